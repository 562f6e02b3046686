"""Least costly excitation of the C6b cooling profile for the growth kinetics."""

import itertools

import numpy as np
import pytest

from casadi_oed.errors import InfeasibleDesignError, InputError, InputTypeError
from casadi_oed.nonlinear import (
    IntegrationError,
    IntegratorSettings,
    PiecewiseConstant,
    fisher_information,
    simulate_batch,
)
from crystallization import c6b_model, excitation_study
from crystallization.estimation import c6b_experiment
from crystallization.excitation import (
    CleanBatch,
    admissible_level_sequences,
    admissible_sequences,
    multilevel_excitation,
    multilevel_monte_carlo,
)

EDGES = np.linspace(0.0, 30.0, 7)
RECIPE = np.array([28.08, 28.08, 34.88, 32.65, 21.80, 21.80])  # the C6b known-answer holds
MINUTES = np.arange(1.0, 30.01, 1.0)


@pytest.mark.slow
def test_least_costly_excitation_halves_the_variances_cheaper_than_d_optimal_and_binary():
    model = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
    recipe = PiecewiseConstant(EDGES, RECIPE)
    study = excitation_study(model, recipe, rng=np.random.default_rng(1))
    design = study.least_costly
    # Independent check at tight tolerances: variances halved, supersaturation kept.
    checker = model.with_settings(IntegratorSettings(abstol=1e-12, reltol=1e-12))
    information = fisher_information(checker, design.experiment).information
    assert np.all(np.diag(np.linalg.inv(information)) <= study.required.variances)
    nominal = fisher_information(checker, design.experiment.with_profile(recipe)).information
    np.testing.assert_allclose(
        study.required.variances, np.diag(np.linalg.inv(nominal)) / 2, rtol=1e-6
    )
    assert checker.simulate(design.profile, MINUTES).outputs[:, 3].min() >= 0.5 - 1e-6
    assert np.all((design.profile.values >= 10.0) & (design.profile.values <= 40.0))
    # ∫ (T − T_recipe)² dt of the holds (5 min each), by hand.
    assert design.cost == pytest.approx(np.sum(5.0 * (design.profile.values[:, 0] - RECIPE) ** 2))
    # The D-optimal profile at twice the cost still falls short, and no scaling
    # within the input bounds makes it meet the requirement ...
    assert study.d_optimal.cost > 1.5 * design.cost
    assert study.required.margin(study.d_optimal.information) < 0
    assert study.d_optimal_scaled_cost is None or study.d_optimal_scaled_cost > design.cost
    # ... nor does a binary sequence of ±10 K around the recipe, which already costs more.
    assert study.binary_cost > 2 * design.cost
    assert study.binary_scaled_cost is None or study.binary_scaled_cost > design.cost


def test_admissible_sequences_counts_against_the_recipe_by_hand():
    model = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
    recipe = PiecewiseConstant(EDGES, RECIPE)
    # The recipe keeps S >= 0.5 g/L: sequences that do not move it away are all admissible ...
    assert model.simulate(recipe, MINUTES).outputs[:, 3].min() >= 0.5
    assert admissible_sequences(model, recipe, (0.0, 1e-9)) == (64, 64)
    # ... and none keeps S above its largest value along the recipe.
    ceiling = model.simulate(recipe, MINUTES).outputs[:, 3].max() + 1.0
    assert admissible_sequences(model, recipe, (0.0, 1e-9), min_supersaturation=ceiling) == (0, 64)
    # ±1 K per hold: the count agrees with simulating each sequence directly.
    count = 0
    for signs in itertools.product((-1.0, 1.0), repeat=6):
        profile = recipe.with_values(RECIPE + np.array(signs))
        count += int(model.simulate(profile, MINUTES).outputs[:, 3].min() >= 0.5)
    assert admissible_sequences(model, recipe, (-1.0, 1.0)) == (count, 64)
    # ±2 K against model.simulate: an admissible sequence keeps S >= 0.5 over the batch,
    # a rejected one leaves it on a prefix of its holds (simulated alone: the
    # integrator restarts at every hold, so the prefix's S is the sequence's).
    admissible = admissible_level_sequences(model, recipe, (-2.0, 2.0))
    chosen = {tuple(row) for row in admissible}
    for signs in itertools.product((-2.0, 2.0), repeat=6):
        if signs in chosen:
            profile = recipe.with_values(RECIPE + np.array(signs))
            assert model.simulate(profile, MINUTES).outputs[:, 3].min() >= 0.5
            continue
        for holds in range(1, 7):
            prefix = PiecewiseConstant(EDGES[: holds + 1], (RECIPE + np.array(signs))[:holds])
            if model.simulate(prefix, MINUTES[: 5 * holds]).outputs[:, 3].min() < 0.5:
                break
        else:
            raise AssertionError(f"{signs} keeps S >= 0.5 but was rejected")
    assert 0 < len(chosen) < 64
    # Without the path constraint only the integration failures are rejected: the 56
    # that integrate (8 of the 64 blow up in their last holds), one failure checked.
    integrable = admissible_level_sequences(model, recipe, (-2.0, 2.0), min_supersaturation=-np.inf)
    assert integrable.shape == (56, 6)
    failing = next(
        signs
        for signs in itertools.product((-2.0, 2.0), repeat=6)
        if signs not in {tuple(row) for row in integrable}
    )
    with pytest.raises(IntegrationError):
        model.simulate(recipe.with_values(RECIPE + np.array(failing)), MINUTES)
    with pytest.raises(InputError, match="at least 2 finite"):
        admissible_sequences(model, recipe, (1.0,))


