"""Multi-stage ProcessMPC: do-mpc's robust CSTR, scenarios from the ellipsoid, re-solves.

do-mpc's robust CSTR template (α ∈ {1, 1.05, 0.95} × β ∈ {1, 1.1, 0.9}, nine
scenarios, n_robust = 1) is run in the same process as ours, same transcription
(Radau 2 × 1), plant (CVODES 1e-10) and IPOPT tolerance (1e-12); states and inputs
are compared in do-mpc's scaled units (x/σ_x, u/σ_u: the cost is nearly flat in
Q_dot, so at equal tolerance the two solvers stop up to ~1e-2 kW apart in Q_dot,
~3e-6 of its scale 2000 kW), and the states also absolutely.
"""

from __future__ import annotations

import numpy as np
import pytest

from mpc.multistage import ScenarioSet
from mpc.multistage_study import compare_over_plants
from mpc.process_cases import CSTR, cstr_controller, cstr_model
from mpc.process_settings import ProcessSolverSettings
from mpc.process_simulation import ProcessSimulator, run_process_loop
from mpc.scenarios import ScenarioMethod, scenarios_from_ellipsoid
from tests.mpc import dompc_process

TIGHT = ProcessSolverSettings(tolerance=1e-12)
X_SCALE, U_SCALE = np.array([1.0, 1.0, 100.0, 100.0]), np.array([100.0, 2000.0])

#: The identified (α, β) and their covariance (s.e. 0.015 and 0.05, correlation 0.5).
THETA = np.array([1.0, 1.0])
COVARIANCE = np.array([[0.015**2, 0.5 * 0.015 * 0.05], [0.5 * 0.015 * 0.05, 0.05**2]])


def do_mpc_grid() -> ScenarioSet:
    return ScenarioSet.grid(cstr_model(), {"alpha": CSTR.scenarios[0], "beta": CSTR.scenarios[1]})


@pytest.fixture(scope="module")
def robust() -> object:
    """do-mpc's nine scenarios, robust horizon 1 (built once, reset by each test)."""
    return cstr_controller(scenarios=do_mpc_grid())


@pytest.mark.slow
def test_robust_cstr_closed_loop_agrees_with_do_mpc() -> None:
    """Nine scenarios, non-anticipative u_0, soft T_R ≤ 140: 4 steps agree to 1e-5."""
    steps = 4
    controller = cstr_controller(solver=TIGHT, scenarios=do_mpc_grid())
    plant = ProcessSimulator(cstr_model(), CSTR.t_step, p=CSTR.parameters)
    ours = run_process_loop(controller, plant, steps, x0=CSTR.x0)
    model = dompc_process.cstr_model()
    theirs = dompc_process.closed_loop(
        dompc_process.cstr_mpc(model, {"ipopt.tol": 1e-12}, robust=True),
        dompc_process.simulator(model, CSTR.t_step, {"alpha": 1.0, "beta": 1.0}),
        CSTR.x0,
        steps,
    )
    assert ours.success.all()
    assert np.max(np.abs(ours.x - theirs["x"]) / X_SCALE) < 1e-5
    assert np.max(np.abs(ours.u - theirs["u"]) / U_SCALE) < 1e-5
    assert np.max(np.abs(ours.x - theirs["x"])) < 1e-5
    # The robust loop is not the nominal one: it cools harder (Q_dot lower) from step 1.
    nominal = run_process_loop(cstr_controller(solver=TIGHT), plant, steps, x0=CSTR.x0)
    assert np.all(ours.u[1:, 1] < nominal.u[1:, 1] - 1.0)


def test_scenario_values_are_parameters_of_the_built_nlp(robust) -> None:
    """New scenario values re-solve the same NLP and match a controller built with them."""
    grid = do_mpc_grid()
    moved = ScenarioSet(grid.points * np.array([0.99, 1.02]), grid.weights)
    controller = robust
    solver = controller.problem.solver
    controller.reset()
    first = controller.step(CSTR.x0)
    controller.reset()
    controller.set_scenarios(moved)
    second = controller.step(CSTR.x0)
    controller.set_scenarios(grid)
    fresh = cstr_controller(scenarios=moved).step(CSTR.x0)
    assert controller.problem.solver is solver
    assert np.max(np.abs(second.u - fresh.u) / U_SCALE) < 1e-6
    assert np.max(np.abs(second.u - first.u) / U_SCALE) > 1e-3
    assert second.scenario_states.shape == (9, 21, 4)
    # Every branch starts at x(t); the hottest scenario (α 0.95, β 1.1) predicts the highest T_R.
    assert np.allclose(second.scenario_states[:, 0], CSTR.x0)
    hottest = np.argmax(second.scenario_states[:, -1, 2])
    assert tuple(grid.points[hottest]) == (0.95, 1.1)


