"""The C6 recipe, the true plant, batch-to-batch learning, ILC and NMPC."""

import casadi as ca
import numpy as np
import pytest
from scipy.stats import chi2

from casadi_oed.demo.registry import available_steps
from casadi_oed.errors import InfeasibleDesignError, InputError, InputTypeError, SolverError
from casadi_oed.nonlinear import (
    IntegratorSettings,
    PiecewiseConstant,
    PiecewiseLinear,
    fisher_information,
)
from crystallization import c6_linear_cooling
from crystallization.batches import batch_to_batch
from crystallization.closed_loop import (
    METASTABLE_SUPERSATURATION,
    TRACKING_HORIZON,
    batch_reference,
    run_closed_loop,
    sampled_model,
)
from crystallization.estimation import C6_NOISE_VARIANCE
from crystallization.ilc import SupersaturationILC, tracking_error
from crystallization.model import metastable_limit, solubility
from crystallization.plant import TruePlant, learning_model, nominal_prior
from crystallization.recipe import (
    RecipeOptimizer,
    RecipeSettings,
    cooling_profile,
    knot_trajectory,
    recipe_quality,
)

TIMES = np.arange(60.0, 1800.1, 60.0)


@pytest.fixture(scope="module")
def model():
    return learning_model()


@pytest.fixture(scope="module")
def learning(model):
    return batch_to_batch(2, rng=np.random.default_rng(0), model=model)


@pytest.fixture(scope="module")
def nominal_recipe(learning):
    # The first batch's recipe: optimised on the nominal kinetics (the prior's mean).
    return learning.records[0].recipe


def test_cooling_profile_integrates_the_rates():
    settings = RecipeSettings(n_intervals=3)
    profile = cooling_profile([-1.0, 0.0, -0.5], settings)
    # 600 s per interval: −10 K, 0 K, −5 K from 323.15 K.
    np.testing.assert_allclose(profile.values[:, 0], [323.15, 313.15, 313.15, 308.15])
    np.testing.assert_allclose(-60 * profile.rates()[:, 0], [1.0, 0.0, 0.5])


def test_recipe_is_feasible_and_locally_optimal(model, nominal_recipe):
    settings = RecipeSettings()
    recipe = nominal_recipe
    # The NLP's quality (restarted step integrators) against a plain simulation.
    checked = recipe_quality(model, recipe.profile)
    assert checked["quality"] == pytest.approx(recipe.quality, rel=1e-7)
    assert checked["metastable_margin"] >= -1e-8
    assert checked["min_supersaturation"] >= settings.min_supersaturation - 1e-8
    assert np.all((recipe.rates >= -settings.max_cooling_rate) & (recipe.rates <= 0))
    assert recipe.profile.values.min() >= 303.15 - 1e-9
    # Metastable margin by hand from the simulated C and T.
    trajectory = model.simulate(recipe.profile, TIMES)
    celsius = recipe.profile(TIMES)[:, 0] - 273.15
    by_hand = metastable_limit(celsius) - trajectory.states[:, 8]
    np.testing.assert_allclose(by_hand, trajectory.outputs[:, 3], atol=1e-12)
    # Better than linear cooling, and than feasible random perturbations of itself.
    linear = recipe_quality(model, c6_linear_cooling(10))["quality"]
    assert recipe.quality > linear + 1.0

    def penalised(rates):
        quality = recipe_quality(model, cooling_profile(rates))
        return quality, quality["quality"] - settings.smoothing * np.sum(np.diff(rates) ** 2)

    best = penalised(recipe.rates)[1]
    rng = np.random.default_rng(3)
    for _ in range(6):
        trial = np.clip(recipe.rates + 0.05 * rng.standard_normal(recipe.rates.size), -1.5, 0)
        if cooling_profile(trial).values.min() < 303.15:
            continue  # below the input bounds: not a feasible recipe
        quality, value = penalised(trial)
        if quality["metastable_margin"] >= 0 and quality["min_supersaturation"] >= 0.005:
            assert value <= best + 1e-6


