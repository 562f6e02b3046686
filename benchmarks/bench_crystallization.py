"""C6 crystalliser: time per batch, estimation, recipe optimisation, ILC update and NMPC step.

The pieces of the batch-to-batch study of :mod:`crystallization.study`, each
timed in one run on the same problem (the true plant of
:mod:`crystallization.plant`, θ = (log kb, log b, log kg, log g), C and L10
every 60 s over the 1800 s batch):

* one batch simulation on the plant (CVODES, tolerances 1e-11) with noise;
* one estimation of θ from a batch with the nominal prior (9.1)–(9.2)
  (:func:`crystallization.estimate_kinetics`, IPOPT Gauss–Newton, with the
  identifiability check and the covariance);
* one recipe optimisation (:class:`crystallization.recipe.RecipeOptimizer`,
  IPOPT with a limited-memory Hessian through CVODES sensitivities), the NLP
  built once, re-solved at the nominal and the true θ;
* one ILC update (lifted Jacobian by CasADi + the cvxpy/Clarabel QP);
* one NMPC step (:class:`mpc.MPC` on the RK4-sampled model, horizon 8,
  median over a closed-loop batch), without and with the information
  constraint (--information, about a minute).

    python benchmarks/bench_crystallization.py
    python benchmarks/bench_crystallization.py --quick        # fewer repeats
    python benchmarks/bench_crystallization.py --information  # adds the NMPC with (7.7)
    python benchmarks/bench_crystallization.py --multilevel 400  # only the C6b multilevel MC

``--multilevel N`` runs instead the Monte Carlo of the finite-batch multilevel
design of C6b (:func:`crystallization.excitation.multilevel_excitation`,
recipe ± 2 K per hold) against the random sequence of the same levels and
length (uniform over the same admissible sequences), N refits each (about
0.25 s per refit), with the det and trace of the sample covariances, their
reduction and the predictions Σ p I⁻¹ and M(p)⁻¹.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from casadi_oed import Experiment
from casadi_oed.nonlinear import PiecewiseConstant
from crystallization import c6b_model, estimate_kinetics
from crystallization.closed_loop import run_closed_loop, sampled_model
from crystallization.excitation import multilevel_excitation, multilevel_monte_carlo
from crystallization.ilc import SupersaturationILC, measured_supersaturation
from crystallization.plant import TruePlant, learning_model, nominal_prior
from crystallization.recipe import RecipeOptimizer
from crystallization.study import EXCITATION_RECIPE, MULTILEVEL_AMPLITUDE
from mpc import InformationTracker

TIMES = np.arange(60.0, 1800.1, 60.0)


def median_time(function, repeats: int) -> float:
    """Median wall time of ``function()`` over ``repeats`` calls (after one warm-up)."""
    function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def multilevel_benchmark(runs: int) -> None:
    """The C6b multilevel design vs the random sequence, ``runs`` refits each (seed 0)."""
    recipe = PiecewiseConstant(np.linspace(0.0, 30.0, 7), list(EXCITATION_RECIPE))
    model = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
    start = time.perf_counter()
    excitation = multilevel_excitation(model, recipe, (-MULTILEVEL_AMPLITUDE, MULTILEVEL_AMPLITUDE))
    design_time = time.perf_counter() - start
    start = time.perf_counter()
    comparison = multilevel_monte_carlo(model, excitation, runs, rng=np.random.default_rng(0))
    monte_carlo_time = time.perf_counter() - start
    p = excitation.design.probabilities
    print(
        f"C6b multilevel design, recipe ± {MULTILEVEL_AMPLITUDE:g} K: "
        f"{excitation.offsets.shape[0]} admissible of 64, design {design_time:.1f} s; "
        f"support {[excitation.offsets[i].tolist() for i in np.flatnonzero(p > 1e-3)]}, "
        f"p {p[p > 1e-3].round(3).tolist()}"
    )
    print(
        f"{runs} refits per design in {monte_carlo_time:.0f} s, {comparison.failures} failed; "
        f"SE of a log det {comparison.log_det_standard_error():.3f}"
    )
    rows = {
        "Monte Carlo": (comparison.designed_covariance, comparison.random_covariance),
        "predicted Σ p I⁻¹": (comparison.designed_prediction, comparison.random_prediction),
        "M(p)⁻¹": (comparison.designed_information_bound, comparison.random_information_bound),
    }
    for label, (designed, random) in rows.items():
        det_ratio = np.linalg.det(designed) / np.linalg.det(random)
        trace_ratio = np.trace(designed) / np.trace(random)
        print(
            f"{label:18s} det {np.linalg.det(designed):.3e} vs {np.linalg.det(random):.3e} "
            f"(reduction {100 * (1 - det_ratio):.0f} %), trace {np.trace(designed):.3e} vs "
            f"{np.trace(random):.3e} (reduction {100 * (1 - trace_ratio):.0f} %)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument(
        "--information",
        action="store_true",
        help="also an NMPC batch with the information constraint",
    )
    parser.add_argument(
        "--multilevel",
        type=int,
        default=0,
        metavar="N",
        help="only the C6b multilevel Monte Carlo, N refits per design",
    )
    arguments = parser.parse_args()
    if arguments.multilevel:
        multilevel_benchmark(arguments.multilevel)
        return
    repeats = 3 if arguments.quick else 7
    rng = np.random.default_rng(0)
    plant, model = TruePlant(), learning_model()
    prior = nominal_prior(model)

    start = time.perf_counter()
    optimizer = RecipeOptimizer(model)
    build = time.perf_counter() - start
    solves = []
    for theta in (model.nominal_theta, plant.theta(model)):
        start = time.perf_counter()
        recipe = optimizer.solve(theta)
        solves.append((time.perf_counter() - start, recipe.iterations))
    nominal = optimizer.solve()
    batch = plant.run(nominal.profile, rng=rng)
    simulate = median_time(lambda: plant.run(nominal.profile, rng=rng), repeats)
    estimates = []
    for _ in range(max(2, repeats // 2)):
        start = time.perf_counter()
        result = estimate_kinetics(model, batch, prior=prior)
        estimates.append((time.perf_counter() - start, result.iterations))
    reference = model.simulate(nominal.profile, TIMES).outputs[:, 2]
    controller = SupersaturationILC(model, reference)
    measured = measured_supersaturation(batch)
    update = median_time(lambda: controller.update(nominal.rates, measured), repeats)
    optimum = optimizer.solve(plant.theta(model))
    target = model.simulate(optimum.profile, TIMES, plant.theta(model)).outputs[:, 2]
    start = time.perf_counter()
    run = run_closed_loop(model, target, rng=rng, plant=plant)
    closed = time.perf_counter() - start

    print("C6 crystalliser, θ = (log kb, log b, log kg, log g), C and L10 every 60 s, 1800 s")
    print(f"one plant batch (CVODES 1e-11, with noise):        {1e3 * simulate:8.1f} ms")
    print(
        "one estimation with the prior (IPOPT GN):          "
        f"{1e3 * np.median([e[0] for e in estimates]):8.0f} ms, "
        f"{int(np.median([e[1] for e in estimates]))} iterations"
    )
    print(f"recipe NLP build:                                   {1e3 * build:8.1f} ms")
    for (seconds, iterations), label in zip(solves, ("nominal θ", "true θ"), strict=True):
        print(
            f"one recipe optimisation ({label:9s}):              {seconds:8.2f} s, "
            f"{iterations} iterations"
        )
    print(f"one ILC update (Jacobian + QP):                     {1e3 * update:8.1f} ms")
    print(
        "one NMPC step (horizon 8, plain):                  "
        f"{1e3 * np.median(run.solve_times):8.1f} ms median, "
        f"{1e3 * np.percentile(run.solve_times, 95):.0f} ms p95; whole batch with the plant "
        f"{closed:.1f} s"
    )
    print(
        "ratios: recipe / estimation "
        f"{solves[0][0] / np.median([e[0] for e in estimates]):.1f}, "
        f"estimation / plant batch {np.median([e[0] for e in estimates]) / simulate:.0f}, "
        f"NMPC step / plant batch {np.median(run.solve_times) / simulate:.1f}"
    )
    if arguments.information:
        tracker = InformationTracker(Experiment(sampled_model(model), model.nominal_theta, 1e-6))
        for y, u in zip(run.supersaturation, run.temperatures, strict=True):
            tracker.advance(float(y), float(u))
        start = time.perf_counter()
        informed = run_closed_loop(
            model, target, rng=rng, plant=plant, requirement=2.0 * tracker.information
        )
        print(
            "one NMPC step with the information constraint:    "
            f"{1e3 * np.median(informed.solve_times):8.0f} ms median "
            f"(batch {time.perf_counter() - start:.0f} s; margin {informed.margin:.3f})"
        )


if __name__ == "__main__":
    main()