def test_robust_horizon_shares_the_first_inputs_of_every_branch(robust) -> None:
    """R = 1: only u_0 is common; R = 3: u_0..u_2 are; the branches differ after."""
    grid = do_mpc_grid()
    for robust_horizon in (1, 3):
        controller = (
            robust
            if robust_horizon == 1
            else cstr_controller(scenarios=grid, robust_horizon=robust_horizon)
        )
        controller.reset()
        controller.step(CSTR.x0)
        problem, w = controller.problem, controller._w
        inputs = np.stack([problem.plan(w, s)[1] for s in range(len(grid))])
        spread = np.ptp(inputs, axis=0).max(axis=1) / U_SCALE.max()
        assert np.all(spread[:robust_horizon] == 0.0)
        assert np.all(spread[robust_horizon:] > 1e-6)


def test_parameter_estimate_reaches_the_controller() -> None:
    """An estimator returning (x̂, p̂) makes the loop predict with p̂ (nominal MPC)."""
    p_hat = np.array([0.98, 1.04])
    plant = ProcessSimulator(cstr_model(), CSTR.t_step, p=CSTR.parameters)
    fed = run_process_loop(
        cstr_controller(), plant, 2, x0=CSTR.x0, estimator=lambda y, u: (y, p_hat)
    )
    given = run_process_loop(cstr_controller(), plant, 2, x0=CSTR.x0, p=p_hat)
    nominal = run_process_loop(cstr_controller(), plant, 2, x0=CSTR.x0)
    assert np.array_equal(fed.u, given.u)
    assert np.max(np.abs(fed.u - nominal.u) / U_SCALE) > 1e-4


def test_multi_stage_estimate_moves_the_scenarios(robust) -> None:
    """A vector p (the estimate) moves the set so that its weighted centre is p."""
    grid = do_mpc_grid()
    shift = np.array([0.02, -0.03])
    robust.reset()
    moved = robust.step(CSTR.x0, p=grid.mean + shift)
    robust.reset()
    built = robust.step(CSTR.x0, p=grid.points + shift)
    assert np.max(np.abs(moved.u - built.u) / U_SCALE) < 1e-9
    robust.reset()
    assert np.max(np.abs(robust.step(CSTR.x0).u - moved.u) / U_SCALE) > 1e-4


@pytest.mark.slow
def test_multi_stage_from_the_ellipsoid_keeps_the_bound_where_nominal_does_not() -> None:
    """20 plants from U, 6 steps, soft T_R ≤ 134.5: nominal violates, multi-stage does not.

    The scenarios are U's centre and its four axis vertices (95 %); the plants are 20
    draws of N(θ̂, P) inside U (seed 1). A violation is an excess over 1e-6 °C at a
    sampling instant (the L1 penalty is exact: a branch that can keep the bound keeps it
    to IPOPT's tolerance). With the nominal MPC a plant hotter than the nominal model
    overshoots: 6 of these 20 do (up to 0.15 °C); the multi-stage MPC keeps the bound in
    every branch, and every plant here lies within the scenarios' reach, so none does.
    """
    model = cstr_model()
    axes = scenarios_from_ellipsoid((THETA, COVARIANCE), 0.95)
    plants = scenarios_from_ellipsoid(
        (THETA, COVARIANCE), 0.95, method=ScenarioMethod.SAMPLED, n_samples=20, rng=1
    ).points
    bound = 134.5
    studies = compare_over_plants(
        {
            "nominal": cstr_controller(soft_bound=bound),
            "multi-stage": cstr_controller(
                soft_bound=bound, scenarios=ScenarioSet.from_ellipsoid(axes, model)
            ),
        },
        model,
        plants,
        6,
        x0=CSTR.x0,
        t_step=CSTR.t_step,
        state=2,
        upper=bound,
    )
    nominal, robust = studies["nominal"], studies["multi-stage"]
    assert nominal.failed == robust.failed == 0
    assert nominal.violations >= 3 and nominal.excess.max() > 0.05
    assert robust.violations == 0
    # Robustness costs performance only where needed: the robust traces stay below.
    assert np.all(robust.traces.max(axis=1) <= nominal.traces.max(axis=1) + 1e-6)
