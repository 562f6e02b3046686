"""The asymptotic model θ* of a too-simple structure and its sandwich covariance.

Full-order cases check the formulas against independent code: with a structure
that contains the plant, θ* = θ0, the score covariance Q reduces to σ² Ē ψψᵀ and
the sandwich to (6.6) of :func:`casadi_oed.information_matrix` (open and closed
loop, with and without a noise model). The reduced-order case OE(2, 2) of the
fourth-order plant of :func:`~casadi_oed.bias.undermodelled_oe_scenario` is checked
against Monte Carlo estimates of :func:`~casadi_oed.bias.identify_batch`.

Tolerances from the sample sizes:

* mean: with R runs the average has standard error sd/√R per parameter (sd from
  the sample covariance); 3 s.e. is the bound of the statement. The finite-N bias
  of PEM is O(1/N) against an s.e. of O(1/√(N R)): at N = 5000, R = 200 it stays
  below one s.e. (measured z ≈ 0.7..1.7 at N = 5000, growing to 6 at N = 1000
  with R = 1500 — why the two checks use different N and R).
* covariance: the generalised eigenvalues of a sample covariance of R Gaussian
  vectors in dimension k against the true one spread over
  (1 ± √(k/R))² (Marchenko–Pastur edges): [0.90, 1.11] for k = 4, R = 1500, so
  15 % leaves ~4 % for the O(1/N) error of the asymptotic covariance at N = 1000.
"""

from __future__ import annotations

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed import bias

SCENARIO = bias.undermodelled_oe_scenario()


def _records(plant, n_runs, n_samples, seed):
    spectrum = oed.DesignedSpectrum(oed.WhiteSpectrum(), [1.0])
    return bias.simulate_records(plant, spectrum, n_samples, n_runs, np.random.default_rng(seed))


def test_full_order_oe_gives_theta0_and_the_information_matrix():
    plant = SCENARIO.plant
    model = bias.asymptotic_model(plant.structure, plant, 1.0)
    np.testing.assert_allclose(model.theta, plant.theta, rtol=1e-9, atol=1e-10)
    assert model.residual_variance == pytest.approx(plant.noise_variance, rel=1e-9)
    experiment = oed.Experiment(plant.structure, plant.theta, plant.noise_variance, 1000)
    expected = np.linalg.inv(oed.information_matrix(experiment, 1.0))
    np.testing.assert_allclose(model.covariance(1000), expected, rtol=1e-6)
    np.testing.assert_allclose(model.full_order_covariance(1000), expected, rtol=1e-6)


def test_full_order_arx_in_closed_loop_matches_the_information_matrix():
    # ψ has a noise-driven part and is correlated with past ε: the cross term of Q
    # must vanish exactly and Ψ must equal Ē ψψᵀ.
    structure = oed.ARX(na=2, nb=2)
    theta = np.array([-1.2, 0.5, 0.4, 0.2])
    plant = oed.Plant(structure, theta, 0.3)
    controller = ([0.4], [1.0])
    model = bias.asymptotic_model(structure, plant, 2.0, controller_id=controller)
    np.testing.assert_allclose(model.theta, theta, rtol=1e-8, atol=1e-10)
    experiment = oed.Experiment(structure, theta, 0.3, 500, controller_id=controller)
    expected = np.linalg.inv(oed.information_matrix(experiment, 2.0))
    np.testing.assert_allclose(model.covariance(500), expected, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(model.hessian, model.gram, rtol=1e-8, atol=1e-12)


def test_measure_bias_is_the_relative_error_of_the_asymptotic_model():
    model = bias.asymptotic_model(SCENARIO.structure, SCENARIO.plant, 1.0)
    omega = np.array([0.2, 0.5, 1.0])
    g0 = SCENARIO.plant.structure.freqresp(SCENARIO.plant.theta, omega)[0]
    g = SCENARIO.structure.freqresp(model.theta, omega)[0]
    measure = oed.RelativeModelError(weight=3.0)
    np.testing.assert_allclose(
        model.measure_bias(measure, 1.0, omega), np.abs(3.0 * (g - g0) / g), rtol=1e-10
    )
    # θ* is a strict minimum of V̄ and the residual variance exceeds σ² by the misfit.
    assert np.linalg.eigvalsh(model.hessian).min() > 0
    assert model.residual_variance > 1.5 * SCENARIO.plant.noise_variance


@pytest.mark.slow
def test_asymptotic_model_is_the_average_of_200_estimates():
    model = bias.asymptotic_model(SCENARIO.structure, SCENARIO.plant, 1.0)
    n_runs, n_samples = 200, 5000
    u, y = _records(SCENARIO.plant, n_runs, n_samples, seed=2024)
    estimates = bias.identify_batch(SCENARIO.structure, u, y, model.theta)
    error = estimates.sample_mean() - model.theta
    standard_error = np.sqrt(np.diag(estimates.sample_covariance()) / n_runs)
    assert np.all(np.abs(error) <= 3.0 * standard_error), error / standard_error


@pytest.mark.slow
def test_sandwich_covariance_matches_the_sample_and_the_full_order_formula_does_not():
    model = bias.asymptotic_model(SCENARIO.structure, SCENARIO.plant, 1.0)
    n_runs, n_samples = 1500, 1000
    u, y = _records(SCENARIO.plant, n_runs, n_samples, seed=7)
    estimates = bias.identify_batch(SCENARIO.structure, u, y, model.theta)
    sample = estimates.sample_covariance()

    def ratios(reference):
        return np.sort(np.linalg.eigvals(np.linalg.solve(reference, sample)).real)

    sandwich = ratios(model.covariance(n_samples))
    assert np.all(np.abs(sandwich - 1.0) <= 0.15), sandwich
    # (6.7) as identify reports it, λ̄ (Ē ψψᵀ)⁻¹/N: the average reported covariance
    # converges to it, and it is off the sample covariance by up to a factor ~1.9.
    full = model.full_order_covariance(n_samples)
    reported = np.linalg.eigvals(np.linalg.solve(full, estimates.covariance.mean(axis=0))).real
    np.testing.assert_allclose(reported, 1.0, atol=0.05)
    assert ratios(full).min() < 0.7, ratios(full)


@pytest.mark.slow
def test_closed_loop_asymptotic_model_and_sandwich_match_monte_carlo():
    # Direct closed-loop identification with C_id = 0.1 (u = r − 0.1 y): the loop
    # enters A_r and A_e. R = 300 runs: the eigenvalue ratios may spread over
    # (1 ± √(4/300))² = [0.78, 1.24]; 5 % more is allowed for the finite N.
    controller = ([0.1], [1.0])
    model = bias.asymptotic_model(SCENARIO.structure, SCENARIO.plant, 1.0, controller_id=controller)
    n_runs, n_samples = 300, 4000
    white = oed.DesignedSpectrum(oed.WhiteSpectrum(), [1.0])
    u, y = bias.simulate_records(
        SCENARIO.plant, white, n_samples, n_runs, np.random.default_rng(3), controller
    )
    estimates = bias.identify_batch(SCENARIO.structure, u, y, model.theta)
    sample = estimates.sample_covariance()
    error = estimates.sample_mean() - model.theta
    assert np.all(np.abs(error) <= 3.0 * np.sqrt(np.diag(sample) / n_runs))
    ratios = np.linalg.eigvals(np.linalg.solve(model.covariance(n_samples), sample)).real
    edge = np.sqrt(4 / n_runs)
    assert np.all(ratios >= 0.95 * (1 - edge) ** 2) and np.all(ratios <= 1.05 * (1 + edge) ** 2)
