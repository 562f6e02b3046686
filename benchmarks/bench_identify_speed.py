"""CPU time of ``identify`` against an older revision of it and against a bare scipy fit.

What is measured
----------------
Three test systems, each simulated in open loop with a unit-variance white
Gaussian input u and white Gaussian noise e of variance 0.1 (seed s of size N
draws u, then e, from ``numpy.random.default_rng((s, N))``):

* OE: y = B/F u + e, B = z⁻¹(1 + 0.5 z⁻¹), F = 1 − 1.5 z⁻¹ + 0.7 z⁻²;
* BJ: y = B/F u + C/D e with the same plant, C = 1 + 0.3 z⁻¹, D = 1 − 0.5 z⁻¹;
* ARMAX: A y = B u + C e with A = F, the same B and C.

For N = 10³, 10⁴, 10⁵ four methods fit the same record:

* ``new``: ``casadi_oed.identify(structure, Dataset(u, y))`` of this checkout, end
  to end (linear start, Gauss–Newton, covariance, informativity checks);
* ``old``: the same call on the code of ``--baseline-src`` (see below);
* ``bare zero``: ``scipy.optimize.least_squares(residual, 0, method="lm")`` with
  residual(θ) = lfilter(D, C, A y − lfilter(B, F, u)) and a finite-difference
  Jacobian: no start, covariance, stability or informativity checks;
* ``bare ARX``: the same from an ARX least-squares start (A, or F, and B of an
  ARX(na or nf, nb) fit, C = D = 1), the start's time included;
* ``bare ARX given``: the same with the ARX start computed beforehand (untimed):
  the Levenberg–Marquardt iterations alone.

Every method runs in a worker process (``new`` and the bare fits on this
checkout, ``old`` on the baseline's), each worker times its own call with
``time.process_time`` (CPU time, so other processes' load does not count) and
the rounds are interleaved: every round calls every method once on every case,
in an order that rotates from round to round. The report gives the median over
the rounds and the ratios new/old, new/bare zero and new/bare ARX, all from this
one run. Before timing, the script checks that new and old return the same θ̂,
covariance and noise variance (largest relative difference printed).

How the baseline is obtained
----------------------------
``--baseline-src`` is the root of a checkout of the revision to compare with,
for example a detached git worktree made next to this one::

    git worktree add --detach ../identify-baseline 3c5a585
    python benchmarks/bench_identify_speed.py --baseline-src ../identify-baseline

The option may be repeated (one ``old <directory name>`` column per checkout).

(3c5a585 is the last revision before the records of merged experiments
entered the Gauss–Newton search.) The worker imports ``casadi_oed`` from that
directory (it is put first on ``PYTHONPATH``); nothing of the older code is
copied here. Without ``--baseline-src`` the ``old`` column is left out.

``--profile`` adds, for each worker, the cumulative time per call of the main
phases of ``identify`` under cProfile at every N (before/after profile).
Set ``OPENBLAS_NUM_THREADS=1`` in the shell for stable numbers on a shared
machine (the workers inherit the environment).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

NOISE_VARIANCE = 0.1
SIZES = (1_000, 10_000, 100_000)
SYSTEMS = ("OE", "BJ", "ARMAX")
ORDERS = {
    "OE": {"nb": 2, "nf": 2, "nk": 1},
    "BJ": {"nb": 2, "nc": 1, "nd": 1, "nf": 2, "nk": 1},
    "ARMAX": {"na": 2, "nb": 2, "nc": 1, "nk": 1},
}
WORKER_METHODS = {
    "new": "identify",
    "bare zero": "bare_zero",
    "bare ARX": "bare_arx",
    "bare ARX given": "bare_arx_given",
}
PHASES = (
    "identify",
    "initial_estimate",
    "_instrumental_oe",
    "_arma",
    "gauss_newton",
    "_gauss_newton",
    "_line_search",
    "steady_state_start",
    "check_informative",
    "__post_init__",
)
REPOSITORY = Path(__file__).resolve().parents[1]


# -- worker side -------------------------------------------------------------------
def record(system: str, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """u and y of ``system`` (seed ``seed`` of size ``n``), simulated without casadi_oed."""
    rng = np.random.default_rng((seed, n))
    u = rng.standard_normal(n)
    e = np.sqrt(NOISE_VARIANCE) * rng.standard_normal(n)
    b, f = [0.0, 1.0, 0.5], [1.0, -1.5, 0.7]
    if system == "OE":
        return u, lfilter(b, f, u) + e
    if system == "BJ":
        return u, lfilter(b, f, u) + lfilter([1.0, 0.3], [1.0, -0.5], e)
    return u, lfilter(b, f, u) + lfilter([1.0, 0.3], f, e)


def bare_residual(orders: dict[str, int], u: np.ndarray, y: np.ndarray) -> Any:
    """θ ↦ D/C (A y − B/F u), the criterion's residual by lfilter alone."""
    na, nb, nc = orders.get("na", 0), orders["nb"], orders.get("nc", 0)
    nd, nk = orders.get("nd", 0), orders["nk"]

    def residual(theta: np.ndarray) -> np.ndarray:
        a = np.concatenate([[1.0], theta[:na]])
        b = np.concatenate([np.zeros(nk), theta[na : na + nb]])
        c = np.concatenate([[1.0], theta[na + nb : na + nb + nc]])
        d = np.concatenate([[1.0], theta[na + nb + nc : na + nb + nc + nd]])
        f = np.concatenate([[1.0], theta[na + nb + nc + nd :]])
        v = lfilter(a, [1.0], y) - lfilter(b, f, u)
        return lfilter(d, c, v) if (nc or nd) else v

    return residual


