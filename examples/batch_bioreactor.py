"""do-mpc's batch bioreactor example with the process MPC: an economic cost.

Run:  python examples/batch_bioreactor.py [output-folder]

The problem of do-mpc's ``examples/batch_reactor`` (written out in
:mod:`mpc.process_cases`): biomass X_s, substrate S_s, product P_s and volume
V_s, one input (the feed inp ∈ [0, 0.2]); the cost −P_s at every stage and at
the end, a rate weight 1 on the feed, X_s ≤ 3.7 and P_s ≤ 3; Radau collocation
of degree 2 with two elements per step, N = 20, Δt = 1 h, a CVODES plant with
Y_x = 0.5, S_in = 200. Runs the first 40 of do-mpc's 150 steps. Ends with a
self-check: every solve succeeded, the bounds held and product was made.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from casadi_oed.plotting import save_figure
from mpc import ProcessLog, ProcessSimulator, plot_process_loop, run_process_loop
from mpc.process_cases import BIOREACTOR, bioreactor_controller, bioreactor_model

STEPS = 40


def closed_loop() -> ProcessLog:
    """do-mpc's controller template on the CVODES plant, state feedback."""
    controller = bioreactor_controller()
    plant = ProcessSimulator(bioreactor_model(), BIOREACTOR.t_step, p=BIOREACTOR.parameters)
    return run_process_loop(controller, plant, STEPS, x0=BIOREACTOR.x0)


def report(log: ProcessLog) -> float:
    """Print the run's figures; the largest excess over the hard bounds X_s ≤ 3.7, P_s ≤ 3."""
    excess = max(log.bound_excess("x", 0, 3.7), log.bound_excess("x", 2, 3.0))
    print(f"P_s after {log.n_steps} h: {log.x[-1, 2]:.4f} mol/l, V_s {log.x[-1, 3]:.2f} m³")
    print(f"max X_s {log.x[:, 0].max():.3f} (≤ 3.7), max P_s {log.x[:, 2].max():.3f} (≤ 3)")
    print(f"feed: max {log.u.max():.4f} m³/h (≤ 0.2)")
    return excess


def figure(log: ProcessLog, output: Path) -> Path:
    """The states and the feed against time, with their bounds."""
    fig = plot_process_loop(log)
    fig.suptitle("do-mpc's batch bioreactor under ProcessMPC (Radau 2 × 2, N = 20)", fontsize=10)
    fig.tight_layout()
    return Path(save_figure(fig, output / "bioreactor_closed_loop.png"))


def main(output: Path) -> None:
    """Closed loop, report, figure, self-check."""
    output.mkdir(parents=True, exist_ok=True)
    log = closed_loop()
    log.save(output / "bioreactor_log.npz")
    excess = report(log)
    print("figure:", figure(log, output))
    if not log.success.all() or excess > 1e-6 or log.x[-1, 2] <= log.x[0, 2]:
        raise SystemExit(f"self-check FAILED: failures {log.failures}, bound excess {excess:.2e}")
    print("self-check passed: every solve succeeded, the bounds held, product was made")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "example-output"))