def test_recipe_nlp_trajectory_matches_the_sample_restarted_one():
    """The recipe NLP restarts its integrator at the knots only; two other paths agree.

    At 1e-13 tolerances the integration error is far below 1e-10: the knot-restarted
    outputs equal one CVODES call with the input as a piecewise linear control, and
    their derivatives with respect to the knot temperatures equal those of the
    trajectory restarted at every sample (:meth:`ODEModel.symbolic_samples`).
    """
    tight = learning_model().with_settings(IntegratorSettings(abstol=1e-13, reltol=1e-13))
    rates = 0.7 * np.array([-0.2, -0.4, -0.5, -0.6, -0.8, -0.9, -1.0, -1.2, -1.4, -1.5])
    theta = tight.nominal_theta
    knots = RecipeSettings().knots
    outputs = RecipeOptimizer(tight).path_outputs(rates, theta)
    plain = tight.simulate(cooling_profile(rates), TIMES).outputs
    # Each output relative to its largest value along the batch.
    scale = np.abs(plain).max(axis=0)
    np.testing.assert_allclose(outputs / scale, plain / scale, rtol=0, atol=1e-10)
    temperatures = ca.MX.sym("T", knots.size)
    z0, _ = tight.initial_function(theta)
    states = knot_trajectory(tight, knots, TIMES)(z0, theta, temperatures)
    concentration = states[8, :] * tight.state_scale[8]  # C, g/g
    restarted, _ = tight.symbolic_samples(cooling_profile(rates), TIMES, theta, temperatures)
    values = cooling_profile(rates).values
    new, old = (
        np.asarray(ca.Function("dC_dT", [temperatures], [ca.jacobian(c, temperatures)])(values))
        for c in (concentration, restarted[0, :])
    )
    np.testing.assert_allclose(new, old, rtol=0, atol=1e-9 * np.abs(old).max())
    with pytest.raises(InputError, match="times lie in"):
        knot_trajectory(tight, knots, [0.0, 60.0])


def test_recipe_errors_name_the_problem(model):
    with pytest.raises(InputError, match="max_cooling_rate"):
        RecipeSettings(max_cooling_rate=0.0)
    too_cold = PiecewiseLinear([0.0, 900.0, 1800.0], [323.15, 310.0, 300.0])
    with pytest.raises(InputError, match="outside the input bounds"):
        recipe_quality(model, too_cold)
    # S ≥ 0.09 from the first minute cannot hold (S(0) = 0.037, and the
    # metastable zone allows S ≤ 0.073 at 50 °C).
    impossible = RecipeSettings(min_supersaturation=0.09, max_iterations=15)
    with pytest.raises(
        InfeasibleDesignError, match=r"supersaturation S >= 0\.09|metastable"
    ) as error:
        RecipeOptimizer(model, impossible).solve()
    assert error.value.constraint != "none"
    # A feasible problem stopped after two iterations: a SolverError with IPOPT's status.
    with pytest.raises(SolverError, match="Maximum_Iterations_Exceeded") as failure:
        RecipeOptimizer(model, RecipeSettings(max_iterations=2)).solve()
    assert failure.value.status == "Maximum_Iterations_Exceeded"


def test_true_plant_differs_from_the_model_and_adds_the_stated_noise(model, nominal_recipe):
    plant = TruePlant()
    clean = plant.trajectory(nominal_recipe.profile, TIMES).outputs[:, :2]
    first = plant.run(nominal_recipe.profile, rng=np.random.default_rng(4))
    again = plant.run(nominal_recipe.profile, rng=np.random.default_rng(4))
    np.testing.assert_array_equal(first.measurements, again.measurements)
    whitened = (first.measurements - clean) / np.sqrt(C6_NOISE_VARIANCE)
    # 60 standard normal draws: their sum of squares lies in the central 99.9 %.
    assert chi2.ppf(0.0005, 60) < np.sum(whitened**2) < chi2.ppf(0.9995, 60)
    # The mis-specification: the plant makes more fines under the nominal recipe.
    assert recipe_quality(plant.model, nominal_recipe.profile)["nucleated"] > (
        nominal_recipe.nucleated + 0.05
    )
    np.testing.assert_allclose(plant.theta(model)[[0, 2]], np.log([5 * 285.0, 0.6 * 1.44e8]))


