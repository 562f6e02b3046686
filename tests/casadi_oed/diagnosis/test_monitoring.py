"""Monitoring (Bombois (2013) §8.1): the Harris index against its closed form, variance checks.

Plant y = b z⁻ᵈ u + v with an AR(2) disturbance v = e/A, d = 3 (declared here):
under minimum-variance control y = F e (F the first d terms of 1/A), so η = 1;
under a detuned controller η = Σ_{i<d} h_i² / Σ h_i² with h the impulse response
of the closed loop S/A, computed here from the loop polynomials (closed form).
"""

import numpy as np
import pytest
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.diagnosis import fit_ar, harris_index, monitor_variances
from casadi_oed.errors import UnstableModelError

A = np.array([1.0, -1.5, 0.7])  # AR(2) disturbance, poles at 0.837 ∠ ±0.46 rad
B, DELAY, SIGMA2 = 0.8, 3, 0.1
N, N_RUNS, ORDER = 4000, 200, 10


def _minimum_variance_parts():
    unit = np.zeros(40)
    unit[0] = 1.0
    impulse = lfilter([1.0], A, unit)
    f = impulse[:DELAY]  # 1/A = F + z^-d L/A
    remainder = np.convolve(A, f)
    remainder = np.pad(remainder, (0, 8))
    remainder[0] -= 1.0
    assert np.allclose(remainder[:DELAY], 0.0)
    l_poly = -np.trim_zeros(remainder[DELAY:], "b")
    return f, l_poly


def _plant():
    """y = b z^-d u + e/A as an ARX model: A y = b A z^-d u + e."""
    return oed.Plant(oed.ARX(na=2, nb=3, nk=DELAY), np.concatenate([A[1:], B * A]), SIGMA2)


def _minimum_variance_controller():
    """C = L/(b F A): y = v/(1 + z^-d L/(F A)) = F A v/(F A + z^-d L) = F e."""
    f, l_poly = _minimum_variance_parts()
    return (l_poly / B, np.convolve(f, A))


def _closed_form(gain):
    """Index and variance under u = −K y: y = e/(A (1 + K b z^-d)), from its impulse response."""
    characteristic = np.zeros(DELAY + 1)
    characteristic[0], characteristic[DELAY] = 1.0, gain * B
    unit = np.zeros(20000)
    unit[0] = 1.0
    h = lfilter([1.0], np.convolve(A, characteristic), unit)
    return float(h[:DELAY] @ h[:DELAY] / (h @ h)), SIGMA2 * float(h @ h)


def test_minimum_variance_control_gives_index_one_and_the_closed_form_variance():
    f, _ = _minimum_variance_parts()  # σ²_mv = σ²(1 + f1² + f2²)
    data = oed.simulate(_plant(), np.zeros(N), controller=_minimum_variance_controller(), rng=0)
    # The loop really is at minimum variance: y = F e sample by sample.
    assert np.allclose(data.y, lfilter(f, [1.0], data.noise), atol=1e-9)
    result = harris_index(data.y, DELAY, order=ORDER)
    assert result.lower <= 1.0 <= result.upper + 1e-12
    assert result.index == pytest.approx(1.0, abs=0.03)
    assert result.minimum_variance == pytest.approx(SIGMA2 * (f @ f), rel=0.1)


@pytest.mark.parametrize("gain", [0.3, 0.8])
def test_harris_index_interval_covers_the_closed_form_at_its_level(gain):
    """Harris index: Monte Carlo mean and interval coverage against the closed form.

    Run count: the mean bound is 3 standard errors of the N_RUNS-run mean plus the
    fixed bias allowance, and the coverage bound 3 binomial standard errors
    (3·√(0.95·0.05/200) = 0.046); both widen as the count falls, so N_RUNS = 200
    is kept.
    """
    plant, controller = _plant(), gain
    exact, _ = _closed_form(gain)
    assert 0.2 < exact < 0.95
    children = np.random.SeedSequence(7).spawn(N_RUNS)
    estimates, covered = [], []
    for child in children:
        data = oed.simulate(
            plant, np.zeros(N), controller=controller, rng=np.random.default_rng(child)
        )
        result = harris_index(data.y, DELAY, order=ORDER, alpha=0.95)
        estimates.append(result.index)
        covered.append(result.lower <= exact <= result.upper)
    estimates = np.array(estimates)
    # Monte Carlo mean vs closed form: three standard errors of the mean, plus the
    # O(p/N) bias of a least-squares AR fit, allowed up to half a standard deviation.
    spread = estimates.std()
    assert abs(estimates.mean() - exact) <= 3 * spread / np.sqrt(N_RUNS) + 0.5 * spread
    # Coverage of the delta-method interval vs its nominal 95 %, three binomial errors.
    assert abs(np.mean(covered) - 0.95) <= 3 * np.sqrt(0.95 * 0.05 / N_RUNS)


