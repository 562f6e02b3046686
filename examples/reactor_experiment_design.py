"""Pyomo.DoE's reactor kinetics example with casadi_oed's nonlinear experiment design.

Run:  python examples/reactor_experiment_design.py [output-folder]

A → B → C with Arrhenius rates, θ = (log A1, log A2, log E1, log E2), CA, CB,
CC measured at nine times with σ = 0.01 M (Wang and Dowling, AIChE J. 2022;
:func:`casadi_oed.cases.reactor.reactor_kinetics`). Design variables: CA(0) in
[1, 5] M and the temperature on eight holds in [300, 700] K. The script

1. checks the Fisher information against an independent scipy Radau
   integration of the sensitivity equations (≥ 8 digits);
2. designs the D-optimal experiment from Pyomo's start (a local optimum,
   log10 det 19.29), then from a Latin hypercube of 20 starts (parallel, through
   the Monte Carlo engine) with bound moves, against the best of 20 uniformly
   random starts;
3. reports every criterion (D, A, E, modified E, pseudo-A) from Pyomo's start,
   and a rounded selection of 5 of the 8 informative sampling times;
4. designs two experiments together against one after the other;
5. designs robustly over an uncertainty ellipsoid against the local design at
   the wrong θ, over 200 draws (no gain for σ = 0.1 M in the preliminary
   experiment, a gain for σ = 0.45 M);
6. maps log10 det over CA(0) × T on the first hold (Pyomo's
   ``compute_FIM_full_factorial`` ranges) as a heatmap;
7. runs one sequential design (design → run → estimate → redesign).

The 100-run coverage study and the CPU comparison with Pyomo.DoE are in
``benchmarks/bench_nonlinear_doe.py``.
"""

import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np

from casadi_oed.cases.reactor import reactor_kinetics, reference_information
from casadi_oed.errors import NotInformativeError, SolverError
from casadi_oed.nonlinear import (
    BatchExperiment,
    DesignSpace,
    DoESettings,
    IntegratorSettings,
    MultiStartSettings,
    SampleSelection,
    SequentialSettings,
    criterion_at,
    ellipsoid_samples,
    factorial_figure,
    factorial_map,
    fisher_information,
    multistart_design,
    optimal_design,
    robust_design,
    sequential_design,
)
from casadi_oed.plotting import save_figure

output = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output")
output.mkdir(parents=True, exist_ok=True)
checks = []


def check(name, passed, detail):
    checks.append(passed)
    print(f"  [{'passed' if passed else 'FAILED'}] {name}: {detail}")


case = reactor_kinetics()
model, template, space = case.model, case.template, case.space

tight = model.with_settings(IntegratorSettings(abstol=1e-12, reltol=1e-12))
print("1. Information at Pyomo's start against scipy Radau (rtol 1e-10)")
ours = fisher_information(tight, template).information
radau = reference_information(template.profile.values.ravel(), 5.0)
error = np.linalg.norm(ours - radau) / np.linalg.norm(radau)
det_error = abs(np.linalg.det(ours) / np.linalg.det(radau) - 1)
check(
    "8 digits", error < 1e-8 and det_error < 1e-8, f"|ΔM|/|M| {error:.1e}, Δdet/det {det_error:.1e}"
)

print("2. D-optimal design: Pyomo's start, a Latin hypercube, 20 random starts")
clock = time.process_time()
local = optimal_design(model, template, space, "D")
seconds = time.process_time() - clock
print(
    f"  from Pyomo's start: log10 det {local.value:.4f} ({local.solver.status}, "
    f"{local.solver.iterations} iterations, {seconds:.2f} s CPU with the NLP's construction)"
)
print(f"  standard deviations of log A1, log A2, log E1, log E2: {local.standard_deviations}")
clock = time.perf_counter()
best = multistart_design(
    model, template, space, "D", multistart=MultiStartSettings(n_starts=20, n_jobs=2)
)
worst, median, top = best.spread
print(
    f"  multi-start (20 Latin hypercube points, 2 processes, {time.perf_counter() - clock:.1f} s "
    f"wall): best {top:.4f}, median {median:.4f}, worst {worst:.4f}; re-seeded starts "
    f"{int(best.reseeds.sum())}, failed {len(best.failures)}"
)
for move in best.moves:
    print(f"  bound move {move.variable} → {move.bound}: {move.before:.4f} → {move.after:.4f}")
print(
    f"  best design: CA(0) = {best.best.point.initial_states['CA']:.2f} M, T = "
    f"{np.round(best.best.point.values.ravel(), 1).tolist()} K"
)
layout = space.layout(model, template)
rng = np.random.default_rng(2024)
random_values = []
# The baseline's starts that converge take 18-191 iterations; the two that do not
# would run to the default 500 (12 s each), so the baseline stops them at 250.
baseline = DoESettings(max_iterations=250)
for _ in range(20):
    start = layout.lower + rng.uniform(size=layout.size) * (layout.upper - layout.lower)
    try:
        random_values.append(
            optimal_design(model, template, space, "D", start=start, settings=baseline).value
        )
    except (NotInformativeError, SolverError) as error:
        print(f"  a random start failed: {type(error).__name__}")
