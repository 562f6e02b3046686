"""Speed and accuracy of casadi-oed's OE and BJ identification against two references.

What is measured
----------------
Two test systems, each simulated in open loop with a unit-variance white Gaussian
input and white Gaussian noise of variance 0.1:

* OE: y = B/F u + e, with B = z⁻¹(1 + 0.5 z⁻¹), F = 1 − 1.5 z⁻¹ + 0.7 z⁻²
  (poles 0.75 ± 0.37j, modulus 0.84), θ0 = [b1, b2, f1, f2] = [1, 0.5, −1.5, 0.7];
* BJ: the same plant with H = C/D, C = 1 + 0.3 z⁻¹, D = 1 − 0.5 z⁻¹,
  θ0 = [b1, b2, c1, d1, f1, f2] = [1, 0.5, 0.3, −0.5, −1.5, 0.7].

For N = 10³, 10⁴, 10⁵ every method gets the same data sets (seed s of size N is
drawn from ``numpy.random.default_rng((s, N))``: the input first, then the noise):

* ``ours``: ``casadi_oed.identify(structure, data)``, end to end (linear start,
  Gauss–Newton, covariance, informativity check);
* ``ours, given start``: ``identify(..., theta_init=x0)`` with x0 the start
  ``casadi_oed.initialisation.initial_estimate`` computes (what ``identify`` uses
  by default), i.e. the iteration and the covariance without the start;
* ``start``: ``initial_estimate`` alone;
* ``bare lm, IV start``: ``scipy.optimize.least_squares(residual, x0, method="lm")``
  with residual(θ) = lfilter(D, C, y − lfilter(B, F, u)) (C = D = 1 for OE), a
  finite-difference Jacobian and default tolerances: no covariance, no stability
  or informativity checks — the floor for this criterion;
* ``bare lm, zero start``: the same from θ = 0 (B = 0, C = D = F = 1), SIPPY's start;
* ``SIPPY``: sippy-unipi's ``system_identification(y, u, "OE" | "BJ", ...)``
  (IPOPT on a multiple-shooting formulation with N or 3N auxiliary variables).
  Its delay convention: ``OE_orders=[nb, nf, nk − 1]`` and
  ``BJ_orders=[nb, nc, nd, nf, nk − 1]`` (its delay 0 already means one sample of
  delay, checked on noise-free data); its coefficients are read back from the
  returned model's NUMERATOR/DENOMINATOR (in powers of z, leading 1 first) into θ
  order [b; c; d; f].

Reported per method: the time in seconds (best of ``--repeats`` rounds on seed
0, each round calling every fast method once, so bursts of load from other
processes hit all of them alike; SIPPY is run once per seed and its seed-0 time
is reported), the median and the maximum over seeds of ‖θ̂ − θ0‖₂ (one
realisation is too noisy to rank methods), the median over seeds of the excess
criterion (V(θ̂) − V*)/V*, where V(θ) = Σ ε²(t, θ) is the zero-initial-condition
prediction-error criterion that ours and the bare fit minimise and V* the
smallest value any method reached on that data set (it shows how completely each
optimiser converged, independently of the noise), and the failed runs: those
whose predictor is unstable (a root of C or F on or outside the unit circle, V
infinite). The summary gives the time ratios ours/bare (end to end: ours against
start + bare; iteration: ours-given-start against bare), SIPPY/ours and the
error ratios, then the log–log slope of time against N (1 = linear growth).

SIPPY needs 80–130 s (OE) and 300–450 s (BJ) at N = 10⁵ on a 2-core machine,
depending on load, so above N = 10⁴ it runs on ``--sippy-seeds-large`` seeds only
(default 1); its error ratio is then taken on those common seeds.

Timings depend on the BLAS threads: on a 2-core machine shared with other jobs,
multi-threaded OpenBLAS makes the tall least-squares solves of the linear start
over 20× slower than one thread (median 63 ms against 2.3 ms for a 10⁴ × 20
lstsq, measured under load). The header prints the CPU count,
``OPENBLAS_NUM_THREADS`` and the load average; set the variable in the shell (the
script does not touch it) for stable numbers.

How to run
----------
::

    python benchmarks/bench_identification.py            # full run, 7-11 min with SIPPY
    python benchmarks/bench_identification.py --quick    # N up to 10⁴, no SIPPY, seconds
    python benchmarks/bench_identification.py --profile  # also cProfile ours at the largest N
    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_identification.py   # one BLAS thread

SIPPY is optional (``pip install casadi-oed[bench]``); without it the SIPPY rows
are skipped and the script says so. ``bench_identify_speed.py`` times ``identify``
against an older checkout of itself and against the bare fits, in CPU time.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import io
import os
import pstats
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.initialisation import initial_estimate

try:
    from sippy_unipi import system_identification as sippy_identification
except ImportError:  # optional peer: the benchmark still runs without it
    sippy_identification = None

NOISE_VARIANCE = 0.1
FULL_SIZES = (1_000, 10_000, 100_000)
QUICK_SIZES = (1_000, 10_000)
SIPPY_ALL_SEEDS_MAX_N = 10_000

OURS = "ours"
OURS_GIVEN_START = "ours, given start"
START = "start"
BARE_IV = "bare lm, IV start"
BARE_ZERO = "bare lm, zero start"
SIPPY = "SIPPY"
METHODS = (OURS, OURS_GIVEN_START, START, BARE_IV, BARE_ZERO, SIPPY)

# casadi_oed functions whose cumulative time the profile reports (nested: the
# first is the whole call, _arma and _instrumental_oe are inside initial_estimate).
PROFILE_PHASES = {
    "identify": "whole call",
    "initial_estimate": "linear start",
    "_instrumental_oe": "  of which IV for B, F",
    "_arma": "  of which Hannan-Rissanen for C, D",
    "gauss_newton": "iteration",
    "filter_errors": "every eps (and psi) evaluation, line search included",
    "check_informative": "informativity check",
}


@dataclass(frozen=True)
class TestSystem:
    """A true system and the SIPPY call that fits the same structure."""

    name: str
    structure: oed.PolynomialStructure
    theta0: np.ndarray

    @property
    def plant(self) -> oed.Plant:
        return oed.Plant(self.structure, self.theta0, NOISE_VARIANCE)

    def sippy_arguments(self) -> dict[str, Any]:
        """Keyword arguments of sippy's system_identification for this structure."""
        s = self.structure
        delay = s.nk - 1  # SIPPY's delay 0 is our nk = 1
        if s.nc == 0 and s.nd == 0:
            return {"id_method": "OE", "OE_orders": [s.nb, s.nf, delay]}
        return {"id_method": "BJ", "BJ_orders": [s.nb, s.nc, s.nd, s.nf, delay]}


