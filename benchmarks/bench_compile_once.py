"""Compile once: the least costly designs of the main job, compiled once and re-solved.

What is measured
----------------
The designs of ``casadi-oed demo``'s design step (seed 0): the Landau closed loop
identified by the demo's experiment, identification and validation steps (run
here first, in-process), N = 500, the cost β_y = β_u = 1, one
``RobustPerformanceConstraint`` (|S| ≤ 1.1 max|S(θ̂)| on 100 log-spaced
frequencies), ``MASpectrum(20)`` (the shaped design) and ``WhiteSpectrum()``.

Four comparisons, each in interleaved rounds (A, B, A, B, ...) in this one
process, CPU time (``time.process_time``) and wall time, medians and their ratio:

1. **refined design against a straightforward grid solve**: ``least_costly_design``
   end to end (solve, dense a-posteriori check, refinement until the check
   passes) against one solve of a straightforward cvxpy formulation of the same
   problem on the user's grid only (P⁻¹(c) written as the sum Σ c_m I_m of
   constant matrices, one S-lemma LMI (7.6) per frequency with constant forms,
   compiled afresh, no check, no refinement). ``least_costly_design`` is timed
   twice: with the compiled problems forgotten before the call (its compilation
   included, what a fresh process pays once) and with them kept (a later call
   with other numbers), and so is the "before" path below;
2. **the cost-versus-N curve** of the main job (``cost_versus_duration`` for
   N = 125 ... 4000, the compiled problems forgotten before every round)
   against the same curve computed as the library computed it before it
   compiled once;
3. **the design step** of the main job (``design_step`` of the demo, figures
   included) with the library's functions against the same step with the
   rebuild-every-solve functions put in their place;
4. **the a-posteriori checks** of the two refined designs, replayed: the
   worst-case region prepared once per check against one built per evaluation.

How "before" is obtained
------------------------
"Before" is a reference path kept in this file (:func:`rebuilt_design`): the
algorithm the library ran until it compiled once — a fresh
``LeastCostlyProblem`` (cvxpy compilation included) for every refinement round
and for every N, with ``spare_frequencies=0``, which builds exactly the problem
on the current grid and solves it with ``cvxpy.Problem.solve``, as before.
Its ``duration_to_match`` and ``cost_versus_duration`` are the library's loops
with that function inside, and the checks are as they were (:func:`as_before`):
one scalar peak search per violated peak, and a ``costless_duration`` whose
bisection evaluates the whole dense grid at every step. Both paths must give designs
that pass the same check at nearly the same cost: the relative cost differences,
the refinement rounds with the frequencies they added, the N found, and J_WC/γ on
200 001 frequencies (:func:`finest_ratio`) are printed. The library solves the
demo's 100-frequency grid on a working set of its LMIs
(:mod:`casadi_oed.design.working_set`), the reference on the whole grid, and the
library's refinement adds more frequencies per round (the failing points beside
each peak and the two bracketing it) than the reference's (the peaks): the costs
agree to the tolerance of the check (about 1e-6 relative), not to the last digit.

BLAS threads
------------
Every path runs with one BLAS thread (``--blas-threads`` to change it), as the
test suite does. Clarabel's PSD cones call the BLAS that scipy loads; with
OpenBLAS's default threads the MA(20) Gram cone's small factorisations keep a
second thread spinning, which doubles the CPU time of every solve without
changing its wall time, on both sides of every comparison.

How to run
----------
::

    python benchmarks/bench_compile_once.py              # 3 / 2 / 2 rounds, ~15 min loaded
    python benchmarks/bench_compile_once.py --quick      # parts 1 and 2 only, 2 rounds
    python benchmarks/bench_compile_once.py --rounds 3   # rounds of parts 2 and 3
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import cvxpy as cp
import numpy as np
from threadpoolctl import threadpool_limits

from casadi_oed import Experiment, MASpectrum, WhiteSpectrum
from casadi_oed.demo import validation_design as step
from casadi_oed.demo.registry import available_steps
from casadi_oed.demo.run import DemoRun
from casadi_oed.design import (
    RobustPerformanceConstraint,
    duration,
    least_costly_design,
)
from casadi_oed.design.context import DesignContext, SolverState, prepared_terms
from casadi_oed.design.duration import cost_versus_duration, costless_duration
from casadi_oed.design.grid import representatives
from casadi_oed.design.problem import CompiledDesign, LeastCostlyProblem
from casadi_oed.design.robust_performance import PreparedRatio
from casadi_oed.errors import InfeasibleDesignError, SolverError
from casadi_oed.robustness import worst_case_performance
from casadi_oed.uncertainty import Ellipsoid, UncertaintyRegion

LENGTHS = [125, 250, 500, 1000, 2000, 4000]


# -- before: a fresh build per refinement round and per N ------------------------------


@contextmanager
def as_before() -> Iterator[None]:
    """The checks as they were: a bisection of ``costless_duration`` that
    evaluates the whole dense grid at every step."""
    passes = duration._noise_only_passes
    duration._noise_only_passes = lambda state, checked, noise, candidates=None: passes(
        state, checked, noise
    )
    try:
        yield
    finally:
        duration._noise_only_passes = passes


def rebuilt_design(experiment: Any, constraints: Any, spectrum: Any, cost: Any) -> Any:
    """``least_costly_design`` as it was: a new LeastCostlyProblem every round."""
    with as_before():
        return _rebuilt_design(experiment, constraints, spectrum, cost)


def _rebuilt_design(experiment: Any, constraints: Any, spectrum: Any, cost: Any) -> Any:
    constraints = list(constraints)
    history: list[list[float]] = []
    for _ in range(11):
        problem = LeastCostlyProblem(experiment, constraints, spectrum, cost, spare_frequencies=0)
        design = problem.solve()
        failing = [check.failing_omega for check in design.checks if not check.passed]
        if not failing:
            design.solver["refinements"] = history
            return design
        added = representatives(np.concatenate(failing))
        history.append(added.tolist())
        constraints = [c.add_frequencies(added) for c in constraints]
    raise SolverError("refinement did not converge", solver="refinement", status="not_converged")


def rebuilt_cost_versus_duration(
    experiment: Any, n_samples_values: Any, constraints: Any, spectrum: Any, cost: Any
) -> list[float]:
    """The cost-versus-N loop of ``cost_versus_duration`` around :func:`rebuilt_design`."""
    return _rebuilt_curve(experiment, n_samples_values, constraints, spectrum, cost)[0]


def _rebuilt_curve(
    experiment: Any, n_samples_values: Any, constraints: Any, spectrum: Any, cost: Any
) -> tuple[list[float], Any]:
    with as_before():
        costless = costless_duration(experiment, constraints)
    costs = []
    for n in n_samples_values:
        if costless is not None and n >= costless:
            costs.append(0.0)
            continue
        costs.append(
            rebuilt_design(experiment.with_samples(int(n)), constraints, spectrum, cost).cost
        )
    return costs, costless


def rebuilt_duration_to_match(
    target_cost: float, *, experiment: Any, constraints: Any, spectrum: Any, cost: Any,
    n_samples_start: int, n_samples_max: int = 10**6, rtol: float = 1e-6,
) -> tuple[int, Any]:  # fmt: skip
    """``duration_to_match``'s doubling and bisection around :func:`rebuilt_design`."""

    def solve(n: int) -> Any:
        return rebuilt_design(experiment.with_samples(int(n)), constraints, spectrum, cost)

    target = target_cost * (1.0 + rtol)
    low = high = n_samples_start
    design = solve(high)
    while design.cost > target:
        low, high = high, 2 * high
        if high > n_samples_max:
            raise InfeasibleDesignError("target not reached", constraint="target cost")
        design = solve(high)
    best = design
    while high - low > 1:
        middle = (low + high) // 2
        candidate = solve(middle)
        if candidate.cost <= target:
            high, best = middle, candidate
        else:
            low = middle
    return high, best


