"""Build once, re-solve often: the cost of a least costly design and of its re-solves.

What is measured
----------------
The Landau flexible transmission (case C1, ARX(4, 2, 3), k = 6 parameters,
σ_e² = 0.1, :func:`casadi_oed.cases.landau_plant`) identified in closed loop under
C_id = :func:`casadi_oed.cases.landau_controller`, N = 500 samples, excitation an
MA spectrum with M = 30 coefficients (:class:`casadi_oed.MASpectrum`), cost the
excitation-induced output power (``ExcitationCost()``), and one
``RobustPerformanceConstraint``: the four-block measure (6.12) of the controller
C = ``landau_controller()`` itself must stay below γ = 1.2 × its nominal peak
(3.66 at 0.36 rad/sample, so γ = 4.39) for every θ in the 95 % ellipsoid, on 200
frequencies ``np.linspace(1e-3, π, 200)``: one 7 × 7 LMI (7.6) per frequency.

Timed (``time.perf_counter``, seconds):

* **build**: ``LeastCostlyProblem(...)`` ("construct": the information terms
  (6.6) by quadrature, the whitening, the constraint forms and the cvxpy
  expression tree), then the first ``solve(check=False)``. cvxpy compiles lazily,
  so the first solve holds the compilation. Every ``cvxpy.Problem.solve`` the
  library makes is recorded (the instance's ``solve`` is wrapped; no library code
  is changed): cvxpy's ``compilation_time`` of each attempt, the rest of each
  attempt as solver time (Clarabel, or the SCS fallback of
  ``LeastCostlyProblem._solve_with_fallback``, with cvxpy's interface, a few ms),
  and the status and iterations. Last comes the a-posteriori check (the exact
  worst case on the 10× denser grid, 2000 frequencies), timed on its own by
  calling every constraint's ``check``, which is all ``solve(check=True)`` adds
  to ``solve(check=False)``;
* **re-solve** for a perturbed θ_init on the same problem: ``update(θ_init)``
  (new numbers in the cvxpy Parameters, no recompilation), then
  ``solve(check=False)`` split the same way, then the check. The sum is
  ``solve(θ_init, check=True)``, which is also timed end to end on its own;
* **fresh build** at the same perturbed θ_init, for comparison, both as above
  and with ``parametric=False`` (constants instead of Parameters, what
  ``least_costly_design`` builds: it compiles faster but cannot be re-solved).

The perturbed θ_init are θ0 + σ ∘ z, with z standard normal (seeded) and σ the
standard deviations of a 500-sample closed-loop experiment with unit white
excitation (``casadi_oed.information.information_matrix``). A draw is rejected
(and counted) if C does not stabilise it or its nominal four-block peak is not
below γ (the design is then infeasible). The table gives the median over
``--repeats`` draws (the build at θ0 is done once); the ratios are of the
"total" rows. Then every design is listed: its time, cost, solver attempts and
its margin max J_WC/γ on the design grid and on the dense check grid (≤ 1
passes; the check allows 1 + 1e-6): a margin of 1 on the grid but above 1 on the
dense grid is a violation between the 200 frequencies (what
``least_costly_design`` refines), not a solver inaccuracy. A fresh build and a
re-solve at the same θ_init solve the same problem, so their costs must agree to
the solver's accuracy; the largest relative difference is printed.

The machine is shared with other jobs: absolute times vary by tens of percent
between runs. An SCS fallback (Clarabel "NumericalError") costs 40–130 s and
appears in the per-design lines; the medians hide it.

How to run
----------
::

    python benchmarks/bench_design.py             # k = 6, M = 30, 200 freq.; 1-6 min
    python benchmarks/bench_design.py --quick     # M = 10, 50 freq., 2 re-solves; 5 s
    python benchmarks/bench_design.py --profile   # also cProfile one build and one re-solve

``--repeats``, ``--scale`` (perturbation in units of σ) and ``--seed`` change the
re-solves.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from casadi_oed.cases import landau_controller, landau_plant
from casadi_oed.design import Design, LeastCostlyProblem
from casadi_oed.design.constraints import (
    SEED_RADIUS_FACTOR,
    ExcitationCost,
    RobustPerformanceConstraint,
)
from casadi_oed.errors import OEDError
from casadi_oed.experiment import Experiment, Plant
from casadi_oed.information import information_matrix
from casadi_oed.measures import FourBlock
from casadi_oed.polynomials import controller_response
from casadi_oed.robustness import worst_case_performance
from casadi_oed.spectra import MASpectrum
from casadi_oed.uncertainty import Ellipsoid, UncertaintyRegion, chi2_quantile

N_SAMPLES = 500
GAMMA_FACTOR = 1.2
FULL = {"M": 30, "n_omega": 200, "repeats": 5}
QUICK = {"M": 10, "n_omega": 50, "repeats": 2}

# (file fragment, function) -> label: cumulative times the profile summary reports.
PROFILE_PHASES = {
    ("casadi_oed/design.py", "information_terms"): "information terms (6.6), quadrature",
    ("casadi_oed/design_constraints.py", "linear"): "cost J_r, quadrature",
    ("casadi_oed/design_constraints.py", "_forms"): "LMI forms N - γ²D (7.6)",
    ("casadi_oed/design.py", "_build"): "cvxpy expression tree (+ forms, cost)",
    ("cvxpy/problems/problem.py", "get_problem_data"): "cvxpy compilation",
    ("cvxpy/reductions/dcp2cone/cone_matrix_stuffing.py", "apply"): "  of which matrix stuffing",
    ("conic_solvers/clarabel_conif.py", "solve_via_data"): "Clarabel",
    ("conic_solvers/scs_conif.py", "solve_via_data"): "SCS (fallback)",
    ("casadi_oed/design_constraints.py", "check"): "a-posteriori check (dense grid)",
}

ROWS = (
    "construct",
    "update",
    "solve(check=False)",
    "  cvxpy compile",
    "  Clarabel",
    "  SCS fallback",
    "check",
    "total",
    "solve(θ, check=True)",
)


@dataclass
class Setup:
    """The design problem's ingredients (everything but θ_init)."""

    structure: Any
    theta0: np.ndarray
    noise_variance: float
    controller: Any
    measure: FourBlock
    omega: np.ndarray
    gamma: float
    M: int

    def constraint(self) -> RobustPerformanceConstraint:
        # Bombois (2013)'s (7.5) radius: the timings in benchmarks/README.md were taken with it.
        return RobustPerformanceConstraint(
            self.measure, self.controller, self.gamma, self.omega, radius_factor=SEED_RADIUS_FACTOR
        )

    def problem(self, theta: np.ndarray, parametric: bool = True) -> LeastCostlyProblem:
        return LeastCostlyProblem(
            Experiment(
                self.structure,
                theta,
                self.noise_variance,
                N_SAMPLES,
                controller_id=self.controller,
                setting="closed",
            ),
            [self.constraint()],
            MASpectrum(self.M),
            ExcitationCost(),
            parametric=parametric,
        )

    def nominal(self, theta: np.ndarray) -> np.ndarray:
        """The four-block measure of the model θ with C, on the design grid."""
        ratio = self.measure.ratio(
            self.omega,
            controller_response(self.controller, self.omega),
            self.structure.plant_fraction(self.omega),
        )
        return ratio.evaluate(theta)