SYSTEMS = (
    TestSystem("OE", oed.OE(nb=2, nf=2, nk=1), np.array([1.0, 0.5, -1.5, 0.7])),
    TestSystem(
        "BJ",
        oed.BJ(nb=2, nc=1, nd=1, nf=2, nk=1),
        np.array([1.0, 0.5, 0.3, -0.5, -1.5, 0.7]),
    ),
)


@dataclass
class Result:
    """Timing and per-seed estimates of one method on one (system, N)."""

    time: float = float("nan")
    thetas: dict[int, np.ndarray] = field(default_factory=dict)
    work: list[int] = field(default_factory=list)
    note: str = ""


def make_data(system: TestSystem, n: int, seed: int) -> oed.Dataset:
    """Seed ``seed`` of size ``n``: unit white input, then the noise, from one generator."""
    rng = np.random.default_rng((seed, n))
    u = rng.standard_normal(n)
    return oed.simulate(system.plant, u, rng=rng)


def interleaved_best_times(
    functions: dict[str, Callable[[], Any]], repeats: int
) -> dict[str, float]:
    """Smallest wall-clock time of each function over ``repeats`` rounds.

    Each round calls every function once, so a burst of load from other processes
    hits all methods alike instead of one method's whole series.
    """
    best = dict.fromkeys(functions, float("inf"))
    for _ in range(repeats):
        for name, function in functions.items():
            start = time.perf_counter()
            function()
            best[name] = min(best[name], time.perf_counter() - start)
    return best


class BareResidual:
    """ε(θ) = D/C (y − B/F u) by two lfilter calls, counting its evaluations."""

    def __init__(self, structure: oed.PolynomialStructure, data: oed.Dataset) -> None:
        self.u, self.y = data.u, data.y
        s = structure
        self.nk, self.nb, self.nc, self.nd, self.nf = s.nk, s.nb, s.nc, s.nd, s.nf
        self.evaluations = 0

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        self.evaluations += 1
        nb, nc, nd = self.nb, self.nc, self.nd
        b = np.concatenate([np.zeros(self.nk), theta[:nb]])
        c = np.concatenate([[1.0], theta[nb : nb + nc]])
        d = np.concatenate([[1.0], theta[nb + nc : nb + nc + nd]])
        f = np.concatenate([[1.0], theta[nb + nc + nd :]])
        v = self.y - lfilter(b, f, self.u)
        return lfilter(d, c, v) if (nc or nd) else v


