"""The CSTR's process MPC producing informative data: the information constraint and stealth.

Run:  python examples/cstr_information.py [output-folder]

do-mpc's CSTR (:func:`mpc.process_cases.cstr_controller`: C_b steered to 0.6 mol/l,
T_R ≤ 140 °C soft) must also deliver data from which its kinetic parameters
θ = (α, β) are identified to ±1 % with 95 % confidence after 40 samples: all four
states measured with the noise :data:`mpc.process_cases.CSTR_NOISE`, the
requirement P_θ⁻¹ ⪰ R of Bombois (2013) (7.7) with R = χ²₀.₉₅(2)/δ² · I
(:func:`mpc.process_information.accuracy_requirement`). Three closed loops on the
same noise (states fed back as measured):

* the plain MPC — its data give β to about ±1.6 % only;
* the informed MPC (:func:`mpc.process_cases.cstr_information`): the Fisher
  information of the planned outputs, with the exact sensitivities of the
  collocation, is constrained in the NLP so that the window ends with P⁻¹ ⪰ R;
* the plain MPC with stealth excitation (:class:`mpc.ProcessStealth`): a ±PRBS on
  each input channel, which the controller does not see (it gets the state with the
  excitation's modelled effect removed), clipped per channel to the input bounds.
  It adds information (and, in open loop, pushes T_R a little past its soft bound),
  but a PRBS of this size does not reach R: β is learned where the informed MPC
  puts its excitation, not from any excitation.

The margin λ_min(T (P⁻¹ − R) Tᵀ) (≥ 0: (7.7) met) of every loop is recomputed at the
end independently (finite differences of CVODES simulations of the applied inputs).
Ends with a self-check: the informed loop meets (7.7) by that computation, the plain
one does not, and in both T_R stayed within 0.05 °C of its soft bound.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np

from casadi_oed.plotting import save_figure
from casadi_oed.uncertainty import information_margin
from mpc import (
    ProcessLog,
    ProcessSimulator,
    ProcessStealth,
    margin_history,
    plot_information_loops,
    run_process_loop,
    simulated_information,
)
from mpc.process_cases import CSTR, CSTR_NOISE, cstr_controller, cstr_information, cstr_model

WINDOW = 40
STEPS = 45


def loops(information) -> dict[str, ProcessLog]:
    """Plain, informed and stealth-excited closed loops on the same measurement noise."""
    rng = np.random.default_rng(7)
    # A ±PRBS per channel held 2 samples: ±5 1/h on F, ±500 kW on Q_dot.
    prbs = np.repeat(rng.choice([-1.0, 1.0], size=(STEPS // 2 + 1, 2)), 2, axis=0)[:STEPS]
    excitation = prbs * np.array([5.0, 500.0])
    controllers = {
        "plain": cstr_controller(),
        "informed": cstr_controller(information=information),
        "stealth": ProcessStealth(cstr_controller(), excitation[:WINDOW], x0=CSTR.x0),
    }
    logs = {}
    for label, controller in controllers.items():
        plant = ProcessSimulator(
            cstr_model(), CSTR.t_step, p=CSTR.parameters, noise=CSTR_NOISE, seed=11
        )
        logs[label] = run_process_loop(
            controller, plant, STEPS, x0=CSTR.x0, estimator=lambda y, u: y
        )
    return logs


def main(output: Path) -> None:
    """Loops, margins (tracked and independent), figure, self-check."""
    output.mkdir(parents=True, exist_ok=True)
    information = cstr_information(WINDOW)
    logs = loops(information)
    model, margins, final = cstr_model(), {}, {}
    for label, log in logs.items():
        inputs = np.vstack([np.zeros(2), log.u])
        margins[label] = margin_history(
            model, information, CSTR.t_step, x_initial=CSTR.x0, inputs=inputs
        )
        matrix = simulated_information(
            model, information, CSTR.t_step, x_initial=CSTR.x0, inputs=inputs
        )
        final[label] = float(information_margin(matrix, information.requirement))
        half_widths = np.sqrt(5.991 * np.diag(np.linalg.inv(matrix)))
        print(
            f"{label:8s}: λ_min(T (P⁻¹ − R) Tᵀ) after {WINDOW} samples {final[label]:+.4f} "
            f"(independent), α ± {half_widths[0]:.2%}, β ± {half_widths[1]:.2%}; "
            f"tracking cost Σ(C_b − 0.6)² {np.sum((log.x[:, 1] - 0.6) ** 2):.3f}, "
            f"max T_R {log.x[:, 2].max():.2f} °C, "
            f"median CPU per solve {1e3 * np.median(log.cpu_time):.0f} ms"
        )
    informed = logs["informed"]
    own = informed.information_margin[WINDOW - 1]
    print(f"informed MPC's own margin at the window's end: {own:+.4f}")
    figure = plot_information_loops(logs, margins, states=("C_b", "T_R"))
    figure.suptitle(
        "CSTR: information constraint (7.7) on (α, β) and stealth excitation", fontsize=10
    )
    figure.tight_layout(rect=(0.0, 0.0, 1.0, 0.97))
    print("figure:", save_figure(figure, output / "cstr_information.png"))
    # The stealth loop's excitation reaches the plant in open loop: T_R may pass 140 °C.
    excess = max(logs[label].bound_excess("x", 2, 140.0) for label in ("plain", "informed"))
    print(
        f"stealth loop: T_R over 140 °C by up to {logs['stealth'].bound_excess('x', 2, 140.0):.2f}"
    )
    if final["informed"] < 0 or final["plain"] >= 0 or excess > 0.05 or not informed.success.all():
        raise SystemExit(
            f"self-check FAILED: margins {final}, T_R excess {excess:.3f}, "
            f"failures {informed.failures}"
        )
    print("self-check passed: the informed loop meets (7.7), the plain one does not")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "example-output"))
