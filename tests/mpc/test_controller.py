"""mpc.MPC: do-mpc and finite-horizon LQR cross-checks, horizons, slacks, fallbacks."""

import warnings

import casadi as ca
import numpy as np
import pytest

import casadi_oed as oed
import mpc
from casadi_oed.errors import DimensionError, InputError, InputTypeError

A = np.array([[1.5, -0.7], [1.0, 0.0]])  # poles 0.75 ± 0.37j
B = np.array([1.0, 0.0])
C = np.array([0.5, 0.3])


def reference(t: int) -> float:
    return 1.0 if t < 25 else -0.5


def do_mpc_loop(horizon, output_weight, input_weight, rate_weight, bound, steps):
    """The same problem in do-mpc: stage cost q(Cx − r)² + ρ_u u², terminal q(Cx − r)²,
    rterm ρ_Δ; it differs from ours by the constant stage-0 term only."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import do_mpc

    model = do_mpc.model.Model("discrete")
    x = model.set_variable("_x", "x", (2, 1))
    u = model.set_variable("_u", "u")
    ref = model.set_variable("_tvp", "ref")
    model.set_rhs("x", ca.DM(A) @ x + ca.DM(B) * u)
    model.setup()
    controller = do_mpc.controller.MPC(model)
    controller.settings.n_horizon = horizon
    controller.settings.t_step = 1.0
    controller.settings.n_robust = 0
    controller.settings.store_full_solution = False
    controller.settings.nlpsol_opts = {
        "ipopt.tol": 1e-12,
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.sb": "yes",
    }
    y = ca.dot(ca.DM(C), x)
    controller.set_objective(
        lterm=output_weight * (y - ref) ** 2 + input_weight * u**2,
        mterm=output_weight * (y - ref) ** 2,
    )
    controller.set_rterm(u=rate_weight)
    controller.bounds["lower", "_u", "u"] = -bound
    controller.bounds["upper", "_u", "u"] = bound
    template = controller.get_tvp_template()

    def tvp(t_now):
        now = round(float(np.ravel(t_now)[0]))
        for k in range(horizon + 1):
            template["_tvp", k, "ref"] = reference(now + k)
        return template

    controller.set_tvp_fun(tvp)
    # do-mpc's setup() calls np.any on a casadi DM (its bound check), which CasADi
    # 3.7 answers with a FutureWarning (issue 2959). do-mpc is
    # written for the legacy behaviour: ask for it explicitly, here only.
    legacy = getattr(ca.GlobalOptions, "getNumpyMode", lambda: None)()
    if legacy is not None:
        ca.GlobalOptions.setNumpyMode(-1)
    try:
        controller.setup()
    finally:
        if legacy is not None:
            ca.GlobalOptions.setNumpyMode(legacy)
    controller.x0 = np.zeros((2, 1))
    controller.u0 = np.zeros((1, 1))
    controller.set_initial_guess()
    state, inputs = np.zeros(2), []
    for _ in range(steps):
        inputs.append(float(np.ravel(controller.make_step(state.reshape(2, 1)))[0]))
        state = A @ state + B * inputs[-1]
    return np.array(inputs)


def our_loop(horizon, output_weight, input_weight, rate_weight, bound, steps):
    settings = mpc.MPCSettings(
        prediction_horizon=horizon,
        output_weight=output_weight,
        input_weight=input_weight,
        rate_weight=rate_weight,
        input_bounds=(-bound, bound),
        solver=mpc.SolverSettings(tolerance=1e-12),
    )
    controller = mpc.MPC(mpc.LinearModel(A, B, C), settings)
    state, inputs = np.zeros(2), []
    for t in range(steps):
        controller.set_state(state)
        preview = [reference(t + k) for k in range(1, horizon + 1)]
        inputs.append(controller.step(float(C @ state), preview))
        state = A @ state + B * inputs[-1]
    return np.array(inputs), controller


def test_reproduces_do_mpc_with_active_input_bounds():
    arguments = (10, 1.0, 0.01, 0.1, 0.25, 50)
    theirs = do_mpc_loop(*arguments)
    ours, _ = our_loop(*arguments)
    active = np.sum(np.abs(ours) >= 0.25 - 1e-9)
    assert active >= 10  # the bounds matter
    assert np.max(np.abs(ours - theirs)) < 1e-5


def finite_horizon_lqr_gain(horizon, output_weight, input_weight):
    """u_0 = −K_0 x_0 for Σ_{k=1}^{N} q y_k² + Σ_{i=0}^{N−1} ρ u_i² (backward Riccati)."""
    Q = output_weight * np.outer(C, C)
    P = Q.copy()
    b = B.reshape(2, 1)
    for _ in range(horizon):
        K = np.linalg.solve(input_weight + b.T @ P @ b, b.T @ P @ A)
        P = Q + A.T @ P @ (A - b @ K)
    return K.ravel()


def test_equals_finite_horizon_lqr_without_active_bounds():
    horizon, q, rho = 12, 1.0, 0.05
    gain = finite_horizon_lqr_gain(horizon, q, rho)
    settings = mpc.MPCSettings(
        prediction_horizon=horizon,
        output_weight=q,
        input_weight=rho,
        input_bounds=(-10.0, 10.0),
        solver=mpc.SolverSettings(tolerance=1e-12),
    )
    controller = mpc.MPC(mpc.LinearModel(A, B, C), settings)
    ours, lqr = np.array([1.0, -1.0]), np.array([1.0, -1.0])
    controller.reset(state=ours)
    for _ in range(50):
        u = controller.step(float(C @ ours), 0.0)  # the predictor state equals the plant's
        assert abs(u) < 10.0 - 1e-3
        assert abs(u - float(-gain @ lqr)) < 1e-7
        ours, lqr = A @ ours + B * u, A @ lqr + B * float(-gain @ lqr)
    assert np.linalg.norm(ours) < 1e-3  # the loop converged, so 50 steps covered a transient


def test_control_horizon_blocks_the_moves_and_the_qp_is_detected():
    settings = mpc.MPCSettings(prediction_horizon=8, control_horizon=3, input_bounds=(-1, 1))
    controller = mpc.MPC(mpc.LinearModel(A, B, C), settings)
    assert controller._plain.quadratic
    controller.step(0.0, 1.0)
    solution = controller.last_solution
    assert solution.plan.shape == (3,)
    assert solution.predicted_output.shape == (8,)
    assert solution.success and solution.status == "Solve_Succeeded"


def test_soft_output_bound_reports_its_slack():
    # |y| <= 0.2 cannot hold after a large initial state: the slack says by how much.
    settings = mpc.MPCSettings(
        prediction_horizon=5, input_bounds=(-0.1, 0.1), output_bounds=(-0.2, 0.2)
    )
    controller = mpc.MPC(mpc.LinearModel(A, B, C), settings)
    controller.reset(state=[3.0, 3.0])
    controller.step(2.4, 0.0)
    solution = controller.last_solution
    assert solution.success
    violation = np.maximum(np.abs(solution.predicted_output) - 0.2, 0.0).max()
    assert solution.output_slack == pytest.approx(violation, abs=1e-9)
    assert solution.output_slack > 0.5
    assert np.all(np.abs(solution.plan) <= 0.1)


def test_polynomial_model_mpc_tracks_an_identified_oe_model():
    structure = oed.OE(nb=1, nf=1, nk=1)
    plant = oed.Plant(structure, [0.6, -0.9], 0.0)
    data = oed.simulate(plant, np.random.default_rng(0).uniform(-1, 1, 300))
    data = oed.Dataset(data.u, data.y + 1e-3 * np.random.default_rng(1).standard_normal(300))
    estimate = oed.identify(structure, data)
    settings = mpc.MPCSettings(prediction_horizon=10, rate_weight=0.01, input_bounds=(-1, 1))
    log = mpc.simulate_closed_loop(plant, mpc.MPC(estimate, settings), 60, reference=0.5)
    assert abs(log.y[-1] - 0.5) < 1e-2
    assert np.all(np.abs(log.u) <= 1.0)


def tank_model():
    """x(t+1) = x + 0.1 (u − 0.5 sqrt(x)) (a draining tank), y = x."""
    x, u, theta = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("theta")
    update = ca.Function("f", [x, u, theta], [x + 0.1 * (u - theta * ca.sqrt(ca.fmax(x, 1e-9)))])
    output = ca.Function("g", [x, theta], [x])
    return mpc.NonlinearModel(update, output, 1, theta=[0.5], initial_state=[1.0])


def test_nonlinear_casadi_model():
    model = tank_model()
    settings = mpc.MPCSettings(prediction_horizon=15, rate_weight=0.1, input_bounds=(0.0, 1.0))
    log = mpc.simulate_closed_loop(model, mpc.MPC(model, settings), 150, reference=2.0)
    assert np.all((log.u >= 0.0) & (log.u <= 1.0))
    assert abs(log.y[-1] - 2.0) < 0.02
    assert all(status == "Solve_Succeeded" for status in log.status)


class FailingSolver:
    """Wraps an nlpsol and makes chosen calls fail (as a CasADi error would)."""

    def __init__(self, solver, failing_calls):
        self.solver, self.failing_calls, self.calls, self.failed = solver, failing_calls, 0, False

    def __call__(self, **arguments):
        self.calls += 1
        self.failed = self.calls in self.failing_calls
        if self.failed:
            raise RuntimeError("forced failure of the solver")
        return self.solver(**arguments)

    def stats(self):
        return self.solver.stats()


class Recorder:
    """Passes through to an MPC and keeps every step's solution."""

    def __init__(self, controller):
        self.controller, self.solutions = controller, []
        self.preview = controller.preview

    def step(self, y, reference):
        u = self.controller.step(y, reference)
        self.solutions.append(self.controller.last_solution)
        return u

    @property
    def last_solution(self):
        return self.controller.last_solution


