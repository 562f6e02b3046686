"""IPOPT estimation of ODE parameters: exact data, priors (9.1)–(9.2), errors, Monte Carlo."""

import numpy as np
import pytest
from scipy.stats import chi2

from casadi_oed.errors import InputTypeError, NotInformativeError, SolverError
from casadi_oed.identification import Estimate, Prior
from casadi_oed.nonlinear import (
    Batch,
    BatchExperiment,
    EstimationSettings,
    Estimator,
    ODEModel,
    PiecewiseConstant,
    estimate,
    fisher_information,
    simulate_batch,
)

from ._textbook import TIGHT, decay, decay_information, first_order
from .test_fisher import product_model

TIMES = np.linspace(0.5, 10.0, 20)
HOLD = PiecewiseConstant([0.0, 10.0], [0.0])
STEPS = PiecewiseConstant(np.arange(0.0, 21.0, 4.0), [1.0, -1.0, 1.0, 0.5, -0.5])


def test_noise_free_data_give_the_true_parameters_from_a_poor_start():
    model = first_order(log=True, settings=TIGHT)
    truth = model.theta_from({"a": 0.8, "b": 1.5})
    experiment = BatchExperiment(STEPS, np.linspace(0.5, 20.0, 40), noise_variance=1e-4)
    data = model.simulate(STEPS, experiment.sampling_times, truth).outputs
    result = estimate(model, Batch(experiment, data), theta_init=model.theta_from({"a": 0.3}))
    np.testing.assert_allclose(result.theta, truth, atol=1e-7)
    assert isinstance(result, Estimate)
    assert result.structure is model
    assert result.noise_variance < 1e-10


@pytest.mark.parametrize("knots_per_segment", [1, 2])
def test_multiple_shooting_finds_the_single_shooting_estimate(knots_per_segment):
    model = first_order(log=True)
    experiment = BatchExperiment(STEPS, np.linspace(0.5, 20.0, 40), noise_variance=1e-4)
    batch = simulate_batch(model, experiment, rng=np.random.default_rng(3))
    start = model.theta_from({"a": 0.2, "b": 6.0})
    single = estimate(model, batch, theta_init=start)
    settings = EstimationSettings(shooting="multiple", knots_per_segment=knots_per_segment)
    multiple = estimate(model, batch, theta_init=start, settings=settings)
    np.testing.assert_allclose(multiple.theta, single.theta, atol=1e-6)
    np.testing.assert_allclose(multiple.covariance, single.covariance, rtol=1e-6)
    assert multiple.metadata["shooting"] == "multiple"


def two_decays(**options) -> ODEModel:
    """y = c1 exp(−t) + c2 exp(−3 t): linear in θ = (c1, c2)."""
    return ODEModel(
        lambda x, u, p: [-x[0], -3 * x[1]],
        lambda x, u, p: x[0] + x[1],
        lambda p: [p[0], p[1]],
        states=["x1", "x2"],
        inputs=["u"],
        parameters=["c1", "c2"],
        outputs=["y"],
        nominal=[1.0, 2.0],
        settings=TIGHT,
        **options,
    )


def test_prior_from_a_first_batch_equals_fitting_both_batches_together():
    # For a model linear in θ, the recursion (9.1)–(9.2) is exact Bayesian updating.
    model = two_decays()
    rng = np.random.default_rng(11)
    first = simulate_batch(model, BatchExperiment(HOLD, TIMES[:10], 0.01), rng=rng)
    second = simulate_batch(model, BatchExperiment(HOLD, TIMES[10:], 0.04), rng=rng)
    earlier = estimate(model, first)
    sequential = estimate(model, second, prior=earlier)
    joint = estimate(model, [first, second])
    np.testing.assert_allclose(sequential.theta, joint.theta, atol=1e-8)
    np.testing.assert_allclose(sequential.covariance, joint.covariance, rtol=1e-7)
    # (9.2): the covariance shrinks, P2⁻¹ = I(batch 2) + P1⁻¹.
    gram = np.column_stack([np.exp(-TIMES[10:]), np.exp(-3 * TIMES[10:])])
    np.testing.assert_allclose(
        sequential.information, gram.T @ gram / 0.04 + earlier.information, rtol=1e-7
    )
    assert sequential.metadata["prior"] is True


def test_estimate_saves_and_loads_with_its_model(tmp_path):
    model = decay()
    batch = simulate_batch(model, BatchExperiment(HOLD, TIMES, 0.01), rng=np.random.default_rng(2))
    result = estimate(model, batch)
    loaded = Estimate.load(result.save(tmp_path / "decay.json"))
    np.testing.assert_array_equal(loaded.theta, result.theta)
    np.testing.assert_array_equal(loaded.covariance, result.covariance)
    np.testing.assert_array_equal(
        loaded.structure.simulate(HOLD, TIMES, loaded.theta).outputs,
        model.simulate(HOLD, TIMES, result.theta).outputs,
    )


