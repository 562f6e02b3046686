"""Faults in and around the MPC loop: solver set-up errors, forced solver failures,
divergent loops, errors mid-run (the partial log survives) and repeated runs."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import casadi_oed as oed
import mpc
from casadi_oed.errors import InputError, OEDError, UnstableModelError

OE11 = oed.OE(nb=1, nf=1, nk=1)
PLANT = oed.Plant(OE11, [0.6, -0.9], 0.01)
ROOT = Path(__file__).resolve().parents[2]
RATES = (-0.1, 0.1)
BOUNDS = (-0.8, 0.8)


def _linear() -> mpc.LinearModel:
    return mpc.LinearModel(np.array([[0.9]]), np.array([[1.0]]), np.array([[0.6]]))


def _bounded(**solver: object) -> mpc.MPC:
    settings = mpc.MPCSettings(
        prediction_horizon=4,
        input_bounds=BOUNDS,
        rate_bounds=RATES,
        solver=mpc.SolverSettings(**solver),
    )
    return mpc.MPC(_linear(), settings)


def _child(code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter (a crash of IPOPT must not take the tests down)."""
    environment = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env=environment,
        timeout=600,
        check=False,
    )


def test_a_linear_solver_ipopt_lacks_is_refused_before_any_solve():
    # Without the check the first step falls back on Invalid_Option and the second one
    # crashes the interpreter (a segmentation fault inside IPOPT).
    done = _child(
        """
        import numpy as np
        import mpc
        from casadi_oed.errors import InputError
        try:
            solver = mpc.SolverSettings(linear_solver="ma97")
        except InputError as error:
            print("refused:", error)
        else:
            model = mpc.LinearModel(np.array([[0.9]]), np.array([[1.0]]), np.array([[0.6]]))
            controller = mpc.MPC(model, mpc.MPCSettings(prediction_horizon=3, solver=solver))
            controller.step(0.0, 1.0)
            controller.step(0.0, 1.0)
            print("accepted")
        """
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "refused: linear_solver 'ma97'" in done.stdout
    assert "mumps" in done.stdout


def test_an_invalid_option_status_is_a_solver_error_with_the_log():
    # The option is forced past the check: IPOPT answers Invalid_Option, which must stop
    # the run (a SolverError carrying the steps done), never fall back and re-solve.
    done = _child(
        """
        import numpy as np
        import casadi_oed as oed
        import mpc
        from casadi_oed.errors import SolverError
        solver = mpc.SolverSettings(method=mpc.SolverMethod.NLP)  # IPOPT, not the QP path
        object.__setattr__(solver, "linear_solver", "ma27")
        model = mpc.LinearModel(np.array([[0.9]]), np.array([[1.0]]), np.array([[0.6]]))
        controller = mpc.MPC(model, mpc.MPCSettings(prediction_horizon=3, solver=solver))
        plant = oed.Plant(oed.OE(1, 1, 1), [0.6, -0.9], 0.01)
        try:
            mpc.simulate_closed_loop(plant, controller, 5, rng=0)
        except SolverError as error:
            print("status:", error.status, "steps logged:", error.log.n_steps)
        """
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "status: Invalid_Option steps logged: 0" in done.stdout


def _failing_at(controller: mpc.MPC, steps: set[int]) -> None:
    """Make the controller's solver fail at the given step indices."""
    original = controller._plain.solve

    def solve(x0, parameters):
        if controller.steps in steps:
            return x0, "Forced_Failure", False, 0, np.nan
        return original(x0, parameters)

    controller._plain.solve = solve


def _moves(log: mpc.ClosedLoopLog) -> np.ndarray:
    """u_c(t) − u(t−1): the controller's move from the input applied before it."""
    return log.controller_output - np.concatenate([[0.0], log.u[:-1]])


def test_forced_failures_mid_run_keep_every_hard_bound_and_are_recorded():
    controller = _bounded()
    failing = {3, 4, 5, 11, 20}
    _failing_at(controller, failing)
    reference = np.where(np.arange(40) % 16 < 8, 1.0, -1.0)
    log = mpc.simulate_closed_loop(PLANT, controller, 30, reference=reference, rng=2)
    assert log.n_steps == 30
    assert set(np.flatnonzero(~log.success)) == failing
    for t in failing:
        assert log.fallback[t] == "previous plan"
        assert "Forced_Failure" in log.status[t]
    assert np.all(log.u >= BOUNDS[0]) and np.all(log.u <= BOUNDS[1])
    moves = _moves(log)
    assert np.all(moves >= RATES[0] - 1e-7) and np.all(moves <= RATES[1] + 1e-7)
    assert np.max(np.abs(moves)) > 0.09  # the rate bound is active in the run


def test_the_fallback_keeps_the_rate_bound_when_an_excitation_moved_the_input():
    # The classical excitation changes u(t−1) after the MPC planned: the shifted plan's
    # first move is then measured from another input and can break the rate bound.
    controller = _bounded()
    failing = set(range(6, 30, 3))
    _failing_at(controller, failing)
    excitation = 0.3 * np.where(np.arange(30) % 2 == 0, 1.0, -1.0)
    log = mpc.simulate_closed_loop(
        PLANT, controller, 30, reference=0.5, excitation=excitation, rng=3
    )
    moves = _moves(log)
    assert set(np.flatnonzero(~log.success)) == failing
    assert np.all(moves >= RATES[0] - 1e-7) and np.all(moves <= RATES[1] + 1e-7)
    assert np.all(log.controller_output >= BOUNDS[0]) and np.all(log.u <= BOUNDS[1])


@pytest.mark.parametrize(
    ("method", "status"),
    [
        (mpc.SolverMethod.NLP, "Maximum_Iterations_Exceeded"),
        (mpc.SolverMethod.AUTO, "qpoases: Maximum number of working set recalculations"),
    ],
)
def test_an_iteration_limit_fails_steps_without_stopping_the_loop(method, status):
    controller = _bounded(max_iterations=1, method=method)
    log = mpc.simulate_closed_loop(PLANT, controller, 15, reference=1.0, rng=0)
    failed = np.flatnonzero(~log.success)
    assert failed.size > 0
    for t in failed:
        assert log.fallback[t] == "previous plan"
        assert status in log.status[t]
    moves = _moves(log)
    assert np.all(moves >= RATES[0] - 1e-7) and np.all(moves <= RATES[1] + 1e-7)
    assert np.all(np.abs(log.u) <= BOUNDS[1])


def test_an_unstable_predictor_is_refused_and_the_mpc_keeps_its_model():
    armax = oed.ARMAX(na=1, nb=1, nc=1, nk=1)
    with pytest.raises(UnstableModelError, match="C = "):
        mpc.MPC(mpc.PolynomialModel(armax, [-0.9, 0.6, 2.0]))
    controller = mpc.MPC(mpc.PolynomialModel(armax, [-0.9, 0.6, 0.3]))
    controller.step(0.1, 1.0)
    with pytest.raises(UnstableModelError, match="1/C"):
        controller.update_parameters([-0.9, 0.6, 2.0])
    np.testing.assert_array_equal(controller.theta, [-0.9, 0.6, 0.3])
    assert np.isfinite(controller.step(0.1, 1.0))


def test_a_diverging_loop_stops_with_the_steps_before():
    # u = −5 y puts the closed-loop pole of 0.6 z⁻¹/(1 − 0.9 z⁻¹) at −2.1.
    with pytest.raises(mpc.DivergenceError) as caught:
        mpc.simulate_closed_loop(PLANT, mpc.LinearController(5.0), 200, reference=1.0, rng=0)
    error = caught.value
    assert isinstance(error, mpc.ClosedLoopError) and isinstance(error, OEDError)
    assert error.signal in ("y", "u") and abs(error.value) > 1e9
    assert error.log.n_steps == error.step > 10
    assert np.all(np.abs(error.log.y) <= 1e9) and np.all(np.abs(error.log.u) <= 1e9)
    assert "diverged" in str(error)
    # The bound is the user's: without it the loop runs on while the numbers are finite.
    settings = mpc.ClosedLoopSettings(divergence_bound=None)
    log = mpc.simulate_closed_loop(
        PLANT, mpc.LinearController(5.0), 60, reference=1.0, rng=0, settings=settings
    )
    assert np.max(np.abs(log.y)) > 1e15


def test_a_controller_raising_mid_run_leaves_the_partial_log():
    def controller(y, reference):
        if abs(y) > 0.5:
            raise RuntimeError("sensor fault")
        return 0.3

    with pytest.raises(mpc.ClosedLoopError, match="sensor fault") as caught:
        mpc.simulate_closed_loop(PLANT, controller, 40, rng=0)
    log = caught.value.log
    assert 0 < log.n_steps < 40
    assert np.all(log.u == 0.3) and np.all(np.abs(log.y) <= 0.5)
    assert isinstance(caught.value.__cause__, RuntimeError)


def test_a_named_error_mid_run_keeps_its_class_and_gets_the_log():
    def controller(y, reference):
        if abs(y) > 0.5:
            raise InputError("y out of the calibrated range")
        return 0.3

    with pytest.raises(InputError, match="calibrated") as caught:
        mpc.simulate_closed_loop(PLANT, controller, 40, rng=0)
    assert 0 < caught.value.log.n_steps < 40


def test_a_reidentification_with_too_few_samples_leaves_the_partial_log():
    plan = mpc.Reidentification(oed.OE(nb=2, nf=2, nk=1), every=3)
    controller = mpc.MPC(mpc.PolynomialModel(oed.OE(nb=2, nf=2, nk=1), [0.6, 0.1, -0.9, 0.1]))
    with pytest.raises(OEDError) as caught:
        mpc.simulate_closed_loop(PLANT, controller, 12, reference=1.0, rng=0, reidentify=plan)
    log = caught.value.log
    assert log.n_steps == 2  # the re-identification after sample 3 failed at step 2
    assert np.all(np.isfinite(log.u)) and log.u.size == log.y.size == 2


def test_the_same_mpc_run_twice_gives_the_same_run():
    controller = _bounded()
    noise = 0.1 * np.random.default_rng(5).standard_normal(20)
    first = mpc.simulate_closed_loop(PLANT, controller, 20, reference=1.0, noise=noise)
    second = mpc.simulate_closed_loop(PLANT, controller, 20, reference=1.0, noise=noise)
    np.testing.assert_array_equal(first.u, second.u)
    np.testing.assert_array_equal(first.y, second.y)
    # Continuing from the controller's state instead is a choice, and it shows.
    settings = mpc.ClosedLoopSettings(reset_controller=False)
    third = mpc.simulate_closed_loop(
        PLANT, controller, 20, reference=1.0, noise=noise, settings=settings
    )
    assert third.u[0] != first.u[0]


def test_a_stealth_wrapper_run_twice_replays_its_excitation():
    excitation = 0.2 * np.random.default_rng(1).standard_normal(30)
    stealth = mpc.Stealth(_bounded(), ((0.0, 0.6), (1.0, -0.9)), excitation)
    first = mpc.simulate_closed_loop(PLANT, stealth, 30, reference=0.5, rng=4)
    second = mpc.simulate_closed_loop(PLANT, stealth, 30, reference=0.5, rng=4)
    np.testing.assert_array_equal(first.r, second.r)
    np.testing.assert_array_equal(first.u, second.u)
    assert np.any(first.r != 0.0)
