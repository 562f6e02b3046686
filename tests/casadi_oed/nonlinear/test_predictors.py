"""mpc.models: predictor form against casadi_oed's ε/ψ, simulation, sensitivities."""

import casadi as ca
import control
import numpy as np
import pytest
from scipy.signal import lfilter

import casadi_oed as oed
import mpc
from casadi_oed.errors import DimensionError, InputError, InputTypeError

CASES = [
    (oed.OE(1, 1, 1), [0.6, -0.9]),
    (oed.ARX(4, 2, 3), [-1.99185, 2.20265, -1.84083, 0.89413, 0.10276, 0.18123]),
    (oed.BJ(2, 1, 1, 2, 1), [1.0, 0.5, 0.3, -0.5, -1.5, 0.7]),
    (oed.ARMAX(2, 2, 1, 2), [-1.5, 0.7, 1.0, 0.5, 0.3]),
    (oed.FIR(3, 2), [1.0, -0.5, 0.25]),
]


def replay(model, y, u, theta):
    """ψ(t) and ŷ(t) from the sensitivity function along a record."""
    z, S = model.initial_state(), np.zeros(model.n_state * model.n_params)
    psi, prediction = [], []
    for t in range(y.size):
        z, S, y_hat, p = (
            np.asarray(v).ravel() for v in model.sensitivity_function(z, S, y[t], u[t], theta)
        )
        psi.append(p)
        prediction.append(float(y_hat[0]))
    return np.array(psi), np.array(prediction)


@pytest.mark.parametrize("structure, theta", CASES, ids=lambda c: repr(c))
def test_predictor_and_psi_match_prediction_error_and_gradient(structure, theta):
    plant = oed.Plant(structure, theta, 0.1)
    data = oed.simulate(plant, np.random.default_rng(0).standard_normal(300), rng=1)
    model = mpc.PolynomialModel(structure, theta)
    psi, prediction = replay(model, data.y, data.u, np.asarray(theta))
    eps, reference_psi = structure.prediction_error_and_gradient(theta, data.u, data.y)
    np.testing.assert_allclose(data.y - prediction, eps, atol=1e-12)
    np.testing.assert_allclose(psi, reference_psi, atol=1e-11)
    # As a true system: y = ŷ + e reproduces casadi_oed.simulate exactly.
    y, _ = model.simulate(data.u, data.noise)
    np.testing.assert_allclose(y, data.y, atol=1e-11)


def test_linear_model_is_the_kalman_predictor_of_its_innovations_form():
    A = np.array([[0.9, 0.2], [0.0, 0.5]])
    B, C, K = np.array([1.0, 0.5]), np.array([1.0, -1.0]), np.array([0.3, 0.1])
    model = mpc.LinearModel(A, B, C, K)
    rng = np.random.default_rng(2)
    u, e = rng.standard_normal(200), rng.standard_normal(200)
    y, y_hat = model.simulate(u, e)
    x, expected = np.zeros(2), np.empty(200)
    for t in range(200):
        expected[t] = C @ x + e[t]
        x = A @ x + B * u[t] + K * e[t]
    np.testing.assert_allclose(y, expected, atol=1e-12)
    np.testing.assert_allclose(y - y_hat, e, atol=1e-12)
    assert model.uses_measurement and not mpc.LinearModel(A, B, C).uses_measurement


def test_control_objects_as_models():
    system = control.ss([[0.9, 0.2], [0.0, 0.5]], [[1.0], [0.5]], [[1.0, -1.0]], [[0.0]], True)
    model = mpc.LinearModel.from_state_space(system)
    u = np.random.default_rng(5).standard_normal(50)
    expected = control.forced_response(system, U=u).outputs
    np.testing.assert_allclose(model.simulate(u)[0], expected, atol=1e-12)
    from_tf = oed.nonlinear.as_model(control.ss2tf(system))
    np.testing.assert_allclose(from_tf.simulate(u)[0], expected, atol=1e-10)
    controller = mpc.MPC(control.ss2tf(system), mpc.MPCSettings(prediction_horizon=5))
    assert np.isfinite(controller.step(0.0, 1.0))
    with pytest.raises(InputError, match="strictly proper"):
        mpc.LinearModel.from_state_space(control.ss([[0.5]], [[1.0]], [[1.0]], [[1.0]], True))
    with pytest.raises(InputTypeError, match="StateSpace"):
        mpc.LinearModel.from_state_space(control.ss2tf(system))


def test_transfer_function_model_with_noise_model():
    plant = control.tf([0, 0.5, 0.2], [1, -1.2, 0.5], True)  # z⁻¹ (0.5 + 0.2 z⁻¹)/A
    noise = control.tf([1, 0.4], [1, -0.8], True)
    model = mpc.PolynomialModel.from_transfer_function(plant, noise)
    assert isinstance(model.structure, oed.BJ)
    rng = np.random.default_rng(3)
    u, e = rng.standard_normal(300), rng.standard_normal(300)
    y, _ = model.simulate(u, e)
    expected = lfilter([0, 0.5, 0.2], [1, -1.2, 0.5], u) + lfilter([1, 0.4], [1, -0.8], e)
    np.testing.assert_allclose(y, expected, atol=1e-10)
    with pytest.raises(InputError, match="strictly proper"):
        mpc.PolynomialModel.from_transfer_function(([1.0, 0.5], [1.0, -0.5]))
    with pytest.raises(InputError, match="monic"):
        mpc.PolynomialModel.from_transfer_function(plant, ([2.0, 0.4], [1.0, -0.8]))


