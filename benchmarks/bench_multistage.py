"""Constraint satisfaction of nominal and multi-stage MPC over plants drawn from U.

do-mpc's CSTR with the soft bound tightened to T_R ≤ 135 °C (so that a 10-step
loop from do-mpc's x0 reaches it), the identified (α, β) = (1, 1) with standard
errors 0.015 and 0.05 (correlation 0.5) and their 95 % ellipsoid U (Bombois
(2013) (6.8)). Controllers: the nominal MPC (predicting with θ̂) and the
multi-stage MPC whose five scenarios are U's centre and its axis vertices
(``scenarios_from_ellipsoid``, AXES), robust horizon 1. Plants: M draws of
N(θ̂, P) inside U (seed 1). Each plant runs both closed loops (interleaved:
nominal, multi-stage, next plant, ...; CVODES plant at 1e-10, IPOPT's defaults);
printed are the violations (plants with T_R above the bound by more than 1e-6 °C
at a sampling instant), the largest excess, failed solves and the per-step CPU
time (median, p95) with the ratio multi-stage / nominal. ``--workers 2`` splits
the plants over two processes (each interleaves its own share). ``--dompc`` also
times our multi-stage MPC against do-mpc's robust CSTR template (9 scenarios,
n_robust = 1, bound 140) step by step, interleaved.

    PYTHONPATH=. python benchmarks/bench_multistage.py                 # 200 plants × 10 steps
    PYTHONPATH=. python benchmarks/bench_multistage.py --plants 20 --steps 6 --bound 134.5
    PYTHONPATH=. python benchmarks/bench_multistage.py --plants 0 --dompc
"""

from __future__ import annotations

import argparse
import multiprocessing
import time

import numpy as np
from bench_process_mpc import timed_solver  # this folder's sibling script

from mpc.multistage import ScenarioSet
from mpc.multistage_study import BoundStudy, compare_over_plants
from mpc.process_cases import CSTR, cstr_controller, cstr_model
from mpc.process_simulation import ProcessSimulator
from mpc.scenarios import ScenarioMethod, scenarios_from_ellipsoid

THETA = np.array([1.0, 1.0])
COVARIANCE = np.array([[0.015**2, 0.5 * 0.015 * 0.05], [0.5 * 0.015 * 0.05, 0.05**2]])


def _share(arguments: tuple[np.ndarray, int, float]) -> dict[str, BoundStudy]:
    plants, steps, bound = arguments
    model = cstr_model()
    axes = scenarios_from_ellipsoid((THETA, COVARIANCE), 0.95)
    controllers = {
        "nominal": cstr_controller(soft_bound=bound),
        "multi-stage": cstr_controller(
            soft_bound=bound, scenarios=ScenarioSet.from_ellipsoid(axes, model)
        ),
    }
    return compare_over_plants(
        controllers, model, plants, steps, x0=CSTR.x0, t_step=CSTR.t_step, state=2, upper=bound
    )


def plants_study(n_plants: int, steps: int, bound: float, workers: int) -> None:
    plants = scenarios_from_ellipsoid(
        (THETA, COVARIANCE), 0.95, method=ScenarioMethod.SAMPLED, n_samples=n_plants, rng=1
    ).points
    shares = [(chunk, steps, bound) for chunk in np.array_split(plants, workers) if len(chunk)]
    start = time.perf_counter()
    if workers > 1:
        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            parts = pool.map(_share, shares)
    else:
        parts = [_share(share) for share in shares]
    wall = time.perf_counter() - start
    print(f"{n_plants} plants from U (95 %), {steps} steps, soft T_R <= {bound}; {wall:.0f} s wall")
    cpu = {}
    for label in parts[0]:
        excess = np.concatenate([part[label].excess for part in parts])
        cpu[label] = np.concatenate([part[label].cpu_time.ravel() for part in parts])
        failed = sum(part[label].failed for part in parts)
        print(
            f"  {label:12s} violations {int(np.sum(excess > 1e-6)):4d} / {len(excess)}"
            f"   max excess {excess.max():.4f} °C   mean excess {excess.mean():.4f} °C"
            f"   failed solves {failed}"
            f"   CPU per step median {np.median(cpu[label]) * 1e3:.1f} ms"
            f" p95 {np.percentile(cpu[label], 95) * 1e3:.1f} ms"
        )
    ratio = np.median(cpu["multi-stage"]) / np.median(cpu["nominal"])
    p95 = np.percentile(cpu["multi-stage"], 95) / np.percentile(cpu["nominal"], 95)
    print(f"  per-step CPU ratio multi-stage / nominal: median {ratio:.2f}, p95 {p95:.2f}")


def dompc_study(steps: int) -> None:
    """Our multi-stage MPC against do-mpc's robust template, interleaved step by step."""
    from tests.mpc import dompc_process

    model = cstr_model()
    grid = ScenarioSet.grid(model, {"alpha": CSTR.scenarios[0], "beta": CSTR.scenarios[1]})
    ours = cstr_controller(scenarios=grid)
    plant = ProcessSimulator(model, CSTR.t_step, p=CSTR.parameters)
    plant.reset(CSTR.x0)
    their_model = dompc_process.cstr_model()
    theirs = dompc_process.cstr_mpc(their_model, robust=True)
    their_plant = dompc_process.simulator(their_model, CSTR.t_step, {"alpha": 1.0, "beta": 1.0})
    times = timed_solver(theirs)
    x0 = CSTR.x0.reshape(-1, 1)
    theirs.x0, their_plant.x0 = x0, x0
    theirs.set_initial_guess()
    cpu, state, gap = [], x0, np.zeros(2)
    for _ in range(steps):
        result = ours.step(plant.x)
        cpu.append(result.cpu_time)
        plant.step(result.u)
        u0 = theirs.make_step(state)
        state = their_plant.make_step(u0)
        gap = np.maximum(gap, np.abs(result.u - np.ravel(u0)))
    ours_cpu, their_cpu = np.array(cpu), np.array(times["cpu"])
    print(
        f"robust CSTR (9 scenarios), {steps} steps: CPU per step ours median "
        f"{np.median(ours_cpu) * 1e3:.0f} ms p95 {np.percentile(ours_cpu, 95) * 1e3:.0f} ms, "
        f"do-mpc median {np.median(their_cpu) * 1e3:.0f} ms p95 "
        f"{np.percentile(their_cpu, 95) * 1e3:.0f} ms; ratio ours / do-mpc median "
        f"{np.median(ours_cpu) / np.median(their_cpu):.2f}, p95 "
        f"{np.percentile(ours_cpu, 95) / np.percentile(their_cpu, 95):.2f}; "
        f"NLP variables {ours.problem.n_w} vs {theirs.n_opt_x}"
    )
    print(
        f"  max |Δu| at IPOPT's default tolerance: F {gap[0]:.1e} 1/h, Q_dot {gap[1]:.1e} kW "
        "(the cost is nearly flat in Q_dot; at tolerance 1e-12 the test finds them "
        "within 1e-5 of σ_u)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", type=int, default=200)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--bound", type=float, default=135.0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--dompc", action="store_true")
    parser.add_argument("--dompc-steps", type=int, default=20)
    arguments = parser.parse_args()
    if arguments.plants > 0:
        plants_study(arguments.plants, arguments.steps, arguments.bound, arguments.workers)
    if arguments.dompc:
        dompc_study(arguments.dompc_steps)


if __name__ == "__main__":
    main()