def test_a_solver_failure_falls_back_and_the_loop_goes_on():
    settings = mpc.MPCSettings(prediction_horizon=6, input_bounds=(-1, 1), rate_weight=0.1)
    controller = mpc.MPC(mpc.LinearModel(A, B, C), settings)
    controller._plain.solver = FailingSolver(controller._plain.solver, {7})
    recorder = Recorder(controller)
    log = mpc.simulate_closed_loop(
        mpc.LinearModel(A, B, C), recorder, 20, reference=1.0, noise_variance=0.01, rng=0
    )
    assert not log.success[6] and log.success[np.arange(20) != 6].all()
    assert log.fallback[6] == "previous plan"
    assert log.status[6].startswith("previous plan (exception: forced failure")
    # The previous plan, shifted by one sample, was applied; the loop went on.
    assert log.u[6] == pytest.approx(recorder.solutions[5].plan[1], abs=1e-12)
    np.testing.assert_allclose(recorder.solutions[6].plan[:-1], recorder.solutions[5].plan[1:])
    assert log.status[7] == "Solve_Succeeded"
    assert np.isnan(recorder.solutions[6].cost)


def test_information_nlp_failure_relaxes_to_plain_mpc_and_is_logged():
    problem = mpc_c5_like()
    controller = problem
    controller._constrained.solver = FailingSolver(controller._constrained.solver, {5, 6})
    log = mpc.simulate_closed_loop(
        oed.Plant(oed.OE(1, 1, 1), [0.6, -0.9], 1.0), controller, 12, rng=3
    )
    failed_step = [i for i, name in enumerate(log.fallback) if name == "plain MPC"]
    assert failed_step == [4]
    assert log.success.all()
    assert np.isnan(log.information_slack[4])
    assert not np.isnan(log.information_slack[5])