check(
    "multi-start ≥ every random start",
    best.best.value >= max(random_values) - 1e-6,
    f"{best.best.value:.4f} vs best of {len(random_values)} random starts "
    f"{max(random_values):.4f} (median {np.median(random_values):.4f})",
)
check(
    "multi-start better than Pyomo's start",
    best.best.value > local.value + 0.1,
    f"det ratio {10 ** (best.best.value - local.value):.2f}",
)

print("3. Every criterion from Pyomo's start")
for criterion in ("D", "A", "E", "ME", "pseudo-A"):
    result = optimal_design(model, template, space, criterion)
    print(
        f"  {criterion:>8}: value {result.value:.6g}, {result.solver.status}, "
        f"{result.solver.iterations} iterations, {result.solver.seconds:.2f} s; T = "
        f"{np.round(result.point.values.ravel()).astype(int).tolist()}"
    )
candidates = BatchExperiment(template.profile, template.sampling_times[1:], 1e-4)
selection = DesignSpace(
    initial_states={"CA": (1.0, 5.0)}, sampling=SampleSelection(budget=5, rounding=True)
)
chosen = optimal_design(model, candidates, selection, "D", start=None)
check(
    "rounded selection within the relaxed bound",
    chosen.value <= chosen.relaxed_value + 1e-9,
    f"5 of 8 times {chosen.experiment.sampling_times.tolist()}: log10 det {chosen.value:.4f} "
    f"(relaxed {chosen.relaxed_value:.4f})",
)

print("4. Two experiments: together against one after the other")
first = best.best
second = optimal_design(model, template, space, "D", prior_information=first.information)
together = optimal_design(
    model, template, space, "D", n_experiments=2, start=[first.point, second.point]
)
check(
    "together ≥ sequential pair",
    together.value >= second.value - 1e-9,
    f"log10 det {together.value:.4f} vs {second.value:.4f} "
    f"(det ratio {10 ** (together.value - second.value):.3f})",
)

print("5. Robust design over the ellipsoid of a preliminary experiment (σ = 0.1 M)")
preliminary = BatchExperiment(template.profile, template.sampling_times, 1e-2)
covariance = np.linalg.inv(fisher_information(model, preliminary).information)
wrong = ellipsoid_samples(model.nominal_theta, covariance, 1, rng=np.random.default_rng(7))[0]
at_wrong = optimal_design(model, template, space, "D", theta=wrong)
robust = robust_design(model, template, space, "D", theta=wrong, covariance=covariance)
draws = ellipsoid_samples(wrong, covariance, 200, rng=np.random.default_rng(8))
values = {
    label: criterion_at(model, template, space, design, draws)
    for label, design in (("local", at_wrong), ("robust", robust))
}
for label, value in values.items():
    print(f"  {label:>6}: worst {value.min():.4f}, median {np.median(value):.4f} (200 draws)")
check(
    # On this problem the expected-criterion design brings no gain over the local one
    # (both medians agree to 1e-3 decades): the check is that it costs nothing either.
    "robust median within 1e-3 of the local median (no gain on this problem)",
    np.median(values["robust"]) >= np.median(values["local"]) - 1e-3,
    f"{np.median(values['robust']):.4f} vs {np.median(values['local']):.4f}",
)
print("   a preliminary experiment with σ = 0.45 M: a larger ellipsoid")
preliminary = BatchExperiment(template.profile, template.sampling_times, 0.2)
covariance = np.linalg.inv(fisher_information(model, preliminary).information)
wrong = ellipsoid_samples(model.nominal_theta, covariance, 1, rng=np.random.default_rng(7))[0]
at_wrong = optimal_design(model, template, space, "D", theta=wrong)
robust = robust_design(model, template, space, "D", theta=wrong, covariance=covariance)
draws = ellipsoid_samples(wrong, covariance, 200, rng=np.random.default_rng(8))
local_values = criterion_at(model, template, space, at_wrong, draws)
difference = criterion_at(model, template, space, robust, draws) - local_values
error = difference.std(ddof=1) / np.sqrt(difference.size)
check(
    # Paired over the same 200 draws: the mean difference is measured to its standard error.
    "robust better on average by more than 2 standard errors",
    difference.mean() > 2 * error,
    f"mean gain {difference.mean():.4f} ± {error:.4f} decades; worst "
    f"{(local_values + difference).min():.4f} vs local {local_values.min():.4f}",
)

print("6. Factorial map of log10 det over CA(0) × T[0] (9 × 9)")
grid = factorial_map(
    model,
    template,
    space,
    {"CA(0)": np.linspace(1.0, 5.0, 9), "T[0]": np.linspace(300.0, 700.0, 9)},
)
figure = factorial_figure(
    grid, title="Reactor: log10 det of the information", labels=("CA(0) (M)", "T on [0, 0.125] (K)")
)
print(f"  best node {grid.best()}; figure {save_figure(figure, output / 'reactor_factorial.png')}")

print("7. One sequential design (two designed rounds after Pyomo's start as preliminary)")
loop = sequential_design(
    model, template, space, "D", rng=np.random.default_rng(1), settings=SequentialSettings()
)
for index, round_ in enumerate(loop.rounds):
    spread = np.sqrt(np.diag(round_.estimate.covariance))
    print(f"  round {index}: σ(θ̂) {np.round(spread, 4).tolist()}, covers θ0: {round_.covered}")

print("all self-checks passed" if all(checks) else "some self-check FAILED")
sys.exit(0 if all(checks) else 1)
