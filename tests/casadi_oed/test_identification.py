"""Prediction-error identification: exact recovery, covariance, prior, bad input."""

import control
import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed import informativity
from casadi_oed.errors import DimensionError, InputError, NotInformativeError, UnstableModelError
from casadi_oed.identification import steady_state_start, uninformative_directions
from casadi_oed.residuals import residual_tests
from tests.structure_examples import EXAMPLES

PLANT_PARAMETERS = {"a", "b", "f"}


@pytest.mark.parametrize("name", EXAMPLES)
def test_noise_free_data_recover_theta0(name):
    structure, theta0 = EXAMPLES[name]
    rng = np.random.default_rng(10)
    data = oed.simulate(oed.Plant(structure, theta0, 0.0), rng.standard_normal(1000))
    plant_part = [p[0] in PLANT_PARAMETERS for p in structure.parameter_names]
    if structure.nc or structure.nd:
        # Without noise the noise model is not identifiable; the error names exactly
        # the c/d directions and the plant part of the last iterate is exact.
        with pytest.raises(NotInformativeError) as caught:
            oed.identify(structure, data)
        directions = caught.value.directions
        assert np.allclose(directions[plant_part], 0.0, atol=1e-6)
        assert directions.shape[1] == structure.nc + structure.nd
        error = np.abs(caught.value.theta - theta0)[plant_part]
    else:
        error = np.abs(oed.identify(structure, data).theta - theta0)
    assert error.max() < 1e-8


@pytest.mark.parametrize("name", EXAMPLES)
def test_closed_loop_noise_free_recovery(name):
    structure, theta0 = EXAMPLES[name]
    rng = np.random.default_rng(11)
    controller = control.tf([0.05, 0.0], [1.0, -0.3], True)
    data = oed.simulate(
        oed.Plant(structure, theta0, 0.0), rng.standard_normal(1000), controller=controller
    )
    if structure.nc or structure.nd:
        with pytest.raises(NotInformativeError):
            oed.identify(structure, data)
    else:
        assert np.abs(oed.identify(structure, data).theta - theta0).max() < 1e-8


def test_covariance_is_the_inverse_sample_information():
    structure, theta0 = EXAMPLES["BJ"]
    rng = np.random.default_rng(12)
    data = oed.simulate(oed.Plant(structure, theta0, 0.1), rng.standard_normal(2000), rng=rng)
    estimate = oed.identify(structure, data)
    eps, psi = structure.prediction_error_and_gradient(estimate.theta, data.u, data.y)
    sigma2 = eps @ eps / eps.size
    np.testing.assert_allclose(estimate.noise_variance, sigma2, rtol=1e-12)
    np.testing.assert_allclose(
        estimate.covariance, sigma2 * np.linalg.inv(psi.T @ psi), rtol=1e-8, atol=1e-14
    )
    # First-order optimality of (6.4): ψᵀε = 0 at θ̂ (relative to its scale).
    assert np.abs(psi.T @ eps).max() < 1e-6 * np.sqrt(np.diag(psi.T @ psi)).max() * np.sqrt(
        eps @ eps
    )


def test_prior_combines_information_as_in_8_7():
    structure, theta0 = EXAMPLES["OE"]
    plant = oed.Plant(structure, theta0, 0.2)
    rng = np.random.default_rng(13)
    first = oed.identify(structure, oed.simulate(plant, rng.standard_normal(800), rng=rng))
    data = oed.simulate(plant, rng.standard_normal(800), rng=rng)
    alone = oed.identify(structure, data)
    combined = oed.identify(structure, data, prior=first, noise_variance=0.2)
    eps, psi = structure.prediction_error_and_gradient(combined.theta, data.u, data.y)
    np.testing.assert_allclose(
        combined.information, psi.T @ psi / 0.2 + first.information, rtol=1e-8
    )
    # The regularised estimate lies between the two (information-weighted), and for a
    # nearly linear problem it is close to the information-weighted average.
    average = np.linalg.solve(
        first.information + alone.information,
        first.information @ first.theta + alone.information @ alone.theta,
    )
    spread = np.sqrt(np.diag(combined.covariance))
    assert np.all(np.abs(combined.theta - average) < 0.1 * spread)
    # Stationarity of Σε²/σ² + ‖θ − θp‖²: ψᵀε/σ² = P_p⁻¹ (θ − θ_p). The iteration
    # stops at a relative predicted decrease of 1e-12, i.e. a relative gradient ~1e-6.
    np.testing.assert_allclose(
        psi.T @ eps / 0.2, first.information @ (combined.theta - first.theta), rtol=1e-5
    )


def test_residual_tests_accept_the_true_structure_and_reject_a_wrong_one():
    structure, theta0 = EXAMPLES["BJ"]
    rng = np.random.default_rng(14)
    data = oed.simulate(oed.Plant(structure, theta0, 0.1), rng.standard_normal(3000), rng=rng)
    right = residual_tests(oed.identify(structure, data), data)
    wrong = residual_tests(oed.identify(oed.ARX(na=1, nb=1), data), data)
    assert right.passed
    assert not wrong.white and not wrong.independent
    assert np.abs(right.autocorrelation).max() < 4 * right.autocorrelation_bound