def _rebuilt_design_step_functions() -> dict[str, Callable[..., Any]]:
    def design(*, experiment: Any, constraints: Any, spectrum: Any, cost: Any) -> Any:
        return rebuilt_design(experiment, constraints, spectrum, cost)

    def curve(*, experiment: Any, n_samples_values: Any, spectrum: Any, constraints: Any,
              cost: Any) -> Any:  # fmt: skip
        from casadi_oed.design.duration import DurationStudy

        costs, costless = _rebuilt_curve(experiment, n_samples_values, constraints, spectrum,
                                         cost)  # fmt: skip
        return DurationStudy(np.asarray(n_samples_values), np.array(costs), [], costless)

    return {
        "least_costly_design": design,
        "duration_to_match": lambda target, **kw: rebuilt_duration_to_match(target, **kw),
        "cost_versus_duration": curve,
    }


# -- the straightforward grid solve -----------------------------------------------------


def straightforward(experiment: Any, constraint: Any, spectrum: Any, cost: Any) -> float:
    """One solve on the user's grid: P⁻¹ as a sum of constant matrices, constant LMIs.

    The whitening θ = θ_init + T δ is kept (without it Clarabel fails on this
    lightly damped plant); everything else is the direct transcription.
    """
    context = DesignContext.from_experiment(experiment, spectrum)
    noise, basis, transform = prepared_terms(context)
    state = SolverState(context, transform, parametric=False)
    k, m = noise.shape[0], basis.shape[0]
    white = [transform.T @ b @ transform for b in basis]
    coefficients = cp.Variable(m)
    information = transform.T @ noise @ transform + sum(
        coefficients[i] * (0.5 * (white[i] + white[i].T)) for i in range(m)
    )
    forms = constraint._forms(state)
    chi2 = constraint.chi2(k)
    multipliers = cp.Variable(len(forms), nonneg=True)
    ellipsoid = cp.bmat(
        [[information, np.zeros((k, 1))], [np.zeros((1, k)), -chi2 * np.ones((1, 1))]]
    )
    lmis = [multipliers[i] * (0.5 * (f + f.T)) - ellipsoid << 0 for i, f in enumerate(forms)]
    linear = cost.linear(context)
    problem = cp.Problem(
        cp.Minimize(linear @ coefficients), list(spectrum.positivity(coefficients)) + lmis
    )
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Solution may be inaccurate", UserWarning)
        problem.solve(solver=cp.CLARABEL)
    return float(linear @ coefficients.value)


