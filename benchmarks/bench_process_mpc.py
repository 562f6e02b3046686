"""Per-step solve time of ProcessMPC against do-mpc on do-mpc's CSTR and bioreactor, interleaved.

Both controllers solve do-mpc's CSTR template (nominal α = β = 1: soft T_R ≤ 140
with penalty 100, Radau collocation of degree 2 with one element per step,
N = 20, Δt = 0.005 h, IPOPT's defaults with MUMPS on both sides), each on its own
closed loop from do-mpc's x0 with a CVODES plant (tolerances 1e-10). The steps
are interleaved — ours at step k, do-mpc's at step k, ours at k + 1, ... — so both
see the same machine load. Timed is the IPOPT call alone (``nlpsol`` for ours,
``Optimizer.solve`` for do-mpc, which is what ``make_step`` spends its time in),
wall and CPU (``time.process_time``); printed are the per-step median and p95 and
the ratios ours / do-mpc (goal ≤ 1), the IPOPT iterations, the NLP sizes, and the
closed-loop agreement of the two runs. ``--case bioreactor`` does the same on
do-mpc's batch bioreactor template (economic cost −P_s, Radau 2 × 2, N = 20, the
nominal scenario Y_x = 0.5, S_in = 200).

    PYTHONPATH=. python benchmarks/bench_process_mpc.py            # 2 rounds of 50 steps
    PYTHONPATH=. python benchmarks/bench_process_mpc.py --case bioreactor
    PYTHONPATH=. python benchmarks/bench_process_mpc.py --steps 20 --rounds 1
    PYTHONPATH=. python benchmarks/bench_process_mpc.py --options   # IPOPT variants too
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from mpc.process_cases import (
    BIOREACTOR,
    CSTR,
    bioreactor_controller,
    bioreactor_model,
    cstr_controller,
    cstr_model,
)
from mpc.process_settings import ProcessSolverSettings
from mpc.process_simulation import ProcessSimulator
from tests.mpc import dompc_process


def timed_solver(controller: Any) -> dict[str, list[float]]:
    """Wrap ``controller.solve`` (the IPOPT call of ``make_step``): wall and CPU per call."""
    times: dict[str, list[float]] = {"wall": [], "cpu": []}
    solve = controller.solve

    def timed() -> None:
        start, cpu = time.perf_counter(), time.process_time()
        solve()
        times["wall"].append(time.perf_counter() - start)
        times["cpu"].append(time.process_time() - cpu)

    controller.solve = timed
    return times


def _pair(case: str, solver: ProcessSolverSettings) -> tuple[Any, Any, Any, Any, np.ndarray]:
    """Our controller and plant, do-mpc's controller and plant, x0 — of one template."""
    if case == "bioreactor":
        ours = bioreactor_controller(solver=solver)
        plant = ProcessSimulator(bioreactor_model(), BIOREACTOR.t_step, p=BIOREACTOR.parameters)
        model = dompc_process.bioreactor_model()
        theirs = dompc_process.bioreactor_mpc(model)
        scenario = {"Y_x": 0.5, "S_in": 200.0}
        return (
            ours,
            plant,
            theirs,
            dompc_process.simulator(model, BIOREACTOR.t_step, scenario),
            (BIOREACTOR.x0),
        )
    ours = cstr_controller(solver=solver)
    plant = ProcessSimulator(cstr_model(), CSTR.t_step, p=CSTR.parameters)
    model = dompc_process.cstr_model()
    theirs = dompc_process.cstr_mpc(model)
    their_plant = dompc_process.simulator(model, CSTR.t_step, {"alpha": 1.0, "beta": 1.0})
    return ours, plant, theirs, their_plant, CSTR.x0


def _round(case: str, steps: int, solver: ProcessSolverSettings) -> dict[str, Any]:
    ours, plant, theirs, their_plant, start = _pair(case, solver)
    plant.reset(start)
    times = timed_solver(theirs)
    x0 = start.reshape(-1, 1)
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


def _summary(label: str, rounds: list[dict[str, Any]], case: str) -> None:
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
    print(f"closed loops: max |Δx| {dx:.2e}, max |Δu| {du:.2e} (IPOPT's default tolerance)")
    if case == "cstr":
        t_r = max(np.max(np.array(r["ours"]["x"])[:, 2]) for r in rounds)
        print(f"max T_R {t_r:.3f} (excess over 140: {max(0.0, t_r - 140.0):.2e})")


def main() -> None:
    """Run the interleaved rounds and print the summaries."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--options", action="store_true", help="also time IPOPT variants")
    parser.add_argument("--case", choices=("cstr", "bioreactor"), default="cstr")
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
        rounds = [_round(arguments.case, arguments.steps, solver) for _ in range(arguments.rounds)]
        title = f"{arguments.case}, {label}: {arguments.rounds} × {arguments.steps} steps"
        _summary(title, rounds, arguments.case)
        print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