def arx_start(orders: dict[str, int], u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """ARX(na or nf, nb) least squares as a start: A (or F) and B, C = D = 1."""
    na, nb, nk = orders.get("na", 0), orders["nb"], orders["nk"]
    poles = na or orders.get("nf", 0)
    n = u.size
    columns = [np.concatenate([np.zeros(i), -y[: n - i]]) for i in range(1, poles + 1)]
    columns += [np.concatenate([np.zeros(nk + i), u[: n - nk - i]]) for i in range(nb)]
    fit = np.linalg.lstsq(np.column_stack(columns), y, rcond=None)[0]
    theta = np.zeros(sum(v for k, v in orders.items() if k != "nk"))
    theta[na : na + nb] = fit[poles:]
    if na:
        theta[:na] = fit[:poles]
    else:
        theta[theta.size - poles :] = fit[:poles]
    return theta


class Worker:
    """The calls a worker process times, on cached records."""

    def __init__(self) -> None:
        import casadi_oed

        self.oed = casadi_oed
        self.cache: dict[tuple[Any, ...], Any] = {}

    def case(self, system: str, n: int) -> tuple[Any, Any, np.ndarray, np.ndarray]:
        if (system, n) not in self.cache:
            u, y = record(system, n)
            structure = getattr(self.oed, system)(**ORDERS[system])
            self.cache[system, n] = (structure, self.oed.Dataset(u, y), u, y)
        return self.cache[system, n]

    def call(self, operation: str, system: str, n: int) -> Any:
        structure, data, u, y = self.case(system, n)
        if operation == "identify":
            return self.oed.identify(structure, data)
        residual = bare_residual(ORDERS[system], u, y)
        if operation == "bare_zero":
            return least_squares(residual, np.zeros(structure.n_params), method="lm")
        if operation == "bare_arx_given":
            if (system, n, "start") not in self.cache:
                self.cache[system, n, "start"] = arx_start(ORDERS[system], u, y)
            return least_squares(residual, self.cache[system, n, "start"], method="lm")
        return least_squares(residual, arx_start(ORDERS[system], u, y), method="lm")

    def handle(self, request: dict[str, Any]) -> dict[str, Any]:
        operation, system, n = request["op"], request["system"], request["n"]
        if operation == "estimate":
            estimate = self.call("identify", system, n)
            return {
                "theta": estimate.theta.tolist(),
                "covariance": estimate.covariance.tolist(),
                "noise_variance": estimate.noise_variance,
            }
        if operation == "profile":
            return {"phases": self.profile(system, n, request["calls"])}
        start = time.process_time()
        self.call(operation, system, n)
        return {"cpu": time.process_time() - start}

    def profile(self, system: str, n: int, calls: int) -> dict[str, float]:
        """Cumulative seconds per identify call of each phase in :data:`PHASES`."""
        self.call("identify", system, n)
        profiler = cProfile.Profile()
        profiler.enable()
        for _ in range(calls):
            self.call("identify", system, n)
        profiler.disable()
        phases: dict[str, float] = {}
        stats = pstats.Stats(profiler).stats  # type: ignore[attr-defined]
        for (filename, _, function), (_, _, _, cumulative, _) in stats.items():
            if "casadi_oed" in filename and function in PHASES:
                key = function if function != "__post_init__" else "Estimate checks"
                if function == "__post_init__" and not filename.endswith("identification.py"):
                    continue
                phases[key] = phases.get(key, 0.0) + cumulative / calls
        return phases


def serve() -> None:
    """Answer one JSON request per line of stdin with one JSON line on stdout."""
    worker = Worker()
    for line in sys.stdin:
        print(json.dumps(worker.handle(json.loads(line))), flush=True)


# -- driver side -------------------------------------------------------------------
class WorkerProcess:
    """A worker running this script with ``source`` first on PYTHONPATH."""

    def __init__(self, source: Path) -> None:
        environment = dict(os.environ)
        environment["PYTHONPATH"] = os.pathsep.join(
            [str(source), *filter(None, [environment.get("PYTHONPATH")])]
        )
        environment.setdefault("MPLBACKEND", "Agg")
        self.process = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "--worker"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=environment,
        )

    def ask(self, **request: Any) -> dict[str, Any]:
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write(json.dumps(request) + "\n")
        self.process.stdin.flush()
        answer = self.process.stdout.readline()
        if not answer:
            raise RuntimeError(f"worker stopped answering {request}")
        return json.loads(answer)

    def close(self) -> None:
        assert self.process.stdin is not None
        self.process.stdin.close()
        self.process.wait(timeout=60)