def test_whiteness_statistic_has_the_chi2_distribution():
    # The portmanteau statistic for the true model is ~ χ²(M): over 200 noise
    # realisations its mean is M within 3 standard errors (sd of χ²(M) is √(2M)).
    structure, theta0 = EXAMPLES["FIR"]
    plant = oed.Plant(structure, theta0, 1.0)
    rng = np.random.default_rng(15)
    max_lag, statistics = 10, []
    estimate_fixed = oed.Estimate(structure, np.asarray(theta0), np.eye(3), 1.0, 2000)
    for _ in range(200):
        data = oed.simulate(plant, rng.standard_normal(2000), rng=rng)
        statistics.append(residual_tests(estimate_fixed, data, max_lag=max_lag).whiteness_statistic)
    standard_error = np.sqrt(2 * max_lag / 200)
    assert abs(np.mean(statistics) - max_lag) < 3 * standard_error


def test_save_and_load_estimate_losslessly(tmp_path):
    structure, theta0 = EXAMPLES["ARMAX"]
    rng = np.random.default_rng(16)
    data = oed.simulate(oed.Plant(structure, theta0, 0.5), rng.standard_normal(600), rng=rng)
    estimate = oed.identify(structure, data)
    path = estimate.save(tmp_path / "estimate.json")
    loaded = oed.Estimate.load(path)
    assert loaded.structure == estimate.structure
    np.testing.assert_array_equal(loaded.theta, estimate.theta)
    np.testing.assert_array_equal(loaded.covariance, estimate.covariance)
    np.testing.assert_array_equal(loaded.information, estimate.information)
    assert loaded.noise_variance == estimate.noise_variance


# -- bad input ----------------------------------------------------------------------


def test_nan_and_inf_in_data_are_rejected():
    with pytest.raises(InputError, match=r"\by\b.*NaN"):
        oed.Dataset(u=np.ones(10), y=np.r_[np.ones(9), np.nan])
    with pytest.raises(InputError, match=r"\bu\b.*infinite"):
        oed.Dataset(u=np.r_[np.ones(9), np.inf], y=np.ones(10))


def test_mismatched_lengths_are_rejected():
    with pytest.raises(DimensionError, match="u has 10 samples but y has 9"):
        oed.Dataset(u=np.ones(10), y=np.ones(9))
    plant = oed.Plant(*EXAMPLES["OE"], 0.1)
    with pytest.raises(DimensionError, match="noise has 5 samples"):
        oed.simulate(plant, np.ones(10), noise=np.ones(5))


def test_orders_that_do_not_fit_the_data_length():
    structure = oed.BJ(nb=4, nc=4, nd=4, nf=4, nk=2)
    data = oed.Dataset(u=np.random.default_rng(0).standard_normal(30), y=np.ones(30))
    with pytest.raises(DimensionError, match="N=30"):
        oed.identify(structure, data)


def test_unstable_noise_model_is_rejected():
    with pytest.raises(UnstableModelError, match="noise model denominator"):
        oed.Plant(oed.BJ(nb=1, nc=1, nd=1, nf=1), [1.0, 0.2, -1.3, -0.5], 1.0)
    with pytest.raises(UnstableModelError, match="inversely stable"):
        oed.Plant(oed.ARMAX(na=1, nb=1, nc=1), [-0.5, 1.0, 2.0], 1.0)


def test_destabilising_controller_is_rejected():
    plant = oed.Plant(*EXAMPLES["OE"], 0.1)
    with pytest.raises(UnstableModelError, match="does not stabilise"):
        oed.simulate(plant, np.ones(50), controller=10.0, rng=0)


def test_closed_loop_without_excitation_and_simple_controller_is_not_informative():
    # ARX(2,2) under a proportional controller with r = 0: u(t) = -k y(t), so the
    # regressors y(t-i) and u(t-i) are proportional: k·a_i + b_i is all the data tell.
    structure = oed.ARX(na=2, nb=2, nk=1)
    plant = oed.Plant(structure, [-1.5, 0.7, 1.0, 0.5], 1.0)
    gain = 0.3
    data = oed.simulate(plant, np.zeros(2000), controller=gain, rng=17)
    with pytest.raises(NotInformativeError) as caught:
        oed.identify(structure, data)
    directions = caught.value.directions
    assert directions.shape[1] == 2
    assert caught.value.parameter_names == ["a1", "a2", "b1", "b2"]
    # ψ = [-y(t-1), -y(t-2), -k y(t-1), -k y(t-2)]: null directions (a_i, b_i) ∝ (k, -1).
    expected = np.array([[gain, 0, -1, 0], [0, gain, 0, -1]], float).T
    projection = expected @ np.linalg.lstsq(expected, directions, rcond=None)[0]
    np.testing.assert_allclose(projection, directions, atol=1e-6)
    assert "a1" in str(caught.value) and "b1" in str(caught.value)
    # The same loop with a richer (second-order) controller is informative with r = 0.
    richer = control.tf([0.3, -0.1, 0.05], [1.0, 0.0, 0.0], True)
    data = oed.simulate(plant, np.zeros(2000), controller=richer, rng=17)
    estimate = oed.identify(structure, data)
    # More than a shape. θ0 lies in the 99.9 % ellipsoid
    # (χ²₀.₉₉₉(4) = 18.47), and the information is regular in every direction.
    offset = estimate.theta - plant.theta
    assert offset @ estimate.information @ offset < 18.47
    assert uninformative_directions(estimate.information).shape[1] == 0


