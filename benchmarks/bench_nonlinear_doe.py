"""Pyomo.DoE's reactor example: CPU time, global starts, two experiments, robust and sequential.

The problem is :func:`casadi_oed.cases.reactor.reactor_kinetics` (A → B → C,
θ = log A1, log A2, log E1, log E2; CA, CB, CC at 9 times, σ = 0.01 M; design
CA(0) ∈ [1, 5] M and T on 8 holds in [300, 700] K). Printed:

* **shortcuts**: CPU time of 20 estimator fits from one start re-using the start's
  information against recomputing it per fit, and of the information of 5 designed
  initial states re-using the model's integrators against compiling them per state,
  and of running and estimating 2 designed initial states (a sequential round's tail);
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
* **global starts**: the D-optima of ``optimal_design`` from 20 uniformly random
  starts against ``multistart_design`` (``--starts`` Latin hypercube points, its
  bound moves, 2 processes) for ``--seeds`` hypercube seeds: the best, how many
  starts reached it, the accepted bound moves and the spread of the local optima;
* **two experiments** designed together (started from the sequential pair)
  against one after the other (the second with the first's information as
  prior);
* **robust design** over the ellipsoid of a preliminary experiment with σ =
  0.1, 0.32 and 0.45 M, against the local design at a θ drawn from that
  ellipsoid: worst, median and mean log10 det over 200 draws, and the paired
  difference robust − local with its standard error;
* **sequential coverage**: ``sequential_coverage`` over ``--runs`` runs (two
  designed rounds after Pyomo's start as preliminary), the fraction of runs whose
  95 % ellipsoid holds θ0 per round, against 0.95 ± 3 binomial standard errors.

    python benchmarks/bench_nonlinear_doe.py                 # ~15-50 min on 2 shared cores
    python benchmarks/bench_nonlinear_doe.py --quick         # 3 rounds, 1 seed, 20 runs
    python benchmarks/bench_nonlinear_doe.py --shortcuts     # only the shortcut ratios
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from casadi_oed.cases.reactor import reactor_kinetics
from casadi_oed.errors import NotInformativeError, SolverError
from casadi_oed.nonlinear import (
    BatchExperiment,
    Estimator,
    MultiStartSettings,
    criterion_at,
    ellipsoid_samples,
    estimate,
    factorial_map,
    fisher_information,
    multistart_design,
    optimal_design,
    robust_design,
    sequential_coverage,
    simulate_batch,
    with_initial_state,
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


def random_optima(case, n: int = 20, seed: int = 2024) -> np.ndarray:
    """The D-optima of ``optimal_design`` from ``n`` uniformly random starts (NaN: failed)."""
    model, template, space = case.model, case.template, case.space
    rng = np.random.default_rng(seed)
    layout = space.layout(model, template)
    values = np.full(n, np.nan)
    for i in range(n):
        start = layout.lower + rng.uniform(size=layout.size) * (layout.upper - layout.lower)
        try:
            values[i] = optimal_design(model, template, space, "D", start=start).value
        except (NotInformativeError, SolverError):
            pass
    return values


def global_starts(n_starts: int, n_seeds: int) -> None:
    case = reactor_kinetics()
    model, template, space = case.model, case.template, case.space
    local = optimal_design(model, template, space, "D")
    randoms = random_optima(case)
    finite = randoms[np.isfinite(randoms)]
    print(
        f"20 uniformly random starts: best {finite.max():.4f}, median {np.median(finite):.4f}, "
        f"worst {finite.min():.4f}, {int(np.sum(randoms > finite.max() - 1e-4))} at the best, "
        f"{20 - finite.size} failed; Pyomo's start {local.value:.4f}"
    )
    for seed in range(n_seeds):
        clock, cpu = time.perf_counter(), time.process_time()
        result = multistart_design(
            model,
            template,
            space,
            "D",
            multistart=MultiStartSettings(n_starts=n_starts, seed=seed, n_jobs=2),
        )
        wall, cpu = time.perf_counter() - clock, time.process_time() - cpu
        values = result.values[np.isfinite(result.values)]
        there = int(np.sum(values > result.best.value - 1e-4))
        distinct, counts = np.unique(np.round(values, 3), return_counts=True)
        moves = "; ".join(
            f"{m.variable}→{m.bound}: {m.before:.4f}→{m.after:.4f}" for m in result.moves
        )
        print(
            f"multi-start seed {seed} ({n_starts} Latin hypercube starts, 2 processes, "
            f"{wall:.1f} s wall, {cpu:.1f} s CPU in the main process): best {result.best.value:.4f}"
            f" (best of the starts alone {values.max():.4f}, {there} of "
            f"{n_starts} starts there); ≥ all 20 random: "
            f"{result.best.value >= finite.max() - 1e-6}; {len(result.failures)} failed, re-seeds "
            f"{int(result.reseeds.sum())}; bound moves: {moves or 'none'}"
        )
        print(
            "    local optima of the starts (log10 det × count): "
            + ", ".join(f"{v:.3f}×{c}" for v, c in zip(distinct[::-1], counts[::-1], strict=True))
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


def robust(noise_variance: float) -> None:
    """Robust against local design over the ellipsoid of a preliminary experiment with σ²."""
    case = reactor_kinetics()
    model, template, space = case.model, case.template, case.space
    preliminary = BatchExperiment(template.profile, template.sampling_times, noise_variance)
    covariance = np.linalg.inv(fisher_information(model, preliminary).information)
    wrong = ellipsoid_samples(model.nominal_theta, covariance, 1, rng=np.random.default_rng(7))[0]
    local = optimal_design(model, template, space, "D", theta=wrong)
    sturdy = robust_design(model, template, space, "D", theta=wrong, covariance=covariance)
    draws = ellipsoid_samples(wrong, covariance, 200, rng=np.random.default_rng(8))
    truth = model.nominal_theta[None, :]
    print(
        f"robust design, preliminary σ = {np.sqrt(noise_variance):.2g} M (σ(θ) "
        f"{np.round(np.sqrt(np.diag(covariance)), 3).tolist()}):"
    )
    values = {}
    for label, design in (("local at the wrong θ", local), ("robust", sturdy)):
        values[label] = criterion_at(model, template, space, design, draws)
        at_truth = criterion_at(model, template, space, design, truth)[0]
        v = values[label]
        print(
            f"{label:>22}: worst {v.min():.4f}, median {np.median(v):.4f}, mean {v.mean():.4f} "
            f"over 200 draws; at θ0 {at_truth:.4f}; T "
            f"{np.round(design.point.values.ravel()).astype(int).tolist()}"
        )
    # Paired over the same draws: the mean difference and its standard error.
    difference = values["robust"] - values["local at the wrong θ"]
    error = difference.std(ddof=1) / np.sqrt(difference.size)
    gain = np.median(values["robust"]) - np.median(values["local at the wrong θ"])
    print(
        f"{'':>22}  robust − local per draw: mean {difference.mean():.4f} ± {error:.4f} (s.e.) "
        f"decades, median gain {gain:.4f}, "
        f"robust better on {np.mean(difference > 0):.0%} of the draws"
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


def _interleaved(paths: dict[str, Any], rounds: int) -> dict[str, float]:
    """Median CPU seconds of each path, the paths alternating within every round."""
    times: dict[str, list[float]] = {name: [] for name in paths}
    for _ in range(rounds):
        for name, path in paths.items():
            clock = time.process_time()
            path()
            times[name].append(time.process_time() - clock)
    return {name: float(np.median(values)) for name, values in times.items()}


def shortcuts(rounds: int) -> None:
    """What the compile-once shortcuts save, against the path without them (same numbers)."""
    case = reactor_kinetics()
    model, template = case.model, case.template
    estimator = Estimator(model, [template])
    rng = np.random.default_rng(3)
    data = [simulate_batch(model, template, rng=rng).measurements for _ in range(20)]

    def fits(fresh: bool) -> None:
        for measurements in data:
            if fresh:  # the information at θ_init recomputed for every fit
                estimator._initial.clear()
            estimator.fit([measurements])

    fisher_information(model, template)  # the parent model's integrators compiled once

    def designed_states(fresh: bool) -> None:
        for concentration in np.linspace(1.0, 5.0, 5):
            designed = with_initial_state(model, {"CA": concentration})
            if fresh:  # a designed model compiling its own integrators
                designed._function_cache.clear()
            fisher_information(designed, template)

    def designed_estimates(fresh: bool) -> None:
        for concentration in (2.0, 4.0):  # a sequential round: run, then estimate
            designed = with_initial_state(model, {"CA": concentration})
            if fresh:
                designed._function_cache.clear()
            batch = simulate_batch(designed, template, rng=np.random.default_rng(1))
            estimate(designed, batch)

    for label, path in (
        ("20 estimator fits from one start", fits),
        ("5 designed CA(0): information", designed_states),
        ("2 designed CA(0): run and estimate", designed_estimates),
    ):
        median = _interleaved(
            {"shortcut": lambda p=path: p(False), "fresh": lambda p=path: p(True)}, rounds
        )
        print(
            f"{label:>34}: {median['shortcut']:.3f} s CPU vs {median['fresh']:.3f} s without "
            f"the shortcut ({median['fresh'] / median['shortcut']:.2f}x), median of {rounds}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--starts", type=int, default=20)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--shortcuts", action="store_true", help="only the shortcut ratios")
    arguments = parser.parse_args()
    if arguments.quick:
        arguments.rounds, arguments.seeds, arguments.runs = 3, 1, 20
    shortcuts(arguments.rounds)
    if arguments.shortcuts:
        return
    timings(arguments.rounds)
    global_starts(arguments.starts, arguments.seeds)
    for variance in (1e-2, 1e-1, 0.2):
        robust(variance)
    coverage(arguments.runs)


if __name__ == "__main__":
    main()
