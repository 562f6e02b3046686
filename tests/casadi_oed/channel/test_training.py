"""Training sequences for a telecommunication channel (Bombois (2013) chapter 12, (6.6), (9.8)).

The Hessian V'' is checked against finite differences of the exact degradation,
P_θ⁻¹ against its closed form for an FIR channel (a Toeplitz matrix of the
autocorrelation), the design's optimality against random feasible spectra, and
the predicted gain over white noise in a Monte Carlo study with fixed seeds.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.linalg import toeplitz

import casadi_oed as oed
from casadi_oed import channel as ch
from casadi_oed.errors import InputError, InputTypeError

THETA = np.array([0.3, 1.0, 0.9, 0.2])
STRUCTURE = oed.FIR(nb=4, nk=0)
SETTING = ch.DeconvolutionSetting(delay=3, noise_variance=0.003, n_grid=64)
N_TAPS = 10


@pytest.fixture(scope="module")
def design() -> ch.TrainingDesign:
    return ch.design_training_sequence(
        STRUCTURE, THETA, SETTING, N_TAPS, ch.TrainingSetting(n_samples=100, power=1.0)
    )


def test_hessian_matches_finite_differences_of_the_exact_degradation():
    """Central differences have an O(h²) error with a large fourth derivative here
    (measured 4e-5 at h = 1e-4 for the (0, 0) entry); h = 1e-5 makes it 100× smaller
    while the rounding of V (≈ 1e-17) over 4h² stays below 1e-7."""
    hessian = ch.equalisation_hessian(STRUCTURE, THETA, SETTING, N_TAPS)
    step, k = 1e-5, THETA.size

    def degradation(theta):
        return ch.equalisation_degradation(STRUCTURE, THETA, theta, SETTING, N_TAPS)

    numeric = np.empty((k, k))
    for i in range(k):
        for j in range(k):
            ei, ej = step * np.eye(k)[i], step * np.eye(k)[j]
            numeric[i, j] = (
                degradation(THETA + ei + ej)
                - degradation(THETA + ei - ej)
                - degradation(THETA - ei + ej)
                + degradation(THETA - ei - ej)
            ) / (4 * step**2)
    np.testing.assert_allclose(hessian, numeric, atol=1e-6 * np.abs(hessian).max())
    assert np.linalg.eigvalsh(hessian).min() > 0
    assert degradation(THETA) == pytest.approx(0.0, abs=1e-14)


def test_degradation_is_the_extra_error_variance_on_the_true_channel():
    """V(θ̂) = J(θ₀, κ(θ̂))² − J(θ₀, κ₀)², here through h2_performance (the ratio path)."""
    theta_hat = THETA + np.array([0.02, -0.01, 0.015, 0.005])
    designed = ch.nominal_equaliser(STRUCTURE, theta_hat, SETTING, N_TAPS)
    ideal = ch.nominal_equaliser(STRUCTURE, THETA, SETTING, N_TAPS)
    difference = (
        oed.h2_performance(STRUCTURE, THETA, designed, SETTING) ** 2
        - oed.h2_performance(STRUCTURE, THETA, ideal, SETTING) ** 2
    )
    value = ch.equalisation_degradation(STRUCTURE, THETA, theta_hat, SETTING, N_TAPS)
    assert value == pytest.approx(difference, rel=1e-8)
    assert value > 0


def test_designed_information_is_the_toeplitz_matrix_of_the_autocorrelation(design):
    """FIR channel: P_θ⁻¹ = (N/σ_v²) Toeplitz(c_0 … c_{k−1}) (6.6)."""
    expected = 100 / 0.003 * toeplitz(design.coefficients)
    np.testing.assert_allclose(design.information, expected, rtol=1e-9, atol=1e-6)
    assert design.spectrum.power(design.coefficients) == pytest.approx(1.0, rel=1e-6)
    assert np.all(design.spectrum_values(np.linspace(0, np.pi, 200)) >= -1e-7)
    white = 0.5 * np.trace(np.linalg.solve(100 / 0.003 * np.eye(4), design.hessian))
    assert design.white_expected_degradation == pytest.approx(white, rel=1e-12)


def test_design_beats_white_noise_and_random_spectra_of_the_same_power(design):
    assert design.gain > 1.3
    rng = np.random.default_rng(4)
    for _ in range(50):
        factor = rng.standard_normal(4)
        lags = np.correlate(factor, factor, "full")[3:] / np.sum(factor**2)  # power 1, Φ ≥ 0
        information = 100 / 0.003 * toeplitz(lags)
        trial = 0.5 * np.trace(np.linalg.solve(information, design.hessian))
        assert trial >= design.expected_degradation * (1 - 1e-6)


def test_monte_carlo_degradation_of_the_designed_training_against_white_noise(design):
    """400 runs each (fixed seeds), N = 100 samples of power 1.

    Each run's V(θ̂) is one draw; the two means are independent, so the standard error
    of their difference is sqrt(s_d²/n + s_w²/n) with the sample variances s². The
    design's advantage must exceed 3 s.e. (the predicted gap is about 35 % of the
    white mean with a coefficient of variation near 1.2, i.e. ≈ 5 s.e. at n = 400).
    The mean itself is ½ tr(V''P_θ) only to first order: E[(ΣφφT)⁻¹] exceeds its
    inverse mean by N/(N − k − 1) ≈ 5 % for white noise, and V is cubic beyond the
    Hessian; so each mean must match the prediction within 3 s.e. plus 15 %.
    """
    n = 400
    trial = functools.partial(ch.degradation_trial, design=design)
    white_trial = functools.partial(trial, coefficients=design.white_coefficients)
    designed = oed.run_monte_carlo(trial, n, seed=1, n_jobs=1, progress=False)
    white = oed.run_monte_carlo(white_trial, n, seed=2, n_jobs=1, progress=False)
    d, w = designed.stack("degradation"), white.stack("degradation")
    assert d.size == w.size == n and np.all(d >= 0) and np.all(w >= 0)
    error = np.sqrt(d.var(ddof=1) / n + w.var(ddof=1) / n)
    assert w.mean() - d.mean() > 3 * error
    for sample, predicted in (
        (d, design.expected_degradation),
        (w, design.white_expected_degradation),
    ):
        standard_error = sample.std(ddof=1) / np.sqrt(n)
        assert abs(sample.mean() - predicted) < 3 * standard_error + 0.15 * predicted
    # Both sequences had the power budget (sample power within 5 s.e. of 1).
    assert abs(designed.stack("power").mean() - 1.0) < 0.05
    assert abs(white.stack("power").mean() - 1.0) < 0.05


def test_realised_sequence_has_the_designed_autocorrelation(design):
    u = ch.TrainingDesign.realize(
        ch.TrainingDesign(**{**design.__dict__, "training": ch.TrainingSetting(n_samples=200_000)})
    , rng=0)  # fmt: skip
    lags = np.array([np.mean(u[: u.size - m] * u[m:]) for m in range(4)])
    # Standard error of a lag estimate ≈ sqrt(Σ_τ ρ(τ)²/N) ≤ sqrt(4/N) ≈ 0.0045 here.
    np.testing.assert_allclose(lags, design.coefficients, atol=0.02)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: ch.TrainingSetting(n_lags=0), InputError, "n_lags"),
        (lambda: ch.TrainingSetting(power=-1.0), InputError, "power"),
        (lambda: ch.TrainingSetting(n_sample=10), InputTypeError, "n_samples"),
        (lambda: ch.design_training_sequence(STRUCTURE, THETA, SETTING, N_TAPS, {"power": 1}),
         InputTypeError, "training"),
        (lambda: ch.equalisation_hessian(STRUCTURE, THETA, SETTING, -1), InputError, "n_taps"),
        (lambda: ch.equalisation_hessian(STRUCTURE, THETA, SETTING, True),
         InputTypeError, "n_taps"),
        (lambda: ch.design_training_sequence(oed.ARX(na=1, nb=2, nk=0), [-0.5, 1.0, 0.5],
                                             SETTING, N_TAPS), InputError, "output-error"),
        (lambda: ch.least_costly_training(oed.ARX(na=1, nb=2, nk=0), [-0.5, 1.0, 0.5],
                                          SETTING, N_TAPS), InputError, "output-error"),
        (lambda: ch.plot_training_spectrum("design"), InputTypeError, "design"),
        (lambda: ch.plot_equalisation({}), InputTypeError, "results"),
        (lambda: ch.plot_equalisation({"a": 1.0}), InputTypeError, "results"),
    ],
)  # fmt: skip
def test_bad_inputs_are_named(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_figures_draw_what_they_say(design):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = ch.plot_training_spectrum(design)
    assert len(ax.lines) == 2 and len(ax.figure.axes) == 2  # the channel on a twin axis
    np.testing.assert_allclose(
        ax.lines[0].get_ydata(), design.spectrum_values(ax.lines[0].get_xdata())
    )
    region = oed.UncertaintyRegion(
        oed.Ellipsoid.from_covariance(THETA, 1e-4 * np.eye(4)), STRUCTURE
    )
    nominal = ch.nominal_equaliser(STRUCTURE, THETA, SETTING, N_TAPS)
    results = {
        "nominal": oed.h2_worst_case(region, nominal, SETTING),
        "zero-forcing-ish": oed.h2_worst_case(region, oed.Equaliser(np.eye(N_TAPS)[3], 3), SETTING),
    }
    axes = ch.plot_equalisation(results)
    assert len(axes.lines) == 4
    np.testing.assert_allclose(axes.lines[0].get_ydata(), results["nominal"].frequency_bound)
    assert f"{results['nominal'].bound:.4g}" in axes.get_legend().get_texts()[0].get_text()
    plt.close("all")
