"""ProcessMPC on linear and small nonlinear plants: LQR limits, constraints, failures, logs."""

from __future__ import annotations

import casadi as ca
import control
import numpy as np
import pytest
import scipy.linalg

from mpc.process_cases import CSTR, cstr_controller, cstr_model
from mpc.process_controller import ProcessMPC
from mpc.process_graphics import plot_process_loop
from mpc.process_log import ProcessLog
from mpc.process_model import ProcessModel
from mpc.process_settings import (
    Bounds,
    FailurePolicy,
    PathConstraint,
    ProcessConstraints,
    ProcessMPCSettings,
    ProcessSolverSettings,
    ProcessWeights,
    References,
)
from mpc.process_simulation import ProcessLoopError, ProcessSimulator, run_process_loop
from mpc.transcription import (
    Collocation,
    CollocationSettings,
    MultipleShooting,
    ShootingSettings,
)
from tests.mpc import dompc_process

A = np.array([[0.9, 0.2], [-0.1, 0.8]])
B = np.array([[1.0, 0.0], [0.3, 0.5]])
Q = np.diag([1.0, 2.0])
R = np.diag([0.1, 0.2])
TIGHT = ProcessSolverSettings(tolerance=1e-12)


def linear_controller(horizon: int, terminal: np.ndarray, bound: float | None = None):
    model = ProcessModel.from_state_space(A, B)
    constraints = ProcessConstraints(
        inputs=None if bound is None else Bounds(lower=-bound, upper=bound)
    )
    return ProcessMPC(
        model,
        ProcessMPCSettings(horizon=horizon, solver=TIGHT),
        transcription=MultipleShooting(),
        weights=ProcessWeights(outputs=Q, terminal=terminal, inputs=R),
        constraints=constraints,
    )


def test_unconstrained_mimo_mpc_with_dare_terminal_weight_is_the_lqr() -> None:
    """With P from the DARE the horizon cost-to-go is exact: u_0 = −K x for any N."""
    gain, riccati, _ = control.dlqr(A, B, Q, R)
    controller = linear_controller(30, riccati)
    x, worst = np.array([1.0, -2.0]), 0.0
    for _ in range(8):
        u = controller.step(x).u
        worst = max(worst, float(np.max(np.abs(u + gain @ x))))
        x = A @ x + B @ u
    assert worst < 1e-6


def test_constrained_mimo_mpc_agrees_with_do_mpc() -> None:
    """|u_i| ≤ 0.4 active in the first steps; do-mpc with the same cost and bounds."""
    _, riccati, _ = control.dlqr(A, B, Q, R)
    steps, x0 = 8, np.array([3.0, -4.0])
    controller = linear_controller(10, riccati, bound=0.4)
    plant = ProcessSimulator(controller.model, 1.0)
    ours = run_process_loop(controller, plant, steps, x0=x0)
    weights = {"Q": Q, "R": R, "P": riccati, "u_lower": -0.4, "u_upper": 0.4}
    theirs_mpc = dompc_process.linear_mpc(A, B, 10, weights)
    theirs_mpc.x0 = x0.reshape(2, 1)
    theirs_mpc.set_initial_guess()
    x, inputs = x0.copy(), []
    for _ in range(steps):
        inputs.append(np.ravel(theirs_mpc.make_step(x.reshape(2, 1))))
        x = A @ x + B @ inputs[-1]
    assert np.sum(np.abs(ours.u) >= 0.4 - 1e-7) >= 4  # the bounds matter
    assert np.max(np.abs(ours.u - np.array(inputs))) < 1e-6


def test_continuous_linear_plant_matches_the_lqr_of_its_exact_discretisation() -> None:
    """dx/dt = A_c x + B_c u with Radau collocation (degree 3) and CVODES shooting against
    the LQR of the zero-order-hold discretisation (matrix exponential)."""
    a_c, b_c = np.array([[-1.0, 2.0], [0.0, -0.5]]), np.array([[0.0], [1.0]])
    t_step = 0.2
    block = scipy.linalg.expm(np.block([[a_c, b_c], [np.zeros((1, 3))]]) * t_step)
    a_d, b_d = block[:2, :2], block[:2, 2:]
    q, r = np.eye(2), np.array([[0.5]])
    gain, riccati, _ = control.dlqr(a_d, b_d, q, r)
    model = ProcessModel.from_state_space(a_c, b_c, time="continuous")
    x0 = np.array([1.0, -1.0])
    for transcription, tolerance in (
        (MultipleShooting(ShootingSettings("cvodes", tolerance=1e-12)), 1e-7),
        (Collocation(CollocationSettings(3, 1, "radau")), 1e-5),
    ):
        controller = ProcessMPC(
            model,
            ProcessMPCSettings(horizon=5, t_step=t_step, solver=TIGHT),
            transcription=transcription,
            weights=ProcessWeights(outputs=q, terminal=riccati, inputs=r),
        )
        assert abs(controller.step(x0).u[0] + gain @ x0).max() < tolerance


