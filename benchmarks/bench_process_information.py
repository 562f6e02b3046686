"""Per-step CPU time of the CSTR's informed process MPC against its plain process MPC, interleaved.

The problem: do-mpc's CSTR template (:func:`mpc.process_cases.cstr_controller`,
N = 20, Radau collocation) from do-mpc's x0, all four states measured with
:data:`mpc.process_cases.CSTR_NOISE` and fed back as measured (x̂ = y), the plant
integrated by CVODES. The informed MPC adds the information constraint of
:func:`mpc.process_cases.cstr_information`: (α, β) to ±1 % with 95 % confidence
after a 40-sample window (R = χ²₀.₉₅(2)/δ² · I), planned information over 10 of the
20 steps, exact sensitivities of the transcription in the NLP. In one loop the
plain and the informed MPC each run their own closed loop of ``--steps`` steps
(same noise seed), stepped in turn — plain at step k, informed at step k, plain at
k + 1, ... — so that both see the same machine load; ``--rounds`` repeats them
with new seeds. Timed is each ``ProcessMPC.step`` call in CPU time
(``time.process_time``): for the informed MPC that includes its tracker (CVODES
sensitivities of the applied input) and the start values of the sensitivities.

Printed: per-step median and p95 over the window's steps and their ratios
informed / plain (goal p95 ≤ 3), IPOPT iterations, NLP sizes, and for every
informed run the check of (7.7) by the independent computation
(:func:`mpc.process_information.simulated_information`, finite differences of
CVODES simulations of the applied inputs) beside the plain run's.

    PYTHONPATH=. python benchmarks/bench_process_information.py             # 2 rounds, ~20 s
    PYTHONPATH=. python benchmarks/bench_process_information.py --rounds 5
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from casadi_oed.uncertainty import information_margin
from mpc.process_cases import CSTR, CSTR_NOISE, cstr_controller, cstr_information, cstr_model
from mpc.process_controller import ProcessMPC
from mpc.process_information import simulated_information
from mpc.process_simulation import ProcessSimulator

WINDOW = 40


class Loop:
    """One closed loop stepped from outside (as run_process_loop, x̂ = y)."""

    def __init__(self, controller: ProcessMPC, seed: int) -> None:
        self.controller = controller
        controller.reset()
        self.plant = ProcessSimulator(
            cstr_model(), CSTR.t_step, p=CSTR.parameters, noise=CSTR_NOISE, seed=seed
        )
        self.plant.reset(CSTR.x0)
        self.y = self.plant.measure(controller.u_previous)
        self.inputs = [controller.u_previous]
        self.cpu: list[float] = []
        self.iterations: list[int] = []
        self.margins: list[float] = []

    def step(self) -> None:
        start = time.process_time()
        result = self.controller.step(self.y)
        self.cpu.append(time.process_time() - start)
        self.iterations.append(result.iterations)
        self.margins.append(result.information_margin)
        self.inputs.append(result.u)
        self.y = self.plant.step(result.u)

    def independent_margin(self, information: Any) -> float:
        matrix = simulated_information(
            cstr_model(), information, CSTR.t_step, x_initial=CSTR.x0, inputs=self.inputs
        )
        return float(information_margin(matrix, information.requirement))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--steps", type=int, default=WINDOW)
    args = parser.parse_args()
    information = cstr_information(WINDOW)
    plain, informed = cstr_controller(), cstr_controller(information=information)
    sizes = (
        (plain.problem.n_w, plain.problem.n_g),
        (
            informed.informed.problem.n_w,
            informed.informed.problem.n_g,
        ),
    )
    print(f"NLP sizes (variables, constraints): plain {sizes[0]}, informed {sizes[1]}")
    times: dict[str, list[float]] = {"plain": [], "informed": []}
    iterations: dict[str, list[int]] = {"plain": [], "informed": []}
    for seed in range(args.rounds):
        loops = {"plain": Loop(plain, seed), "informed": Loop(informed, seed)}
        for _ in range(args.steps):
            for loop in loops.values():
                loop.step()
        for label, loop in loops.items():
            times[label].extend(loop.cpu)
            iterations[label].extend(loop.iterations)
        margin = {label: loop.independent_margin(information) for label, loop in loops.items()}
        own = loops["informed"].margins[WINDOW - 1]
        print(
            f"round {seed}: independent λ_min(T (P⁻¹ − R) Tᵀ) after {WINDOW} samples: "
            f"informed {margin['informed']:+.4f} (its own log {own:+.4f}), "
            f"plain {margin['plain']:+.4f}"
        )
    stats = {}
    for label in times:
        cpu = np.array(times[label])
        stats[label] = (np.median(cpu), np.percentile(cpu, 95))
        print(
            f"{label:8s} CPU per step: median {1e3 * stats[label][0]:6.1f} ms, p95 "
            f"{1e3 * stats[label][1]:6.1f} ms; IPOPT iterations median "
            f"{np.median(iterations[label]):.0f}, max {np.max(iterations[label])}"
        )
    ratio = np.array(times["informed"]) / np.array(times["plain"])
    worst = np.argsort(ratio)[::-1][:4]
    print(
        "largest per-step ratios (round:step, ratio, iterations informed/plain): "
        + "; ".join(
            f"{i // args.steps}:{i % args.steps} {ratio[i]:.2f} "
            f"{iterations['informed'][i]}/{iterations['plain'][i]}"
            for i in worst
        )
    )
    print(
        f"ratio informed / plain: median {stats['informed'][0] / stats['plain'][0]:.2f}, "
        f"p95 {stats['informed'][1] / stats['plain'][1]:.2f} (goal <= 3); "
        f"per-step ratio median {np.median(ratio):.2f}, p95 {np.percentile(ratio, 95):.2f}"
    )


if __name__ == "__main__":
    main()