def test_multilevel_excitation_beats_the_random_sequence_in_monte_carlo():
    """The multilevel design of C6b against a random admissible sequence, by Monte Carlo.

    Run count: the agreement bounds are 3 standard errors of a log det of an n-run
    3×3 covariance, 3·√(6/(n − 1)) = 0.83 at n = 80, widening as n falls, so the
    80 runs are kept.
    """
    model = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
    recipe = PiecewiseConstant(EDGES, RECIPE)
    excitation = multilevel_excitation(model, recipe, (-2.0, 2.0))
    design = excitation.design
    # Only admissible sequences are candidates: each keeps S >= 0.5 g/L, by direct simulation.
    for index in range(excitation.offsets.shape[0]):
        profile = excitation.profile(index)
        assert model.simulate(profile, MINUTES).outputs[:, 3].min() >= 0.5
        assert np.all(np.abs(profile.values[:, 0] - RECIPE) == 2.0)
    # Kiefer–Wolfowitz: tr(M(p)⁻¹ I(s)) ≤ k = 3 on every candidate, = 3 on the support.
    inverse = np.linalg.inv(np.einsum("s,sjk->jk", design.probabilities, design.informations))
    sensitivity = np.array([np.trace(inverse @ i) for i in design.informations])
    assert sensitivity.max() <= 3 * (1 + 1e-5)
    np.testing.assert_allclose(sensitivity[design.probabilities > 1e-3], 3.0, rtol=1e-4)
    runs = 80
    comparison = multilevel_monte_carlo(model, excitation, runs, rng=np.random.default_rng(5))
    assert comparison.failures == 0
    assert set(comparison.designed_indices) <= set(np.flatnonzero(design.probabilities > 0))
    log_det = {
        label: np.linalg.slogdet(matrix)[1]
        for label, matrix in {
            "designed": comparison.designed_covariance,
            "random": comparison.random_covariance,
            "designed predicted": comparison.designed_prediction,
            "random predicted": comparison.random_prediction,
        }.items()
    }
    # log det of a 3×3 sample covariance of n runs: SE ≈ sqrt(2·3/(n − 1)) = 0.28.
    error = np.sqrt(6 / (runs - 1))
    assert log_det["designed"] < log_det["random"]
    # Each Monte Carlo covariance agrees with its prediction Σ p I(s)⁻¹ within 3 SE ...
    assert abs(log_det["designed"] - log_det["designed predicted"]) < 3 * error
    assert abs(log_det["random"] - log_det["random predicted"]) < 3 * error
    # ... and the predicted reduction is itself a reduction.
    assert log_det["designed predicted"] < log_det["random predicted"]


def test_clean_batch_draws_the_measurements_of_simulate_batch():
    # The Monte Carlo's shortcut (one simulation per candidate) against simulate_batch:
    # the same seed gives the same measurements, draw after draw.
    model = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
    experiment = c6b_experiment(PiecewiseConstant(EDGES, RECIPE + 1.0))
    truth = model.theta_from({"k2": 1.9, "a": 0.52, "b": 7.0})
    clean = CleanBatch(model, experiment, truth)
    ours, theirs = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(3):
        np.testing.assert_array_equal(
            clean.noisy(ours), simulate_batch(model, experiment, truth, rng=theirs).measurements
        )
    with pytest.raises(InputTypeError, match="rng"):
        clean.noisy(7)


def test_multilevel_excitation_names_the_path_constraint_when_nothing_is_admissible():
    model = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
    recipe = PiecewiseConstant(EDGES, RECIPE)
    ceiling = model.simulate(recipe, MINUTES).outputs[:, 3].max() + 1.0
    with pytest.raises(InfeasibleDesignError, match="min_supersaturation") as caught:
        multilevel_excitation(model, recipe, (0.0, 1e-9), min_supersaturation=ceiling)
    assert caught.value.constraint == "min_supersaturation"