def test_non_identifiable_parameters_are_refused_before_solving():
    experiment = BatchExperiment(STEPS, np.linspace(0.5, 20.0, 40), noise_variance=1e-4)
    model = product_model()
    batch = simulate_batch(model, experiment, rng=np.random.default_rng(0))
    with pytest.raises(NotInformativeError, match=r"0\.71·log b − 0\.71·log c"):
        estimate(model, batch)
    fixed = model.with_fixed(["c"])
    result = estimate(fixed, batch)
    assert result.theta.size == 2


def test_failed_ipopt_solve_raises_with_its_status():
    model = first_order(log=True)
    experiment = BatchExperiment(STEPS, np.linspace(0.5, 20.0, 40), noise_variance=1e-4)
    data = model.simulate(STEPS, experiment.sampling_times).outputs
    estimator = Estimator(model, [experiment], EstimationSettings(max_iterations=1))
    with pytest.raises(SolverError, match="Maximum_Iterations_Exceeded") as info:
        estimator.fit([data], theta_init=model.theta_from({"a": 0.1, "b": 8.0}))
    assert info.value.solver == "ipopt"
    assert info.value.status == "Maximum_Iterations_Exceeded"


def test_bad_arguments_are_named():
    model = decay()
    with pytest.raises(InputTypeError, match=r"rng must be a numpy\.random\.Generator"):
        simulate_batch(model, BatchExperiment(HOLD, TIMES), rng=3)
    with pytest.raises(ValueError, match="one row per sampling time"):
        Batch(BatchExperiment(HOLD, TIMES), np.zeros(3))


def monte_carlo(estimator, model, experiment, runs, seed):
    rng = np.random.default_rng(seed)
    estimates = []
    for _ in range(runs):
        batch = simulate_batch(model, experiment, rng=rng)
        estimates.append(estimator.fit([batch.measurements]).theta)
    return np.array(estimates)


def whitened_covariance_eigenvalues(errors, covariance):
    root = np.linalg.cholesky(covariance)
    whitened = np.linalg.solve(root, errors.T).T
    return np.linalg.eigvalsh(np.cov(whitened.T))


@pytest.mark.slow
def test_monte_carlo_covariance_and_coverage_match_the_information():
    """Monte Carlo covariance, coverage and bias against the Cramér–Rao information.

    Run count: the eigenvalue check (15 %) at 3 standard errors of a variance,
    3·√(2/n) ≤ 0.15, needs n ≥ 800; the coverage and bias bounds are 3 standard
    errors of the n-run mean (binomial √(0.95·0.05/n), √(P_ii/n)), so they widen as
    n falls — fixed at their n = 1000 widths they would be 2.7 standard errors at
    n = 800. The 1000 runs are what the coverage and bias bounds need and are kept.
    """
    runs = 1000
    model = decay()
    experiment = BatchExperiment(HOLD, TIMES, noise_variance=0.05**2)
    information = decay_information(2.0, 0.3, TIMES, 0.05**2)
    covariance = np.linalg.inv(information)
    estimator = Estimator(model, [experiment])
    errors = monte_carlo(estimator, model, experiment, runs, seed=2024) - model.nominal_theta
    # Whitened by the Cramér–Rao covariance, the MC covariance must be the identity:
    # every eigenvalue within 15 % (the standard error of a variance is sqrt(2/n) = 4.5 %).
    eigenvalues = whitened_covariance_eigenvalues(errors, covariance)
    assert np.all(np.abs(eigenvalues - 1) < 0.15), eigenvalues
    inside = np.einsum("ij,jk,ik->i", errors, information, errors) <= chi2.ppf(0.95, 2)
    standard_error = np.sqrt(0.95 * 0.05 / runs)
    assert abs(inside.mean() - 0.95) < 3 * standard_error
    # The mean error is the bias: within 3 standard errors of zero per parameter.
    assert np.all(np.abs(errors.mean(axis=0)) < 3 * np.sqrt(np.diag(covariance) / runs))
    # The reported covariance is the information at θ̂, close to the true one.
    reported = fisher_information(model, experiment, model.nominal_theta + errors[0]).covariance
    np.testing.assert_allclose(reported, covariance, rtol=0.2)


def test_fits_reusing_the_start_information_equal_fits_of_fresh_estimators():
    """An Estimator computes the information at θ_init (its scaling) once per θ_init
    and prior: later fits return what a fresh Estimator returns, bit for bit, and a
    start where θ is not identifiable is refused on every call."""
    model = decay()
    experiment = BatchExperiment(HOLD, TIMES, noise_variance=0.05**2)
    reused = Estimator(model, [experiment])
    rng = np.random.default_rng(5)
    batches = [simulate_batch(model, experiment, rng=rng) for _ in range(3)]
    first = reused.fit([batches[0].measurements])
    prior = Prior(first.theta, first.information)
    for batch in batches:
        for options in ({}, {"theta_init": [1.8, 0.35]}, {"prior": prior}):
            again = reused.fit([batch.measurements], **options)
            fresh = Estimator(model, [experiment]).fit([batch.measurements], **options)
            np.testing.assert_array_equal(again.theta, fresh.theta)
            np.testing.assert_array_equal(again.covariance, fresh.covariance)
    # With A = 0 the output is identically zero: k does not enter, refused each time.
    for _ in range(2):
        with pytest.raises(NotInformativeError):
            reused.fit([batches[0].measurements], theta_init=[0.0, 0.3])
