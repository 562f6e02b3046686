"""Tests of casadi_oed.cases: the reference cases recomputed, and the Landau C_id.

Every expected number is recomputed here from its definition, independently of
the code under test where possible; the case name (C1..C5 of docs/cases.rst)
is quoted in each test.
"""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
from scipy import linalg, stats

from casadi_oed import cases, loops, polynomials
from casadi_oed.errors import InputError, InputTypeError, UnstableModelError


def _zinv_eval(p, w):
    """p(e^{-jω}) for an ascending z⁻¹ polynomial (independent of the module)."""
    z_inv = np.exp(-1j * np.asarray(w, dtype=float))
    return sum(c * z_inv**k for k, c in enumerate(p))


def _landau_full_b():
    c1 = cases.landau()
    return np.concatenate([np.zeros(c1.nk), c1.b])


def _spectral_radius_char(num_c, den_c):
    """Largest |root| of A·Dc + z^-nk B·Nc for the C1 plant (z⁻¹ polynomials)."""
    a = np.array(cases.landau().a)
    b = _landau_full_b()
    p1 = np.convolve(a, den_c)
    p2 = np.convolve(b, num_c)
    n = max(p1.size, p2.size)
    p = np.zeros(n)
    p[: p1.size] += p1
    p[: p2.size] += p2
    return float(np.abs(np.roots(p)).max())


# ---------------------------------------------------------------------------
# C1 — the Landau plant
# ---------------------------------------------------------------------------


def test_c1_poles_match_readme():
    """C1: |p| = 0.986 at 0.3936 rad/sample and 0.959 at 1.4817 rad/sample."""
    c1 = cases.landau()
    poles = np.roots(c1.a)  # monic z⁻¹ polynomial of degree 4 = z⁴ A(z⁻¹) in z
    upper = sorted((p for p in poles if p.imag > 0), key=lambda p: np.angle(p))
    assert len(upper) == 2
    for pole, modulus, freq in zip(upper, c1.pole_moduli, c1.pole_frequencies, strict=True):
        assert round(abs(pole), 3) == modulus
        assert round(float(np.angle(pole)), 4) == freq


def test_c1_static_gain():
    """C1: B0(1)/A0(1) = 1.0753, also through control's dcgain of the plant."""
    c1 = cases.landau()
    gain = sum(c1.b) / sum(c1.a)
    assert round(gain, 4) == c1.static_gain
    assert float(control.dcgain(c1.transfer_function())) == pytest.approx(gain, rel=1e-12)


def test_c1_plant_frequency_response_and_theta():
    """C1: the z-form TransferFunction equals z⁻³B0/A0 on the unit circle."""
    c1 = cases.landau()
    w = np.linspace(0.01, 3.1, 50)
    expected = _zinv_eval(_landau_full_b(), w) / _zinv_eval(c1.a, w)
    got = c1.transfer_function()(np.exp(1j * w))
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    np.testing.assert_array_equal(c1.theta0, [*c1.a[1:], *c1.b])


# ---------------------------------------------------------------------------
# C1 — the identification controller
# ---------------------------------------------------------------------------


def test_landau_controller_structure():
    """C1 C_id: order <= 4, integral action (pole at z = 1), otherwise stable."""
    ctrl = cases.landau_controller()
    assert control.isdtime(ctrl, strict=True)
    den = np.asarray(ctrl.den[0][0], dtype=float)
    assert den.size - 1 <= 4
    poles = np.roots(den)
    assert np.min(np.abs(poles - 1.0)) < 1e-12
    others = poles[np.abs(poles - 1.0) > 1e-9]
    assert np.all(np.abs(others) < 1.0)
    num, den_zinv = polynomials.controller_polynomials(ctrl)
    np.testing.assert_allclose(num, cases.LANDAU_CONTROLLER_NUMERATOR)
    np.testing.assert_allclose(den_zinv, [*cases.LANDAU_CONTROLLER_DENOMINATOR, 0.0])