def mpc_c5_like():
    structure = oed.OE(1, 1, 1)
    requirement = 30.0 * np.array([[3.0, -2.0], [-2.0, 6.0]])
    experiment = oed.Experiment.from_plant(oed.Plant(structure, [0.6, -0.9], 1.0), 50)
    information = mpc.InformationConstraint(requirement, experiment)
    settings = mpc.MPCSettings(prediction_horizon=5, input_bounds=(-1, 1), output_bounds=(-1, 1))
    return mpc.MPC(mpc.PolynomialModel(structure, [0.6, -0.9]), settings, information)


def test_update_parameters_replays_the_data():
    structure = oed.OE(1, 1, 1)
    controller = mpc.MPC(mpc.PolynomialModel(structure, [0.6, -0.9]))
    for y in (0.1, 0.3, -0.2):
        controller.step(y, 0.0)
    controller.update_parameters([0.5, -0.8])
    replay = mpc.MPC(mpc.PolynomialModel(structure, [0.5, -0.8]))
    for y, u in controller._history:
        z = replay.model.step_function(replay._z, y, u, replay.theta)[0]
        replay._z = np.asarray(z).ravel()
    np.testing.assert_allclose(controller.state, replay._z, atol=1e-14)


def test_set_applied_input_changes_the_predictor():
    model = mpc.LinearModel(A, B, C)
    controller = mpc.MPC(model, mpc.MPCSettings(prediction_horizon=4))
    controller.step(0.0, 1.0)
    controller.set_applied_input(0.3)
    np.testing.assert_allclose(controller.state, B * 0.3)
    with pytest.raises(InputError, match="previous step"):
        mpc.MPC(model).set_applied_input(1.0)


@pytest.mark.parametrize(
    "arguments, match",
    [
        ({"prediction_horizon": 0}, "prediction_horizon"),
        ({"prediction_horizon": 4, "control_horizon": 5}, "control_horizon"),
        ({"output_weight": 0.0}, "output_weight"),
        ({"rate_weight": -1.0}, "rate_weight"),
        ({"input_bounds": (1.0, -1.0)}, "input_bounds"),
        ({"output_bounds": (np.nan, 1.0)}, "output_bounds"),
    ],
)
def test_settings_are_checked(arguments, match):
    with pytest.raises(InputError, match=match):
        mpc.MPCSettings(**arguments)


def test_bad_arguments():
    model = mpc.LinearModel(A, B, C)
    with pytest.raises(InputTypeError, match="settings"):
        mpc.MPC(model, settings={"prediction_horizon": 3})
    with pytest.raises(InputTypeError, match="information"):
        mpc.MPC(model, information=np.eye(2))
    with pytest.raises(InputError, match="information constraint needs a parametrised"):
        experiment = oed.Experiment.from_plant(oed.Plant(oed.OE(1, 1, 1), [0.6, -0.9], 1.0), 10)
        mpc.MPC(model, information=mpc.InformationConstraint(np.eye(2), experiment))
    controller = mpc.MPC(model)
    with pytest.raises(InputError, match="y must be finite"):
        controller.step(np.nan)
    with pytest.raises(InputError, match="reference"):
        controller.step(0.0, [np.inf])
    with pytest.raises(DimensionError, match="state must have 2"):
        controller.reset(state=[1.0])
    with pytest.raises(InputError, match="max_iterations"):
        mpc.SolverSettings(max_iterations=-1)
