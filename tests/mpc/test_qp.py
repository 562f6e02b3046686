"""mpc.MPC's plain problem as a QP (mpc.qp): the same inputs as IPOPT, and failures that show."""

import pickle

import casadi as ca
import numpy as np
import pytest

import casadi_oed as oed
import mpc
from casadi_oed.errors import InputTypeError
from mpc.qp import QuadraticSolver, is_quadratic_program

A = np.array([[1.5, -0.7], [1.0, 0.0]])
B = np.array([1.0, 0.0])
C = np.array([0.5, 0.3])
STRUCTURE = oed.OE(1, 1, 1)
THETA = [0.6, -0.9]
INPUT_BOUND, RATE_BOUND, OUTPUT_BOUND = 0.4, 0.1, 1.0


def square(n, amplitude, period):
    return amplitude * np.where((np.arange(n) // (period // 2)) % 2 == 0, 1.0, -1.0)


def settings_for(method, **changes):
    arguments = {
        "prediction_horizon": 12,
        "rate_weight": 0.05,
        "input_weight": 0.01,
        "input_bounds": (-INPUT_BOUND, INPUT_BOUND),
        "rate_bounds": (-RATE_BOUND, RATE_BOUND),
        "output_bounds": (-OUTPUT_BOUND, OUTPUT_BOUND),
        # Small enough for the tracking to pay for the slack (σ₁ below the
        # cost gradient at the bound), so the soft bound is exceeded.
        "slack_weight": 0.1,
        "slack_quadratic_weight": 1.0,
        "solver": mpc.SolverSettings(method=method),
    }
    arguments.update(changes)
    return mpc.MPCSettings(**arguments)


def closed_loop(method, steps=120, **changes):
    """The OE plant in closed loop with noise, tracking a square wave beyond |y| <= 1."""
    controller = mpc.MPC(mpc.PolynomialModel(STRUCTURE, THETA), settings_for(method, **changes))
    plant = oed.Plant(STRUCTURE, THETA, 0.01)
    reference = square(steps + 40, 1.4, 40)
    log = mpc.simulate_closed_loop(plant, controller, steps, reference=reference, rng=4)
    return log, controller


def is_ipopt(solver):
    return isinstance(solver, ca.Function) and solver.class_name() == "IpoptInterface"


@pytest.fixture(scope="module")
def loops():
    return {method: closed_loop(method) for method in mpc.SolverMethod}


def test_the_plain_linear_mpc_is_solved_as_a_qp(loops):
    qp, nlp = loops[mpc.SolverMethod.AUTO][1], loops[mpc.SolverMethod.NLP][1]
    assert isinstance(qp._plain.solver, QuadraticSolver)
    assert is_ipopt(nlp._plain.solver)
    assert qp._plain.quadratic and nlp._plain.quadratic


def test_qp_and_ipopt_give_the_same_inputs_with_every_bound_active(loops):
    qp_log, nlp_log = loops[mpc.SolverMethod.AUTO][0], loops[mpc.SolverMethod.NLP][0]
    assert qp_log.success.all() and nlp_log.success.all()
    assert set(qp_log.status) == {"Solve_Succeeded"}
    # Every kind of bound shapes this loop: the comparison covers the active sets.
    assert np.sum(np.abs(qp_log.u) >= INPUT_BOUND - 1e-9) >= 10
    moves = np.abs(np.diff(qp_log.u))
    assert np.sum(moves >= RATE_BOUND - 1e-9) >= 10
    assert np.all(moves <= RATE_BOUND + 1e-9)
    assert np.all(np.abs(qp_log.u) <= INPUT_BOUND)
    assert np.sum(qp_log.output_slack > 1e-3) >= 10
    np.testing.assert_allclose(qp_log.u, nlp_log.u, rtol=0, atol=1e-6)
    np.testing.assert_allclose(qp_log.y, nlp_log.y, rtol=0, atol=1e-6)
    np.testing.assert_allclose(qp_log.output_slack, nlp_log.output_slack, rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    "changes",
    [
        # A Hessian singular in the slacks (σ₂ = 0, the linear exact penalty) and
        # in nothing else; a control horizon shorter than the prediction horizon.
        # This problem is degenerate for an interior point: IPOPT at its default
        # tolerance 1e-8 stops about 1e-5 away in u, at 1e-12 within 1e-7.
        {"slack_quadratic_weight": 0.0, "control_horizon": 4, "tolerance": 1e-12},
        # A linear model in state space, no input weight, no rate bounds.
        {"input_weight": 0.0, "rate_bounds": (-np.inf, np.inf), "prediction_horizon": 20},
    ],
    ids=["linear-slack-penalty", "state-space"],
)
def test_qp_equals_ipopt_on_other_problems(changes):
    logs, changes = [], dict(changes)
    tolerance = changes.pop("tolerance", 1e-8)
    for method in mpc.SolverMethod:
        solver = mpc.SolverSettings(method=method, tolerance=tolerance)
        settings = settings_for(method, solver=solver, **changes)
        if "control_horizon" in changes:
            controller = mpc.MPC(mpc.PolynomialModel(STRUCTURE, THETA), settings)
            plant = oed.Plant(STRUCTURE, THETA, 0.01)
        else:
            controller = mpc.MPC(mpc.LinearModel(A, B, C), settings)
            plant = mpc.LinearModel(A, B, C)
        reference = square(140, 1.4, 40)
        logs.append(mpc.simulate_closed_loop(plant, controller, 100, reference=reference, rng=2))
    assert logs[0].success.all() and logs[1].success.all()
    assert np.sum(np.abs(logs[0].u) >= INPUT_BOUND - 1e-9) >= 5
    assert np.sum(logs[0].output_slack > 1e-6) >= 5
    np.testing.assert_allclose(logs[0].u, logs[1].u, rtol=0, atol=1e-6)


def test_ipopt_stays_for_nonlinear_and_information_constrained_problems():
    x, u, theta = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("theta")
    update = ca.Function("f", [x, u, theta], [x + 0.1 * (u - theta * ca.sqrt(ca.fmax(x, 1e-9)))])
    output = ca.Function("g", [x, theta], [x])
    tank = mpc.NonlinearModel(update, output, 1, theta=[0.5], initial_state=[1.0])
    controller = mpc.MPC(tank, mpc.MPCSettings(prediction_horizon=5, input_bounds=(0, 1)))
    assert not controller._plain.quadratic
    assert is_ipopt(controller._plain.solver)
    requirement = 30.0 * np.array([[3.0, -2.0], [-2.0, 6.0]])
    experiment = oed.Experiment.from_plant(oed.Plant(STRUCTURE, THETA, 1.0), 50)
    information = mpc.InformationConstraint(requirement, experiment)
    settings = mpc.MPCSettings(prediction_horizon=5, input_bounds=(-1, 1))
    constrained = mpc.MPC(mpc.PolynomialModel(STRUCTURE, THETA), settings, information)
    assert is_ipopt(constrained._constrained.solver)
    assert isinstance(constrained._plain.solver, QuadraticSolver)  # its "plain MPC" fallback


def test_a_qp_that_runs_out_of_iterations_falls_back_and_says_so():
    # One working-set change is not enough to reach the bounds from a cold start.
    settings = settings_for(mpc.SolverMethod.AUTO, solver=mpc.SolverSettings(max_iterations=1))
    controller = mpc.MPC(mpc.PolynomialModel(STRUCTURE, THETA), settings)
    u = controller.step(0.0, 1.4)
    solution = controller.last_solution
    assert not solution.success
    assert solution.fallback == "previous plan"
    assert solution.status.startswith("previous plan (qpoases: ")
    assert u == 0.0  # u(t−1) held: there is no previous plan yet
    assert np.isnan(solution.cost)


class FailingCall:
    """Wraps the QP's CasADi function; the chosen calls raise as a CasADi error would."""

    def __init__(self, function, failing_calls):
        self.function, self.failing_calls, self.calls = function, failing_calls, 0

    def call(self, values):
        self.calls += 1
        if self.calls in self.failing_calls:
            raise RuntimeError("forced failure of the QP")
        return self.function.call(values)

    def stats(self):
        return self.function.stats()


def test_a_qp_error_falls_back_restarts_cold_and_the_loop_rejoins_ipopt():
    qp = mpc.MPC(mpc.PolynomialModel(STRUCTURE, THETA), settings_for(mpc.SolverMethod.AUTO))
    solver = qp._plain.solver
    restart = solver.restart

    def restart_then_fail_at_the_tenth_call() -> None:  # the loop resets the controller first
        restart()
        solver._solver = FailingCall(solver._solver, {10})

    solver.restart = restart_then_fail_at_the_tenth_call
    nlp = mpc.MPC(mpc.PolynomialModel(STRUCTURE, THETA), settings_for(mpc.SolverMethod.NLP))
    reference = square(60, 1.4, 40)
    logs = []
    for controller in (qp, nlp):
        plant = oed.Plant(STRUCTURE, THETA, 0.01)
        logs.append(mpc.simulate_closed_loop(plant, controller, 30, reference=reference, rng=5))
    qp_log, nlp_log = logs
    assert not qp_log.success[9] and np.delete(qp_log.success, 9).all()
    assert qp_log.fallback[9] == "previous plan"
    assert qp_log.status[9] == "previous plan (exception: forced failure of the QP)"
    assert not isinstance(solver._solver, FailingCall)  # rebuilt: the next solve is cold
    assert qp_log.status[10] == "Solve_Succeeded"
    np.testing.assert_allclose(qp_log.u[:9], nlp_log.u[:9], rtol=0, atol=1e-6)
    assert abs(qp_log.u[9] - nlp_log.u[9]) > 1e-4  # the fallback applied another input
    # The same state and the same u(t−1) again give IPOPT's input (the loops diverged
    # at step 9, so compare each solver's answer to the same problem).
    state, previous = qp.state, qp._u_prev
    nlp.reset(state=state, previous_input=previous)
    qp.reset(state=state, previous_input=previous)
    preview = reference[1:13]
    assert qp.step(0.3, preview) == pytest.approx(nlp.step(0.3, preview), abs=1e-6)


def test_the_qp_solver_prints_nothing(capsys):
    controller = mpc.MPC(mpc.LinearModel(A, B, C), mpc.MPCSettings(prediction_horizon=5))
    controller.step(0.0, 1.0)
    controller.step(0.1, 1.0)
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_convexity_check_and_method_setting():
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    assert is_quadratic_program(ca.sumsqr(x - p) + p**4 * x[0], x[0] + x[1], x)
    assert not is_quadratic_program(ca.sumsqr(x) + x[0] ** 3, ca.SX(0, 1), x)
    assert not is_quadratic_program(ca.sumsqr(x), x[0] * x[1], x)
    with pytest.raises(InputTypeError, match="method must be a SolverMethod"):
        mpc.SolverSettings(method="nlp")
    solver = QuadraticSolver({"x": x, "p": p, "f": ca.sumsqr(x - p), "g": x[0] + x[1]})
    np.testing.assert_allclose(solver(p=2.0, lbg=-np.inf, ubg=1.0)["x"], [0.5, 0.5], atol=1e-12)
    assert solver.stats()["return_status"] == "Solve_Succeeded"
    with pytest.raises(InputTypeError, match="lam_x"):
        solver(p=1.0, lam_x=[0.0, 0.0])


def test_a_controller_with_its_qp_pickles_and_solves_the_same_after(capsys):
    # Parallel Monte Carlo runs send controllers to worker processes.
    settings = settings_for(mpc.SolverMethod.AUTO)
    controller = mpc.MPC(mpc.PolynomialModel(STRUCTURE, THETA), settings)
    controller.step(0.2, 1.4)
    copy = pickle.loads(pickle.dumps(controller))
    assert isinstance(copy._plain.solver, QuadraticSolver)
    for y in (0.3, 0.5, 0.9):
        assert copy.step(y, 1.4) == pytest.approx(controller.step(y, 1.4), abs=1e-12)
    assert copy.last_solution.success
    assert capsys.readouterr().out == ""