def test_landau_controller_stabilises_two_ways():
    """C1: closed-loop poles inside |z| < 1 by A·Dc + B·Nc and by control.feedback."""
    c1 = cases.landau()
    ctrl = cases.landau_controller()
    from_polys = loops.closed_loop_poles(c1.a, c1.b, c1.nk, ctrl)
    loop = control.feedback(control.ss(c1.transfer_function()) * control.ss(ctrl))  # u = r − C y
    from_ss = np.linalg.eigvals(loop.A)
    assert from_polys.size == from_ss.size == 6
    assert np.abs(from_polys).max() < 1.0
    assert np.abs(from_ss).max() < 1.0
    # Same poles as sets: every pole of one path has a partner in the other.
    distance = np.abs(from_polys[:, None] - from_ss[None, :])
    assert distance.min(axis=1).max() < 1e-8
    assert distance.min(axis=0).max() < 1e-8
    # The design requirement: every pole in |z| <= 0.9 (up to the rounding of C).
    assert np.abs(from_polys).max() < cases.LANDAU_CONTROLLER_POLE_RADIUS + 1e-3


def test_landau_modulus_margin_dense_grid_and_control():
    """C1: 1/‖S‖∞ >= 0.5 on a 2^17 grid, equal to control.stability_margins' sm."""
    c1 = cases.landau()
    ctrl = cases.landau_controller()
    num_c, den_c = polynomials.controller_polynomials(ctrl)
    w = np.linspace(0.0, np.pi, 2**17)
    ad = _zinv_eval(np.convolve(c1.a, den_c), w)
    bn = _zinv_eval(np.convolve(_landau_full_b(), num_c), w)
    grid_margin = 1.0 / np.abs(ad / (ad + bn)).max()
    assert grid_margin >= 0.5
    _, _, sm, _, _, _ = control.stability_margins(c1.transfer_function() * ctrl, method="poly")
    margins = cases.landau_controller_margins()
    assert margins.modulus_margin == pytest.approx(grid_margin, rel=1e-6)
    assert margins.modulus_margin == pytest.approx(sm, rel=1e-6)
    assert 1.0 / loops.sensitivity_peak(c1.a, c1.b, c1.nk, ctrl) == pytest.approx(sm, rel=1e-6)


def test_landau_gain_and_phase_margins_match_control():
    """C1: gain margin >= 2 and phase margin equal to control's; gm is exact."""
    c1 = cases.landau()
    ctrl = cases.landau_controller()
    gm, pm, _, wpc, wgc, _ = control.stability_margins(c1.transfer_function() * ctrl, method="poly")
    margins = cases.landau_controller_margins()
    assert margins.gain_margin >= 2.0
    assert margins.gain_margin == pytest.approx(gm, rel=1e-6)
    assert margins.gain_margin_frequency == pytest.approx(wpc, rel=1e-6)
    assert margins.phase_margin == pytest.approx(pm, rel=1e-6)
    assert margins.phase_margin_frequency == pytest.approx(wgc, rel=1e-6)
    assert margins.lower_gain_margin == 0.0
    # The gain margin is where stability is lost.
    num_c, den_c = polynomials.controller_polynomials(ctrl)
    assert _spectral_radius_char(num_c * margins.gain_margin * (1 - 1e-4), den_c) < 1.0
    assert _spectral_radius_char(num_c * margins.gain_margin * (1 + 1e-4), den_c) > 1.0
    # No lower gain margin: stable all the way down to a tiny gain.
    for k in (1e-3, 0.1, 0.5):
        assert _spectral_radius_char(num_c * k, den_c) < 1.0


def test_landau_delay_margin():
    """C1: L e^{-jωτ} = −1 at the delay margin; 1 extra sample is tolerated, 2 are not."""
    c1 = cases.landau()
    margins = cases.landau_controller_margins()
    num_c, den_c = polynomials.controller_polynomials(cases.landau_controller())
    w, tau = margins.delay_margin_frequency, margins.delay_margin
    loop = _zinv_eval(np.convolve(_landau_full_b(), num_c), w) / _zinv_eval(
        np.convolve(c1.a, den_c), w
    )
    assert loop * np.exp(-1j * w * tau) == pytest.approx(-1.0, abs=1e-8)
    assert 1.0 < tau < 2.0
    one, two = np.array([0.0, 1.0]), np.array([0.0, 0.0, 1.0])
    assert _spectral_radius_char(np.convolve(num_c, one), np.append(den_c, 0.0)) < 1.0
    assert _spectral_radius_char(np.convolve(num_c, two), np.append(den_c, [0.0, 0.0])) > 1.0