def test_nonlinear_model_sensitivity_matches_finite_differences():
    x, u, theta = ca.SX.sym("x", 2), ca.SX.sym("u"), ca.SX.sym("theta", 2)
    update = ca.Function(
        "f",
        [x, u, theta],
        [ca.vertcat(theta[0] * x[0] + ca.tanh(u), x[0] ** 2 * theta[1] + 0.5 * x[1])],
    )
    output = ca.Function("g", [x, theta], [x[1] + theta[1] * x[0]])
    model = mpc.NonlinearModel(update, output, 2, theta=[0.7, 0.3])
    u_record = np.sin(0.3 * np.arange(40))
    psi, _ = replay(model, np.zeros(40), u_record, model.theta)
    for i in range(2):
        step = np.zeros(2)
        step[i] = 1e-6
        high, _ = model.simulate(u_record, theta=model.theta + step)
        low, _ = model.simulate(u_record, theta=model.theta - step)
        np.testing.assert_allclose(psi[:, i], (high - low) / 2e-6, atol=1e-7)


def test_model_arguments_are_checked():
    with pytest.raises(InputError, match="nk >= 1"):
        mpc.PolynomialModel(oed.OE(1, 1, 0), [1.0, 0.5])
    with pytest.raises(InputTypeError, match="PolynomialStructure"):
        mpc.PolynomialModel("OE", [1.0])
    with pytest.raises(DimensionError, match="B must have 2"):
        mpc.LinearModel(np.eye(2), [1.0], [1.0, 0.0])
    with pytest.raises(InputError, match="n_state"):
        mpc.NonlinearModel(lambda x, u, t: x, lambda x, t: x, 0)
    model = mpc.PolynomialModel(oed.OE(1, 1, 1), [0.6, -0.9])
    with pytest.raises(DimensionError, match="theta must have 2"):
        model.check_theta([1.0])
    with pytest.raises(InputError, match="no parameters"):
        _ = mpc.LinearModel(np.eye(1), [1.0], [1.0]).sensitivity_function
    with pytest.raises(InputTypeError, match="model must be"):
        oed.nonlinear.as_model("a model")


def _nonlinear_model():
    x, u, theta = ca.SX.sym("x", 2), ca.SX.sym("u"), ca.SX.sym("theta", 2)
    update = ca.Function("f", [x, u, theta], [ca.vertcat(theta[0] * x[0] + ca.tanh(u), x[1])])
    output = ca.Function("g", [x, theta], [x[1] + theta[1] * x[0] ** 2])
    return mpc.NonlinearModel(update, output, 2, theta=[0.7, 0.3])


@pytest.mark.parametrize("structure, theta", CASES, ids=lambda c: repr(c))
def test_numeric_predictor_steps_as_the_casadi_step_function(structure, theta):
    """The matrices read off the Jacobian reproduce the CasADi step at random (z, y, u)."""
    model = mpc.PolynomialModel(structure, theta)
    predictor = model.numeric_predictor()
    assert predictor.affine
    rng = np.random.default_rng(3)
    for _ in range(20):
        z, (y, u) = rng.standard_normal(model.n_state), rng.standard_normal(2)
        z_next, y_hat = (np.asarray(v).ravel() for v in model.step_function(z, y, u, theta))
        np.testing.assert_allclose(predictor.update(z, y, u), z_next, rtol=1e-13, atol=1e-13)
        assert predictor.output(z) == pytest.approx(float(y_hat[0]), rel=1e-13, abs=1e-13)


def test_numeric_predictor_of_a_nonlinear_model_calls_casadi_and_follows_theta():
    model = _nonlinear_model()
    predictor = model.numeric_predictor()
    assert not predictor.affine  # x0² in the output, tanh(u) in the update
    z, theta = np.array([0.4, -0.2]), model.theta
    z_next, y_hat = (np.asarray(v).ravel() for v in model.step_function(z, 0.0, 0.5, theta))
    np.testing.assert_array_equal(predictor.update(z, 0.0, 0.5), z_next)
    assert predictor.output(z) == float(y_hat[0])
    assert model.numeric_predictor() is predictor  # built once per θ
    other = model.numeric_predictor(theta + 0.1)
    assert other is not predictor and np.array_equal(other.theta, theta + 0.1)
    with pytest.raises(DimensionError, match="must have 2 entries"):
        model.numeric_predictor([1.0, 2.0, 3.0])


def test_linear_model_predictor_is_its_state_space_matrices():
    a = np.array([[0.5, 0.1], [0.0, 0.3]])
    model = mpc.LinearModel(a, [1.0, 0.5], [1.0, -1.0], K=[0.2, 0.1])
    predictor = model.numeric_predictor()
    z, y, u = np.array([0.3, -0.7]), 0.9, -0.4
    innovation = y - model.C @ z
    expected = a @ z + model.B * u + model.K * innovation  # x̂(t+1) = A x̂ + B u + K (y − C x̂)
    np.testing.assert_allclose(predictor.update(z, y, u), expected, rtol=1e-14)
    assert predictor.output(z) == pytest.approx(model.C @ z, rel=1e-14)