def make_setup(M: int, n_omega: int) -> Setup:
    plant = landau_plant()
    omega = np.linspace(1e-3, np.pi, n_omega)
    controller = landau_controller()
    setup = Setup(
        plant.structure, plant.theta, plant.noise_variance, controller, FourBlock(), omega, 1.0, M
    )
    setup.gamma = GAMMA_FACTOR * float(setup.nominal(setup.theta0).max())
    return setup


def perturbations(setup: Setup, count: int, scale: float, seed: int) -> tuple[list, int]:
    """``count`` admissible θ0 + scale σ ∘ z and the number of rejected draws."""
    information = information_matrix(
        Experiment(
            setup.structure,
            setup.theta0,
            setup.noise_variance,
            N_SAMPLES,
            controller_id=setup.controller,
        ),
        1.0,
    )
    sigma = np.sqrt(np.diag(np.linalg.inv(information)))
    rng = np.random.default_rng(seed)
    accepted, rejected = [], 0
    while len(accepted) < count:
        if rejected > 100 * count:
            raise RuntimeError("almost every perturbation is infeasible; lower --scale")
        theta = setup.theta0 + scale * sigma * rng.standard_normal(sigma.size)
        try:
            Experiment.from_plant(
                Plant(setup.structure, theta, setup.noise_variance),
                N_SAMPLES,
                controller_id=setup.controller,
                setting="closed",
            )
        except OEDError:
            rejected += 1
            continue
        if np.max(setup.nominal(theta)) >= setup.gamma:
            rejected += 1
            continue
        accepted.append(theta)
    return accepted, rejected