def test_landau_margins_are_the_documented_ones():
    """C1: the numbers quoted in landau_controller's docstring are the computed ones."""
    m = cases.landau_controller_margins()
    assert round(m.modulus_margin, 3) == 0.714
    assert round(m.gain_margin, 2) == 3.56
    assert round(m.phase_margin, 1) == 72.0
    assert round(m.delay_margin, 2) == 1.42
    assert round(m.delay_margin_seconds, 3) == 0.071
    assert round(m.bandwidth, 3) == 0.096
    assert len(m.gain_crossover_frequencies) == 5
    np.testing.assert_allclose(
        m.closed_loop_pole_moduli, [0.9007, 0.8998, 0.8998, 0.8704, 0.8704, 0.2864], atol=5e-5
    )
    assert m.integral_action
    assert m.controller_pole_moduli == pytest.approx((1.0, 0.0), abs=1e-12)
    assert "modulus margin" in m.summary()


def test_landau_margins_recomputed_from_their_definitions():
    """C1: the figures test_landau_margins_are_the_documented_ones
    compares with the docstring, derived here without casadi_oed.loops: closed-loop
    poles by numpy.roots, gain crossovers and the bandwidth on a 2^17 grid refined by
    brentq, the delay margin from its definition min ((∠L + π) mod 2π)/ω_c."""
    from scipy.optimize import brentq

    c1 = cases.landau()
    m = cases.landau_controller_margins()
    num_c, den_c = polynomials.controller_polynomials(cases.landau_controller())
    a, b = np.array(c1.a), _landau_full_b()
    characteristic = np.zeros(max(a.size + den_c.size, b.size + num_c.size) - 1)
    characteristic[: a.size + den_c.size - 1] += np.convolve(a, den_c)
    characteristic[: b.size + num_c.size - 1] += np.convolve(b, num_c)
    moduli = np.sort(np.abs(np.roots(np.trim_zeros(characteristic, "b"))))[::-1]
    np.testing.assert_allclose(m.closed_loop_pole_moduli, moduli, atol=1e-9)

    def loop(w):
        return _zinv_eval(np.convolve(b, num_c), w) / _zinv_eval(np.convolve(a, den_c), w)

    grid = np.linspace(1e-6, np.pi, 2**17)
    gain = np.abs(loop(grid)) - 1.0
    brackets = np.flatnonzero(np.sign(gain[:-1]) != np.sign(gain[1:]))
    crossovers = np.array(
        [brentq(lambda w: abs(loop(w)) - 1.0, grid[i], grid[i + 1], xtol=1e-14) for i in brackets]
    )
    np.testing.assert_allclose(m.gain_crossover_frequencies, crossovers, rtol=1e-7)
    delays = np.mod(np.angle(loop(crossovers)) + np.pi, 2 * np.pi) / crossovers
    assert m.delay_margin == pytest.approx(delays.min(), rel=1e-6)
    complementary = np.abs(loop(grid) / (1 + loop(grid))) - 1 / np.sqrt(2)
    first = int(np.flatnonzero(complementary < 0)[0])
    bandwidth = brentq(
        lambda w: abs(loop(w) / (1 + loop(w))) - 1 / np.sqrt(2), grid[first - 1], grid[first]
    )
    assert m.bandwidth == pytest.approx(bandwidth, rel=1e-6)


def test_landau_tuning_is_reproducible():
    """C1: re-running the tuning gives the published coefficients after rounding."""
    r = cases.tune_landau_controller()
    np.testing.assert_allclose(np.round(r, 3), cases.LANDAU_CONTROLLER_NUMERATOR, atol=1e-12)
    assert _spectral_radius_char(r, np.array([1.0, -1.0])) <= 0.9 + 1e-6


