"""The information constraint with linearised planned sensitivities (Sensitivities.LINEARISED)."""

import casadi as ca
import numpy as np
import pytest

import casadi_oed as oed
import mpc
from mpc.linearisation import PlannedSensitivities

STRUCTURE = oed.OE(1, 1, 1)
THETA0 = np.array([0.6, -0.9])


def small_problem(window=60, **options):
    """OE(1, 1, 1) at θ0, |u| ≤ 1, R reachable in ``window`` samples (Cholesky form)."""
    requirement = 0.5 * window * np.array([[2.0, -4.0], [-4.0, 20.0]])
    settings = mpc.InformationSettings(formulation=mpc.PSDFormulation.CHOLESKY, **options)
    experiment = oed.Experiment.from_plant(oed.Plant(STRUCTURE, THETA0, 1.0), window)
    constraint = mpc.InformationConstraint(requirement, experiment, settings=settings)
    mpc_settings = mpc.MPCSettings(prediction_horizon=5, input_bounds=(-1.0, 1.0))
    return mpc.MPC(mpc.PolynomialModel(STRUCTURE, THETA0), mpc_settings, constraint)


@pytest.mark.slow
def test_linearised_sensitivities_change_nothing_when_psi_is_affine_in_u():
    # The OE predictor's ψ is linear in the inputs: its linearisation is exact, so
    # both NLPs are the same problem and IPOPT takes the same path.
    logs = []
    for sensitivities in (mpc.Sensitivities.EXACT, mpc.Sensitivities.LINEARISED):
        controller = small_problem(sensitivities=sensitivities)
        plant = oed.Plant(STRUCTURE, THETA0, 1.0)
        logs.append(mpc.simulate_closed_loop(plant, controller, 30, rng=5))
    exact, linearised = logs
    assert np.any(np.abs(exact.u) > 0.5)  # the constraint excites
    np.testing.assert_allclose(linearised.u, exact.u, atol=1e-6)
    np.testing.assert_allclose(linearised.information[-1], exact.information[-1], rtol=1e-6)


def test_the_linearisation_is_exact_at_its_point_with_a_second_order_error():
    inputs, base = ca.SX.sym("u", 3), ca.SX.sym("p", 2)
    # A ψ nonlinear in u, with a known Jacobian.
    psi = [
        ca.vertcat(ca.sin(base[0] * inputs[0]), inputs[0] * inputs[1] * base[1]),
        ca.vertcat(ca.exp(0.3 * inputs[2]), inputs[1] ** 2),
    ]
    planned = PlannedSensitivities(inputs, base, psi)
    exact = ca.Function("exact", [inputs, base], [ca.vertcat(*psi)])
    linear = ca.Function(
        "linear", [inputs, ca.vertcat(base, planned.symbols)], [ca.vertcat(*planned.psi)]
    )
    u0, p = np.array([0.4, -0.7, 1.1]), np.array([1.3, 0.8])
    parameters = planned.with_slope(planned.at(u0, p))
    np.testing.assert_allclose(linear(u0, parameters), exact(u0, p), rtol=1e-14)
    direction = np.array([1.0, -2.0, 0.5])
    errors = [
        float(
            np.abs(
                (linear(u0 + h * direction, parameters) - exact(u0 + h * direction, p)).full()
            ).max()
        )
        for h in (1e-2, 5e-3)
    ]
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.05)  # O(h²): the slope is exact