def test_batch_to_batch_learning_reaches_the_true_optimum(model, learning):
    result = learning
    gaps = result.gaps
    assert gaps[0] > 0.05  # the nominal recipe is far from the plant's optimum
    assert gaps[1] <= 0.02
    assert result.batches_to_reach(0.02) == 2
    # J* is the best: no recipe of the learning beats the true-kinetics optimum.
    assert np.all(gaps >= -1e-6)
    # J* by an independent evaluation: the optimum's quality on the plant model.
    plant = TruePlant()
    direct = recipe_quality(plant.model, result.optimum.profile)["quality"]
    assert result.optimum_quality == pytest.approx(direct, rel=1e-9)
    assert result.optimum.quality == pytest.approx(direct, rel=1e-6)
    # (9.1)-(9.2), every batch refitted with the first prior: the final information is
    # the nominal prior's plus the Fisher information of all batches at the final estimate.
    prior = nominal_prior(model)
    np.testing.assert_allclose(result.records[0].covariance, np.linalg.inv(prior.information))
    experiments = [record.batch.experiment for record in result.records]
    data = fisher_information(model, experiments, result.final.theta).information
    np.testing.assert_allclose(result.final.information, data + prior.information, rtol=1e-6)
    determinants = [np.linalg.det(r.covariance) for r in result.records]
    determinants.append(np.linalg.det(result.final.covariance))
    assert np.all(np.diff(determinants) < 0)
    # The growth kinetics are learned to a few per cent; the nucleation ones only
    # along the combination the batches excite (a thin ellipsoid, nonlinear in θ).
    error = result.final.theta - result.theta_true
    assert np.all(np.abs(error[2:]) < 0.05)
    assert np.all(np.abs(error) < np.abs(result.records[0].theta - result.theta_true) + 1e-9)


def test_chained_prior_follows_the_seed_recursion(model):
    # refit_all=False is Bombois (2013)'s literal (9.2): the last step adds the last batch's
    # information (at the new estimate) to the information of the chained prior.
    result = batch_to_batch(2, rng=np.random.default_rng(0), model=model, refit_all=False)
    last = result.records[-1]
    data = fisher_information(model, last.batch.experiment, result.final.theta).information
    np.testing.assert_allclose(
        result.final.information, data + np.linalg.inv(last.covariance), rtol=1e-6
    )
    assert result.gaps[-1] <= 0.02
    with pytest.raises(InputTypeError, match="refit_all"):
        batch_to_batch(1, rng=np.random.default_rng(0), model=model, refit_all="yes")


def test_ilc_lifted_jacobian_and_update(model, nominal_recipe):
    rates = nominal_recipe.rates
    times = TIMES
    reference = model.simulate(nominal_recipe.profile, times).outputs[:, 2]
    controller = SupersaturationILC(model, reference)
    values, jacobian = controller.lifted(rates)
    np.testing.assert_allclose(values, reference, rtol=1e-6, atol=1e-9)  # two integrations
    # Central differences of the lifted map, one rate at a time, at tight tolerances
    # (at rates whose end temperature stays inside the input bounds when perturbed).
    tight = model.with_settings(IntegratorSettings(abstol=1e-13, reltol=1e-13))
    rates = 0.95 * rates
    _, jacobian = SupersaturationILC(tight, reference).lifted(rates)
    for j in (0, 4, 9):
        step = np.zeros(rates.size)
        step[j] = 1e-3
        up = tight.simulate(cooling_profile(rates + step), times).outputs[:, 2]
        down = tight.simulate(cooling_profile(rates - step), times).outputs[:, 2]
        scale = np.max(np.abs(jacobian[:, j]))
        np.testing.assert_allclose(jacobian[:, j], (up - down) / 2e-3, atol=1e-5 * scale)
    # On the model itself (noise free), one update from perturbed rates moves
    # the supersaturation most of the way back to the reference.
    start = np.clip(
        rates + np.array([0.3, -0.3, 0.2, 0.0, 0.1, -0.1, 0.0, 0.05, 0.0, 0.0]), -1.5, 0
    )
    before = model.simulate(cooling_profile(start), times).outputs[:, 2]
    updated = SupersaturationILC(model, reference, input_weight=1e-6).update(start, before)
    after = model.simulate(cooling_profile(updated), times).outputs[:, 2]
    assert np.sqrt(np.mean((after - reference) ** 2)) < 0.2 * np.sqrt(
        np.mean((before - reference) ** 2)
    )