def test_pure_integral_controller_barely_stabilises():
    """C1: k/(1 − z⁻¹) is stable only for 0 < k < 0.0259 and never beats |p| ≈ 0.99.

    The range is computed two ways: from the gain margin of 1/(1 − z⁻¹) scaled
    down to a stable gain (Nyquist crossing), and by bisection on the
    closed-loop spectral radius.
    """
    c1 = cases.landau()
    k0 = 0.005
    integral = control.tf([k0, 0.0], [1.0, -1.0], True)  # k0 z/(z − 1) = k0/(1 − z⁻¹)
    k_max_nyquist = k0 * loops.loop_margins(c1.a, c1.b, c1.nk, integral).gain_margin

    def stable(k):
        return _spectral_radius_char(np.array([k]), np.array([1.0, -1.0])) < 1.0

    lo, hi = k0, 1.0
    assert stable(lo)
    assert not stable(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    assert k_max_nyquist == pytest.approx(lo, rel=1e-8)
    assert round(k_max_nyquist, 4) == 0.0259
    # Small positive gains are stable, negative ones are not (no lower limit but 0).
    assert stable(1e-6)
    assert not stable(-1e-6)
    # The best spectral radius over the whole stable range stays above the
    # open-loop resonance 0.986: integral control makes the slowest mode worse.
    ks = np.linspace(1e-4, k_max_nyquist * 0.999, 400)
    best = min(_spectral_radius_char(np.array([k]), np.array([1.0, -1.0])) for k in ks)
    assert 0.986 < best < 0.995
    assert cases.landau_controller_margins().spectral_radius < best - 0.08


# ---------------------------------------------------------------------------
# C2 — worst-case |T|
# ---------------------------------------------------------------------------


def test_c2_information_matrix_lyapunov():
    """C2: I_F = (1/λ) E[ψψᵀ] via a discrete Lyapunov equation.

    ψ1 = z⁻¹/(1 + f1 z⁻¹) u and ψ2 = −b1 z⁻²/(1 + f1 z⁻¹)² u, u unit white:
    states x1 = ψ1, x2 = z⁻¹/(1 + f1 z⁻¹) x1, ψ2 = −b1 x2.
    """
    c2 = cases.case_c2()
    b1, f1 = c2.theta0
    a = np.array([[-f1, 0.0], [1.0, -f1]])
    b = np.array([[1.0], [0.0]])
    c = np.array([[1.0, 0.0], [0.0, -b1]])
    p = linalg.solve_discrete_lyapunov(a, c2.input_variance * (b @ b.T))
    info = c @ p @ c.T / c2.noise_variance
    np.testing.assert_allclose(info, c2.information_per_sample, rtol=1e-4)
    np.testing.assert_allclose(c2.inverse_covariance, c2.n_samples * info, rtol=1e-4)


def test_c2_information_matrix_frequency_integral():
    """C2: I_F = (1/2πλ) ∫ Ψ Ψ* Φu dω on a dense periodic grid (exponential convergence)."""
    c2 = cases.case_c2()
    b1, f1 = c2.theta0
    w = 2.0 * np.pi * np.arange(4096) / 4096
    z_inv = np.exp(-1j * w)
    psi = np.vstack([z_inv / (1 + f1 * z_inv), -b1 * z_inv**2 / (1 + f1 * z_inv) ** 2])
    info = (psi @ psi.conj().T).real / w.size * c2.input_variance / c2.noise_variance
    np.testing.assert_allclose(info, c2.information_per_sample, rtol=1e-4)


def test_c2_nominal_complementary_sensitivity():
    """C2: |T(θ0)| with T = G0 C/(1 + G0 C), C = 1, at the tabulated ω."""
    c2 = cases.case_c2()
    w = np.array(c2.omega)
    g = _zinv_eval([0.0, *c2.b], w) / _zinv_eval(c2.f, w)
    t = np.abs(c2.controller_gain * g / (1 + c2.controller_gain * g))
    np.testing.assert_allclose(t, c2.nominal, atol=1e-6)
    # Same through control's TransferFunction objects.
    loop = c2.transfer_function() * c2.controller()
    t_ctrl = np.abs(control.feedback(loop)(np.exp(1j * w)))
    np.testing.assert_allclose(t_ctrl, c2.nominal, atol=1e-6)


def test_c2_chi2_and_worst_case_brute_force():
    """C2: χ²_0.95(2) and the worst case of |T| over the filled ellipsoid by brute force."""
    c2 = cases.case_c2()
    chi2 = stats.chi2.ppf(c2.alpha, 2)
    assert chi2 == pytest.approx(c2.chi2_quantile, abs=1e-6)
    half = np.linalg.cholesky(np.linalg.inv(c2.inverse_covariance))
    angles = np.linspace(0.0, 2.0 * np.pi, 20001)
    radii = np.linspace(0.0, 1.0, 11)
    unit = np.concatenate([r * np.vstack([np.cos(angles), np.sin(angles)]) for r in radii], axis=1)
    theta = np.asarray(c2.theta0)[:, None] + math.sqrt(chi2) * half @ unit
    for w, nominal, worst in zip(c2.omega, c2.nominal, c2.worst_case, strict=True):
        z_inv = np.exp(-1j * w)
        g = theta[0] * z_inv / (1 + theta[1] * z_inv)
        brute = np.abs(g / (1 + g)).max()
        assert brute == pytest.approx(worst, abs=2e-6)
        assert worst > nominal


# ---------------------------------------------------------------------------
# C3 — least costly input
# ---------------------------------------------------------------------------


def test_c3_data_shape():
    """C3: 40 frequencies of linspace(1e-3, π, 40); powers fall with M."""
    c3 = cases.case_c3()
    np.testing.assert_array_equal(c3.omega, np.linspace(1e-3, np.pi, 40))
    assert c3.lags == (1, 2, 5, 10)
    assert all(p1 > p2 for p1, p2 in zip(c3.min_power, c3.min_power[1:], strict=False))
    assert c3.equality_ratio == pytest.approx(c3.relative_bound)
    assert c3.theta0 == cases.case_c2().theta0


def test_c3_white_noise_power_by_bisection():
    """C3: M = 1 (white) minimum power 6.27387 by bisection on the input variance.

    White input of variance σ² gives P⁻¹ = N σ² I_F (I_F of case C2, unit
    input); the worst case of |T| on the ellipsoid boundary is taken by brute
    force on 8001 points per frequency.
    """
    c2, c3 = cases.case_c2(), cases.case_c3()
    info = np.array(c2.information_per_sample)
    chi2 = stats.chi2.ppf(c3.alpha, 2)
    angles = np.linspace(0.0, 2.0 * np.pi, 8001)
    circle = np.vstack([np.cos(angles), np.sin(angles)])
    w = np.asarray(c3.omega)[:, None]
    z_inv = np.exp(-1j * w)
    b1, f1 = c3.theta0
    g0 = b1 * z_inv / (1 + f1 * z_inv)
    bound = c3.relative_bound * np.abs(g0 / (1 + g0))

    def meets(power):
        half = np.linalg.cholesky(np.linalg.inv(c3.n_samples * power * info))
        theta = np.asarray(c3.theta0)[:, None] + math.sqrt(chi2) * half @ circle
        g = theta[0][None, :] * z_inv / (1 + theta[1][None, :] * z_inv)
        return bool(np.all(np.abs(g / (1 + g)).max(axis=1) <= bound[:, 0]))

    lo, hi = 1.0, 20.0
    assert not meets(lo)
    assert meets(hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if meets(mid) else (mid, hi)
    assert hi == pytest.approx(c3.min_power[0], rel=1e-5)


# ---------------------------------------------------------------------------
# C4 — application constraint in closed form
# ---------------------------------------------------------------------------


def test_c4_closed_form_powers():
    """C4: min power γχ²/(2N); white noise σ² >= γχ²/(2N)·λmax(V'') = min·(1 + |ρ|)."""
    c4 = cases.case_c4()
    chi2 = stats.chi2.ppf(c4.alpha, 2)
    scale = c4.gamma * chi2 / 2.0  # MOOSE2: γ multiplies
    # FIR with white input σ²: N·I_F = N σ²/λ · I.
    assert scale * c4.noise_variance / c4.n_samples == pytest.approx(c4.min_power, abs=1e-6)
    for rho, power in zip(c4.white_noise_rho, c4.white_noise_power, strict=True):
        lam_max = np.linalg.eigvalsh(c4.hessian(rho)).max()
        white = scale * c4.noise_variance * lam_max / c4.n_samples
        assert white == pytest.approx(power, abs=1e-5)
        assert white == pytest.approx(c4.min_power * (1 + abs(rho)), abs=1e-5)
        assert abs(rho) > c4.rho_limit(1)  # white noise cannot reach the minimum
    lam_max = np.linalg.eigvalsh(np.array(c4.diagonal_hessian)).max()
    diagonal = scale * c4.noise_variance * lam_max / c4.n_samples
    assert diagonal == pytest.approx(c4.diagonal_min_power, abs=1e-6)


@pytest.mark.parametrize("lags", [1, 2, 3, 5, 10])
def test_c4_rho_limit_is_the_largest_ma_lag_one_correlation(lags):
    """C4: cos(π/(M+1)) is the largest r1/r0 of an MA spectrum with M lags.

    For u = Σ_{i<M} c_i e(t−i), r1/r0 = cᵀ J c/cᵀ c with J the symmetric
    M×M matrix of 1/2 on the first off-diagonals: its top eigenvalue.
    """
    j = 0.5 * (np.eye(lags, k=1) + np.eye(lags, k=-1))
    top = np.linalg.eigvalsh(j).max() if lags > 1 else 0.0
    assert top == pytest.approx(cases.case_c4().rho_limit(lags), abs=1e-12)


# ---------------------------------------------------------------------------
# C5 — MPC case data
# ---------------------------------------------------------------------------


def test_c5_oe_form_matches_state_space():
    """C5: c z⁻¹/(1 − a z⁻¹) has the impulse response c aᵏ⁻¹ of the state space."""
    c5 = cases.case_c5()
    assert c5.theta0 == (c5.output_gain, c5.state_pole)
    _, h = control.impulse_response(c5.transfer_function(), T=np.arange(8))
    expected = np.concatenate([[0.0], c5.output_gain * c5.state_pole ** np.arange(7)])
    np.testing.assert_allclose(np.squeeze(h), expected, atol=1e-12)
    assert len(c5.reference) == 7
    assert c5.reference[:3] == (1.0, 1.0, 1.0)
    assert c5.reference[3:] == (-1.0,) * 4
    assert c5.application_samples == 10
    assert c5.convention == cases.case_c4().convention == "MOOSE2"


# ---------------------------------------------------------------------------
# Data hygiene and validation
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "factory",
    [cases.landau, cases.case_c2, cases.case_c3, cases.case_c4, cases.case_c5],
)
def test_cases_are_frozen_and_hashable(factory):
    """C1–C5: immutable data (tuples, frozen), equal on every call."""
    case = factory()
    assert case == factory()
    hash(case)
    first = dataclasses.fields(case)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(case, first, None)
    assert case.name.startswith("C")


def test_controller_polynomials_conversion():
    """1/(z² − 0.5 z) is z⁻²/(1 − 0.5 z⁻¹): the numerator gets the delays."""
    num, den = polynomials.controller_polynomials(control.tf([1.0], [1.0, -0.5, 0.0], True))
    np.testing.assert_allclose(num, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(den, [1.0, -0.5, 0.0])
    tf = polynomials.transfer_function([2.0], [1.0, -0.5], nk=2)
    num, den = polynomials.controller_polynomials(tf)
    np.testing.assert_allclose(num, [0.0, 0.0, 2.0])
    np.testing.assert_allclose(den, [1.0, -0.5, 0.0])


def test_validation_errors():
    """Bad controllers and unstable loops raise the toolbox's errors."""
    c1 = cases.landau()
    with pytest.raises(InputTypeError):
        polynomials.controller_polynomials([1.0, 2.0])
    with pytest.raises(InputError):
        polynomials.controller_polynomials(control.tf([1.0], [1.0, 1.0]))  # continuous time
    with pytest.raises(InputError):
        polynomials.controller_polynomials(control.tf([1.0, 0.0, 0.0], [1.0, -1.0], True))
    with pytest.raises(InputError):
        loops.closed_loop_poles(c1.a, c1.b, -1, cases.landau_controller())
    with pytest.raises(InputError):
        loops.closed_loop_poles([0.0, 1.0], c1.b, c1.nk, cases.landau_controller())
    with pytest.raises(UnstableModelError):
        loops.loop_margins(c1.a, c1.b, c1.nk, control.tf([0.05, 0.0], [1.0, -1.0], True))
    with pytest.raises(InputError):
        cases.tune_landau_controller(pole_radius=1.5)