# -- timing -------------------------------------------------------------------------------


class _PerCallWorstCase:
    """J_WC as computed before the region was prepared once: every evaluation builds
    the region and calls ``worst_case_performance`` (which checks the inputs, the
    nominal stability and whitens U again), and starts its iteration cold."""

    def __init__(self, region: UncertaintyRegion, controller: Any, measure: Any) -> None:
        self.region, self.controller, self.measure = region, controller, measure
        self.whitening = region.ellipsoid.whitening()

    def evaluate(self, grid: np.ndarray, start: Any = None) -> tuple[Any, np.ndarray]:
        del start  # no warm start: every evaluation starts afresh
        region = UncertaintyRegion(self.region.ellipsoid, self.region.structure)
        result = worst_case_performance(region, self.controller, grid, measure=self.measure)
        return result, np.zeros((np.size(grid), len(self.region.ellipsoid.center)))


def per_call_ratio_function(self: Any, context: Any, information: np.ndarray) -> Any:
    """The check's ω ↦ J_WC(ω)/γ(ω) as the library computed it before it prepared the
    region once (:class:`_PerCallWorstCase`)."""
    ellipsoid = Ellipsoid(context.theta, information, self.chi2(len(information)))
    region = UncertaintyRegion(ellipsoid, context.structure)
    return PreparedRatio(
        _PerCallWorstCase(region, self.controller, self.measure),
        lambda grid: self._bound().on(grid, lambda at: self.nominal(context, at)),
    )


@contextmanager
def per_call_checks() -> Iterator[None]:
    """The robust-performance check with :func:`per_call_ratio_function` inside."""
    library = RobustPerformanceConstraint._ratio_function
    RobustPerformanceConstraint._ratio_function = per_call_ratio_function
    try:
        yield
    finally:
        RobustPerformanceConstraint._ratio_function = library