def test_variance_monitoring_interval_and_alarm():
    """Variance interval coverage and the alarm rate at the requirement, by Monte Carlo.

    Run count: both bounds are 3 binomial standard errors of the N_RUNS-run rate
    (0.046 for the coverage, 0.033 for the alarm rate at 200 runs), widening as
    the count falls, so N_RUNS = 200 is kept.
    """
    plant, controller = _plant(), 0.8
    _, variance = _closed_form(0.8)
    children = np.random.SeedSequence(8).spawn(N_RUNS)
    covered, alarms = [], []
    for child in children:
        data = oed.simulate(
            plant, np.zeros(N), controller=controller, rng=np.random.default_rng(child)
        )
        checks = monitor_variances(data.u, data.y, {"y": variance}, order=ORDER)
        covered.append(checks["y"].lower <= variance <= checks["y"].upper)
        alarms.append(checks["y"].alarm)
    assert abs(np.mean(covered) - 0.95) <= 3 * np.sqrt(0.95 * 0.05 / N_RUNS)
    # At the requirement the alarm fires only when the interval misses from above: ≈ 2.5 %.
    assert np.mean(alarms) <= 0.025 + 3 * np.sqrt(0.025 * 0.975 / N_RUNS)
    # A doubled disturbance variance is flagged.
    louder = oed.Plant(plant.structure, plant.theta, 2 * SIGMA2)
    data = oed.simulate(louder, np.zeros(N), controller=controller, rng=1)
    assert monitor_variances(data.u, data.y, {"y": variance}, order=ORDER)["y"].alarm


def test_monitoring_refuses_bad_arguments():
    with pytest.raises(oed.InputError, match="delay must be a positive integer"):
        harris_index(np.random.default_rng(0).standard_normal(500), 0)
    with pytest.raises(oed.InputError, match="requirements keys must be 'u' or 'y'"):
        monitor_variances(np.zeros(500), np.ones(500), {"r": 1.0})
    with pytest.raises(oed.InputError, match="alpha must be in"):
        harris_index(np.random.default_rng(0).standard_normal(500), 2, alpha=1.5)


def test_a_random_walk_is_refused_and_a_persistent_stationary_signal_is_not():
    """The Dickey–Fuller test behind every AR fit, at its 5 % level, over 100 seeds."""

    def refused(signal: np.ndarray, order: int) -> bool:
        try:
            fit_ar(signal, order)
        except UnstableModelError as error:
            # A root of the fit on or outside the circle, or inside but not significantly.
            assert "unit root" in str(error) or "is unstable" in str(error)
            return True
        return False

    seeds = [np.random.default_rng(seed).standard_normal(1000) for seed in range(100)]
    walks = sum(refused(np.cumsum(e), 5) for e in seeds)
    persistent = sum(refused(lfilter([1.0], [1.0, -0.95], e), 5) for e in seeds)
    long_order = sum(refused(lfilter([1.0], [1.0, -0.9], e), 20) for e in seeds)
    # Least squares puts every walk's root just inside the circle: each would look stationary.
    assert walks >= 90
    assert persistent == 0 and long_order == 0
    # The index of a walk would be a number without meaning: refused, naming the signal.
    with pytest.raises(UnstableModelError, match=r"y has a unit root|of y is unstable"):
        harris_index(np.cumsum(seeds[0]), 2, order=5)
