"""do-mpc's CSTR example with the process MPC: two inputs, a soft temperature bound.

Run:  python examples/cstr_dompc.py [output-folder]

The problem of do-mpc's ``examples/CSTR`` (its template model, controller and
simulator, written out in :mod:`mpc.process_cases`): the Van de Vusse reactor
with states C_a, C_b, T_R, T_K and inputs F (feed) and Q_dot (cooling), C_b
steered to 0.6 mol/l under the soft bound T_R ≤ 140 °C (L1 penalty 100), Radau
collocation of degree 2 with one element per step, N = 20, Δt = 0.005 h, the
plant integrated by CVODES from do-mpc's x0 for the 50 steps of its main.py.
Ends with a self-check: every solve succeeded and the soft bound held.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from casadi_oed.plotting import save_figure
from mpc import ProcessLog, ProcessSimulator, plot_process_loop, run_process_loop
from mpc.process_cases import CSTR, cstr_controller, cstr_model

STEPS = 50  # do-mpc's main.py


def closed_loop() -> ProcessLog:
    """do-mpc's controller template on the CVODES plant (α = β = 1), state feedback."""
    controller = cstr_controller()
    plant = ProcessSimulator(cstr_model(), CSTR.t_step, p=CSTR.parameters)
    return run_process_loop(controller, plant, STEPS, x0=CSTR.x0)


def report(log: ProcessLog) -> float:
    """Print the run's figures; the largest T_R excess over 140 °C."""
    excess = log.bound_excess("x", 2, 140.0)
    print(f"C_b after {log.n_steps} steps: {log.x[-1, 1]:.4f} mol/l (target 0.6)")
    print(f"max T_R: {log.x[:, 2].max():.3f} °C, excess over 140: {excess:.2e}")
    print(f"soft-bound penalty paid: max {log.penalty.max():.2e} per step")
    print(
        f"IPOPT iterations: median {int(sorted(log.iterations)[log.n_steps // 2])}, "
        f"solve time median {1e3 * sorted(log.solve_time)[log.n_steps // 2]:.0f} ms"
    )
    return excess


def figure(log: ProcessLog, output: Path) -> Path:
    """The states (bounds dotted, the soft bound dashed) and the inputs against time."""
    fig = plot_process_loop(log, extra_bounds={"T_R": 140.0})
    fig.suptitle("do-mpc's CSTR under ProcessMPC (Radau 2 × 1, N = 20)", fontsize=10)
    fig.tight_layout()
    return Path(save_figure(fig, output / "cstr_closed_loop.png"))


def main(output: Path) -> None:
    """Closed loop, report, figure, self-check."""
    output.mkdir(parents=True, exist_ok=True)
    log = closed_loop()
    log.save(output / "cstr_log.npz")
    excess = report(log)
    print("figure:", figure(log, output))
    if not log.success.all() or excess > 1e-6:
        raise SystemExit(f"self-check FAILED: failures {log.failures}, T_R excess {excess:.2e}")
    print("self-check passed: every solve succeeded and T_R ≤ 140 held")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "example-output"))
