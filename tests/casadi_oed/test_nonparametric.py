"""Non-parametric frequency responses against the truth and against scipy's Welch estimate.

Independent references: G0 of the simulating system, ``scipy.signal.csd``/``welch``
(Welch's averaged periodograms, a different estimator of the same ratio), a
Monte Carlo of the estimate's error against the variance formula (6.72), and the
exact ratio of DFTs of a noise-free periodic response.
"""

import numpy as np
import pytest
from scipy.signal import csd, welch

import casadi_oed as oed
from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.nonparametric import empirical_transfer_function, spectral_analysis

STRUCTURE = oed.ARX(na=1, nb=1, nk=1)
THETA = np.array([-0.8, 0.5])  # G0 = 0.5 z⁻¹/(1 − 0.8 z⁻¹), H0 = 1/(1 − 0.8 z⁻¹)
OMEGA = np.array([0.1, 0.3, 0.6, 1.0, 1.5, 2.2, 3.0])


def _g0(omega):
    return STRUCTURE.freqresp(THETA, omega)[0]


def _open_loop(seed, n, variance=0.1):
    rng = np.random.default_rng(seed)
    plant = oed.Plant(STRUCTURE, THETA, variance)
    return oed.simulate(plant, rng.standard_normal(n), rng=rng)


def test_spectral_analysis_is_within_its_error_bars_and_agrees_with_welch():
    data = _open_loop(0, 40_000)
    estimate = spectral_analysis(data, OMEGA, lag_window=60)
    error = np.abs(estimate.response - _g0(OMEGA))
    assert np.all(error < 4 * estimate.standard_deviation)
    # Welch with 256-sample Hann segments: scipy's csd(u, y) = conj(U)·Y averages.
    f, p_uy = csd(data.u, data.y, nperseg=256)
    _, p_uu = welch(data.u, nperseg=256)
    welch_g = np.interp(OMEGA, 2 * np.pi * f, (p_uy / p_uu).real) + 1j * np.interp(
        OMEGA, 2 * np.pi * f, (p_uy / p_uu).imag
    )
    np.testing.assert_allclose(estimate.response, welch_g, rtol=0.08)
    assert estimate.method == "spa" and estimate.instrument == "u"


def test_error_variance_matches_formula_6_72_by_monte_carlo():
    runs, n = 200, 4096
    omega = np.array([0.5, 1.5, 2.5])
    squared, predicted = np.zeros(omega.size), np.zeros(omega.size)
    for seed in range(runs):
        estimate = spectral_analysis(_open_loop(seed, n, variance=1.0), omega, lag_window=30)
        squared += np.abs(estimate.response - _g0(omega)) ** 2 / runs
        predicted += estimate.standard_deviation**2 / runs
    # E|Ĝ − G0|² is (6.72) plus a small window bias; the sampling error of a mean of
    # 200 squared complex Gaussians is ≈ 1/sqrt(200) = 7 %, so 25 % covers both.
    np.testing.assert_allclose(squared, predicted, rtol=0.25)


def test_closed_loop_uses_the_excitation_as_instrument():
    rng = np.random.default_rng(3)
    plant = oed.Plant(STRUCTURE, THETA, 1.0)
    data = oed.simulate(plant, 0.3 * rng.standard_normal(40_000), controller=0.8, rng=rng)
    with_r = spectral_analysis(data, OMEGA, lag_window=60)
    with_u = spectral_analysis(data, OMEGA, lag_window=60, instrument="u")
    assert with_r.instrument == "r"
    assert np.all(np.abs(with_r.response - _g0(OMEGA)) < 4 * with_r.standard_deviation)
    # Φ_yu/Φ_uu is pulled towards −1/C_id by the noise fed back: far off the truth.
    assert np.mean(np.abs(with_u.response - _g0(OMEGA))) > 5 * np.mean(
        np.abs(with_r.response - _g0(OMEGA))
    )


def test_etfe_is_exact_for_a_noise_free_periodic_response():
    period = 512
    lines = 2 * np.pi * np.arange(1, 40) / period
    r = np.tile(oed.multisine(period, lines), 2)
    data = oed.simulate(oed.Plant(STRUCTURE, THETA, 0.0), r)
    _, steady = data.split(period)  # the second period: no transient left
    estimate = empirical_transfer_function(steady)
    np.testing.assert_allclose(estimate.omega, lines, rtol=1e-12)
    np.testing.assert_allclose(estimate.response, _g0(lines), rtol=1e-9)


def test_overlay_on_the_bode_axes():
    import matplotlib.pyplot as plt

    data = _open_loop(1, 2000)
    data = oed.Dataset(data.u, data.y, sampling_time=0.01)
    estimate = spectral_analysis(data)
    magnitude, phase = estimate.plot()
    assert phase.get_xlabel() == "frequency [Hz]"
    np.testing.assert_allclose(magnitude.lines[0].get_xdata(), estimate.omega / (2 * np.pi * 0.01))
    plt.close("all")


def test_errors():
    data = _open_loop(0, 200)
    with pytest.raises(InputError, match="lag_window must be an integer"):
        spectral_analysis(data, lag_window=0)
    with pytest.raises(InputError, match="instrument='r' needs the excitation"):
        spectral_analysis(oed.Dataset(data.u, data.y), instrument="r")
    with pytest.raises(InputError, match="instrument must be 'u' or 'r'"):
        spectral_analysis(data, instrument="e")
    with pytest.raises(InputTypeError, match="data must be a Dataset"):
        empirical_transfer_function(data.u)