def cpu(function: Callable[[], Any]) -> tuple[float, Any, float]:
    """CPU seconds of ``function()``, its value and its wall-clock seconds."""
    start, wall = time.process_time(), time.perf_counter()
    value = function()
    return time.process_time() - start, value, time.perf_counter() - wall


def interleaved(runs: dict[str, Callable[[], Any]], rounds: int) -> dict[str, list[Any]]:
    """Each run once per round, in turn; per run the list of (CPU seconds, value, wall
    seconds)."""
    results: dict[str, list[Any]] = {name: [] for name in runs}
    for index in range(rounds):
        for name, run in runs.items():
            results[name].append(cpu(run))
            print(f"  round {index + 1}: {name:42s} {results[name][-1][0]:8.2f} s", flush=True)
    return results


def report(results: dict[str, list[Any]], reference: str) -> None:
    """Medians of CPU and wall time and the ratios of each to ``reference``."""

    def medians(name: str) -> tuple[float, float]:
        values = results[name]
        return statistics.median(v[0] for v in values), statistics.median(v[2] for v in values)

    base = medians(reference)
    for name in results:
        median, wall = medians(name)
        print(
            f"  {name:42s} median {median:8.2f} s CPU   {reference} / this = "
            f"{base[0] / median:5.2f}x   (wall {wall:.2f} s, {base[1] / wall:5.2f}x)"
        )


def _landau_run(output: Path) -> DemoRun:
    """The demo's experiment, identification and validation steps at seed 0."""
    registry = available_steps()
    run = DemoRun(output, 0, 2000, np.random.default_rng(0))
    for name in ("experiment", "identification", "validation"):
        run.reports[name] = registry[name].run(run)
    return run


def _problem(run: DemoRun) -> tuple[Experiment, list[Any]]:
    omega, gamma = step.landau_requirement(run.estimate, run.controller)
    constraints = [
        RobustPerformanceConstraint(step.requirement_measure(), run.controller, gamma, omega)
    ]
    return (
        Experiment.from_estimate(
            run.estimate, step.DESIGN_LENGTH, controller_id=step.landau_controller()
        ),
        constraints,
    )


def part_refined(experiment: Any, constraints: list[Any], rounds: int) -> None:
    """1. least_costly_design end to end against the straightforward grid solve."""
    print("\n1. refined least_costly_design (MASpectrum(20), N = 500) against one "
          "straightforward grid solve")  # fmt: skip
    spectrum, cost = MASpectrum(step.SHAPED_LAGS), step.DESIGN_COST

    def fresh() -> Any:
        CompiledDesign.forget()
        return least_costly_design(experiment, constraints, spectrum, cost)

    results = interleaved(
        {
            "straightforward grid solve (no check)": lambda: straightforward(
                experiment, constraints[0], spectrum, cost
            ),
            "least_costly_design, compiling": fresh,
            "least_costly_design, compiled": lambda: least_costly_design(
                experiment, constraints, spectrum, cost
            ),
            "before: rebuilt every round": lambda: rebuilt_design(
                experiment, constraints, spectrum, cost
            ),
        },
        rounds,
    )
    report(results, "straightforward grid solve (no check)")
    design = results["least_costly_design, compiled"][0][1]
    before = results["before: rebuilt every round"][0][1]
    grid_cost = results["straightforward grid solve (no check)"][0][1]
    print(f"  refined cost {design.cost:.10g} after {len(design.solver['refinements'])} "
          f"refinements, working sets {design.solver['working_sets']} of "
          f"{constraints[0].omega.size} frequencies; grid-only cost {grid_cost:.10g} "
          "(lower: the grid misses peaks)")  # fmt: skip
    print(
        f"  before: cost {before.cost:.10g} after {len(before.solver['refinements'])} "
        f"refinements; relative difference {abs(design.cost / before.cost - 1):.2e}"
    )
    for name, found in (("after", design), ("before", before)):
        added = [np.round(r, 5).tolist() for r in found.solver["refinements"]]
        print(f"  frequencies added per round, {name}: {added}")
        worst, at = finest_ratio(experiment, constraints[0], spectrum, found)
        print(f"  {name}: J_WC/γ on the check grid {found.checks[0].ratio:.8f}, on "
              f"{FINE_POINTS} points {worst:.8f} (at ω = {at:.5f})")  # fmt: skip


