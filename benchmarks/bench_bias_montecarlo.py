"""The large Monte Carlo runs behind the bias tests, and batched against per-record identification.

What is measured
----------------
On the reference problem of :func:`casadi_oed.bias.undermodelled_oe_scenario`
(OE(2, 2) of a fourth-order OE plant, σ² = 0.02, white unit-variance input):

1. the asymptotic model θ* against the average of R estimates at N = 10⁴ (z-scores
   (mean − θ*)/s.e.), and the generalised eigenvalues of the sample covariance
   against the sandwich Ψ⁻¹QΨ⁻¹/N and against the full-order formula λ̄(Ēψψᵀ)⁻¹/N;
2. the validation rates of the bias-aware and the variance-only designs with
   R runs each (N = 1000);
3. CPU time (time.process_time) of ``identify_batch`` on R records against R calls
   of ``identify``, in interleaved rounds (batch, loop, batch, loop, ...), medians
   and their ratio.

Run:  python benchmarks/bench_bias_montecarlo.py [--runs R] [--rounds K]
      (defaults R = 1000, K = 3; a few minutes on a shared 2-core machine)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import casadi_oed as oed
from casadi_oed import bias


def asymptotics(scenario: bias.BiasScenario, runs: int, n_samples: int) -> None:
    model = bias.asymptotic_model(scenario.structure, scenario.plant, 1.0)
    white = oed.DesignedSpectrum(oed.WhiteSpectrum(), [1.0])
    u, y = bias.simulate_records(scenario.plant, white, n_samples, runs, np.random.default_rng(1))
    estimates = bias.identify_batch(scenario.structure, u, y, model.theta)
    sample = estimates.sample_covariance()
    z = (estimates.sample_mean() - model.theta) / np.sqrt(np.diag(sample) / runs)
    print(f"N = {n_samples}, R = {runs}: z-scores of the mean against θ*: {np.round(z, 2)}")
    for label, reference in (
        ("sandwich", model.covariance(n_samples)),
        ("full-order (6.7)", model.full_order_covariance(n_samples)),
    ):
        ratios = np.sort(np.linalg.eigvals(np.linalg.solve(reference, sample)).real)
        print(f"  eigenvalues of sample / {label}: {np.round(ratios, 3)}")


def validation(scenario: bias.BiasScenario, runs: int) -> None:
    structure, plant = scenario.structure, scenario.plant
    requirement, n = scenario.requirement, scenario.n_samples
    spectrum = oed.MASpectrum(8)
    pilot = bias.asymptotic_model(structure, plant, 1.0)
    designs = {
        "variance-only": bias.variance_only_design(
            structure, pilot.theta, plant, requirement, n, spectrum=spectrum
        ),
        "bias-aware": bias.bias_aware_design(structure, plant, requirement, n, spectrum=spectrum),
    }
    for label, design in designs.items():
        rate = bias.validation_rate(
            structure, plant, design.spectrum, requirement, n, n_runs=runs, seed=3
        )
        print(
            f"{label:>14}: cost {design.cost:.5f}, validated {rate.passed_runs}/{runs} = "
            f"{rate.rate:.3f} ± {rate.standard_error:.3f}"
        )


def timing(scenario: bias.BiasScenario, runs: int, rounds: int) -> None:
    model = bias.asymptotic_model(scenario.structure, scenario.plant, 1.0)
    white = oed.DesignedSpectrum(oed.WhiteSpectrum(), [1.0])
    u, y = bias.simulate_records(scenario.plant, white, 1000, runs, np.random.default_rng(2))
    times: dict[str, list[float]] = {"batch": [], "loop": []}
    for _ in range(rounds):
        start = time.process_time()
        bias.identify_batch(scenario.structure, u, y, model.theta)
        times["batch"].append(time.process_time() - start)
        start = time.process_time()
        for row in range(runs):
            oed.identify(scenario.structure, oed.Dataset(u=u[row], y=y[row]))
        times["loop"].append(time.process_time() - start)
    batch, loop = np.median(times["batch"]), np.median(times["loop"])
    print(
        f"{runs} OE(2, 2) fits at N = 1000, CPU medians of {rounds} interleaved rounds: "
        f"identify_batch {batch:.2f} s, identify per record {loop:.2f} s, ratio {loop / batch:.1f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=3)
    arguments = parser.parse_args()
    scenario = bias.undermodelled_oe_scenario()
    asymptotics(scenario, arguments.runs, 10_000)
    validation(scenario, 2 * arguments.runs)
    timing(scenario, min(arguments.runs, 300), arguments.rounds)


if __name__ == "__main__":
    main()
