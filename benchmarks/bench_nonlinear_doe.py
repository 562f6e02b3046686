"""Pyomo.DoE's reactor example: CPU time, global starts, two experiments, robust and sequential.

The problem is :func:`casadi_oed.cases.reactor.reactor_kinetics` (A → B → C,
θ = log A1, log A2, log E1, log E2; CA, CB, CC at 9 times, σ = 0.01 M; design
CA(0) ∈ [1, 5] M and T on 8 holds in [300, 700] K). Printed:

* **CPU time** (``time.process_time``, medians over interleaved rounds, each
  round building the model afresh so that the integrators are compiled inside
  the timing, as Pyomo builds its model inside ``run_doe``): (a) the D-optimal
  design from Pyomo's start (``optimal_design``, NLP construction and the
  a-posteriori check included), (b) the 2 × 2 factorial of CA(0) ∈ {1, 5},
  T[0] ∈ {300, 700} (``factorial_map``). Pyomo.DoE is not installed here (it
  needs an IPOPT AMPL executable that PyPI does not ship); the ratios are
  against the figures measured with Pyomo.DoE on this kind of machine and
  stated with the task: ``run_doe`` 5.1–5.4 s CPU and ``compute_FIM`` on the
  2 × 2 factorial 1.53–1.66 s (the ratio uses the lower, least favourable end);
* **global starts**: ``multistart_design`` from Pyomo's start plus a Latin
  hypercube of ``--starts`` points against the best of 20 uniformly random
  starts (``optimal_design``), with the spread of the local optima;
* **two experiments** designed together (started from the sequential pair)
  against one after the other (the second with the first's information as
  prior);
* **robust design** over the ellipsoid of a preliminary experiment with σ =
  0.1 M, against the local design at a θ drawn from that ellipsoid: worst and
  median log10 det over 200 draws;
* **sequential coverage**: ``sequential_coverage`` over ``--runs`` runs (two
  designed rounds after Pyomo's start as preliminary), the fraction of runs whose
  95 % ellipsoid holds θ0 per round, against 0.95 ± 3 binomial standard errors.

    python benchmarks/bench_nonlinear_doe.py                 # ~10 min on 2 cores
    python benchmarks/bench_nonlinear_doe.py --quick         # 3 rounds, 12 starts, 20 runs
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from casadi_oed.cases.reactor import reactor_kinetics
from casadi_oed.errors import NotInformativeError, SolverError
from casadi_oed.nonlinear import (
    BatchExperiment,
    MultiStartSettings,
    criterion_at,
    ellipsoid_samples,
    factorial_map,
    fisher_information,
    multistart_design,
    optimal_design,
    robust_design,
    sequential_coverage,
)

PYOMO_RUN_DOE = (5.1, 5.4)
PYOMO_FACTORIAL = (1.53, 1.66)


def timings(rounds: int) -> None:
    times: dict[str, list[float]] = {"run_doe": [], "factorial": []}
    values = {}
    for _ in range(rounds):
        clock = time.process_time()
        case = reactor_kinetics()
        design = optimal_design(case.model, case.template, case.space, "D")
        times["run_doe"].append(time.process_time() - clock)
        values["run_doe"] = design.value
        clock = time.process_time()
        case = reactor_kinetics()
        grid = factorial_map(
            case.model, case.template, case.space, {"CA(0)": [1.0, 5.0], "T[0]": [300.0, 700.0]}
        )
        times["factorial"].append(time.process_time() - clock)
        values["factorial"] = grid.values.ravel()
    for key, pyomo in (("run_doe", PYOMO_RUN_DOE), ("factorial", PYOMO_FACTORIAL)):
        median = float(np.median(times[key]))
        print(
            f"{key:>10}: median {median:.3f} s CPU over {rounds} rounds "
            f"(min {min(times[key]):.3f}); Pyomo.DoE {pyomo[0]}–{pyomo[1]} s: "
            f"{pyomo[0] / median:.1f}× faster; result {np.round(values[key], 4)}"
        )


def global_starts(n_starts: int) -> None:
    case = reactor_kinetics()
    model, template, space = case.model, case.template, case.space
    local = optimal_design(model, template, space, "D")
    clock = time.perf_counter()
    result = multistart_design(
        model,
        template,
        space,
        "D",
        multistart=MultiStartSettings(n_starts=n_starts, seed=3, n_jobs=2),
        starts=[local.vector],
    )
    wall = time.perf_counter() - clock
    worst, median, best = result.spread
    print(
        f"multi-start ({n_starts} + Pyomo's start, 2 processes, {wall:.1f} s wall): best "
        f"{best:.4f}, median {median:.4f}, worst {worst:.4f}; re-seeds "
        f"{int(result.reseeds.sum())}, failed {len(result.failures)}; Pyomo's start "
        f"{local.value:.4f}"
    )
    rng = np.random.default_rng(2024)
    random_values = []
    layout = space.layout(model, template)
    for _ in range(20):
        start = layout.lower + rng.uniform(size=layout.size) * (layout.upper - layout.lower)
        try:
            random_values.append(optimal_design(model, template, space, "D", start=start).value)
        except (NotInformativeError, SolverError):
            pass
    print(
        f"20 random starts: best {max(random_values):.4f}, median {np.median(random_values):.4f}, "
        f"{20 - len(random_values)} failed; multi-start ≥ all: "
        f"{result.best.value >= max(random_values) - 1e-6}"
    )
    first = result.best
    second = optimal_design(model, template, space, "D", prior_information=first.information)
    together = optimal_design(
        model, template, space, "D", n_experiments=2, start=[first.point, second.point]
    )
    print(
        f"two experiments: together log10 det {together.value:.4f}, one after the other "
        f"{second.value:.4f} (det ratio {10 ** (together.value - second.value):.4f})"
    )


def robust() -> None:
    case = reactor_kinetics()
    model, template, space = case.model, case.template, case.space
    preliminary = BatchExperiment(template.profile, template.sampling_times, 1e-2)
    covariance = np.linalg.inv(fisher_information(model, preliminary).information)
    wrong = ellipsoid_samples(model.nominal_theta, covariance, 1, rng=np.random.default_rng(7))[0]
    local = optimal_design(model, template, space, "D", theta=wrong)
    sturdy = robust_design(model, template, space, "D", theta=wrong, covariance=covariance)
    draws = ellipsoid_samples(wrong, covariance, 200, rng=np.random.default_rng(8))
    truth = model.nominal_theta[None, :]
    for label, design in (("local at the wrong θ", local), ("robust", sturdy)):
        values = criterion_at(model, template, space, design, draws)
        at_truth = criterion_at(model, template, space, design, truth)[0]
        print(
            f"{label:>20}: worst {values.min():.4f}, median {np.median(values):.4f} over 200 "
            f"draws; at θ0 {at_truth:.4f}"
        )


def coverage(n_runs: int) -> None:
    case = reactor_kinetics()
    clock = time.perf_counter()
    study = sequential_coverage(
        case.model, case.template, case.space, "D", n_runs=n_runs, seed=5, n_jobs=2
    )
    wall = time.perf_counter() - clock
    band = 3 * study.standard_error
    print(
        f"sequential coverage over {study.covered.shape[0]} runs ({wall:.0f} s wall, "
        f"{len(study.failures)} failed): {np.round(study.fraction, 3).tolist()} per round; "
        f"0.95 ± {band:.3f}: {bool(np.all(np.abs(study.fraction - 0.95) <= band))}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--starts", type=int, default=40)
    parser.add_argument("--runs", type=int, default=100)
    arguments = parser.parse_args()
    if arguments.quick:
        arguments.rounds, arguments.starts, arguments.runs = 3, 12, 20
    timings(arguments.rounds)
    global_starts(arguments.starts)
    robust()
    coverage(arguments.runs)


if __name__ == "__main__":
    main()