#: The independent look at a design: J_WC/γ on this many equally spaced frequencies.
FINE_POINTS = 200_001


def finest_ratio(
    experiment: Any, constraint: Any, spectrum: Any, design: Any
) -> tuple[float, float]:
    """The largest J_WC/γ of ``design`` over :data:`FINE_POINTS` frequencies spanning
    the constraint's grid (200 times the check grid), and where it is."""
    context = DesignContext.from_experiment(experiment, spectrum)
    fine = np.linspace(constraint.omega.min(), constraint.omega.max(), FINE_POINTS)
    ratio = constraint._ratio_function(context, design.information)(fine)
    return float(ratio.max()), float(fine[np.argmax(ratio)])


def part_curve(experiment: Any, constraints: list[Any], rounds: int) -> None:
    """2. the cost-versus-N curve, compiled once against rebuilt every solve."""
    print(f"\n2. cost versus N (N = {LENGTHS}), MASpectrum(20)")
    spectrum, cost = MASpectrum(step.SHAPED_LAGS), step.DESIGN_COST

    def after() -> list[float]:
        CompiledDesign.forget()
        study = cost_versus_duration(experiment, LENGTHS, constraints, spectrum, cost)
        return study.cost.tolist()

    results = interleaved(
        {
            "before: rebuilt every solve": lambda: rebuilt_cost_versus_duration(
                experiment, LENGTHS, constraints, spectrum, cost
            ),
            "after: compiled once": after,
        },
        rounds,
    )
    report(results, "before: rebuilt every solve")
    before, now = (np.array(results[name][0][1]) for name in results)
    difference = np.max(np.abs(now - before) / np.maximum(np.abs(before), 1e-300))
    print(f"  costs {now.round(6).tolist()}; largest relative difference {difference:.2e}")


def part_step(run: DemoRun, rounds: int) -> None:
    """3. the demo's design step with the library's functions against the rebuilt ones."""
    print("\n3. the main job's design step (casadi-oed demo --steps design --seed 0)")
    library = {name: getattr(step, name) for name in _rebuilt_design_step_functions()}
    state = {"rng": run.rng.bit_generator.state}

    def design_step(functions: dict[str, Callable[..., Any]]) -> dict[str, Any]:
        run.rng.bit_generator.state = state["rng"]
        CompiledDesign.forget()
        for name, function in functions.items():
            setattr(step, name, function)
        try:
            return step.design_step(run)
        finally:
            for name, function in library.items():
                setattr(step, name, function)

    results = interleaved(
        {
            "before: rebuilt every solve": lambda: design_step(_rebuilt_design_step_functions()),
            "after: compiled once": lambda: design_step(library),
            "compiled once, checks per call": lambda: per_call(lambda: design_step(library)),
        },
        rounds,
    )
    report(results, "before: rebuilt every solve")
    report(
        {
            name: results[name]
            for name in ("compiled once, checks per call", "after: compiled once")
        },
        "compiled once, checks per call",
    )
    before, now, checks = (results[name][0][1] for name in results)
    shaped = (now["shaped"]["cost"], before["shaped"]["cost"])
    print(f"  shaped cost relative difference after/before {abs(shaped[0] / shaped[1] - 1):.2e}")
    print(f"  checks per call: white needs N = {checks['white_noise_length_to_match']}, shaped "
          f"cost {checks['shaped']['cost']!r}")  # fmt: skip
    print(f"  white needs N = {now['white_noise_length_to_match']} (before: "
          f"{before['white_noise_length_to_match']}); shaped cost {now['shaped']['cost']!r} "
          f"(before: {before['shaped']['cost']!r})")  # fmt: skip