def test_transcriptions_converge_to_the_same_plan() -> None:
    """CSTR, N = 20: Radau 3 × 2, Legendre 3 × 2 and RK4 shooting (10 substeps) agree."""
    plans = []
    for transcription in (
        Collocation(CollocationSettings(3, 2, "radau")),
        Collocation(CollocationSettings(3, 2, "legendre")),
        MultipleShooting(ShootingSettings("rk4", substeps=10)),
    ):
        controller = cstr_controller(transcription, ProcessSolverSettings(tolerance=1e-10))
        plans.append(controller.step(CSTR.x0))
    for plan in plans[1:]:
        assert np.max(np.abs(plan.states - plans[0].states)) < 1e-3
        assert abs(plan.u[0] - plans[0].u[0]) < 1e-5 * abs(plans[0].u[0])


def test_soft_bound_is_exact_when_feasible_and_paid_when_not() -> None:
    """T_R ≤ 135 soft with penalty 100 binds in the CSTR and holds exactly (ε = 0, the
    plan of the hard bound); T_R ≤ 133 from T_R(0) = 134.14 cannot hold at k = 0 and its
    violation is paid and reported."""
    steps = []
    for upper, soft in ((135.0, True), (135.0, False), (133.0, True)):
        controller = cstr_controller()
        model = controller.model
        constraint = PathConstraint(model.symbols["x"][2], upper=upper, soft=soft, penalty=100.0)
        constraints = ProcessConstraints(
            states=controller.constraints.states,
            inputs=controller.constraints.inputs,
            path=(constraint,),
        )
        changed = ProcessMPC(
            model,
            controller.settings,
            transcription=controller.transcription,
            weights=controller.weights,
            references=References(outputs=[0, 0.6, 0, 0], states=[0, 0.6, 0, 0]),
            constraints=constraints,
        )
        steps.append(changed.step(CSTR.x0))
    soft_plan, hard_plan, violated = steps
    free_plan = cstr_controller().step(CSTR.x0)  # its soft bound is 140
    assert np.max(free_plan.states[:, 2]) > 136.0  # so T_R ≤ 135 binds:
    assert np.max(hard_plan.states[:-1, 2]) > 135.0 - 1e-4
    assert soft_plan.max_violation < 1e-7 and soft_plan.penalty < 1e-5
    np.testing.assert_allclose(soft_plan.u, hard_plan.u, rtol=1e-5, atol=1e-5)
    # IPOPT relaxes each bound by 1e-8 max(1, |bound|) (its bound_relax_factor).
    assert violated.max_violation == pytest.approx(CSTR.x0[2] - 133.0, abs=1e-5)
    assert violated.penalty >= 100.0 * (CSTR.x0[2] - 133.0) - 1e-3


def test_infeasible_problem_is_a_recorded_failure_or_a_named_error() -> None:
    """A hard T_R ≤ 130 at k = 0 with T_R(0) = 134.14: IPOPT says infeasible."""
    model = cstr_model()
    constraints = ProcessConstraints(
        path=(PathConstraint(model.symbols["x"][2], upper=130.0, name="T_R"),)
    )
    plant = ProcessSimulator(model, CSTR.t_step)
    for policy in (FailurePolicy.RECORD, FailurePolicy.RAISE):
        settings = ProcessMPCSettings(horizon=5, t_step=CSTR.t_step, on_failure=policy)
        controller = ProcessMPC(model, settings, constraints=constraints)
        if policy is FailurePolicy.RECORD:
            log = run_process_loop(controller, plant, 2, x0=CSTR.x0)
            assert not log.success.any() and "Infeasible" in log.status[0]
        else:
            with pytest.raises(ProcessLoopError, match="failed with status") as caught:
                run_process_loop(controller, plant, 2, x0=CSTR.x0)
            assert caught.value.log.n_steps == 1 and caught.value.step == 0


def test_a_step_that_raises_keeps_the_log_of_the_steps_before() -> None:
    controller = linear_controller(5, np.eye(2))
    plant = ProcessSimulator(controller.model, 1.0)
    calls = []

    def estimator(y: np.ndarray, u: np.ndarray) -> np.ndarray:
        calls.append(1)
        if len(calls) == 4:
            raise RuntimeError("sensor lost")
        return y

    with pytest.raises(ProcessLoopError, match="sensor lost") as caught:
        run_process_loop(controller, plant, 10, x0=[1.0, 1.0], estimator=estimator)
    log = caught.value.log
    assert log.n_steps == 3 and log.x.shape == (3, 2) and "sensor lost" in log.error


