"""Time per step of the MPC, plain and with the information constraint (Bombois (2013) §7.4, C.58).

What is measured
----------------
Case C5's loop (:mod:`mpc.reference`): plant G0 = 0.6 z⁻¹/(1 − 0.9 z⁻¹), OE, λ = 1,
an MPC on the OE model at θ0 with |u| ≤ 1 (hard), |y| ≤ 1 (soft, σ₁ = σ₂ = 10⁵),
output weight 1, tracking a square reference of amplitude 0.5 and period 40
samples, with N_p = N_c ∈ {5, 20, 40}:

* **plain**: the MPC without the information constraint (a convex QP, solved
  by qpOASES, :mod:`mpc.qp`; ``benchmarks/bench_mpc_qp.py`` compares it with
  IPOPT and do-mpc);
* **information**: the same MPC with C5's requirement R = γ χ²_0.99(2)/2 · V''
  over a window of 3000 samples (Cholesky formulation, schedule pacing), so the
  constraint is active at every measured step.

For each horizon the two controllers are built, then run in the same closed
loop with the same noise for ``--steps`` samples, alternating plain and
information blocks of ``--block`` steps so that both see the same machine
load. Per-step time is the wall time of ``MPC.step`` (parameter update, IPOPT
solve and Python overhead, from :attr:`mpc.ClosedLoopLog.solve_time`); the
first ``--warmup`` steps of each run are dropped. Printed: median and 95th
percentile per step, median IPOPT iterations, NLP build time, and the ratio
information/plain of the medians and of the 95th percentiles. Aims:
ratio ≤ 10 and information median < 50 ms at N_p = 20.

The machine is shared: absolute times move by tens of percent between runs, the
ratios much less.

How to run
----------
::

    python benchmarks/bench_mpc.py                 # 400 steps per controller; ~1 min
    python benchmarks/bench_mpc.py --steps 100     # quick look
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from typing import Any

import numpy as np

import mpc
from mpc.reference import c5_problem

HORIZONS = (5, 20, 40)


def square_reference(n: int, amplitude: float = 0.5, period: int = 40) -> np.ndarray:
    return amplitude * np.where((np.arange(n) // (period // 2)) % 2 == 0, 1.0, -1.0)


def controllers(horizon: int, problem: Any) -> dict[str, tuple[mpc.MPC, float]]:
    """The plain and the information-constrained MPC, with their build times.

    Both use C5's requirement (V'' of the horizon-5 application MPC) whatever N_p.
    """
    settings = replace(problem.settings, prediction_horizon=horizon, control_horizon=horizon)
    out = {}
    for name in ("plain", "information"):
        start = time.perf_counter()
        information = None
        if name == "information":
            information = mpc.InformationConstraint(
                problem.constraint, problem.experiment, settings=problem.information_settings
            )
        model = mpc.PolynomialModel(problem.structure, problem.theta0)
        out[name] = (mpc.MPC(model, settings, information), time.perf_counter() - start)
    return out


class Block:
    """Runs a controller step by step on its own plant copy, in blocks."""

    def __init__(self, controller: mpc.MPC, noise: np.ndarray, reference: np.ndarray) -> None:
        self.controller, self.noise, self.reference = controller, noise, reference
        self.model = mpc.PolynomialModel(controller.model.structure, controller.model.theta)
        self.z = self.model.initial_state()
        self.t = 0
        self.times: list[float] = []
        self.iterations: list[int] = []
        self.active: list[bool] = []

    def run(self, steps: int) -> None:
        step, theta, preview = self.model.step_function, self.model.theta, self.controller.preview
        for _ in range(steps):
            t = self.t
            y = float(step(self.z, 0.0, 0.0, theta)[1]) + self.noise[t]
            clock = time.perf_counter()
            u = self.controller.step(y, self.reference[t + 1 : t + 1 + preview])
            self.times.append(time.perf_counter() - clock)
            solution = self.controller.last_solution
            self.iterations.append(solution.iterations)
            self.active.append(solution.information_active)
            self.z = np.asarray(step(self.z, y, u, theta)[0]).ravel()
            self.t += 1


def measure(
    problem: Any, horizon: int, steps: int, block: int, warmup: int, seed: int
) -> dict[str, Any]:
    built = controllers(horizon, problem)
    noise = np.random.default_rng(seed).standard_normal(steps + 1)
    reference = square_reference(steps + horizon + 2)
    runs = {name: Block(controller, noise, reference) for name, (controller, _) in built.items()}
    done = 0
    while done < steps:
        size = min(block, steps - done)
        for run in runs.values():
            run.run(size)
        done += size
    result: dict[str, Any] = {"horizon": horizon}
    for name, run in runs.items():
        times = np.array(run.times[warmup:])
        result[name] = {
            "median_ms": 1e3 * float(np.median(times)),
            "p95_ms": 1e3 * float(np.percentile(times, 95)),
            "iterations": float(np.median(run.iterations[warmup:])),
            "build_s": built[name][1],
            "active": float(np.mean(run.active[warmup:])),
        }
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400, help="steps per controller")
    parser.add_argument("--block", type=int, default=20, help="steps per alternating block")
    parser.add_argument("--warmup", type=int, default=10, help="first steps not timed")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    problem = c5_problem()
    _ = problem.hessian  # V'' (40 closed-loop MPC runs), before any timing
    rows = [measure(problem, h, args.steps, args.block, args.warmup, args.seed) for h in HORIZONS]
    header = (
        f"{'N_p':>4} | {'plain med':>9} {'p95':>7} {'it':>4} {'build':>6} | "
        f"{'info med':>9} {'p95':>7} {'it':>4} {'build':>6} {'active':>6} | "
        f"{'ratio med':>9} {'ratio p95':>9}"
    )
    print(f"time per MPC step [ms], {args.steps} steps (first {args.warmup} dropped), C5 loop")
    print(header)
    print("-" * len(header))
    for row in rows:
        plain, info = row["plain"], row["information"]
        print(
            f"{row['horizon']:>4} | {plain['median_ms']:>9.2f} {plain['p95_ms']:>7.2f} "
            f"{plain['iterations']:>4.0f} {plain['build_s']:>5.2f}s | "
            f"{info['median_ms']:>9.2f} {info['p95_ms']:>7.2f} {info['iterations']:>4.0f} "
            f"{info['build_s']:>5.2f}s {info['active']:>6.2f} | "
            f"{info['median_ms'] / plain['median_ms']:>9.2f} "
            f"{info['p95_ms'] / plain['p95_ms']:>9.2f}"
        )
    at_20 = next(row for row in rows if row["horizon"] == 20)
    ratios = [row["information"]["median_ms"] / row["plain"]["median_ms"] for row in rows]
    print(
        f"aims: information/plain median ratio <= 10 at every horizon: "
        f"{'met' if max(ratios) <= 10 else 'NOT met'} (largest {max(ratios):.2f}); "
        f"information median < 50 ms at N_p = 20: "
        f"{'met' if at_20['information']['median_ms'] < 50 else 'NOT met'} "
        f"({at_20['information']['median_ms']:.2f} ms)"
    )


if __name__ == "__main__":
    main()
