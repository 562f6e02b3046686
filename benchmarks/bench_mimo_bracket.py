"""The MIMO worst-case bracket on 1000 frequencies: dense IPM, direct Clarabel, cvxpy; μ.

What is measured
----------------
A 2 × 2 MIMO ARX plant with 12 parameters (na = 1 full, nb = 2, nk = 1), the
95 % ellipsoid of a covariance with correlated parameters, a static decoupled
controller, the four-block transfer, 1000 frequencies on [0.001, π].

* A: the upper bound as :func:`casadi_oed.robustness.mimo_worst_case` computes it
  by default (``solver="dense"``: the multiplier LMI kept complex Hermitian and
  solved by the small dense interior-point method, one m × m Schur complement
  per iteration, Clarabel only as the fallback);
* B: the conic data of the same LMI assembled with numpy in its real form and
  Clarabel called directly (``solver="clarabel"``, the previous default);
* C: the straightforward way: the same LMI written in cvxpy and one cvxpy
  Problem built and solved per frequency (``solver="cvxpy"``).

All three are timed per frequency in interleaved rounds (A, B, C, A, B, C, ...
on the same frequencies, CPU time), on ``--sample`` frequencies spread over the
grid (all 1000 with ``--sample 1000``); the medians, their ratios and the
projected totals for the 1000 frequencies are printed, and the largest
differences of the bounds. Then μ at ``--mu-sample`` frequencies: the certified level
iteration (the default) against the bisection on μ with Clarabel (the previous
path), interleaved, with their ratio and largest relative difference.
``--full`` also runs the whole bracket (lower and upper) on the 1000
frequencies with the fast path and prints its CPU time and gap distribution.

    PYTHONPATH=. python benchmarks/bench_mimo_bracket.py [--sample 40] [--mu-sample 5] [--full]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import casadi_oed as oed
from casadi_oed.multivariable import MIMOARX
from casadi_oed.robustness import MIMOBracketSettings, mimo_worst_case
from casadi_oed.robustness.mimo import _fraction, _mu_bisection, _mu_level
from casadi_oed.robustness.mimo_lft import lmi_blocks, row_whitened
from casadi_oed.threads import one_blas_thread

STRUCTURE = MIMOARX(1, 2, 1, n_outputs=2, n_inputs=2)
THETA = np.array([-0.6, 0.1, 1.0, 0.5, 0.2, 0.1, 0.05, -0.5, 0.3, 0.1, 0.8, 0.4])


def problem(n_frequencies: int):
    rng = np.random.default_rng(5)
    factor = rng.standard_normal((12, 12))
    covariance = (factor @ factor.T / 12 + np.eye(12)) * 2e-4
    ellipsoid = oed.Ellipsoid.from_covariance(THETA, covariance, 0.95)
    omega = np.linspace(0.001, np.pi, n_frequencies)
    controller = np.broadcast_to(0.3 * np.eye(2), (n_frequencies, 2, 2)).astype(complex)
    return ellipsoid, omega, controller


PATHS = ("dense", "clarabel", "cvxpy")


def interleaved(ellipsoid, omega, controller, sample):
    """Per-frequency CPU times of the three paths, alternating on the same frequencies."""
    settings = {path: MIMOBracketSettings(samples=1, ascent_steps=0, solver=path) for path in PATHS}
    times = {path: [] for path in PATHS}
    difference = {path: 0.0 for path in PATHS[1:]}
    for f in np.linspace(0, omega.size - 1, sample).astype(int):
        one = slice(f, f + 1)
        upper = {}
        for path in PATHS:
            start = time.process_time()
            bracket = mimo_worst_case(
                STRUCTURE, ellipsoid, controller[one], omega[one], settings=settings[path]
            )
            times[path].append(time.process_time() - start)
            upper[path] = bracket.upper[0]
        for path in PATHS[1:]:
            change = abs(upper["dense"] - upper[path]) / upper[path]
            difference[path] = max(difference[path], float(change))
    return {k: np.array(v) for k, v in times.items()}, difference


def mu_interleaved(ellipsoid, omega, controller, sample, steps=14):
    """CPU per frequency of μ: level iteration (dense) against bisection (Clarabel)."""
    parts, rows = _fraction(STRUCTURE, ellipsoid, controller, omega, "sensitivity")
    d_w = row_whitened(parts[2], np.linalg.inv(ellipsoid.information), ellipsoid.chi2, rows)
    times = {"level": [], "bisection": []}
    difference = 0.0
    with one_blas_thread():
        for f in np.linspace(0, omega.size - 1, sample).astype(int):
            _, _, phis = lmi_blocks(None, None, d_w[:, f], None, np.sort(rows))
            start = time.process_time()
            level = _mu_level(phis, 2.0**-steps, dense=True)
            times["level"].append(time.process_time() - start)
            start = time.process_time()
            bisection = _mu_bisection(phis, steps, dense=False)
            times["bisection"].append(time.process_time() - start)
            difference = max(difference, abs(level - bisection) / bisection)
    return {k: np.array(v) for k, v in times.items()}, difference


def main() -> None:
    # cvxpy's "Solution may be inaccurate" on the reference path: its bound is certified
    # a posteriori anyway, and the difference of the two bounds is printed.
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frequencies", type=int, default=1000)
    parser.add_argument("--sample", type=int, default=40)
    parser.add_argument("--mu-sample", type=int, default=5)
    parser.add_argument("--full", action="store_true")
    args = parser.parse_args()
    ellipsoid, omega, controller = problem(args.frequencies)
    times, difference = interleaved(ellipsoid, omega, controller, args.sample)
    medians = {path: np.median(times[path]) for path in PATHS}
    total = args.frequencies
    print(f"{args.sample} frequencies, interleaved, CPU s per frequency (median):")
    for path, label in zip(
        PATHS, ("dense IPM      ", "direct Clarabel", "cvxpy per freq."), strict=True
    ):
        print(
            f"  {label}  {medians[path]:.4f}   projected {total} frequencies: "
            f"{medians[path] * total:.1f} s"
        )
    print(f"  ratio direct Clarabel / dense = {medians['clarabel'] / medians['dense']:.2f}")
    print(f"  ratio cvxpy / dense = {medians['cvxpy'] / medians['dense']:.2f}")
    print(f"  ratio cvxpy / direct Clarabel = {medians['cvxpy'] / medians['clarabel']:.2f}")
    for path in PATHS[1:]:
        print(f"  largest relative difference dense vs {path} {difference[path]:.2e}")
    mu_times, mu_difference = mu_interleaved(ellipsoid, omega, controller, args.mu_sample)
    level, bisection = np.median(mu_times["level"]), np.median(mu_times["bisection"])
    print(
        f"μ (resolution 2^-14), CPU s per frequency (median): level iteration {level:.4f}, "
        f"bisection with Clarabel {bisection:.4f}, ratio {bisection / level:.2f}; "
        f"largest relative difference {mu_difference:.2e}"
    )
    if args.full:
        start = time.process_time()
        bracket = mimo_worst_case(STRUCTURE, ellipsoid, controller, omega)
        spent = time.process_time() - start
        gap = bracket.gap
        print(
            f"full bracket on {omega.size} frequencies: {spent:.1f} s CPU; relative gap "
            f"median {np.median(gap):.3g}, 90% {np.quantile(gap, 0.9):.3g}, max {gap.max():.3g}"
        )


if __name__ == "__main__":
    main()