def bare_fit(
    structure: oed.PolynomialStructure, data: oed.Dataset, x0: np.ndarray
) -> tuple[np.ndarray, int]:
    """Unchecked Levenberg–Marquardt fit; returns θ̂ and the residual evaluations."""
    residual = BareResidual(structure, data)
    solution = least_squares(residual, x0, method="lm")
    return solution.x, residual.evaluations


def sippy_fit(system: TestSystem, data: oed.Dataset) -> tuple[np.ndarray, str]:
    """SIPPY's OE/BJ estimate in our θ order and whatever it printed."""
    assert sippy_identification is not None
    s = system.structure
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        model = sippy_identification(data.y, data.u, **system.sippy_arguments())
    # NUMERATOR[0][0] = [0]*delay + [b1, ..., bnb] and the denominators [1, f1, ...]
    # are polynomials in z with the same degree as in z⁻¹ ascending order.
    numerator = np.asarray(model.NUMERATOR[0][0], dtype=float)
    denominator = np.asarray(model.DENOMINATOR[0][0], dtype=float)
    noise_numerator = np.asarray(model.NUMERATOR_H[0][0], dtype=float)
    noise_denominator = np.asarray(model.DENOMINATOR_H[0][0], dtype=float)
    delay = s.nk - 1
    theta = np.concatenate(
        [
            numerator[delay : delay + s.nb],
            noise_numerator[1 : 1 + s.nc],
            noise_denominator[1 : 1 + s.nd],
            denominator[1 : 1 + s.nf],
        ]
    )
    return theta, " ".join(printed.getvalue().split())


def run_case(
    system: TestSystem, n: int, seeds: int, repeats: int, sippy_seeds: int
) -> dict[str, Result]:
    """All methods on all seeds of one (system, N)."""
    s = system.structure
    datasets = [make_data(system, n, seed) for seed in range(seeds)]
    results = {method: Result() for method in METHODS}
    for seed, data in enumerate(datasets):
        estimate = oed.identify(s, data)
        results[OURS].thetas[seed] = estimate.theta
        results[OURS].work.append(estimate.iterations)
        x0 = initial_estimate(s, data.u, data.y)
        results[START].thetas[seed] = x0
        for method, start in ((BARE_IV, x0), (BARE_ZERO, np.zeros(s.n_params))):
            theta, evaluations = bare_fit(s, data, start)
            results[method].thetas[seed] = theta
            results[method].work.append(evaluations)
        if sippy_identification is not None and seed < sippy_seeds:
            begin = time.perf_counter()
            theta, printed = sippy_fit(system, data)
            elapsed = time.perf_counter() - begin
            results[SIPPY].thetas[seed] = theta
            if seed == 0:
                results[SIPPY].time = elapsed
            if printed:
                results[SIPPY].note = f"seed {seed} printed: {printed[:120]}"
    data = datasets[0]
    x0 = initial_estimate(s, data.u, data.y)
    zero = np.zeros(s.n_params)
    timed: dict[str, Callable[[], Any]] = {
        OURS: lambda: oed.identify(s, data),
        OURS_GIVEN_START: lambda: oed.identify(s, data, theta_init=x0),
        START: lambda: initial_estimate(s, data.u, data.y),
        BARE_IV: lambda: bare_fit(s, data, x0),
        BARE_ZERO: lambda: bare_fit(s, data, zero),
    }
    for method, seconds in interleaved_best_times(timed, repeats).items():
        results[method].time = seconds
    if sippy_identification is None:
        results[SIPPY].note = "skipped: sippy-unipi is not installed"
    elif sippy_seeds == 0:
        results[SIPPY].note = "skipped (--quick or --no-sippy)"
    return results


def errors(system: TestSystem, result: Result, seeds: list[int] | None = None) -> list[float]:
    """‖θ̂ − θ0‖ for the given seeds (default: every seed the method ran on)."""
    chosen = sorted(result.thetas) if seeds is None else seeds
    return [float(np.linalg.norm(result.thetas[k] - system.theta0)) for k in chosen]


