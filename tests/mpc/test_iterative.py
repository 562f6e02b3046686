"""The iterative scheme of Bombois (2013), chapter 9 with mpc.MPC in the loop (mpc.iterative)."""

from __future__ import annotations

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import InfeasibleDesignError, InputError, InputTypeError
from casadi_oed.iterative import IterativeSettings, ModellingErrorCost, smallest_gamma
from mpc import MPCRule, MPCSettings, Reidentification, run_iterative_mpc, simulate_closed_loop

#: The first-order plant of case D2 (G = 0.36 z⁻¹/(1 − 0.7 z⁻¹), H = 1/(1 − 0.5 z⁻¹)).
STRUCTURE = oed.BJ(nb=1, nc=0, nd=1, nf=1, nk=1)
THETA0 = np.array([0.36, -0.5, -0.7])
PLANT = oed.Plant(STRUCTURE, THETA0, 0.1)
RULE = MPCRule(MPCSettings(prediction_horizon=10, control_horizon=3, input_weight=0.1), 30)


@pytest.fixture(scope="module")
def start():
    rng = np.random.default_rng(3)
    data = oed.simulate(
        PLANT,
        0.3 * rng.standard_normal(200),
        controller=RULE.controller(STRUCTURE, THETA0),
        rng=rng,
    )
    initial = oed.identify(STRUCTURE, data)
    cost = ModellingErrorCost(STRUCTURE, initial.theta, initial.noise_variance, RULE, n_grid=512)
    return initial, cost, smallest_gamma(initial.information, cost.hessian, 0.95)


def test_the_rule_is_the_mpc_linear_equivalent():
    """Two ways to the same loop: the MPC itself and its impulse-response FIR, same noise
    (agreement to the loop MPC's IPOPT tolerance 10⁻⁸, not to rounding)."""
    e = np.sqrt(0.1) * np.random.default_rng(0).standard_normal(300)
    fir = oed.simulate(PLANT, np.zeros(300), controller=RULE.controller(STRUCTURE, THETA0), noise=e)
    loop = simulate_closed_loop(PLANT, RULE.mpc(STRUCTURE, THETA0), 300, noise=e)
    assert np.abs(fir.y - loop.y).max() < 1e-6 * np.abs(loop.y).max()
    np.testing.assert_allclose(fir.u, loop.u, atol=1e-6 * np.abs(loop.u).max())
    gains = RULE.gains(STRUCTURE, THETA0)
    assert gains.shape == (30,) and abs(gains[-1]) < 1e-8 * abs(gains[0])


def test_scheme_under_mpc_reidentifies_through_the_hook_and_measures_its_costs(start):
    """Every interval re-identified by the hook (one estimate per interval; once: one), the
    loop's θ̂ chain is the hook's, V_i of the FIR on G0 against V̂_i measured with the MPC
    (both positive, same order: one 300-sample interval each), validation per interval."""
    initial, cost, g1 = start
    settings = IterativeSettings(2, 300, 1.2 * g1)
    measure = oed.FourBlock(left=(0.3, 0.3), right=(1.0, 1.0))
    omega = np.linspace(0.01, np.pi, 30)
    common = {"rng": 4, "initial_cost": cost, "measure": measure, "omega": omega}
    every = run_iterative_mpc(PLANT, initial, RULE, settings, **common)
    once = run_iterative_mpc(PLANT, initial, RULE, settings, updates="once", **common)
    assert [e["interval"] for e in every.metadata["reidentifications"]] == [1, 2]
    assert [e["interval"] for e in once.metadata["reidentifications"]] == [1]
    assert len(every.plans) == 2 and len(once.plans) == 1
    np.testing.assert_allclose(
        every.intervals[1].theta, every.metadata["reidentifications"][0]["theta"]
    )
    np.testing.assert_allclose(every.final.theta, every.metadata["reidentifications"][1]["theta"])
    # Same seed, same interval 1 in both runs.
    assert every.intervals[0].measured_cost == pytest.approx(once.intervals[0].measured_cost)
    for record in every.intervals + once.intervals:
        assert record.validation is not None and record.validation["stable"]
        assert record.modelling_error > 0 and record.measured_modelling_error > 0
        assert 0.2 < record.measured_modelling_error / record.modelling_error < 5
    assert every.predicted_cost <= once.predicted_cost * (1 + 1e-6)


def test_errors_name_the_argument(start):
    initial, cost, g1 = start
    with pytest.raises(InfeasibleDesignError, match=r"t_max=.* is infeasible"):
        run_iterative_mpc(
            PLANT, initial, RULE, IterativeSettings(2, 100, 0.5 * g1), rng=0, initial_cost=cost
        )
    with pytest.raises(InputError, match="length must be an integer >= 2"):
        MPCRule(MPCSettings(), 1)
    with pytest.raises(InputTypeError, match="rule must be an MPCRule"):
        run_iterative_mpc(PLANT, initial, object(), IterativeSettings(2, 100, g1), rng=0)
    with pytest.raises(InputError, match="rng is required"):
        run_iterative_mpc(PLANT, initial, RULE, IterativeSettings(2, 100, g1))


def test_an_unexcited_interval_is_its_own_loop_without_r(start):
    """Why run_iterative_mpc measures V̂_i on the interval itself when r = 0: the hook's
    MPC, updated to θ̂_2 and reset, runs exactly (bit for bit) as a fresh MPC on θ̂_2 with
    the same noise, and the hook changes nothing before the interval's last sample."""
    initial, _, _ = start
    hook = Reidentification(STRUCTURE, every=300, prior=initial, noise_variance=0.1)
    controller = RULE.mpc(STRUCTURE, initial.theta)
    first = simulate_closed_loop(PLANT, controller, 300, rng=5, reidentify=hook)
    alone = simulate_closed_loop(PLANT, RULE.mpc(STRUCTURE, initial.theta), 300, noise=first.noise)
    assert np.array_equal(first.y, alone.y) and np.array_equal(first.u, alone.u)
    theta_2 = np.asarray(first.metadata["reidentifications"][0]["theta"])
    assert not np.array_equal(theta_2, initial.theta)
    controller.reset()
    second = simulate_closed_loop(PLANT, controller, 300, rng=6)
    fresh = simulate_closed_loop(PLANT, RULE.mpc(STRUCTURE, theta_2), 300, noise=second.noise)
    assert np.array_equal(second.y, fresh.y) and np.array_equal(second.u, fresh.u)
