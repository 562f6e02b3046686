"""The crystallisation study of seed 9.5 (C.54, C.48): learning, ILC, NMPC, excitation.

``python -m crystallization.main --output DIR [--seed S]`` runs the whole
study and writes its figures and ``crystallization_report.json``:

1. batch-to-batch learning (:func:`~crystallization.batches.batch_to_batch`)
   from the nominal (mis-specified) kinetics on the true plant, with the gap
   to the true-plant optimum J* per batch and the shrinking ellipsoids;
2. supersaturation ILC (:func:`~crystallization.ilc.run_ilc`) on the same
   plant from the same nominal recipe, in a table against the learning;
3. the crystalliser under :class:`mpc.MPC` (:mod:`crystallization.closed_loop`)
   tracking the supersaturation of the learned recipe, with the nominal and
   the learned kinetics, and (full run only) with the information constraint
   of :func:`~crystallization.informed.growth_requirement` — the variances of
   log kg and log g halved against the plain batch — checked on the plant, and
   the Monte Carlo benefit of its data (:func:`~crystallization.informed.informed_study`);
4. (full run only) the designed excitations of the C6b kinetics
   (:func:`~crystallization.excitation.excitation_study`): least costly vs
   D-optimal vs a random binary sequence; and the finite-batch multilevel
   design (:func:`~crystallization.excitation.multilevel_excitation`, recipe
   ± ``MULTILEVEL_AMPLITUDE`` per hold) against a random sequence of the same
   levels and length, by Monte Carlo refits
   (:func:`~crystallization.excitation.multilevel_monte_carlo`).

``demo_step(run)`` is the reduced run of ``casadi-oed demo`` (steps 1–3
without the information constraint, four ILC batches); its summary states
every criterion, pass or FAIL, and after them the numbers without a target
as "reported".
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from casadi_oed.demo import DemoStep
from casadi_oed.nonlinear import PiecewiseConstant
from mpc import InformationTracker

from .batches import LearningResult, batch_to_batch
from .closed_loop import METASTABLE_SUPERSATURATION, run_closed_loop, sampled_model
from .excitation import (
    admissible_sequences,
    excitation_study,
    multilevel_excitation,
    multilevel_monte_carlo,
)
from .ilc import ILCResult, run_ilc, tracking_error
from .informed import informed_study
from .model import c6b_model
from .plant import TruePlant, learning_model, nominal_prior
from .plots import (
    plot_closed_loop_batch,
    plot_ellipsoids,
    plot_excitation,
    plot_ilc,
    plot_multilevel,
    plot_objective,
    plot_trajectories,
)
from .recipe import PATH_INTERVAL, RecipeSettings

__all__ = ["CRYSTALLIZATION_STEP", "demo_step", "learning_table", "main", "run_study"]

#: The C6b recipe of the excitation study: the known-answer holds, six of 5 min.
EXCITATION_RECIPE = (28.08, 28.08, 34.88, 32.65, 21.80, 21.80)
#: δ (K) of the multilevel levels recipe ± δ: 32 of the 64 sequences keep S ≥
#: 0.5 g/L (48 at 1 K, 18 at 3 and 5 K, 4 at 10 K), and 2 K excites more than 1 K.
MULTILEVEL_AMPLITUDE = 2.0
#: Monte Carlo refits per design in the study (about 0.25 s each).
MULTILEVEL_RUNS = 100


def _save(figure: Any, path: Path) -> str:
    import matplotlib.pyplot as plt

    figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(figure)
    return path.name


def learning_table(
    learning: LearningResult, ilc: ILCResult, plant: TruePlant | None = None
) -> list[dict[str, Any]]:
    """Per batch: J on the plant, gap to J* and RMS(S − S_ref) for learning and ILC."""
    rows = []
    plant = plant or TruePlant()
    for index in range(max(len(learning.records), len(ilc.records))):
        row: dict[str, Any] = {"batch": index + 1}
        if index < len(learning.records):
            record = learning.records[index]
            row["learning_quality"] = record.achieved["quality"]
            row["learning_gap_percent"] = 100 * record.gap
            row["learning_tracking"] = tracking_error(plant, record.recipe.profile, ilc.reference)
            row["det_covariance"] = float(np.linalg.det(record.covariance))
        if index < len(ilc.records):
            record = ilc.records[index]
            row["ilc_quality"] = record.achieved["quality"]
            row["ilc_gap_percent"] = 100 * record.gap
            row["ilc_tracking"] = record.tracking_error
        rows.append(row)
    return rows


def _format_table(rows: list[dict[str, Any]]) -> str:
    lines = ["batch | learning J (gap %) | ILC J (gap %) | ILC RMS(S − S_ref)"]
    for row in rows:
        learning = (
            f"{row['learning_quality']:.2f} ({row['learning_gap_percent']:.2f})"
            if "learning_quality" in row
            else "—"
        )
        ilc = (
            f"{row['ilc_quality']:.2f} ({row['ilc_gap_percent']:.2f})"
            if "ilc_quality" in row
            else "—"
        )
        tracking = f"{row['ilc_tracking']:.2e}" if "ilc_tracking" in row else "—"
        lines.append(f"{row['batch']} | {learning} | {ilc} | {tracking}")
    return "\n".join(lines)


def _information_requirement(
    model: Any, run: Any, factor: float, noise_std: float, theta: Any = None
) -> np.ndarray:
    """``factor`` × the information (6.7) the plain NMPC batch ``run`` collected, at θ."""
    tracker = InformationTracker(sampled_model(model), noise_std**2, model.check_theta(theta))
    for y, u in zip(run.supersaturation, run.temperatures, strict=True):
        tracker.advance(float(y), float(u))
    return factor * tracker.information


def _multilevel_checks(
    multilevel: Any, comparison: Any, admissible: dict[float, tuple[int, int]]
) -> list[tuple[str, bool, str]]:
    """The finite-batch multilevel design vs the random sequence: criteria and numbers."""
    design = multilevel.design
    k = design.information.shape[0]
    error = comparison.log_det_standard_error()

    def log_det(matrix: np.ndarray) -> float:
        return float(np.linalg.slogdet(matrix)[1])

    designed, random = comparison.designed_covariance, comparison.random_covariance
    det_ratio = np.exp(log_det(designed) - log_det(random))
    trace_ratio = np.trace(designed) / np.trace(random)
    mixture = np.exp(
        log_det(comparison.designed_prediction) - log_det(comparison.random_prediction)
    )
    bound = np.exp(
        log_det(comparison.designed_information_bound)
        - log_det(comparison.random_information_bound)
    )
    sensitivities = design.sensitivities()
    agree = [
        abs(log_det(sample) - log_det(predicted)) < 3 * error
        for sample, predicted in (
            (designed, comparison.designed_prediction),
            (random, comparison.random_prediction),
        )
    ]
    runs = comparison.designed_estimates.shape[0], comparison.random_estimates.shape[0]
    return [
        (
            "multilevel design is D-optimal over the admissible sequences "
            f"(Kiefer–Wolfowitz: max tr(M⁻¹ I(s)) ≤ k = {k})",
            bool(sensitivities.max() <= k * (1 + 1e-5)),
            f"max {sensitivities.max():.6f} over {sensitivities.size} admissible sequences "
            f"(recipe ± {MULTILEVEL_AMPLITUDE:g} K per hold; "
            + ", ".join(f"{a}/{t} for δ = {d:g} K" for d, (a, t) in admissible.items())
            + " keep S ≥ 0.5 g/L)",
        ),
        (
            "multilevel design: Monte Carlo det of the covariance below the random sequence's",
            bool(det_ratio < 1),
            f"{runs[0]} / {runs[1]} refits: det {np.linalg.det(designed):.2e} vs "
            f"{np.linalg.det(random):.2e} (× {det_ratio:.2f}, reduction "
            f"{100 * (1 - det_ratio):.0f} %, SE of each log det {error:.2f}); trace "
            f"{np.trace(designed):.2e} vs {np.trace(random):.2e} (× {trace_ratio:.2f}, "
            f"reduction {100 * (1 - trace_ratio):.0f} %); predicted det × "
            f"{mixture:.2f} (Σ p I⁻¹), × {bound:.2f}"
            " (M(p)⁻¹ vs the uniform mean information's inverse)",
        ),
        (
            "multilevel Monte Carlo covariances match the prediction Σ p I(s)⁻¹ "
            "(log det within 3 SE)",
            all(agree),
            f"log det designed {log_det(designed):.2f} vs "
            f"{log_det(comparison.designed_prediction):.2f}, random {log_det(random):.2f} vs "
            f"{log_det(comparison.random_prediction):.2f} "
            f"(3 SE = {3 * error:.2f})",
        ),
    ]


def run_study(
    output: Path,
    rng: np.random.Generator,
    *,
    n_batches: int = 5,
    ilc_batches: int = 5,
    full: bool = True,
) -> dict[str, Any]:
    """The study; writes the figures into ``output`` and returns the report (see the module)."""
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    plant, model, settings = TruePlant(), learning_model(), RecipeSettings()
    learning = batch_to_batch(
        n_batches, rng=rng, plant=plant, model=model, recipe_settings=settings
    )
    ilc = run_ilc(
        ilc_batches,
        rng=rng,
        optimum_quality=learning.optimum_quality,
        plant=plant,
        model=model,
        recipe_settings=settings,
        nominal_recipe=learning.records[0].recipe,
    )
    rows = learning_table(learning, ilc, plant)
    figures = [
        _save(plot_trajectories(learning, plant), output / "crystallization_trajectories.png"),
        _save(plot_objective(learning, ilc), output / "crystallization_objective.png"),
        _save(plot_ellipsoids(learning), output / "crystallization_ellipsoids.png"),
        _save(plot_ilc(ilc, plant), output / "crystallization_ilc.png"),
    ]
    # Closed loop: track the supersaturation the last learned recipe predicts.
    last = learning.records[-1]
    times = np.arange(PATH_INTERVAL, 1800.0 + 1e-9, PATH_INTERVAL)
    row = list(model.output_names).index("S")
    reference = model.simulate(last.recipe.profile, times, last.theta).outputs[:, row]
    # What the learned recipe's open loop achieves against the same reference.
    open_loop = tracking_error(plant, last.recipe.profile, reference)
    runs = {
        "NMPC, nominal kinetics": run_closed_loop(model, reference, rng=rng, plant=plant),
        "NMPC, learned kinetics": run_closed_loop(
            model, reference, rng=rng, plant=plant, theta=learning.final.theta
        ),
    }
    informed = None
    if full:
        # Not "1.5 × the plain information in every direction": the nucleation
        # direction cannot reach it (README Decisions, crystallization.informed).
        # The learned kinetics: the information is evaluated at the MPC's θ, and
        # at the nominal θ it overstates the plant's growth information twofold.
        plain = runs["NMPC, learned kinetics"]
        informed = informed_study(
            model,
            plain,
            _information_requirement(model, plain, 1.0, 1e-3, learning.final.theta),
            reference,
            rng=rng,
            prior=nominal_prior(model),
            theta=learning.final.theta,
            plant=plant,
        )
        runs["NMPC, learned kinetics + information constraint (growth var. ÷ 2)"] = informed.run
    figures.append(_save(plot_closed_loop_batch(runs), output / "crystallization_closed_loop.png"))
    study, admissible, multilevel, comparison = None, {}, None, None
    if full:
        recipe = PiecewiseConstant(np.linspace(0.0, 30.0, 7), list(EXCITATION_RECIPE))
        c6b = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
        study = excitation_study(c6b, recipe, rng=rng)
        figures.append(
            _save(plot_excitation(study, recipe), output / "crystallization_excitation.png")
        )
        # A stationary multilevel (or random) sequence of the binary's levels, or
        # of ±1 K, cannot hold the S ≥ 0.5 path constraint: count the admissible.
        admissible = {
            amplitude: admissible_sequences(c6b, recipe, (-amplitude, amplitude))
            for amplitude in (10.0, 1.0)
        }
        # The finite-batch design draws only admissible whole batches.
        multilevel = multilevel_excitation(
            c6b, recipe, (-MULTILEVEL_AMPLITUDE, MULTILEVEL_AMPLITUDE)
        )
        admissible[MULTILEVEL_AMPLITUDE] = (
            multilevel.offsets.shape[0],
            2 ** recipe.values.shape[0],
        )
        comparison = multilevel_monte_carlo(c6b, multilevel, MULTILEVEL_RUNS, rng=rng)
        figures.append(
            _save(
                plot_multilevel(multilevel, comparison, c6b.parameter_names),
                output / "crystallization_multilevel.png",
            )
        )

    reached = learning.batches_to_reach(0.02)
    determinants = [float(np.linalg.det(r.covariance)) for r in learning.records]
    determinants.append(float(np.linalg.det(learning.final.covariance)))
    margins = [r.achieved["metastable_margin"] for r in learning.records]
    nominal_run = runs["NMPC, nominal kinetics"]
    checks = [
        (
            "learning within 2 % of the true-plant optimum within 5 batches",
            reached is not None and reached <= 5,
            f"gap per batch {', '.join(f'{100 * g:.2f}' for g in learning.gaps)} %, "
            f"within 2 % from batch {reached}; J* = {learning.optimum_quality:.2f} µm",
        ),
        (
            "covariance shrinks every batch (9.2)",
            bool(np.all(np.diff(determinants) < 0)),
            f"det P from {determinants[0]:.2e} to {determinants[-1]:.2e}",
        ),
        (
            "recipes stay in the metastable zone on the plant",
            min(margins) >= 0,
            f"smallest Cm − C {min(margins):.2e} g/g",
        ),
        (
            "ILC reduces the supersaturation tracking error",
            ilc.tracking_errors[-1] < ilc.tracking_errors[0],
            f"RMS(S − S_ref) {ilc.tracking_errors[0]:.2e} → {ilc.tracking_errors[-1]:.2e}; "
            f"ILC gap {100 * ilc.gaps[-1]:.2f} % vs learning {100 * learning.gaps[-1]:.2f} % "
            "at the last batch",
        ),
        (
            "NMPC with the nominal kinetics cuts the S error of the kinetic mismatch, "
            "within S_max and the rate limit",
            nominal_run.tracking_error < 0.5 * ilc.tracking_errors[0]
            and nominal_run.max_supersaturation <= METASTABLE_SUPERSATURATION
            and nominal_run.max_cooling_rate <= settings.max_cooling_rate,
            f"RMS(S − S_ref) {nominal_run.tracking_error:.2e} (nominal kinetics), "
            f"{runs['NMPC, learned kinetics'].tracking_error:.2e} (learned) vs open loop "
            f"{ilc.tracking_errors[0]:.2e} (nominal recipe against its own prediction); max S "
            f"{nominal_run.max_supersaturation:.4f} ≤ {METASTABLE_SUPERSATURATION:.4f}; max "
            f"cooling {nominal_run.max_cooling_rate:.2f} K/min ≤ {settings.max_cooling_rate}; "
            f"median step {1e3 * np.median(nominal_run.solve_times):.0f} ms",
        ),
    ]
    final = learning.final
    errors = final.theta - learning.theta_true
    deviations = np.sqrt(np.diag(final.covariance))
    prior_deviations = np.sqrt(np.diag(np.linalg.inv(nominal_prior(model).information)))
    shrink = deviations / prior_deviations
    checks.append(
        (
            f"kinetics after batch {n_batches}: each estimate within 3 SE of the truth",
            bool(np.all(np.abs(errors) <= 3 * deviations)),
            ", ".join(
                f"{name} {value:.3f} ± {sd:.3f} (true {true:.3f}, prior SE {p:.2f})"
                for name, value, sd, true, p in zip(
                    model.parameter_names,
                    final.theta,
                    deviations,
                    learning.theta_true,
                    prior_deviations,
                    strict=True,
                )
            )
            + f"; learned least: {model.parameter_names[int(np.argmax(shrink))]} "
            f"(SE {np.max(shrink):.0%} of the prior's)",
        )
    )
    if informed is not None:
        checks.extend(informed.checks)
    if study is not None:
        scaled = [
            c for c in (study.d_optimal_scaled_cost, study.binary_scaled_cost) if c is not None
        ]
        checks.append(
            (
                "least costly excitation cheaper than D-optimal and binary",
                study.least_costly.cost < study.d_optimal.cost
                and study.least_costly.cost < study.binary_cost
                and all(study.least_costly.cost < c for c in scaled),
                f"cost {study.least_costly.cost:.0f} vs D-optimal {study.d_optimal.cost:.0f} "
                f"(scaled {study.d_optimal_scaled_cost}) vs binary {study.binary_cost:.0f} "
                f"(scaled {study.binary_scaled_cost})",
            )
        )
    reported = list(informed.reported) if informed is not None else []
    if comparison is not None:
        checks.extend(_multilevel_checks(multilevel, comparison, admissible))
        support = np.flatnonzero(multilevel.design.probabilities > 1e-3)
        reported.append(
            (
                "multilevel design's support",
                ", ".join(
                    f"recipe + ({', '.join(f'{o:+g}' for o in multilevel.offsets[i])}) K "
                    f"p = {multilevel.design.probabilities[i]:.3f}"
                    for i in support
                )
                + f"; refits that failed {comparison.failures}",
            )
        )
    summary = "; ".join(f"{name}: {'pass' if ok else 'FAIL'} ({text})" for name, ok, text in checks)
    if reported:
        summary += "; reported (no target): " + "; ".join(
            f"{name}: {text}" for name, text in reported
        )
    if not full:
        summary += (
            "; not in this reduced run (full run only, python -m crystallization.main): the "
            "informed NMPC (about 2 min) and the C6b excitations"
        )
    return {
        "summary": summary,
        "table": rows,
        "table_text": _format_table(rows),
        "optimum_quality": learning.optimum_quality,
        "gaps_percent": (100 * learning.gaps).tolist(),
        "batches_to_two_percent": reached,
        "ilc_gaps_percent": (100 * ilc.gaps).tolist(),
        "ilc_tracking": ilc.tracking_errors.tolist(),
        "det_covariance": determinants,
        "theta_true": learning.theta_true.tolist(),
        "theta_final": learning.final.theta.tolist(),
        "closed_loop": {
            label: {
                "tracking_error": run.tracking_error,
                "max_supersaturation": run.max_supersaturation,
                "max_cooling_rate": run.max_cooling_rate,
                "median_step_seconds": float(np.median(run.solve_times)),
                "failures": run.failures,
                "information_margin": run.margin,
            }
            for label, run in runs.items()
        },
        "open_loop_tracking_error": open_loop,
        "informed": None
        if informed is None
        else {
            "old_requirement_reach": informed.old_reach,
            "growth_requirement_reach": informed.new_reach,
            "multiple_nominal": informed.multiple_nominal,
            "multiple_true": informed.multiple_true,
            "variance_ratios": informed.variance_ratios,
            "log_ratio_standard_error": informed.variance_standard_error,
        },
        "admissible_sequences": {f"±{d:g} K": list(counts) for d, counts in admissible.items()},
        "multilevel": None
        if comparison is None
        else {
            "amplitude": MULTILEVEL_AMPLITUDE,
            "probabilities": multilevel.design.probabilities.tolist(),
            "offsets": multilevel.offsets.tolist(),
            "runs": MULTILEVEL_RUNS,
            "failures": comparison.failures,
            "designed_covariance": comparison.designed_covariance.tolist(),
            "random_covariance": comparison.random_covariance.tolist(),
            "designed_prediction": comparison.designed_prediction.tolist(),
            "random_prediction": comparison.random_prediction.tolist(),
        },
        "reported": {name: text for name, text in reported},
        "files": figures,
        "checks": {name: bool(ok) for name, ok, _ in checks},
        "checks_passed": int(sum(bool(ok) for _, ok, _ in checks)),
        "checks_total": len(checks),
    }


def demo_step(run: Any) -> dict[str, Any]:
    """Reduced study for ``casadi-oed demo``: 5 learning batches, 4 ILC batches, plain NMPC."""
    return run_study(
        Path(run.output), run.step_rng("crystallization"), n_batches=5, ilc_batches=4, full=False
    )


CRYSTALLIZATION_STEP = DemoStep(
    "crystallization",
    demo_step,
    "crystalliser (seed 9.5): batch-to-batch learning vs ILC on a mis-specified plant, NMPC",
    order=60,
)


def main(argv: list[str] | None = None) -> int:
    """``python -m crystallization.main --output DIR [--seed S]``: the full study."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--output", type=Path, required=True)
    parser.add_argument("--seed", type=int, default=0)
    arguments = parser.parse_args(argv)
    result = run_study(arguments.output, np.random.default_rng(arguments.seed), full=True)
    (arguments.output / "crystallization_report.json").write_text(json.dumps(result, indent=2))
    print(result["table_text"])
    print(result["summary"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