# -- informativity decided on the steady part of the record -------------
OE22 = oed.OE(nb=2, nf=2, nk=1)
OE22_THETA = np.array([0.5, 0.3, -1.2, 0.5])  # F roots at |z| = 0.71


def _open_loop_data(r: np.ndarray, seed: int) -> oed.Dataset:
    return oed.simulate(oed.Plant(OE22, OE22_THETA, 0.1), r, rng=np.random.default_rng(seed))


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("line", [0.7, 0.0], ids=["one sinusoid", "constant"])
def test_one_sinusoid_or_a_constant_is_not_informative_for_oe22(line, seed):
    # OE(2, 2) in open loop needs r sufficiently rich of order nb + nf = 4 (Bombois (2013) §11.2):
    # a sinusoid gives 2 of the 4 conditions, a constant 1. The start-up transient used
    # to make the 800-sample information look regular (λmin/λmax ~1e-3..1e-6).
    r = np.cos(line * np.arange(800))
    with pytest.raises(NotInformativeError) as caught:
        oed.identify(OE22, _open_loop_data(r, seed))
    error = caught.value
    lost = OE22.n_params - informativity.predicted_rank(OE22, OE22_THETA, [line])
    assert lost == (2 if line else 3)  # the theory's count, checked by hand above
    assert error.directions.shape == (OE22.n_params, lost)
    assert "steady state" in str(error) and "b1" in str(error) and "f1" in str(error)
    # The directions are exactly those the line spectrum cannot see, computed in the
    # frequency domain (6.6) at the same θ (OE with H = 1 in open loop: no noise part).
    spectrum = informativity.multisine_information(
        informativity.Experiment(OE22, error.theta, 0.1, 800), [line]
    )
    residual = np.linalg.norm(spectrum @ error.directions) / np.linalg.norm(spectrum)
    assert residual < 1e-8


def test_rich_enough_excitation_stays_informative_for_oe22():
    # Two sinusoids give the 4 conditions OE(2, 2) needs, and white noise all of them:
    # both identify, and θ0 lies in the 99.9 % ellipsoid (χ²₀.₉₉₉(4) = 18.47).
    t = np.arange(800)
    for r in (np.cos(0.7 * t) + np.cos(2.1 * t), np.random.default_rng(3).standard_normal(800)):
        estimate = oed.identify(OE22, _open_loop_data(r, 4))
        offset = estimate.theta - OE22_THETA
        assert offset @ estimate.information @ offset < 18.47
        assert 0 < estimate.metadata["steady_start"] < 200


def test_one_sinusoid_is_informative_for_arx22_and_with_a_prior():
    # ARX(2, 2): the noise excites the a-directions, one sinusoid the b-directions
    # (ν = nb = 2); OE(2, 2) with a regular prior is informative whatever the data.
    arx = oed.ARX(na=2, nb=2, nk=1)
    r = np.cos(0.7 * np.arange(800))
    data = oed.simulate(oed.Plant(arx, [-1.2, 0.5, 0.5, 0.3], 0.1), r, rng=5)
    assert np.all(np.isfinite(oed.identify(arx, data).covariance))
    prior = oed.Prior(OE22_THETA, 100.0 * np.eye(4))
    estimate = oed.identify(OE22, _open_loop_data(r, 5), prior=prior, noise_variance=0.1)
    assert np.linalg.eigvalsh(estimate.information).min() >= 100.0 - 1e-9


def test_steady_state_start_follows_the_slowest_predictor_pole():
    # ARX has a FIR predictor: it settles after its lags. OE with F = (1 − ρ z⁻¹)²:
    # (t + 1)³ ρ^t ≤ 1e-8 plus the lags (nb + nf + nk = 5), solved here by brute force.
    assert steady_state_start(oed.ARX(na=2, nb=2, nk=3), np.zeros(4)) == 7
    for rho in (0.5, 0.9, 0.99):
        theta = np.array([1.0, 0.0, -2 * rho, rho**2])
        t = np.arange(20000)
        settled = int(np.flatnonzero((t + 1.0) ** 3 * rho**t <= 1e-8)[0])
        assert steady_state_start(OE22, theta) == 5 + settled
