"""Worst-case performance over U: the default exact path against the per-frequency LMI.

What is measured
----------------
One validation problem with k = 6 parameters: an OE(3, 3) plant (poles 0.9 e^{±0.6j}
and 0.7, so lightly damped enough to need the whitening of docs/conventions.rst, "Numerics"), a
PI-like controller that stabilises every plant of U, the four-block measure (6.11)
with a first-order weight, U an ellipsoid with χ²_0.95(6) and a random P⁻¹ whose
eigenvalues span three decades, scaled to a stability margin of 1.5. On
``--n-omega`` frequencies (default 1000, log-spaced on [1e-3, π]):

* ``exact``: ``worst_case_performance(..., method="exact")``: one Dinkelbach
  iteration on batched trust-region subproblems for all frequencies at once
  (median of ``--repeats`` runs);
* ``lmi``: ``worst_case_performance(..., method="lmi")``: the S-lemma LMI (6.17)
  compiled once in cvxpy and re-solved with Clarabel at each frequency (one run).

Printed: both times, their ratio, and the largest relative disagreement of J_WC
and of the attained value at the returned worst θ. The two paths run interleaved
in one process (the LMI in ``--repeats`` slices of the frequency grid, an exact
run before each slice), so both see the same machine load and the ratio is
meaningful on a noisy machine even when the absolute times are not. Times are
wall-clock; the exact path's is the median of its runs.

OpenBLAS is limited to one thread (``OPENBLAS_NUM_THREADS=1`` unless set): the
exact path is many tiny batched LAPACK/BLAS calls (k = 6), for which BLAS
threads only add contention (measured 2.3× slower CPU time with 2 threads on a
loaded 2-core machine); cvxpy/Clarabel are single-threaded anyway.

Usage: ``python benchmarks/bench_robustness.py [--n-omega 1000] [--repeats 10]``
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time

import control
import numpy as np

from casadi_oed.measures import FourBlock
from casadi_oed.robustness import (
    WorstCasePerformance,
    is_robustly_stable,
    worst_case_performance,
)
from casadi_oed.structures import OE
from casadi_oed.uncertainty import Ellipsoid, UncertaintyRegion, chi2_quantile


def problem(seed: int = 0) -> tuple[Ellipsoid, OE, control.TransferFunction, FourBlock]:
    """The benchmark's U, structure (k = 6), controller and measure."""
    rng = np.random.default_rng(seed)
    structure = OE(nb=3, nf=3, nk=1)
    poles = [0.9 * np.exp(0.6j), 0.9 * np.exp(-0.6j), 0.7]
    f = np.real(np.poly(poles))
    theta = np.r_[0.1, 0.05, 0.02, f[1:]]
    controller = control.tf([0.1, -0.05], [1.0, -1.0], True)  # PI, nominal poles ≤ 0.924
    basis, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    information = basis @ np.diag(10.0 ** rng.uniform(4.0, 7.0, 6)) @ basis.T
    ellipsoid = Ellipsoid(theta, information, chi2_quantile(0.95, 6), 0.95)
    margin = is_robustly_stable(UncertaintyRegion(ellipsoid, structure), controller).margin
    ellipsoid = ellipsoid.scaled(margin / 1.5)
    weight = control.tf([0.5, 0.0], [1.0, -0.5], True)
    return ellipsoid, structure, controller, FourBlock(left=(weight, 1.0), right=(1.0, 1.0))


def main() -> None:
    """Run the comparison and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-omega", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    ellipsoid, structure, controller, measure = problem()
    omega = np.geomspace(1e-3, np.pi, args.n_omega)

    exact_times, lmi_time, lmi_parts = [], 0.0, []
    for chunk in np.array_split(np.arange(omega.size), args.repeats):
        start = time.perf_counter()
        exact = worst_case_performance(
            UncertaintyRegion(ellipsoid, structure), controller, omega, measure
        )
        exact_times.append(time.perf_counter() - start)
        start = time.perf_counter()
        lmi_parts.append(
            worst_case_performance(
                UncertaintyRegion(ellipsoid, structure), controller, omega[chunk], measure, "lmi"
            )
        )
        lmi_time += time.perf_counter() - start
    lmi = WorstCasePerformance(
        omega,
        np.concatenate([part.value for part in lmi_parts]),
        np.concatenate([part.theta for part in lmi_parts]),
        np.concatenate([part.nominal for part in lmi_parts]),
        "lmi",
        measure,
    )
    exact_time = float(np.median(exact_times))

    disagreement = np.max(np.abs(exact.value - lmi.value) / exact.value)
    # Value attained at each path's worst θ, through the measure's direct formula.
    z_num, z_den = structure.plant_fraction(omega)
    attained = {}
    for name, result in (("exact", exact), ("lmi", lmi)):
        plant = np.einsum("nk,nk->n", z_num, result.theta) / (
            1.0 + np.einsum("nk,nk->n", z_den, result.theta)
        )
        value = measure.evaluate(plant, controller, omega)
        attained[name] = np.max(np.abs(value - result.value) / result.value)

    print(f"worst-case performance, k = {structure.n_params}, {omega.size} frequencies")
    print(f"  exact (batched TRS, median of {args.repeats}): {exact_time:8.4f} s")
    print(
        f"  lmi (cvxpy + Clarabel, per ω):       {lmi_time:10.4f} s "
        f"({1e3 * lmi_time / omega.size:.2f} ms per frequency)"
    )
    print(f"  time ratio lmi / exact:              {lmi_time / exact_time:10.1f}")
    print(f"  largest relative disagreement J_WC:  {disagreement:10.2e}")
    print(
        f"  value attained at worst θ (rel. err): exact {attained['exact']:.2e}, "
        f"lmi {attained['lmi']:.2e}"
    )
    print(f"  peak J_WC {exact.value.max():.4g} at ω = {omega[np.argmax(exact.value)]:.4g}")


if __name__ == "__main__":
    main()
