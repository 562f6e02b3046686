"""The informed NMPC: its growth requirement, the window information, and the closed loop."""

import numpy as np
import pytest

from casadi_oed import Experiment
from casadi_oed.errors import InputError
from crystallization import c6_linear_cooling
from crystallization.closed_loop import (
    METASTABLE_SUPERSATURATION,
    run_closed_loop,
    sampled_model,
)
from crystallization.informed import (
    GROWTH_PARAMETERS,
    INFORMED_SETTINGS,
    growth_requirement,
    reachable_multiple,
    window_information,
)
from crystallization.plant import TruePlant, learning_model
from crystallization.recipe import RecipeOptimizer
from mpc import InformationTracker

NAMES = ["log kb", "log b", "log kg", "log g"]
TIMES = np.arange(60.0, 1800.1, 60.0)


def random_information(rng, k=4):
    root = rng.standard_normal((k, k)) * np.logspace(-2, 2, k)
    return root @ root.T + 1e-3 * np.eye(k)


def test_reachable_multiple_of_diagonal_matrices():
    assert reachable_multiple(np.diag([4.0, 9.0]), np.diag([2.0, 1.0])) == pytest.approx(2.0)
    assert reachable_multiple(np.diag([4.0, 9.0]), np.diag([0.0, 3.0])) == pytest.approx(3.0)


def test_growth_requirement_is_the_bound_on_the_growth_block_of_the_covariance():
    rng = np.random.default_rng(4)
    reference = random_information(rng)
    requirement = growth_requirement(reference, NAMES, divisor=2.0)
    variances = np.diag(np.linalg.inv(reference))
    growth = [NAMES.index(n) for n in GROWTH_PARAMETERS]
    np.testing.assert_allclose(np.diag(requirement)[growth], 2.0 / variances[growth])
    assert np.count_nonzero(requirement) == 2
    met = 0
    for _ in range(200):
        information = random_information(rng)
        block = np.linalg.inv(information)[np.ix_(growth, growth)]
        # Independent path: P_EE ⪯ diag(v) with v the reference variances ÷ 2.
        inside = np.linalg.eigvalsh(np.diag(variances[growth] / 2) - block).min() >= 0
        assert (reachable_multiple(information, requirement) >= 1) == inside
        if inside:
            met += 1
            assert np.all(np.diag(block) <= variances[growth] / 2 * (1 + 1e-12))
    assert met > 0
    with pytest.raises(InputError, match="divisor"):
        growth_requirement(reference, NAMES, divisor=1.0)
    with pytest.raises(InputError, match="parameters must be some of"):
        growth_requirement(reference, NAMES, parameters=["log kd"])


def test_window_information_by_cvodes_matches_the_mpc_tracker():
    model = learning_model()
    temperatures = c6_linear_cooling()(TIMES - 30.0)[:, 0]
    tracker = InformationTracker(Experiment(sampled_model(model), model.nominal_theta, 1e-6))
    for u in temperatures:
        tracker.advance(0.0, float(u))
    cvodes = window_information(model, temperatures)
    # Runge–Kutta (4 steps per minute) against CVODES: relative to the largest entry.
    assert np.abs(cvodes - tracker.information).max() < 1e-4 * np.abs(cvodes).max()
    with pytest.raises(InputError, match="30 values"):
        window_information(model, temperatures[:-1])


@pytest.mark.slow
def test_informed_nmpc_meets_the_growth_requirement_on_the_true_plant():
    model, plant = learning_model(), TruePlant()
    truth = plant.theta(model)
    recipe = RecipeOptimizer(model).solve(truth)
    reference = model.simulate(recipe.profile, TIMES, truth).outputs[:, 2]
    # The MPC's model at θ0, standing in for the learned kinetics of the main study.
    plain = run_closed_loop(
        model, reference, rng=np.random.default_rng(0), plant=plant, theta=truth
    )
    tracker = InformationTracker(Experiment(sampled_model(model), truth, 1e-6))
    for u in plain.temperatures:
        tracker.advance(0.0, float(u))
    requirement = growth_requirement(tracker.information, model.parameter_names)
    assert reachable_multiple(tracker.information, requirement) < 1  # plain falls short
    run = run_closed_loop(
        model,
        reference,
        rng=np.random.default_rng(1),
        plant=plant,
        theta=truth,
        requirement=requirement,
        information_settings=INFORMED_SETTINGS,
    )
    assert run.failures == 0
    assert run.margin >= 0
    # Recomputed by CVODES from the applied temperatures (the plant's θ0 = the MPC's θ).
    on_plant = window_information(model, run.temperatures, truth)
    assert reachable_multiple(on_plant, requirement) >= 1
    steps = np.diff(np.concatenate([[323.15], run.temperatures]))
    assert np.all(steps <= 1e-6) and np.all(steps >= -1.5 - 1e-6)
    assert np.all((run.temperatures >= 303.15 - 1e-9) & (run.temperatures <= 323.15 + 1e-9))
    assert 0.0 <= run.supersaturation.min()
    assert run.max_supersaturation <= METASTABLE_SUPERSATURATION