def timed(function: Callable[[], Any]) -> tuple[Any, float]:
    start = time.perf_counter()
    value = function()
    return value, time.perf_counter() - start


def quiet(function: Callable[[], Any]) -> Any:
    # Clarabel's "AlmostSolved" makes cvxpy warn; the status is recorded anyway.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return function()


class SolveLog:
    """Records every ``cvxpy.Problem.solve`` the library makes on one design problem.

    ``LeastCostlyProblem.solve`` tries Clarabel and falls back to SCS; wrapping the
    instance's ``solve`` (the library is not touched) gives, per attempt, the
    solver, its status ("error" when cvxpy raises), the wall time, cvxpy's
    compilation time (``Problem.compilation_time``, public) and the iterations.
    """

    def __init__(self, problem: LeastCostlyProblem) -> None:
        self.attempts: list[dict[str, Any]] = []
        inner = problem.problem
        original = inner.solve

        def solve(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            status, iterations = "error", 0
            try:
                value = original(*args, **kwargs)
                status, iterations = inner.status, inner.solver_stats.num_iters or 0
                return value
            finally:
                self.attempts.append(
                    {
                        "solver": str(kwargs.get("solver", args[0] if args else "?")),
                        "status": status,
                        "wall": time.perf_counter() - start,
                        "compile": float(inner.compilation_time or 0.0),
                        "iterations": int(iterations),
                    }
                )

        inner.solve = solve

    def since(self, start: int) -> dict[str, Any]:
        """Times per phase of the attempts from index ``start`` on."""
        attempts = self.attempts[start:]
        parts = {"  cvxpy compile": sum(a["compile"] for a in attempts)}
        for solver, row in (("CLARABEL", "  Clarabel"), ("SCS", "  SCS fallback")):
            parts[row] = sum(a["wall"] - a["compile"] for a in attempts if a["solver"] == solver)
        parts["attempts"] = ", ".join(
            f"{a['solver']} {a['status']} ({a['iterations']} it, {a['wall']:.1f} s)"
            for a in attempts
        )
        return parts


def solve_parts(problem: LeastCostlyProblem, log: SolveLog) -> tuple[Design, dict[str, Any]]:
    """``problem.solve(check=False)`` timed and split, then the check timed on its own."""
    start = len(log.attempts)
    design, total = timed(lambda: quiet(lambda: problem.solve(check=False)))
    checks, check_time = timed(
        lambda: [c.check(problem.state, design.information) for c in problem.constraints]
    )
    design.checks = checks
    return design, {"solve(check=False)": total, **log.since(start), "check": check_time}


def grid_margin(setup: Setup, design: Design) -> float:
    """max J_WC/γ on the design grid itself (the check uses a 10× denser grid)."""
    k = setup.structure.n_params
    ellipsoid = Ellipsoid(design.theta_init, design.information, chi2_quantile(0.95, k))
    worst = worst_case_performance(
        UncertaintyRegion(ellipsoid, setup.structure),
        setup.controller,
        setup.omega,
        measure=setup.measure,
    )
    return float(np.max(worst.value) / setup.gamma)


def summary(setup: Setup, design: Design, times: dict[str, Any]) -> dict[str, Any]:
    return {
        "times": times,
        "cost": design.cost,
        "grid margin": grid_margin(setup, design),
        "dense margin": max(design.ratios.values()),
        "passed": design.passed,
    }


def build(
    setup: Setup, theta: np.ndarray, parametric: bool = True
) -> tuple[LeastCostlyProblem, SolveLog, dict[str, Any]]:
    problem, construct = timed(lambda: setup.problem(theta, parametric))
    log = SolveLog(problem)
    design, parts = solve_parts(problem, log)
    times = {"construct": construct, **parts}
    times["total"] = construct + parts["solve(check=False)"] + parts["check"]
    return problem, log, summary(setup, design, times)


def resolve(
    setup: Setup, problem: LeastCostlyProblem, log: SolveLog, theta: np.ndarray
) -> dict[str, Any]:
    _, update = timed(lambda: problem.update(theta))
    design, parts = solve_parts(problem, log)
    times = {"update": update, **parts}
    times["total"] = update + parts["solve(check=False)"] + parts["check"]
    run = summary(setup, design, times)
    start = len(log.attempts)
    _, times["solve(θ, check=True)"] = timed(lambda: quiet(lambda: problem.solve(theta)))
    run["end to end"] = log.since(start)["attempts"]
    return run


def median_times(runs: list[dict[str, Any]]) -> dict[str, float]:
    keys = [key for key in runs[0]["times"] if key != "attempts"]
    return {key: statistics.median(run["times"][key] for run in runs) for key in keys}


def print_table(columns: dict[str, dict[str, float]]) -> None:
    names = list(columns)
    print(f"{'time [s]':<22}" + "".join(f"{name:>20}" for name in names))
    for row in ROWS:
        cells = "".join(
            f"{columns[name][row]:>20.3f}" if row in columns[name] else f"{'–':>20}"
            for name in names
        )
        print(f"{row:<22}{cells}")


def print_designs(label: str, runs: list[dict[str, Any]]) -> None:
    for i, run in enumerate(runs):
        print(
            f"  {label} {i}: {run['times']['total']:6.2f} s, cost {run['cost']:.6g}, margin grid "
            f"{run['grid margin']:.6f} / dense {run['dense margin']:.6f} "
            f"({'passed' if run['passed'] else 'FAILED'}); {run['times']['attempts']}"
        )
        if "end to end" in run:
            print(f"  {' ' * len(label)}    solve(θ, check=True) again: {run['end to end']}")


def print_profile(label: str, profiler: cProfile.Profile, top: int) -> None:
    stats = pstats.Stats(profiler)
    total = stats.total_tt
    print(f"\ncProfile, {label}: {total:.2f} s under the profiler")
    for (fragment, function), name in PROFILE_PHASES.items():
        cumulative = [
            entry[3]
            for (path, _, func), entry in stats.stats.items()
            if func == function and path.replace("\\", "/").endswith(fragment)
        ]
        if cumulative:
            seconds = max(cumulative)
            print(f"  {name:<42}{seconds:>8.2f} s {100 * seconds / total:>5.1f} %")
    stream = io.StringIO()
    pstats.Stats(profiler, stream=stream).sort_stats("tottime").print_stats(top)
    lines = [line for line in stream.getvalue().splitlines() if line.strip()]
    start = next(i for i, line in enumerate(lines) if line.lstrip().startswith("ncalls"))
    print("  top functions by own time:")
    for line in lines[start : start + top + 1]:
        print("   " + line.replace(sys.prefix + "/lib/", "").replace("site-packages/", ""))


def profile(setup: Setup, theta: np.ndarray, top: int) -> None:
    """cProfile one build (+ solve with check) and one re-solve (with check)."""
    profiler = cProfile.Profile()
    profiler.enable()
    quiet(lambda: setup.problem(setup.theta0).solve())
    profiler.disable()
    print_profile("build: LeastCostlyProblem(θ0) + solve()", profiler, top)
    problem = setup.problem(setup.theta0)
    quiet(lambda: problem.solve(check=False))  # compiled outside the profiler
    profiler = cProfile.Profile()
    profiler.enable()
    quiet(lambda: problem.solve(theta))
    profiler.disable()
    print_profile("re-solve: solve(θ_init) on the built problem", profiler, top)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="M = 10, 50 frequencies")
    parser.add_argument("--repeats", type=int, help="re-solves (default 5, quick 2)")
    parser.add_argument("--scale", type=float, default=1.0, help="perturbation in σ units")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--profile", action="store_true", help="cProfile a build and a re-solve")
    parser.add_argument("--top", type=int, default=8, help="profile rows shown")
    args = parser.parse_args(argv)
    config = dict(QUICK if args.quick else FULL)
    if args.repeats is not None:
        config["repeats"] = args.repeats
    setup = make_setup(config["M"], config["n_omega"])
    print(
        f"Landau ARX(4,2,3), k = {setup.structure.n_params}, closed loop with "
        f"landau_controller(), N = {N_SAMPLES}, MASpectrum({setup.M}), ExcitationCost() "
        f"(output power); cvxpy {cp.__version__}"
    )
    print(
        f"RobustPerformanceConstraint(FourBlock(), C = landau_controller(), "
        f"γ = {GAMMA_FACTOR} × {setup.gamma / GAMMA_FACTOR:.4f} = {setup.gamma:.4f}, "
        f"{setup.omega.size} frequencies in [1e-3, π]), check on {10 * setup.omega.size}"
    )
    thetas, rejected = perturbations(setup, config["repeats"], args.scale, args.seed)
    print(
        f"θ_init for re-solves: θ0 + {args.scale:g} σ ∘ z, {len(thetas)} accepted, "
        f"{rejected} rejected (unstable loop or nominal peak ≥ γ); seed {args.seed}"
    )

    problem, log, first = build(setup, setup.theta0)
    resolved = [resolve(setup, problem, log, theta) for theta in thetas]
    fresh = [build(setup, theta)[2] for theta in thetas]
    constant = [build(setup, theta, parametric=False)[2] for theta in thetas]

    re_solve = median_times(resolved)
    columns = {
        "build θ0": first["times"],
        "re-solve (med.)": re_solve,
        "fresh build (med.)": median_times(fresh),
        "fresh, constants": median_times(constant),
    }
    print("\nfresh build: LeastCostlyProblem at the re-solve's θ_init; 'constants': with")
    print("parametric=False, as least_costly_design builds it (cannot be re-solved)\n")
    print_table(columns)

    def ratio(column: str, check: bool = True) -> str:
        times = columns[column]
        numerator = times["total"] - (0.0 if check else times["check"])
        denominator = re_solve["total"] - (0.0 if check else re_solve["check"])
        return f"{numerator / denominator:.2f}"

    print(
        f"\nratio build / re-solve: {ratio('build θ0')} ({first['times']['total']:.2f} s / "
        f"{re_solve['total']:.2f} s); at the same θ_init: fresh build / re-solve "
        f"{ratio('fresh build (med.)')}, fresh with constants / re-solve "
        f"{ratio('fresh, constants')}"
    )
    print(
        f"without the check: build / re-solve {ratio('build θ0', False)}, fresh / re-solve "
        f"{ratio('fresh build (med.)', False)}, constants / re-solve "
        f"{ratio('fresh, constants', False)}"
    )
    print("\nDesigns (total time, cost, margin max J_WC/γ, the solver attempts):")
    print_designs("build θ0   ", [first])
    print_designs("re-solve   ", resolved)
    print_designs("fresh build", fresh)
    print_designs("constants  ", constant)
    difference = max(
        abs(a["cost"] - b["cost"]) / abs(b["cost"])
        for runs in (fresh, constant)
        for a, b in zip(resolved, runs, strict=True)
    )
    print(f"largest relative cost difference re-solve vs fresh builds: {difference:.2e}")
    if args.profile:
        profile(setup, thetas[0], args.top)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
