"""C6 crystalliser: information from CasADi sensitivities vs central differences, in one run.

The problem: the C6 moment model of ``docs/cases.rst`` under the
nominal linear cooling 323.15 → 303.15 K over 1800 s, six log-parameters
(kb, Eb/R, b, kg, Eg/R, g), C and the seed mean size L10 measured every 60 s
(σ_C = 1e-3 g/g, σ_L10 = 1 µm). For each way of computing the Fisher
information P⁻¹ = Σ ψᵀψ/σ² it prints the time per evaluation (median) and the
digits of every eigenvalue against a reference computed with the sensitivity
equations at abstol 1e-14, reltol 1e-13 (eigenvalues from the singular values
of the weighted sensitivity matrix, so the small ones are not lost to the
1e13 conditioning):

* CasADi forward sensitivities (CVODES, sensitivity equations integrated with
  the states) at several tolerances;
* central finite differences of a CVODES simulation (tolerance 1e-10 and 1e-12)
  at the best of a range of relative steps (chosen with the reference, i.e. the
  most favourable case for differences).

It also times one batch simulation, one sensitivity simulation and one
estimation of the three growth parameters (kg, Eg/R, g) with IPOPT.

    python benchmarks/bench_nonlinear.py             # about 10 s
    python benchmarks/bench_nonlinear.py --quick     # fewer repeats and steps
    python benchmarks/bench_nonlinear.py --designs   # adds the C6b excitation study (~1 min)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from casadi_oed.nonlinear import (
    BatchExperiment,
    Estimator,
    IntegratorSettings,
    PiecewiseConstant,
    fisher_information,
    simulate_batch,
)
from crystallization import c6_linear_cooling, c6_model, c6b_model, excitation_study

TIMES = np.arange(0.0, 1800.1, 60.0)
NOISE = np.array([1e-3, 1.0])  # σ of C (g/g) and L10 (µm)


def median_time(function, repeats: int) -> float:
    """Median wall time of ``function()`` over ``repeats`` calls (after one warm-up)."""
    function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def eigenvalues_from_root(root: np.ndarray) -> np.ndarray:
    return np.sort(np.linalg.svd(root, compute_uv=False) ** 2)


def sensitivity_root(model, theta) -> np.ndarray:
    trajectory = model.simulate(c6_linear_cooling(), TIMES, theta, sensitivities=True)
    return (trajectory.sensitivities[:, :2, :] / NOISE[None, :, None]).reshape(-1, theta.size)


def difference_root(model, theta, step: float) -> np.ndarray:
    columns = []
    for j in range(theta.size):
        shift = np.zeros(theta.size)
        shift[j] = step
        plus = model.simulate(c6_linear_cooling(), TIMES, theta + shift).outputs[:, :2]
        minus = model.simulate(c6_linear_cooling(), TIMES, theta - shift).outputs[:, :2]
        columns.append(((plus - minus) / (2 * step) / NOISE).ravel())
    return np.column_stack(columns)


def digits(values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    error = np.abs(values - reference) / np.abs(reference)
    return -np.log10(np.maximum(error, 1e-16))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and steps")
    parser.add_argument(
        "--designs", action="store_true", help="also time the C6b least costly excitation study"
    )
    arguments = parser.parse_args()
    repeats = 5 if arguments.quick else 21
    steps = [1e-3, 1e-4, 1e-5] if arguments.quick else [1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5]

    reference_model = c6_model(settings=IntegratorSettings(abstol=1e-14, reltol=1e-13))
    theta = reference_model.nominal_theta
    reference = eigenvalues_from_root(sensitivity_root(reference_model, theta))
    print("C6 information, six log-parameters, C and L10 every 60 s over 1800 s")
    print("reference eigenvalues:", " ".join(f"{v:.6e}" for v in reference))
    print(f"condition number {reference[-1] / reference[0]:.3g}")
    experiment = BatchExperiment(c6_linear_cooling(), TIMES, NOISE**2, outputs=("C", "L10"))
    weakest = fisher_information(reference_model, experiment)
    print("weakest direction:", np.round(np.linalg.svd(weakest.root)[2][-1], 3), "\n")

    rows = []
    for tolerance in (1e-7, 1e-8, 1e-9, 1e-10):
        model = c6_model(settings=IntegratorSettings(abstol=tolerance, reltol=tolerance))
        seconds = median_time(lambda model=model: sensitivity_root(model, theta), repeats)
        values = eigenvalues_from_root(sensitivity_root(model, theta))
        rows.append(
            (f"CasADi sensitivities, tol {tolerance:.0e}", seconds, digits(values, reference))
        )
    for tolerance in (1e-10, 1e-12):
        model = c6_model(settings=IntegratorSettings(abstol=tolerance, reltol=tolerance))
        best = max(
            steps,
            key=lambda step, model=model: digits(
                eigenvalues_from_root(difference_root(model, theta, step)), reference
            ).min(),
        )
        seconds = median_time(
            lambda model=model, best=best: difference_root(model, theta, best), max(3, repeats // 3)
        )
        values = eigenvalues_from_root(difference_root(model, theta, best))
        rows.append(
            (
                f"central differences, tol {tolerance:.0e}, step {best:.0e}",
                seconds,
                digits(values, reference),
            )
        )

    fastest_difference = min(row[1] for row in rows if row[0].startswith("central"))
    print(f"{'method':48s} {'ms':>8s} {'vs FD':>7s}  digits per eigenvalue (ascending)   min")
    for label, seconds, row_digits in rows:
        print(
            f"{label:48s} {1e3 * seconds:8.2f} {fastest_difference / seconds:7.1f}x  "
            + " ".join(f"{d:4.1f}" for d in row_digits)
            + f"   {row_digits.min():4.1f}"
        )

    default = c6_model()
    plain = median_time(lambda: default.simulate(c6_linear_cooling(), TIMES), repeats)
    sensitive = median_time(
        lambda: default.simulate(c6_linear_cooling(), TIMES, sensitivities=True), repeats
    )
    growth = c6_model(fixed=["kb", "Eb/R", "b"])
    growth_experiment = BatchExperiment(
        c6_linear_cooling(), TIMES[1:], NOISE**2, outputs=("C", "L10")
    )
    start = time.perf_counter()
    estimator = Estimator(growth, [growth_experiment])
    build = time.perf_counter() - start
    rng = np.random.default_rng(0)
    batches = [
        simulate_batch(growth, growth_experiment, rng=rng)
        for _ in range(3 if arguments.quick else 5)
    ]
    fits = []
    for batch in batches:
        start = time.perf_counter()
        result = estimator.fit([batch.measurements])
        fits.append((time.perf_counter() - start, result.iterations))
    print()
    print(f"one batch simulation (default tolerances 1e-9): {1e3 * plain:.2f} ms")
    print(f"one sensitivity simulation (six parameters):    {1e3 * sensitive:.2f} ms")
    print(f"estimator build (kg, Eg/R, g):                   {1e3 * build:.1f} ms")
    print(
        "one estimation (IPOPT, Gauss-Newton):            "
        f"{1e3 * np.median([f[0] for f in fits]):.0f} ms median, "
        f"{int(np.median([f[1] for f in fits]))} iterations"
    )
    if arguments.designs:
        kinetics = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
        recipe = PiecewiseConstant(
            np.linspace(0.0, 30.0, 7), [28.08, 28.08, 34.88, 32.65, 21.80, 21.80]
        )
        start = time.perf_counter()
        study = excitation_study(kinetics, recipe, rng=np.random.default_rng(1))
        print(
            f"C6b excitation study (least costly + D-optimal + scalings): "
            f"{time.perf_counter() - start:.1f} s; least costly cost {study.least_costly.cost:.4g} "
            f"({study.least_costly.iterations} IPOPT iterations), D-optimal at "
            f"{study.d_optimal.cost:.4g} misses the requirement (margin "
            f"{study.required.margin(study.d_optimal.information):.3g}), binary ±10 K costs "
            f"{study.binary_cost:.4g}"
        )
    print(
        "recipe optimisation, estimation with a prior, ILC and NMPC step: bench_crystallization.py"
    )


if __name__ == "__main__":
    main()
