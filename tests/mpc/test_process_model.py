"""ProcessModel: dimensions, names, Functions, and do-mpc's CSTR and bioreactor equations."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from casadi_oed.errors import DimensionError, InputError
from mpc.process_cases import BIOREACTOR, CSTR, bioreactor_model, cstr_model
from mpc.process_model import ProcessModel


def test_cstr_rhs_matches_hand_computed_arrhenius_terms() -> None:
    """The C_b equation at one point, from the template's numbers by hand."""
    model = cstr_model()
    x, u, p = CSTR.x0, np.array([10.0, -1000.0]), np.array([1.05, 1.1])
    kelvin = x[2] + 273.15
    k_1 = 1.1 * 1.287e12 * np.exp(-9758.3 / kelvin)
    k_2 = 1.287e12 * np.exp(-9758.3 / kelvin)
    expected = -10.0 * x[1] + k_1 * x[0] - k_2 * x[1]
    rhs = np.asarray(model.functions["rhs"](x, [], u, p)).ravel()
    assert rhs[1] == pytest.approx(expected, rel=1e-12)
    assert rhs[3] == pytest.approx((-1000.0 + 4032.0 * 0.215 * (x[2] - x[3])) / 10.0, rel=1e-12)


def test_bioreactor_volume_grows_with_the_feed() -> None:
    model = bioreactor_model()
    rhs = np.asarray(model.functions["rhs"](BIOREACTOR.x0, [], [0.1], [0.5, 200.0])).ravel()
    assert rhs[3] == 0.1
    assert model.state_names == ("X_s", "S_s", "P_s", "V_s")


def test_rhs_of_wrong_length_names_both_shapes() -> None:
    x, u = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
    with pytest.raises(DimensionError, match=r"rhs has shape \(2, 1\) but x has shape \(3, 1\)"):
        ProcessModel(x, u, x[:2] + u)


def test_state_space_model_steps_like_its_matrices() -> None:
    a, b = np.array([[0.9, 0.1], [0.0, 0.8]]), np.array([[1.0, 0.0], [0.5, 1.0]])
    model = ProcessModel.from_state_space(a, b, time="discrete")
    step = model.step_function(1.0)
    x, u = np.array([1.0, -2.0]), np.array([0.3, 0.7])
    np.testing.assert_allclose(np.asarray(step(x, u, [])).ravel(), a @ x + b @ u, atol=1e-15)
    with pytest.raises(DimensionError, match="x0 has shape"):
        model.check([1.0, 2.0, 3.0], "x", "x0")


def test_continuous_step_agrees_with_a_fine_rk4() -> None:
    """The CVODES step of the CSTR against 2000 RK4 substeps (one CasADi mapaccum)."""
    model = cstr_model()
    f = model.functions["rhs"]
    u, p = np.array([10.0, -1000.0]), np.array([1.0, 1.0])
    x = ca.SX.sym("x", 4)
    h = 0.005 / 2000
    k1 = f(x, [], u, p)
    k2 = f(x + h / 2 * k1, [], u, p)
    k3 = f(x + h / 2 * k2, [], u, p)
    k4 = f(x + h * k3, [], u, p)
    rk4 = ca.Function("rk4", [x], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    reference = np.asarray(rk4.mapaccum(2000)(CSTR.x0))[:, -1]
    stepped = np.asarray(model.step_function(0.005)(CSTR.x0, u, p)).ravel()
    np.testing.assert_allclose(stepped, reference, rtol=1e-8)


def test_unknown_names_key_is_named() -> None:
    x, u = ca.SX.sym("x", 1), ca.SX.sym("u", 1)
    with pytest.raises(InputError, match="did you mean 'x'"):
        ProcessModel(x, u, -x + u, names={"xx": ("a",)})


def test_from_ode_steps_like_the_closed_form_solution() -> None:
    """dx/dt = −a x + b u (a = 0.5, b = 2): x(T) = x0 e^{−aT} + (b u / a)(1 − e^{−aT})."""
    from casadi_oed.nonlinear import ODEModel

    ode = ODEModel(
        lambda x, u, p: -p[0] * x[0] + p[1] * u[0],
        lambda x, u, p: 3.0 * x[0],
        [0.0],
        states=["x"],
        inputs=["u"],
        parameters=["a", "b"],
        outputs=["y"],
        nominal={"a": 0.5, "b": 2.0},
    )
    model = ProcessModel.from_ode(ode)
    assert model.names["p"] == ("a", "b") and model.output_names == ("y",)
    np.testing.assert_array_equal(model.nominal, [0.5, 2.0])
    stepped = float(model.step_function(0.7)([1.5], [0.4], model.nominal))
    decay = np.exp(-0.5 * 0.7)
    assert stepped == pytest.approx(1.5 * decay + 2.0 * 0.4 / 0.5 * (1 - decay), rel=1e-9)
    assert float(model.functions["output"]([2.0], [], [0.4], model.nominal)) == 6.0