def test_dae_model_gives_the_plan_of_its_ode() -> None:
    """x' = −x + z, 0 = z − u² (z = u²) against x' = −x + u², both collocated."""
    x, z, u = ca.SX.sym("x"), ca.SX.sym("z"), ca.SX.sym("u")
    dae = ProcessModel(x, u, -x + z, z=z, algebraic=z - u**2, y=x)
    ode = ProcessModel(x, u, -x + u**2, y=x)
    plans = []
    for model in (dae, ode):
        controller = ProcessMPC(
            model,
            ProcessMPCSettings(horizon=6, t_step=0.5, solver=TIGHT),
            weights=ProcessWeights(outputs=1.0, terminal=1.0, inputs=0.1),
            references=References(outputs=2.0, states=2.0),
            constraints=ProcessConstraints(inputs=Bounds(lower=0.0, upper=1.5)),
        )
        plans.append(controller.step([0.0]))
    np.testing.assert_allclose(plans[0].u, plans[1].u, atol=1e-7)
    np.testing.assert_allclose(plans[0].states, plans[1].states, atol=1e-8)


def test_new_references_reuse_the_built_problem() -> None:
    """Same solver object, a new set point moves the plan; rate bounds hold."""
    model = ProcessModel.from_state_space(A, B)
    controller = ProcessMPC(
        model,
        ProcessMPCSettings(horizon=8, solver=TIGHT),
        transcription=MultipleShooting(),
        weights=ProcessWeights(outputs=1.0, terminal=1.0, rates=0.01),
        constraints=ProcessConstraints(rates=Bounds(lower=-0.3, upper=0.3)),
    )
    solver = controller.problem.solver
    first = controller.step([0.0, 0.0])
    second = controller.step([0.0, 0.0], references=References(outputs=[1.0, -1.0]))
    assert controller.problem.solver is solver
    assert np.allclose(first.u, 0.0, atol=1e-8) and np.linalg.norm(second.u) > 0.1
    rates = np.diff(np.vstack([first.u, second.inputs]), axis=0)
    assert np.max(np.abs(rates)) <= 0.3 + 1e-7


def test_log_saves_and_loads_losslessly_and_plots(tmp_path) -> None:
    controller = cstr_controller()
    plant = ProcessSimulator(cstr_model(), CSTR.t_step, noise=[0.0, 0.001, 0.0, 0.0], seed=1)
    log = run_process_loop(controller, plant, 3, x0=CSTR.x0)
    assert np.std(log.y[:, 1] - log.x[:, 1]) > 0 and np.all(log.y[:, 0] == log.x[:, 0])
    for suffix in (".npz", ".json"):
        loaded = ProcessLog.load(log.save(tmp_path / f"log{suffix}"))
        np.testing.assert_array_equal(loaded.u, log.u)
        assert loaded.status == log.status and loaded.names == log.names
        np.testing.assert_array_equal(loaded.bounds["u"][0], log.bounds["u"][0])
    figure = plot_process_loop(log)
    assert len(figure.axes) == 4 + 2
    assert figure.axes[3].get_ylabel().startswith("T_K")


def test_output_bounds_soft_state_bounds_and_a_terminal_constraint_hold() -> None:
    """y = x₁ + x₂ ≤ 0.5 hard on y_1..y_N, x₂ ≤ 0.12 soft (without it x₂ reaches 0.153;
    feasible, so it holds exactly), x_N = 0 as a terminal equality; driven towards
    y_ref = 2 from x(0) = (0.2, 0.1)."""
    model = ProcessModel.from_state_space(A, B, np.array([[1.0, 1.0]]))
    x = model.symbols["x"]
    constraints = ProcessConstraints(
        outputs=Bounds(upper=0.5),
        soft_states=Bounds(upper=[np.inf, 0.12]),
        soft_penalty=1e3,
        terminal=(PathConstraint(x, lower=0.0, upper=0.0, name="x_N = 0"),),
    )
    controller = ProcessMPC(
        model,
        ProcessMPCSettings(horizon=12, solver=TIGHT),
        transcription=MultipleShooting(),
        weights=ProcessWeights(outputs=1.0, inputs=0.01),
        references=References(outputs=2.0),
        constraints=constraints,
    )
    plan = controller.step([0.2, 0.1])
    outputs = plan.states[1:] @ np.array([1.0, 1.0])
    assert plan.success
    assert np.max(outputs) <= 0.5 + 1e-7 and np.max(outputs) > 0.5 - 1e-4  # binding
    assert 0.12 - 1e-4 < np.max(plan.states[:, 1]) <= 0.12 + 1e-7  # binding, held
    assert plan.max_violation < 1e-7 and plan.penalty < 1e-4
    np.testing.assert_allclose(plan.states[-1], 0.0, atol=1e-8)
