"""ProcessMPC against do-mpc 5.1 run in the same process, on do-mpc's own examples.

Same problem, same transcription (Radau collocation), same plant integration
(CVODES, tolerances 1e-10) and the same IPOPT tolerance on both sides (1e-12: the
CSTR's cost is nearly flat in Q_dot — its rate weight is 1e-3 on Q_dot/2000 — so
at IPOPT's default 1e-8 both tools stop up to 1e-3 kW apart, each within its own
tolerance). Closed-loop states and inputs are compared in do-mpc's scaled units
(x/σ_x, u/σ_u, the variables both NLPs solve for) and absolutely.
"""

from __future__ import annotations

import numpy as np
import pytest

from mpc.process_cases import (
    BIOREACTOR,
    CSTR,
    bioreactor_controller,
    bioreactor_model,
    cstr_controller,
    cstr_model,
)
from mpc.process_settings import ProcessSolverSettings
from mpc.process_simulation import ProcessSimulator, run_process_loop
from tests.mpc import dompc_process

TIGHT = ProcessSolverSettings(tolerance=1e-12)
STEPS = 12


@pytest.mark.slow
def test_cstr_closed_loop_agrees_with_do_mpc() -> None:
    """do-mpc's CSTR: two inputs, soft T_R ≤ 140 (penalty 100), Radau 2 × 1, N = 20."""
    controller = cstr_controller(solver=TIGHT)
    plant = ProcessSimulator(cstr_model(), CSTR.t_step, p=CSTR.parameters)
    ours = run_process_loop(controller, plant, STEPS, x0=CSTR.x0)
    model = dompc_process.cstr_model()
    theirs = dompc_process.closed_loop(
        dompc_process.cstr_mpc(model, {"ipopt.tol": 1e-12}),
        dompc_process.simulator(model, CSTR.t_step, {"alpha": 1.0, "beta": 1.0}),
        CSTR.x0,
        STEPS,
    )
    x_scale, u_scale = np.array([1.0, 1.0, 100.0, 100.0]), np.array([100.0, 2000.0])
    assert ours.success.all()
    assert np.max(np.abs(ours.x - theirs["x"]) / x_scale) < 1e-5
    assert np.max(np.abs(ours.u - theirs["u"]) / u_scale) < 1e-5
    assert np.max(np.abs(ours.x - theirs["x"])) < 1e-5
    # The loop moves: Q_dot leaves 0 and C_b heads for 0.6.
    assert np.ptp(ours.u[:, 1]) > 1.0 and abs(ours.x[-1, 1] - 0.6) < abs(CSTR.x0[1] - 0.6)
    # The soft bound T_R ≤ 140 holds exactly (excess 0, no penalty paid).
    assert ours.bound_excess("x", 2, 140.0) == 0.0
    assert np.max(ours.penalty) < 1e-6


@pytest.mark.slow
def test_bioreactor_closed_loop_agrees_with_do_mpc() -> None:
    """do-mpc's batch bioreactor: Radau 2 × 2, N = 20, economic cost −P_s."""
    steps = 10
    controller = bioreactor_controller(solver=TIGHT)
    plant = ProcessSimulator(bioreactor_model(), BIOREACTOR.t_step, p=BIOREACTOR.parameters)
    ours = run_process_loop(controller, plant, steps, x0=BIOREACTOR.x0)
    model = dompc_process.bioreactor_model()
    theirs = dompc_process.closed_loop(
        dompc_process.bioreactor_mpc(model, {"ipopt.tol": 1e-12}),
        dompc_process.simulator(model, BIOREACTOR.t_step, {"Y_x": 0.5, "S_in": 200.0}),
        BIOREACTOR.x0,
        steps,
    )
    assert ours.success.all()
    assert np.max(np.abs(ours.x - theirs["x"])) < 1e-5
    assert np.max(np.abs(ours.u - theirs["u"])) < 1e-5
    assert np.all(np.diff(ours.u[:5, 0]) > 0)  # the feed ramps up