def excess_criteria(
    system: TestSystem, n: int, results: dict[str, Result]
) -> tuple[dict[str, float], dict[str, int]]:
    """Per method: median over seeds of (V(θ̂) − V*)/V* and the number of failed runs.

    V* is the smallest criterion any method reached on that seed. A run fails when
    its predictor is unstable (a root of C or F on or outside the unit circle),
    where V is infinite; the median is taken over the runs that did not fail.
    """
    excess: dict[str, list[float]] = {m: [] for m in results if results[m].thetas}
    failures = dict.fromkeys(excess, 0)
    for seed in sorted(results[OURS].thetas):
        data = make_data(system, n, seed)
        values = {}
        for method in excess:
            theta = results[method].thetas.get(seed)
            if theta is None:
                continue
            if not system.structure.predictor_is_stable(theta):
                failures[method] += 1
                continue
            eps = system.structure.prediction_error(theta, data.u, data.y)
            values[method] = float(eps @ eps)
        best = min(values.values())
        for method, value in values.items():
            excess[method].append((value - best) / best)
    medians = {m: statistics.median(v) if v else float("nan") for m, v in excess.items()}
    return medians, failures


def log_log_slope(sizes: list[int], times: list[float]) -> float:
    """Least-squares slope of log(time) against log(N)."""
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def ratio(numerator: float, denominator: float) -> str:
    if not (np.isfinite(numerator) and np.isfinite(denominator)) or denominator == 0:
        return "-"
    return f"{numerator / denominator:.3g}"


def print_report(system: TestSystem, sizes: list[int], cases: dict[int, dict[str, Result]]) -> None:
    print(f"\n=== {system.name}: {system.structure!r}, theta0 = {system.theta0.tolist()} ===")
    header = (
        f"{'N':>7}  {'method':<20} {'time [s]':>10} {'|th-th0| med':>12} {'max':>9} "
        f"{'(V-V*)/V*':>9} {'fails':>7}  {'work (median)':<22}"
    )
    print(header)
    print("-" * len(header))
    for n in sizes:
        results = cases[n]
        excess, failures = excess_criteria(system, n, results)
        for method in METHODS:
            r = results[method]
            if method == SIPPY and not r.thetas:
                print(f"{n:>7}  {method:<20} {r.note}")
                continue
            err = errors(system, r)
            if err:
                err_text = f"{statistics.median(err):12.3e} {max(err):9.2e}"
                exc_text = f"{excess[method]:9.1e} {f'{failures[method]}/{len(err)}':>7}"
            else:
                err_text = f"{'(same θ as ours)':>22}"
                exc_text = f"{'':>17}"
            work = ""
            if method == OURS:
                work = f"{statistics.median(r.work):g} Gauss-Newton iter."
            elif method in (BARE_IV, BARE_ZERO):
                work = f"{statistics.median(r.work):g} residual evals"
            print(f"{n:>7}  {method:<20} {r.time:10.4f} {err_text} {exc_text}  {work}")
            if method == SIPPY and r.note:
                print(f"{'':>9}note: {r.note}")
        print()

    print(f"--- {system.name}: ratios (time: seed 0, best of repeats; error: median over seeds)")
    header = (
        f"{'N':>7} {'ours/bare':>10} {'ours/bare':>10} {'SIPPY/ours':>11} "
        f"{'err ours/bare':>14} {'err ours/SIPPY':>15}"
    )
    print(header)
    print(
        f"{'':>7} {'end-to-end':>10} {'iteration':>10} {'time':>11} {'':>14} {'(same seeds)':>15}"
    )
    print("-" * len(header))
    for n in sizes:
        r = cases[n]
        end_to_end = ratio(r[OURS].time, r[START].time + r[BARE_IV].time)
        iteration = ratio(r[OURS_GIVEN_START].time, r[BARE_IV].time)
        sippy_time = ratio(r[SIPPY].time, r[OURS].time)
        err_bare = ratio(
            statistics.median(errors(system, r[OURS])),
            statistics.median(errors(system, r[BARE_IV])),
        )
        common = sorted(r[SIPPY].thetas)
        err_sippy = "-"
        if common:
            err_sippy = ratio(
                statistics.median(errors(system, r[OURS], common)),
                statistics.median(errors(system, r[SIPPY], common)),
            )
            err_sippy += f" ({len(common)})"
        print(
            f"{n:>7} {end_to_end:>10} {iteration:>10} {sippy_time:>11} {err_bare:>14} "
            f"{err_sippy:>15}"
        )

    print(f"--- {system.name}: growth of time with N (log-log slope over N = {sizes})")
    for method in (OURS, OURS_GIVEN_START, START, BARE_IV, SIPPY):
        times = [cases[n][method].time for n in sizes]
        if len(sizes) >= 2 and all(np.isfinite(times)):
            steps = ", ".join(f"x{b / a:.3g}" for a, b in pairwise(times))
            print(f"  {method:<20} slope {log_log_slope(sizes, times):.2f}  (per decade: {steps})")


