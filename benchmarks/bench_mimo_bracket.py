"""The MIMO worst-case bracket on 1000 frequencies: direct Clarabel against cvxpy per frequency.

What is measured
----------------
A 2 × 2 MIMO ARX plant with 12 parameters (na = 1 full, nb = 2, nk = 1), the
95 % ellipsoid of a covariance with correlated parameters, a static decoupled
controller, the four-block transfer, 1000 frequencies on [0.001, π].

* A: the upper bound as :func:`casadi_oed.robustness.mimo_worst_case` computes it
  (the conic data of the multiplier LMI assembled with numpy, Clarabel called
  directly, nothing rebuilt by a modelling layer);
* B: the straightforward way: the same LMI written in cvxpy and one cvxpy
  Problem built and solved per frequency (``solver="cvxpy"``).

Both are timed per frequency in interleaved rounds (A, B, A, B, ... on the same
frequencies, CPU time), on ``--sample`` frequencies spread over the grid (all
1000 with ``--sample 1000``); the medians, their ratio and the projected totals
for the 1000 frequencies are printed, and the largest difference of the two
bounds. ``--full`` also runs the whole bracket (lower and upper) on the 1000
frequencies with the fast path and prints its CPU time and gap distribution.

    PYTHONPATH=. python benchmarks/bench_mimo_bracket.py [--sample 40] [--full]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import casadi_oed as oed
from casadi_oed.multivariable import MIMOARX
from casadi_oed.robustness import MIMOBracketSettings, mimo_worst_case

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


def interleaved(ellipsoid, omega, controller, sample):
    """Per-frequency CPU times of the two paths, alternating on the same frequencies."""
    light = MIMOBracketSettings(samples=1, ascent_steps=0)
    reference = MIMOBracketSettings(samples=1, ascent_steps=0, solver="cvxpy")
    times = {"direct": [], "cvxpy": []}
    difference = 0.0
    for f in np.linspace(0, omega.size - 1, sample).astype(int):
        one = slice(f, f + 1)
        start = time.process_time()
        fast = mimo_worst_case(STRUCTURE, ellipsoid, controller[one], omega[one], settings=light)
        times["direct"].append(time.process_time() - start)
        start = time.process_time()
        slow = mimo_worst_case(
            STRUCTURE, ellipsoid, controller[one], omega[one], settings=reference
        )
        times["cvxpy"].append(time.process_time() - start)
        difference = max(difference, float(abs(fast.upper[0] - slow.upper[0]) / slow.upper[0]))
    return {k: np.array(v) for k, v in times.items()}, difference


def main() -> None:
    # cvxpy's "Solution may be inaccurate" on the reference path: its bound is certified
    # a posteriori anyway, and the difference of the two bounds is printed.
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frequencies", type=int, default=1000)
    parser.add_argument("--sample", type=int, default=40)
    parser.add_argument("--full", action="store_true")
    args = parser.parse_args()
    ellipsoid, omega, controller = problem(args.frequencies)
    times, difference = interleaved(ellipsoid, omega, controller, args.sample)
    a, b = np.median(times["direct"]), np.median(times["cvxpy"])
    total = args.frequencies
    print(f"{args.sample} frequencies, interleaved, CPU s per frequency (median):")
    print(f"  direct Clarabel  {a:.4f}   projected {total} frequencies: {a * total:.1f} s")
    print(f"  cvxpy per freq.  {b:.4f}   projected {total} frequencies: {b * total:.1f} s")
    print(f"  ratio cvxpy / direct = {b / a:.2f}")
    print(f"  largest relative difference of the two bounds {difference:.2e}")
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