def relative_difference(first: dict[str, Any], second: dict[str, Any]) -> float:
    """Largest relative difference of θ̂, covariance and noise variance."""
    worst = 0.0
    for key in ("theta", "covariance", "noise_variance"):
        a, b = np.asarray(first[key]), np.asarray(second[key])
        worst = max(worst, float(np.max(np.abs(a - b)) / np.max(np.abs(a))))
    return worst


def measure(
    workers: dict[str, WorkerProcess], sizes: list[int], rounds: int
) -> dict[tuple[str, int, str], list[float]]:
    """CPU seconds of every (system, N, method) over interleaved rounds."""
    methods = list(workers)
    times: dict[tuple[str, int, str], list[float]] = {}
    for round_index in range(rounds + 1):  # round 0 warms every worker and case up
        order = methods[round_index % len(methods) :] + methods[: round_index % len(methods)]
        for n in sizes:
            for system in SYSTEMS:
                for method in order:
                    operation = WORKER_METHODS.get(method, "identify")
                    cpu = workers[method].ask(op=operation, system=system, n=n)["cpu"]
                    if round_index:
                        times.setdefault((system, n, method), []).append(cpu)
    return times


def report(
    times: dict[tuple[str, int, str], list[float]], sizes: list[int], methods: list[str]
) -> None:
    """Median CPU time of every method and the ratios of ``new`` to each other one."""
    header = f"{'system':<6} {'N':>7}" + "".join(f" {m + ' [ms]':>15}" for m in methods)
    header += "".join(f" {'new/' + m:>13}" for m in methods[1:])
    print(header)
    print("-" * len(header))
    for n in sizes:
        for system in SYSTEMS:
            medians = {m: statistics.median(times[system, n, m]) for m in methods}
            line = f"{system:<6} {n:>7}" + "".join(f" {1e3 * medians[m]:15.2f}" for m in methods)
            line += "".join(f" {medians['new'] / medians[m]:13.2f}" for m in methods[1:])
            print(line)


def print_profiles(workers: dict[str, WorkerProcess], sizes: list[int]) -> None:
    """Phases of identify under cProfile for every code version (not the bare fits)."""
    for name in [m for m in workers if m not in WORKER_METHODS or m == "new"]:
        print(f"\n--- cProfile of identify, {name} code: cumulative ms per call (profiled)")
        for system in SYSTEMS:
            for n in sizes:
                calls = 20 if n <= 10_000 else 3
                phases = workers[name].ask(op="profile", system=system, n=n, calls=calls)["phases"]
                parts = "  ".join(
                    f"{key}={1e3 * value:.2f}"
                    for key, value in sorted(phases.items(), key=lambda item: -item[1])
                )
                print(f"{system:<6} {n:>7}  {parts}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument(
        "--baseline-src",
        type=Path,
        action="append",
        default=[],
        help="root of a checkout of older code (repeat the option for several)",
    )
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds (default 7)")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--profile", action="store_true", help="cProfile phases per N")
    args = parser.parse_args(argv)
    if args.worker:
        serve()
        return
    if args.rounds < 1:
        parser.error("--rounds must be >= 1")
    workers = {"new": WorkerProcess(REPOSITORY)}
    baselines = {}
    for source in args.baseline_src:
        if not (source / "casadi_oed" / "__init__.py").is_file():
            parser.error(f"--baseline-src {source} holds no casadi_oed package")
        label = "old" if len(args.baseline_src) == 1 else f"old {source.resolve().name}"
        baselines[label] = source
        workers[label] = WorkerProcess(source.resolve())
    for method in ("bare zero", "bare ARX", "bare ARX given"):
        workers[method] = workers["new"]
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    print(f"cpus {os.cpu_count()}; OPENBLAS_NUM_THREADS={threads}; load {os.getloadavg()[0]:.2f}")
    for label, source in baselines.items():
        print(f"{label}: casadi_oed of {source}")
    print(f"{args.rounds} interleaved rounds, CPU time (time.process_time in each worker)")
    try:
        for label in baselines:
            worst = max(
                relative_difference(
                    workers["new"].ask(op="estimate", system=s, n=n),
                    workers[label].ask(op="estimate", system=s, n=n),
                )
                for s in SYSTEMS
                for n in args.sizes
            )
            print(f"new against {label}: largest relative difference of θ̂, P, σ̂²: {worst:.2e}")
        report(measure(workers, args.sizes, args.rounds), args.sizes, list(workers))
        if args.profile:
            print_profiles(workers, args.sizes)
    finally:
        for worker in {id(w): w for w in workers.values()}.values():
            worker.close()
    print(f"load at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
