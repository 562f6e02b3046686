"""Where the CPU time of the main job's least costly designs goes.

Profiles (cProfile with ``time.process_time`` as its clock) the two calls of
``bench_compile_once.py`` whose speed matters: the refined ``least_costly_design``
(MASpectrum(20), N = 500, the compiled problem kept from an earlier call) and the
cost-versus-N curve (N = 125 ... 4000, the compiled problems forgotten first, so
one compilation is included), and prints the CPU seconds of each part:

* Clarabel's own solve (native code, not slowed by the profiler);
* cvxpy: the compilation (``Chain.apply``: canonicalisation and the parametric
  map, once per build) and the re-application of the parametric map per solve
  (``apply_parameters``), and the conversion of the data into a Clarabel solver;
* cutting the unused frequency slots out of the conic data;
* the a-posteriori check on the dense grid, split into the dense pass and the
  peak searches between grid points (``local_peak``, one per violated peak);
* the working sets' exact ratio on the whole grid after each solve, and
  ``costless_duration``'s bisection (the curve only);
* the quadratures of (6.6) and of the cost (``unit_information_terms``,
  ``ExcitationCost.linear``);
* the rest (Python around it).

The profiler slows Python-heavy parts (cvxpy, the checks) by 2–3×, not the
native solver: the unprofiled CPU time of each call is printed first, and the
shares under the profiler overstate the Python parts.

::

    python benchmarks/profile_design.py            # both calls, ~2 min loaded
    python benchmarks/profile_design.py --top 30   # and the 30 most expensive functions
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_compile_once as bench

from casadi_oed import MASpectrum
from casadi_oed.demo import validation_design as step
from casadi_oed.design import least_costly_design
from casadi_oed.design.duration import cost_versus_duration
from casadi_oed.design.problem import CompiledDesign

#: (label, file suffix, function name) of the parts, by cumulative CPU time.
PARTS = [
    ("Clarabel solve (native)", "~", "<method 'solve' of 'builtins.DefaultSolver' objects>"),
    ("cvxpy compilation (Chain.apply)", "reductions/chain.py", "apply"),
    ("cvxpy parameter re-application", "cone_matrix_stuffing.py", "apply_parameters"),
    ("cvxpy data -> Clarabel solver", "clarabel_conif.py", "new_solver"),
    ("slots cut out of the conic data", "design/compiled.py", "_rows_to_drop"),
    ("dense check (all of it)", "design/robust_performance.py", "check"),
    ("  of which peak searches", "design/grid.py", "local_peak"),
    ("working sets: exact ratio on the grid", "design/working_set.py", "violated"),
    ("costless_duration (its bisection)", "design/duration.py", "costless_duration"),
    ("quadratures of (6.6)", "design/context.py", "unit_information_terms"),
    ("quadrature of the cost", "design/constraints.py", "linear"),
]
#: Parts counted inside an earlier one (not added again to the total).
NESTED = {"  of which peak searches"}


def cumulative(stats: pstats.Stats, suffix: str, name: str) -> float:
    """Cumulative seconds of the functions ``name`` in files ending with ``suffix``."""
    total = 0.0
    for (filename, _, function), row in stats.stats.items():  # type: ignore[attr-defined]
        if function == name and filename.endswith(suffix):
            total += row[3]
    return total


def profile(label: str, call: Callable[[], Any], top: int) -> None:
    """Unprofiled CPU seconds of ``call()``, then its profiled breakdown."""
    start = time.process_time()
    call()
    plain = time.process_time() - start
    profiler = cProfile.Profile(time.process_time)
    profiler.enable()
    call()
    profiler.disable()
    stats = pstats.Stats(profiler)
    total = stats.total_tt  # type: ignore[attr-defined]
    print(f"\n{label}: {plain:.2f} s CPU unprofiled, {total:.2f} s under the profiler")
    accounted = 0.0
    for part, suffix, name in PARTS:
        seconds = cumulative(stats, suffix, name)
        accounted += 0.0 if part in NESTED else seconds
        print(f"  {part:36s} {seconds:7.2f} s  {100 * seconds / total:5.1f} %")
    rest = total - accounted
    print(f"  {'the rest':36s} {rest:7.2f} s  {100 * rest / total:5.1f} %")
    if top:
        stats.sort_stats("cumulative").print_stats(top)
        stats.sort_stats("tottime").print_stats(top)


def main() -> None:
    """Profile the refined design and the cost-versus-N curve."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--top", type=int, default=0, help="also print the top functions")
    arguments = parser.parse_args()
    spectrum, cost = MASpectrum(step.SHAPED_LAGS), step.DESIGN_COST
    with tempfile.TemporaryDirectory() as folder:
        experiment, constraints = bench._problem(bench._landau_run(Path(folder)))

        def refined() -> Any:
            return least_costly_design(experiment, constraints, spectrum, cost)

        def curve() -> Any:
            CompiledDesign.forget()
            return cost_versus_duration(experiment, bench.LENGTHS, constraints, spectrum, cost)

        refined()  # compiled once: the profiled calls re-solve
        profile("refined least_costly_design (compiled kept)", refined, arguments.top)
        profile(f"cost versus N, N = {bench.LENGTHS} (one compilation)", curve, arguments.top)


if __name__ == "__main__":
    main()