def per_call(function: Callable[[], Any]) -> Any:
    """``function()`` with the per-call robust-performance check."""
    with per_call_checks():
        return function()


def part_checks(experiment: Any, constraints: list[Any], rounds: int) -> None:
    """4. the a-posteriori checks of the design step's designs, prepared against per call."""
    print("\n4. the dense checks and peak searches of the design step (replayed)")
    recorded: list[tuple[Any, Any, Any, np.ndarray]] = []
    library = RobustPerformanceConstraint.check

    def record(self: Any, context: Any, information: np.ndarray) -> Any:
        facts = SimpleNamespace(theta=context.theta.copy(), structure=context.structure)
        recorded.append((self, facts, information.copy(), library(self, facts, information)))
        return recorded[-1][3]

    RobustPerformanceConstraint.check = record
    try:
        for spectrum in (MASpectrum(step.SHAPED_LAGS), WhiteSpectrum()):
            CompiledDesign.forget()
            least_costly_design(experiment, constraints, spectrum, step.DESIGN_COST)
    finally:
        RobustPerformanceConstraint.check = library

    def replay() -> list[Any]:
        return [c.check(facts, info) for c, facts, info, _ in recorded]

    results = interleaved(
        {"before: per call": lambda: per_call(replay), "after: region prepared once": replay},
        rounds,
    )
    report(results, "before: per call")
    gaps = [
        _check_difference(a, b)
        for a, b in zip(results["before: per call"][0][1], replay(), strict=True)
    ]
    print(f"  {len(recorded)} checks (both designs, every refinement round); same verdicts: "
          f"{all(g[0] for g in gaps)}; largest relative difference of the worst ratio "
          f"{max(g[1] for g in gaps):.1e}, of the located peaks {max(g[2] for g in gaps):.1e} "
          "(the peak searches start their iterations warm: equal to the certified 1e-12, "
          "peaks located to the search's 1e-6 of a grid step)")  # fmt: skip


def _check_difference(first: Any, second: Any) -> tuple[bool, float, float]:
    """(same passed flag and number of peaks, relative difference of the worst ratio,
    largest relative difference of the located peaks) of two checks."""
    same = first.passed == second.passed and first.failing_omega.size == second.failing_omega.size
    worst = abs(first.ratio / second.ratio - 1.0)
    peaks = (
        float(np.max(np.abs(first.failing_omega / second.failing_omega - 1.0), initial=0.0))
        if same
        else np.inf
    )
    return same, worst, peaks


def main() -> None:
    """Run the four comparisons (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="parts 1, 2 and 4, 2 rounds")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of parts 2, 3 and 4")
    parser.add_argument(
        "--parts", type=int, nargs="+", default=[1, 2, 3, 4], help="which parts to run"
    )
    parser.add_argument(
        "--blas-threads", type=int, default=1, help="BLAS threads of every path (default 1)"
    )
    arguments = parser.parse_args()
    if arguments.blas_threads < 1 or arguments.rounds < 1:
        parser.error("--blas-threads and --rounds must be at least 1")
    unknown = set(arguments.parts) - {1, 2, 3, 4}
    if unknown:
        parser.error(f"--parts are 1, 2, 3 and 4, got {sorted(unknown)}")
    parts = set(arguments.parts) - ({3} if arguments.quick else set())
    print(f"BLAS threads: {arguments.blas_threads}")
    with threadpool_limits(limits=arguments.blas_threads, user_api="blas"):
        _run(parts, arguments)


def _run(parts: set[int], arguments: argparse.Namespace) -> None:
    with tempfile.TemporaryDirectory() as folder:
        run = _landau_run(Path(folder))
        experiment, constraints = _problem(run)
        if 1 in parts:
            part_refined(experiment, constraints, 2 if arguments.quick else 3)
        if 2 in parts:
            part_curve(experiment, constraints, arguments.rounds)
        if 4 in parts:
            part_checks(experiment, constraints, arguments.rounds + 1)
        if 3 in parts:
            part_step(run, arguments.rounds)


if __name__ == "__main__":
    main()