def test_sampled_model_matches_cvodes_and_nmpc_tracks_within_the_constraints(
    model, learning, nominal_recipe
):
    sampled = sampled_model(model)
    temperatures = np.linspace(322.0, 305.0, 30)
    state, rk4 = sampled.initial_state(), []
    for temperature in temperatures:
        state, _ = (
            np.asarray(v).ravel()
            for v in sampled.step_function(state, 0.0, temperature, model.nominal_theta)
        )
        rk4.append(float(sampled.step_function(state, 0.0, 0.0, model.nominal_theta)[1]))
    held = PiecewiseConstant(np.arange(0.0, 1800.1, 60.0), temperatures)
    cvodes = model.simulate(held, TIMES).outputs[:, 2]
    np.testing.assert_allclose(rk4, cvodes, rtol=1e-4)
    # S by hand from the CVODES states.
    celsius = temperatures - 273.15
    concentration = model.simulate(held, TIMES).states[:, 8]
    np.testing.assert_allclose(
        cvodes, (concentration - solubility(celsius)) / solubility(celsius), rtol=1e-10
    )
    # NMPC with the nominal (mis-specified) kinetics tracks a plant-feasible reference
    # closer than the nominal recipe follows its own prediction in open loop.
    plant = TruePlant()
    optimum = learning.optimum
    reference = model.simulate(optimum.profile, TIMES, plant.theta(model)).outputs[:, 2]
    run = run_closed_loop(model, reference, rng=np.random.default_rng(2), plant=plant)
    assert run.failures == 0
    predicted = model.simulate(nominal_recipe.profile, TIMES).outputs[:, 2]
    assert run.tracking_error < 0.5 * tracking_error(plant, nominal_recipe.profile, predicted)
    assert run.max_supersaturation <= METASTABLE_SUPERSATURATION
    assert np.all((run.temperatures >= 303.15 - 1e-9) & (run.temperatures <= 323.15 + 1e-9))
    # Monotone cooling at most 1.5 K/min (the hard rate bounds of the MPC).
    steps = np.diff(np.concatenate([[323.15], run.temperatures]))
    assert np.all(steps <= 1e-7) and np.all(steps >= -1.5 - 1e-7)
    assert run.max_cooling_rate == pytest.approx(-steps.min())


def test_crystallization_demo_step_is_registered():
    steps = available_steps()
    assert "crystallization" in steps
    assert steps["crystallization"].run.__module__ == "crystallization.main"


def test_batch_reference_tail_lets_the_mpc_track_a_recipe_that_ends_cold(model):
    # A learned recipe that ends near 38 °C cooling at 1 K/min: with S_ref held
    # past the batch end the MPC's horizon runs into the 30 °C bound and gives up
    # the last minutes; with the recipe's final T held there it tracks them.
    plant = TruePlant()
    truth = plant.theta(model)
    rates = [0, 0, 0, -0.060, -0.137, -0.204, -0.355, -0.624, -0.898, -1.017]
    profile = cooling_profile(rates)
    reference = batch_reference(model, profile, truth)
    assert reference.shape == (TIMES.size + TRACKING_HORIZON,)
    np.testing.assert_array_equal(
        reference[: TIMES.size], model.simulate(profile, TIMES, truth).outputs[:, 2]
    )
    # Holding T lets the crystals grow the supersaturation down: the tail falls.
    assert np.all(np.diff(reference[TIMES.size - 1 :]) < 0)
    held_s = run_closed_loop(
        model, reference[: TIMES.size], rng=np.random.default_rng(0), plant=plant, theta=truth
    )
    held_t = run_closed_loop(
        model, reference, rng=np.random.default_rng(0), plant=plant, theta=truth
    )
    assert held_t.failures == 0 and held_s.failures == 0
    np.testing.assert_array_equal(held_t.reference, reference[: TIMES.size])
    assert held_t.tracking_error < 2e-4 < 5e-4 < held_s.tracking_error
    with pytest.raises(InputError, match="horizon"):
        batch_reference(model, profile, truth, horizon=0)
    with pytest.raises(InputTypeError, match="profile"):
        batch_reference(model, PiecewiseConstant(np.array([0.0, 1800.0]), [320.0]), truth)
    with pytest.raises(InputError, match="at least 30"):
        run_closed_loop(model, reference[:29], rng=np.random.default_rng(0), plant=plant)