def profile_ours(system: TestSystem, n: int, calls: int, lines: int) -> None:
    """cProfile of ``calls`` identify calls on seed 0 (times per call), sorted by own time."""
    data = make_data(system, n, 0)
    oed.identify(system.structure, data)  # warm caches outside the profile
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(calls):
        oed.identify(system.structure, data)
    profiler.disable()
    print(f"\n=== profile: identify({system.structure!r}) at N = {n}, seed 0, {calls} calls ===")
    stats = pstats.Stats(profiler, stream=sys.stdout)
    cumulative: dict[str, float] = {}
    for (filename, _, function), (_, _, _, cumtime, _) in stats.stats.items():  # type: ignore[attr-defined]
        if "casadi_oed" in filename and function in PROFILE_PHASES:
            cumulative[function] = cumulative.get(function, 0.0) + cumtime / calls
    total = cumulative.get("identify", float("nan"))
    print("phases (cumulative time per call, share of identify):")
    for function, meaning in PROFILE_PHASES.items():
        seconds = cumulative.get(function, 0.0)
        print(f"  {function:<30} {seconds:8.4f} s {seconds / total:6.1%}  {meaning}")
    print(f"hotspots (totals over the {calls} calls):")
    stats.strip_dirs().sort_stats("tottime").print_stats(lines)


def machine_state() -> str:
    """CPU count, BLAS thread setting and load: timings depend on all three."""
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return f"cpus {os.cpu_count()}; OPENBLAS_NUM_THREADS={threads}; load average {load}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 10^3, 10^4 and no SIPPY")
    parser.add_argument("--no-sippy", action="store_true", help="skip SIPPY")
    parser.add_argument("--seeds", type=int, default=5, help="realisations per N (default 5)")
    parser.add_argument(
        "--repeats", type=int, default=7, help="timing repetitions of the fast methods"
    )
    parser.add_argument(
        "--sippy-seeds-large",
        type=int,
        default=1,
        help=f"seeds SIPPY runs on for N > {SIPPY_ALL_SEEDS_MAX_N} (default 1)",
    )
    parser.add_argument(
        "--sizes", type=int, nargs="+", help="override the sample sizes N (for experiments)"
    )
    parser.add_argument("--profile", action="store_true", help="cProfile ours at the largest N")
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.repeats < 1:
        parser.error("--seeds and --repeats must be >= 1")

    sizes = list(args.sizes or (QUICK_SIZES if args.quick else FULL_SIZES))
    use_sippy = not (args.quick or args.no_sippy)
    if sippy_identification is None:
        print("SIPPY skipped: sippy-unipi is not installed (pip install casadi-oed[bench])")
    elif not use_sippy:
        print("SIPPY skipped (--quick or --no-sippy)")
    print(
        f"seeds per N: {args.seeds}; timing: best of {args.repeats} interleaved rounds on "
        f"seed 0; noise variance {NOISE_VARIANCE}; numpy {np.__version__}"
    )
    print(machine_state())
    for system in SYSTEMS:
        oed.identify(system.structure, make_data(system, sizes[0], 0))  # warm-up
        cases = {}
        for n in sizes:
            sippy_seeds = 0
            if use_sippy:
                sippy_seeds = args.seeds if n <= SIPPY_ALL_SEEDS_MAX_N else args.sippy_seeds_large
            cases[n] = run_case(system, n, args.seeds, args.repeats, sippy_seeds)
        print_report(system, sizes, cases)
    if args.profile:
        for system in SYSTEMS:
            profile_ours(system, max(sizes), calls=args.repeats, lines=15)
    print(f"\nat the end: {machine_state()}")


if __name__ == "__main__":
    main()
