"""ODEModel: simulation and sensitivities against closed forms and central differences."""

import casadi as ca
import numpy as np
import pytest

from casadi_oed.errors import DimensionError, InputError
from casadi_oed.models import model_from_dict
from casadi_oed.nonlinear import (
    IntegrationError,
    IntegratorSettings,
    ODEModel,
    PiecewiseConstant,
    PiecewiseLinear,
)

from ._textbook import TIGHT, decay, first_order, first_order_response

EDGES = np.array([0.0, 2.0, 3.5, 6.0, 8.0, 10.0])
VALUES = np.array([1.0, -1.0, 2.0, 0.5, -0.5])
TIMES = np.array([0.5, 1.0, 2.0, 3.0, 4.5, 6.0, 7.25, 9.0, 10.0])


def test_piecewise_constant_response_and_sensitivities_match_closed_form():
    model = first_order(settings=TIGHT)
    trajectory = model.simulate(PiecewiseConstant(EDGES, VALUES), TIMES, sensitivities=True)
    outputs, sensitivities = first_order_response(0.5, 2.0, EDGES, VALUES, TIMES)
    np.testing.assert_allclose(trajectory.outputs[:, 0], outputs, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(
        trajectory.sensitivities[:, 0, :], sensitivities, rtol=1e-8, atol=1e-10
    )


def test_log_parameters_scale_sensitivities_by_the_parameter():
    model = first_order(log=True, settings=TIGHT)
    assert model.parameter_names == ["log a", "log b"]
    np.testing.assert_allclose(model.nominal_theta, np.log([0.5, 2.0]))
    trajectory = model.simulate(PiecewiseConstant(EDGES, VALUES), TIMES, sensitivities=True)
    _, sensitivities = first_order_response(0.5, 2.0, EDGES, VALUES, TIMES)
    np.testing.assert_allclose(
        trajectory.sensitivities[:, 0, :], sensitivities * [0.5, 2.0], rtol=1e-8, atol=1e-10
    )


def test_piecewise_linear_response_matches_closed_form():
    knots = np.array([0.0, 3.0, 5.0, 10.0])
    levels = np.array([0.0, 1.5, -1.0, 0.5])
    model = first_order(settings=TIGHT)
    times = np.linspace(0.5, 10.0, 20)
    trajectory = model.simulate(PiecewiseLinear(knots, levels), times)
    a, b = 0.5, 2.0
    expected = []
    for t in times:
        x = 0.0
        for k in range(3):
            if t <= knots[k]:
                break
            slope = (levels[k + 1] - levels[k]) / (knots[k + 1] - knots[k])
            tau = min(t, knots[k + 1]) - knots[k]
            beta = b * slope / a
            alpha = (b * levels[k] - beta) / a
            x = alpha + beta * tau + (x - alpha) * np.exp(-a * tau)
        expected.append(x)
    np.testing.assert_allclose(trajectory.outputs[:, 0], expected, rtol=1e-9, atol=1e-11)


def test_initial_state_depending_on_theta_gives_its_sensitivity():
    model = decay(settings=TIGHT)
    times = np.linspace(0.0, 10.0, 11)
    trajectory = model.simulate(PiecewiseConstant([0.0, 10.0], [0.0]), times, sensitivities=True)
    expected = np.column_stack([np.exp(-0.3 * times), -2.0 * times * np.exp(-0.3 * times)])
    np.testing.assert_allclose(trajectory.outputs[:, 0], 2.0 * np.exp(-0.3 * times), rtol=1e-10)
    np.testing.assert_allclose(trajectory.sensitivities[:, 0, :], expected, rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("kind", [PiecewiseConstant, PiecewiseLinear])
def test_sensitivities_match_central_differences(kind):
    model = first_order(log=True, settings=TIGHT)
    knots = EDGES if kind is PiecewiseConstant else np.linspace(0.0, 10.0, 6)
    profile = kind(knots, VALUES if kind is PiecewiseConstant else [0.0, 1.0, -1.0, 2.0, 0.5, 0.0])
    theta = model.nominal_theta
    exact = model.simulate(profile, TIMES, theta, sensitivities=True).sensitivities[:, 0, :]
    step = 1e-4
    for j in range(2):
        shift = np.zeros(2)
        shift[j] = step
        plus = model.simulate(profile, TIMES, theta + shift).outputs[:, 0]
        minus = model.simulate(profile, TIMES, theta - shift).outputs[:, 0]
        central = (plus - minus) / (2 * step)
        error = np.max(np.abs(exact[:, j] - central)) / np.max(np.abs(central))
        assert error < 1e-6


def test_fixed_parameters_leave_theta_and_keep_their_value():
    model = first_order().with_fixed(["a"], {"a": 0.25})
    assert model.parameter_names == ["b"]
    outputs, _ = first_order_response(0.25, 3.0, EDGES, VALUES, TIMES)
    trajectory = model.simulate(PiecewiseConstant(EDGES, VALUES), TIMES, theta=[3.0])
    np.testing.assert_allclose(trajectory.outputs[:, 0], outputs, rtol=1e-7, atol=1e-9)
    assert model.physical([3.0]) == {"a": 0.25, "b": 3.0}


def test_description_round_trips_through_json_functions():
    model = first_order(log=True, input_bounds=(-1.0, 2.0))
    loaded = model_from_dict(model.to_dict())
    assert isinstance(loaded, ODEModel)
    assert loaded.parameter_names == model.parameter_names
    profile = PiecewiseConstant(EDGES, VALUES)
    np.testing.assert_array_equal(
        loaded.simulate(profile, TIMES).outputs, model.simulate(profile, TIMES).outputs
    )
    with pytest.raises(InputError, match="outside the input bounds"):
        loaded.simulate(PiecewiseConstant(EDGES, 3 * VALUES), TIMES)


def test_profile_outside_input_bounds_is_refused_with_time_and_value():
    model = first_order(input_bounds=(-1.0, 1.5))
    with pytest.raises(InputError, match=r"input u = 2 at t = 3\.5 lies outside .*\[-1, 1\.5\]"):
        model.simulate(PiecewiseConstant(EDGES, VALUES), TIMES)


def test_failed_integration_names_time_span_and_parameters():
    # dx/dt = p x² from x(0) = 1 escapes to infinity at t = 1/p = 1.
    model = ODEModel(
        lambda x, u, p: p[0] * x[0] ** 2 + 0 * u[0],
        lambda x, u, p: x[0],
        [1.0],
        states=["x"],
        inputs=["u"],
        parameters=["p"],
        outputs=["y"],
        nominal=[1.0],
        settings=IntegratorSettings(max_steps=2000),
    )
    profile = PiecewiseConstant([0.0, 0.5, 1.5, 2.0], [0.0, 0.0, 0.0])
    with pytest.raises(IntegrationError, match=r"on t in \[0\.5, 1\.5\] at parameters p=1") as info:
        model.simulate(profile, [0.25, 2.0])
    assert info.value.time_span == (0.5, 1.5)
    assert info.value.status == "integration_failed"


def test_bad_arguments_are_named():
    model = first_order()
    profile = PiecewiseConstant(EDGES, VALUES)
    with pytest.raises(InputError, match="sampling_times must lie in the profile's span"):
        model.simulate(profile, [1.0, 11.0])
    with pytest.raises(DimensionError, match="theta must have 2 entries"):
        model.simulate(profile, TIMES, theta=[1.0])
    with pytest.raises(InputError, match="a is estimated as a logarithm but its nominal value -1"):
        first_order(log=True).with_nominal({"a": -1.0})
    with pytest.raises(InputError, match="strictly increasing"):
        PiecewiseConstant([0.0, 1.0, 1.0], [1.0, 2.0])
    with pytest.raises(DimensionError, match="values must have 2 rows"):
        PiecewiseLinear([0.0, 1.0], [1.0, 2.0, 3.0])


def test_profiles_evaluate_and_give_end_values_linear_in_the_values():
    constant = PiecewiseConstant([0.0, 1.0, 3.0], [2.0, -1.0])
    linear = PiecewiseLinear([0.0, 1.0, 3.0], [0.0, 2.0, -2.0])
    np.testing.assert_allclose(constant([0.0, 0.5, 1.0, 2.9, 3.0])[:, 0], [2, 2, -1, -1, -1])
    np.testing.assert_allclose(linear([0.0, 0.5, 1.0, 2.0, 3.0])[:, 0], [0, 1, 2, 0, -2])
    grid = np.array([0.0, 0.5, 1.0, 2.0, 3.0])
    start, end = linear.end_weights(grid)
    np.testing.assert_allclose(start @ linear.values[:, 0], [0.0, 1.0, 2.0, 0.0])
    np.testing.assert_allclose(end @ linear.values[:, 0], [1.0, 2.0, 0.0, -2.0])
    np.testing.assert_allclose(linear.rates()[:, 0], [2.0, -2.0])


def test_derivatives_with_respect_to_a_linear_profile_match_central_differences():
    # Guards the restart path: CasADi's own derivatives of an integrator with
    # piecewise controls are wrong (and crash on re-evaluation).
    model = first_order(settings=TIGHT)
    profile = PiecewiseLinear(np.linspace(0.0, 10.0, 6), [0.0, 1.0, -1.0, 2.0, 0.5, 0.0])
    values = ca.MX.sym("values", 6, 1)
    outputs, _ = model.symbolic_samples(profile, TIMES, model.nominal_theta, values)
    total = ca.sum2(outputs)
    function = ca.Function("total", [values], [total, ca.gradient(total, values)])
    base = profile.values[:, 0]
    gradient = np.asarray(function(base)[1]).ravel()
    for _ in range(2):  # evaluated twice: the crash happened on the second call
        gradient_again = np.asarray(function(base + 0.1)[1]).ravel()
    step = 1e-5
    central = [
        (float(function(base + step * e)[0]) - float(function(base - step * e)[0])) / (2 * step)
        for e in np.eye(6)
    ]
    np.testing.assert_allclose(gradient, central, rtol=1e-6, atol=1e-9)
    # y is linear in u for this model: the gradient does not depend on the profile.
    np.testing.assert_allclose(gradient_again, gradient, rtol=1e-7)
