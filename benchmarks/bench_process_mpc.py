"""Per-step solve time of ProcessMPC against do-mpc on do-mpc's CSTR, interleaved.

Both controllers solve do-mpc's CSTR template (nominal α = β = 1: soft T_R ≤ 140
with penalty 100, Radau collocation of degree 2 with one element per step,
N = 20, Δt = 0.005 h, IPOPT's defaults with MUMPS on both sides), each on its own
closed loop from do-mpc's x0 with a CVODES plant (tolerances 1e-10). The steps
are interleaved — ours at step k, do-mpc's at step k, ours at k + 1, ... — so both
see the same machine load. Timed is the IPOPT call alone (``nlpsol`` for ours,
``Optimizer.solve`` for do-mpc, which is what ``make_step`` spends its time in),
wall and CPU (``time.process_time``); printed are the per-step median and p95 and
the ratios ours / do-mpc (goal ≤ 1), the IPOPT iterations, the NLP sizes, and the
closed-loop agreement of the two runs.

    PYTHONPATH=. python benchmarks/bench_process_mpc.py            # 2 rounds of 50 steps
    PYTHONPATH=. python benchmarks/bench_process_mpc.py --steps 20 --rounds 1
    PYTHONPATH=. python benchmarks/bench_process_mpc.py --options   # IPOPT variants too
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from mpc.process_cases import CSTR, cstr_controller, cstr_model
from mpc.process_settings import ProcessSolverSettings
from mpc.process_simulation import ProcessSimulator
from tests.mpc import dompc_process


def _round(steps: int, solver: ProcessSolverSettings) -> dict[str, Any]:
    ours = cstr_controller(solver=solver)
    plant = ProcessSimulator(cstr_model(), CSTR.t_step, p=CSTR.parameters)
    plant.reset(CSTR.x0)
    model = dompc_process.cstr_model()
    theirs = dompc_process.cstr_mpc(model)
    their_plant = dompc_process.simulator(model, CSTR.t_step, {"alpha": 1.0, "beta": 1.0})
    times = dompc_process.timed_solver(theirs)
    x0 = CSTR.x0.reshape(-1, 1)
    theirs.x0, their_plant.x0 = x0, x0
    theirs.set_initial_guess()
    record: dict[str, list[Any]] = {key: [] for key in ("wall", "cpu", "iter", "x", "u")}
    their_record: dict[str, list[Any]] = {key: [] for key in ("iter", "x", "u")}
    state = x0
    for _ in range(steps):
        result = ours.step(plant.x)
        record["wall"].append(result.solve_time)
        record["cpu"].append(result.cpu_time)
        record["iter"].append(result.iterations)
        record["x"].append(plant.x.copy())
        record["u"].append(result.u)
        plant.step(result.u)
        u0 = theirs.make_step(state)
        their_record["iter"].append(int(theirs.solver_stats["iter_count"]))
        their_record["x"].append(np.ravel(state).copy())
        their_record["u"].append(np.ravel(u0))
        state = their_plant.make_step(u0)
    their_record["wall"], their_record["cpu"] = times["wall"], times["cpu"]
    sizes = {
        "ours": (ours.problem.n_w, ours.problem.n_g),
        "do-mpc": (int(theirs.n_opt_x), int(theirs.n_opt_lagr)),
    }
    return {"ours": record, "do-mpc": their_record, "sizes": sizes}


def _summary(label: str, rounds: list[dict[str, Any]]) -> None:
    print(f"\n== {label}")
    stats = {}
    for who in ("ours", "do-mpc"):
        wall = np.concatenate([r[who]["wall"] for r in rounds])
        cpu = np.concatenate([r[who]["cpu"] for r in rounds])
        iterations = np.concatenate([r[who]["iter"] for r in rounds])
        stats[who] = {
            "wall": (np.median(wall), np.percentile(wall, 95)),
            "cpu": (np.median(cpu), np.percentile(cpu, 95)),
        }
        print(
            f"{who:7s} wall median {1e3 * stats[who]['wall'][0]:7.1f} ms  p95 "
            f"{1e3 * stats[who]['wall'][1]:7.1f} ms | CPU median {1e3 * stats[who]['cpu'][0]:7.1f}"
            f" ms  p95 {1e3 * stats[who]['cpu'][1]:7.1f} ms | iterations median "
            f"{np.median(iterations):.0f} (total {iterations.sum()})  NLP (variables, "
            f"constraints) {rounds[0]['sizes'][who]}"
        )
    for kind in ("wall", "cpu"):
        ratio = np.array(stats["ours"][kind]) / np.array(stats["do-mpc"][kind])
        print(f"ratio ours / do-mpc ({kind}): median {ratio[0]:.2f}, p95 {ratio[1]:.2f}")
    dx = max(np.max(np.abs(np.array(r["ours"]["x"]) - np.array(r["do-mpc"]["x"]))) for r in rounds)
    du = max(np.max(np.abs(np.array(r["ours"]["u"]) - np.array(r["do-mpc"]["u"]))) for r in rounds)
    t_r = max(np.max(np.array(r["ours"]["x"])[:, 2]) for r in rounds)
    print(
        f"closed loops: max |Δx| {dx:.2e}, max |Δu| {du:.2e} (IPOPT tol 1e-8 on both); "
        f"max T_R {t_r:.3f} (excess over 140: {max(0.0, t_r - 140.0):.2e})"
    )


def main() -> None:
    """Run the interleaved rounds and print the summaries."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--options", action="store_true", help="also time IPOPT variants")
    arguments = parser.parse_args()
    variants = {"IPOPT defaults (as do-mpc)": ProcessSolverSettings()}
    if arguments.options:
        variants.pop("IPOPT defaults (as do-mpc)")
        variants["shifted warm start"] = ProcessSolverSettings(shift=True)
        variants["warm start with duals"] = ProcessSolverSettings(warm_start_duals=True)
        variants["duals, shift, mu_init 1e-5"] = ProcessSolverSettings(
            warm_start_duals=True, shift=True, barrier_start=1e-5
        )
        variants["duals, mu_init 1e-5"] = ProcessSolverSettings(
            warm_start_duals=True, barrier_start=1e-5
        )
    for label, solver in variants.items():
        start = time.perf_counter()
        rounds = [_round(arguments.steps, solver) for _ in range(arguments.rounds)]
        _summary(f"{label}: {arguments.rounds} × {arguments.steps} steps", rounds)
        print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
