"""The crystallisation study as named steps, each returning a typed result (Bombois (2013) §9.5).

1. :func:`compare_batches` — batch-to-batch learning
   (:func:`~crystallization.batches.batch_to_batch`) from the nominal
   (mis-specified) kinetics on the true plant, against the supersaturation ILC
   (:func:`~crystallization.ilc.run_ilc`) from the same nominal recipe;
2. :func:`closed_loop_step` — the crystalliser under :class:`mpc.MPC`
   tracking the supersaturation of the learned recipe, with the nominal and the
   learned kinetics, and optionally with the information constraint of
   :func:`~crystallization.informed.growth_requirement`
   (:func:`~crystallization.informed.informed_study`);
3. :func:`excitation_step` — the designed excitations of the C6b kinetics
   (least costly vs D-optimal vs a random binary sequence) and the
   finite-batch multilevel design against a random sequence of the same levels;
4. :func:`study_criteria` — every criterion, each a
   :class:`~casadi_oed.criteria.Criterion`.

:func:`run_steps` chains them into a :class:`CrystallizationStudy`;
:func:`learn_recipe` runs the learning alone and returns the recipe optimised
with the learned kinetics as a :class:`LearnedRecipe`. Neither writes a
figure (:mod:`crystallization.main` does).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from casadi_oed import Experiment
from casadi_oed.checks import as_count
from casadi_oed.criteria import Criterion, format_summary
from casadi_oed.errors import InputTypeError
from casadi_oed.identification import Estimate
from casadi_oed.nonlinear import ODEModel, PiecewiseConstant
from mpc import InformationTracker

from .batches import LearningResult, batch_to_batch
from .closed_loop import (
    METASTABLE_SUPERSATURATION,
    TRACKING_HORIZON,
    ClosedLoopBatch,
    batch_reference,
    run_closed_loop,
    sampled_model,
)
from .excitation import (
    ExcitationStudy,
    MultilevelComparison,
    MultilevelExcitation,
    admissible_sequences,
    excitation_study,
    multilevel_criteria,
    multilevel_excitation,
    multilevel_monte_carlo,
)
from .ilc import ILCResult, run_ilc, tracking_error
from .informed import InformedStudy, informed_study
from .model import c6b_model
from .plant import TruePlant, learning_model, nominal_prior
from .recipe import Recipe, RecipeOptimizer, RecipeSettings, recipe_quality
from .report import (
    format_table,
    informed_report,
    learning_table,
    multilevel_report,
    run_report,
)

__all__ = [
    "EXCITATION_RECIPE",
    "MULTILEVEL_AMPLITUDE",
    "MULTILEVEL_RUNS",
    "BatchComparison",
    "ClosedLoopStudy",
    "CrystallizationStudy",
    "ExcitationResults",
    "LearnedRecipe",
    "StudyCase",
    "closed_loop_step",
    "compare_batches",
    "excitation_step",
    "learn_recipe",
    "run_steps",
    "study_criteria",
]

#: The C6b recipe of the excitation study: the known-answer holds, six of 5 min.
EXCITATION_RECIPE = (28.08, 28.08, 34.88, 32.65, 21.80, 21.80)
#: δ (K) of the multilevel levels recipe ± δ: 32 of the 64 sequences keep S ≥
#: 0.5 g/L (48 at 1 K, 18 at 3 and 5 K, 4 at 10 K), and 2 K excites more than 1 K.
MULTILEVEL_AMPLITUDE = 2.0
#: Monte Carlo refits per design in the study (about 0.25 s each).
MULTILEVEL_RUNS = 100


@dataclass(frozen=True)
class StudyCase:
    """The plant, the model learned and the recipe settings the steps share.

    Attributes
    ----------
    plant : TruePlant
    model : ODEModel
        The C6 model learned (:func:`~crystallization.plant.learning_model`).
    settings : RecipeSettings
    """

    plant: TruePlant
    model: ODEModel
    settings: RecipeSettings

    @classmethod
    def default(cls) -> StudyCase:
        """The study's case: the mis-specified plant, the learning model, default settings."""
        return cls(TruePlant(), learning_model(), RecipeSettings())


@dataclass(frozen=True)
class BatchComparison:
    """Step 1: batch-to-batch learning against ILC on the same plant.

    Attributes
    ----------
    learning : LearningResult
    ilc : ILCResult
    table : list of dict
        :func:`learning_table`.
    """

    learning: LearningResult
    ilc: ILCResult
    table: list[dict[str, Any]]

    @property
    def determinants(self) -> list[float]:
        """det P before each batch and after the last one."""
        values = [float(np.linalg.det(r.covariance)) for r in self.learning.records]
        return [*values, float(np.linalg.det(self.learning.final.covariance))]


def compare_batches(
    case: StudyCase, n_batches: int, ilc_batches: int, *, rng: np.random.Generator
) -> BatchComparison:
    """``n_batches`` of learning, then ``ilc_batches`` of ILC from the same nominal recipe."""
    learning = batch_to_batch(
        n_batches, rng=rng, plant=case.plant, model=case.model, recipe_settings=case.settings
    )
    ilc = run_ilc(
        ilc_batches,
        rng=rng,
        optimum_quality=learning.optimum_quality,
        plant=case.plant,
        model=case.model,
        recipe_settings=case.settings,
        nominal_recipe=learning.records[0].recipe,
    )
    return BatchComparison(learning, ilc, learning_table(learning, ilc, case.plant))


@dataclass(frozen=True)
class ClosedLoopStudy:
    """Step 2: NMPC batches tracking the learned recipe's supersaturation.

    Attributes
    ----------
    reference : numpy.ndarray
        S_ref at 60 … 1800 s, predicted for the last learned recipe.
    open_loop_error : float
        RMS(S − S_ref) of that recipe applied open loop on the plant.
    runs : dict of str to ClosedLoopBatch
        By label; the informed batch last when there is one.
    informed : InformedStudy or None
    """

    reference: np.ndarray
    open_loop_error: float
    runs: dict[str, ClosedLoopBatch]
    informed: InformedStudy | None


_NOMINAL_RUN = "NMPC, nominal kinetics"
_LEARNED_RUN = "NMPC, learned kinetics"
_INFORMED_RUN = "NMPC, learned kinetics + information constraint (growth var. ÷ 2)"


def _information_requirement(
    model: Any, run: Any, factor: float, noise_std: float, theta: Any = None
) -> np.ndarray:
    """``factor`` × the information (6.7) the plain NMPC batch ``run`` collected, at θ."""
    tracker = InformationTracker(
        Experiment(sampled_model(model), model.check_theta(theta), noise_std**2)
    )
    for y, u in zip(run.supersaturation, run.temperatures, strict=True):
        tracker.advance(float(y), float(u))
    return factor * tracker.information


def closed_loop_step(
    case: StudyCase, learning: LearningResult, *, rng: np.random.Generator, informed: bool
) -> ClosedLoopStudy:
    """NMPC with the nominal and the learned kinetics; with ``informed``, the informed batch."""
    model, plant = case.model, case.plant
    last = learning.records[-1]
    # S_ref over the batch, then the recipe's last temperature held over the
    # horizon past its end (batch_reference: a held S_ref there is unreachable
    # for a recipe that ends cold and fast).
    preview = batch_reference(model, last.recipe.profile, last.theta)
    reference = preview[: preview.size - TRACKING_HORIZON]
    # What the learned recipe's open loop achieves against the same reference.
    open_loop = tracking_error(plant, last.recipe.profile, reference)
    runs = {
        _NOMINAL_RUN: run_closed_loop(model, preview, rng=rng, plant=plant),
        _LEARNED_RUN: run_closed_loop(
            model, preview, rng=rng, plant=plant, theta=learning.final.theta
        ),
    }
    study = None
    if informed:
        # Not "1.5 × the plain information in every direction": the nucleation
        # direction cannot reach it (crystallization.informed). The learned
        # kinetics: the information is evaluated at the MPC's θ, and at the
        # nominal θ it overstates the plant's growth information twofold.
        plain = runs[_LEARNED_RUN]
        study = informed_study(
            model,
            plain,
            _information_requirement(model, plain, 1.0, 1e-3, learning.final.theta),
            preview,
            rng=rng,
            prior=nominal_prior(model),
            theta=learning.final.theta,
            plant=plant,
        )
        runs[_INFORMED_RUN] = study.run
    return ClosedLoopStudy(reference, open_loop, runs, study)


@dataclass(frozen=True)
class ExcitationResults:
    """Step 3: designed excitations of the C6b kinetics.

    Attributes
    ----------
    recipe : PiecewiseConstant
        The hold recipe excited (:data:`EXCITATION_RECIPE`).
    parameter_names : tuple of str
        The C6b parameters estimated.
    study : ExcitationStudy
        Least costly vs D-optimal vs binary.
    admissible : dict of float to (int, int)
        Per amplitude δ, admissible sequences of recipe ± δ and their number.
    multilevel : MultilevelExcitation
    comparison : MultilevelComparison
        Its Monte Carlo refits against the random sequence.
    """

    recipe: PiecewiseConstant
    parameter_names: tuple[str, ...]
    study: ExcitationStudy
    admissible: dict[float, tuple[int, int]]
    multilevel: MultilevelExcitation
    comparison: MultilevelComparison


def excitation_step(*, rng: np.random.Generator) -> ExcitationResults:
    """Least costly, D-optimal and binary excitations; the multilevel design by Monte Carlo."""
    recipe = PiecewiseConstant(np.linspace(0.0, 30.0, 7), list(EXCITATION_RECIPE))
    c6b = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
    study = excitation_study(c6b, recipe, rng=rng)
    # A stationary multilevel (or random) sequence of the binary's levels, or
    # of ±1 K, cannot hold the S ≥ 0.5 path constraint: count the admissible.
    admissible = {
        amplitude: admissible_sequences(c6b, recipe, (-amplitude, amplitude))
        for amplitude in (10.0, 1.0)
    }
    # The finite-batch design draws only admissible whole batches.
    multilevel = multilevel_excitation(c6b, recipe, (-MULTILEVEL_AMPLITUDE, MULTILEVEL_AMPLITUDE))
    admissible[MULTILEVEL_AMPLITUDE] = (multilevel.offsets.shape[0], 2 ** recipe.values.shape[0])
    comparison = multilevel_monte_carlo(c6b, multilevel, MULTILEVEL_RUNS, rng=rng)
    return ExcitationResults(
        recipe, tuple(c6b.parameter_names), study, admissible, multilevel, comparison
    )


def _batch_criteria(
    case: StudyCase, batches: BatchComparison, closed_loop: ClosedLoopStudy
) -> list[Criterion]:
    learning, ilc = batches.learning, batches.ilc
    reached = learning.batches_to_reach(0.02)
    determinants = batches.determinants
    margins = [r.achieved["metastable_margin"] for r in learning.records]
    nominal_run = closed_loop.runs[_NOMINAL_RUN]
    return [
        Criterion(
            "learning within 2 % of the true-plant optimum within 5 batches",
            reached is not None and reached <= 5,
            f"gap per batch {', '.join(f'{100 * g:.2f}' for g in learning.gaps)} %, "
            f"within 2 % from batch {reached}; J* = {learning.optimum_quality:.2f} µm",
        ),
        Criterion(
            "covariance shrinks every batch (9.2)",
            bool(np.all(np.diff(determinants) < 0)),
            f"det P from {determinants[0]:.2e} to {determinants[-1]:.2e}",
        ),
        Criterion(
            "recipes stay in the metastable zone on the plant",
            min(margins) >= 0,
            f"smallest Cm − C {min(margins):.2e} g/g",
        ),
        Criterion(
            "ILC reduces the supersaturation tracking error",
            ilc.tracking_errors[-1] < ilc.tracking_errors[0],
            f"RMS(S − S_ref) {ilc.tracking_errors[0]:.2e} → {ilc.tracking_errors[-1]:.2e}; "
            f"ILC gap {100 * ilc.gaps[-1]:.2f} % vs learning {100 * learning.gaps[-1]:.2f} % "
            "at the last batch",
        ),
        # A target, not a probability: it holds on every learned recipe (the error
        # × 0.20–0.40 of the open loop's over the demo's seeds 0–9, the larger
        # factors where the nominal model's S bias meets the 1.5 K/min limit).
        Criterion(
            "NMPC with the nominal kinetics at least halves the S error of the kinetic "
            "mismatch, within S_max and the rate limit",
            nominal_run.tracking_error < 0.5 * ilc.tracking_errors[0]
            and nominal_run.max_supersaturation <= METASTABLE_SUPERSATURATION
            and nominal_run.max_cooling_rate <= case.settings.max_cooling_rate,
            f"RMS(S − S_ref) {nominal_run.tracking_error:.2e} (nominal kinetics, "
            f"× {nominal_run.tracking_error / ilc.tracking_errors[0]:.2f}), "
            f"{closed_loop.runs[_LEARNED_RUN].tracking_error:.2e} (learned) vs open loop "
            f"{ilc.tracking_errors[0]:.2e} (nominal recipe against its own prediction); max S "
            f"{nominal_run.max_supersaturation:.4f} ≤ {METASTABLE_SUPERSATURATION:.4f}; max "
            f"cooling {nominal_run.max_cooling_rate:.2f} K/min ≤ "
            f"{case.settings.max_cooling_rate}; "
            f"median step {1e3 * np.median(nominal_run.solve_times):.0f} ms",
        ),
    ]


def _kinetics_criterion(case: StudyCase, learning: LearningResult) -> Criterion:
    model, final = case.model, learning.final
    errors = final.theta - learning.theta_true
    deviations = np.sqrt(np.diag(final.covariance))
    prior_deviations = np.sqrt(np.diag(np.linalg.inv(nominal_prior(model).information)))
    shrink = deviations / prior_deviations
    return Criterion(
        f"kinetics after batch {len(learning.records)}: each estimate within 3 SE of the truth",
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


def _excitation_criteria(excitation: ExcitationResults) -> list[Criterion]:
    study = excitation.study
    scaled = [c for c in (study.d_optimal_scaled_cost, study.binary_scaled_cost) if c is not None]
    cheaper = Criterion(
        "least costly excitation cheaper than D-optimal and binary",
        study.least_costly.cost < study.d_optimal.cost
        and study.least_costly.cost < study.binary_cost
        and all(study.least_costly.cost < c for c in scaled),
        f"cost {study.least_costly.cost:.0f} vs D-optimal {study.d_optimal.cost:.0f} "
        f"(scaled {study.d_optimal_scaled_cost}) vs binary {study.binary_cost:.0f} "
        f"(scaled {study.binary_scaled_cost})",
    )
    return [
        cheaper,
        *multilevel_criteria(
            excitation.multilevel,
            excitation.comparison,
            excitation.admissible,
            MULTILEVEL_AMPLITUDE,
        ),
    ]


def study_criteria(
    case: StudyCase,
    batches: BatchComparison,
    closed_loop: ClosedLoopStudy,
    excitation: ExcitationResults | None = None,
) -> tuple[Criterion, ...]:
    """Every criterion of the steps run, in the order the summary states them."""
    criteria = [
        *_batch_criteria(case, batches, closed_loop),
        _kinetics_criterion(case, batches.learning),
    ]
    if closed_loop.informed is not None:
        criteria.extend(closed_loop.informed.criteria)
    if excitation is not None:
        criteria.extend(_excitation_criteria(excitation))
    return tuple(criteria)


_REDUCED_RUN_NOTE = (
    "not in this reduced run (full run only, python -m crystallization.main): the "
    "informed NMPC (about 2 min) and the C6b excitations"
)


@dataclass(frozen=True)
class CrystallizationStudy:
    """The whole study: every step's result and the criteria.

    Attributes
    ----------
    case : StudyCase
    batches : BatchComparison
    closed_loop : ClosedLoopStudy
    excitation : ExcitationResults or None
        ``None`` in the reduced run.
    criteria : tuple of Criterion
    full : bool
        Whether the informed NMPC and the excitations were run.
    """

    case: StudyCase
    batches: BatchComparison
    closed_loop: ClosedLoopStudy
    excitation: ExcitationResults | None
    criteria: tuple[Criterion, ...]
    full: bool

    def summary(self) -> str:
        """One line: every criterion, then the measurements; what a reduced run left out."""
        text = format_summary(self.criteria)
        return text if self.full else f"{text}; {_REDUCED_RUN_NOTE}"

    def report(self, files: Sequence[str] = ()) -> dict[str, Any]:
        """The JSON-ready numbers of every step, the summary and the verdicts."""
        learning, ilc = self.batches.learning, self.batches.ilc
        checked = [c for c in self.criteria if c.passed is not None]
        return {
            "summary": self.summary(),
            "table": self.batches.table,
            "table_text": format_table(self.batches.table),
            "optimum_quality": learning.optimum_quality,
            "gaps_percent": (100 * learning.gaps).tolist(),
            "batches_to_two_percent": learning.batches_to_reach(0.02),
            "ilc_gaps_percent": (100 * ilc.gaps).tolist(),
            "ilc_tracking": ilc.tracking_errors.tolist(),
            "det_covariance": self.batches.determinants,
            "theta_true": learning.theta_true.tolist(),
            "theta_final": learning.final.theta.tolist(),
            "closed_loop": {label: run_report(run) for label, run in self.closed_loop.runs.items()},
            "open_loop_tracking_error": self.closed_loop.open_loop_error,
            "informed": informed_report(self.closed_loop.informed),
            "admissible_sequences": {}
            if self.excitation is None
            else {f"±{d:g} K": list(n) for d, n in self.excitation.admissible.items()},
            "multilevel": None
            if self.excitation is None
            else multilevel_report(
                self.excitation.multilevel,
                self.excitation.comparison,
                amplitude=MULTILEVEL_AMPLITUDE,
                runs=MULTILEVEL_RUNS,
            ),
            "reported": {c.name: c.detail for c in self.criteria if c.passed is None},
            "files": list(files),
            "checks": {c.name: bool(c.passed) for c in checked},
            "checks_passed": int(sum(bool(c.passed) for c in checked)),
            "checks_total": len(checked),
        }


def _check_rng(rng: Any) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng


def run_steps(
    rng: np.random.Generator,
    *,
    n_batches: int = 5,
    ilc_batches: int = 5,
    full: bool = True,
) -> CrystallizationStudy:
    """Learn, compare with ILC, close the loop, excite and judge: the study without figures.

    Parameters
    ----------
    rng : numpy.random.Generator
        Measurement noise of every batch and the Monte Carlo refits.
    n_batches, ilc_batches : int
        Batches of learning and of ILC.
    full : bool
        Also the informed NMPC and the C6b excitations (several minutes).

    Returns
    -------
    CrystallizationStudy
    """
    rng = _check_rng(rng)
    if not isinstance(full, bool):
        raise InputTypeError(f"full must be a bool, got {type(full).__name__}")
    n_batches, ilc_batches = (
        as_count(n_batches, "n_batches", 1),
        as_count(ilc_batches, "ilc_batches", 1),
    )
    case = StudyCase.default()
    batches = compare_batches(case, n_batches, ilc_batches, rng=rng)
    closed_loop = closed_loop_step(case, batches.learning, rng=rng, informed=full)
    excitation = excitation_step(rng=rng) if full else None
    criteria = study_criteria(case, batches, closed_loop, excitation)
    return CrystallizationStudy(case, batches, closed_loop, excitation, criteria, full)


@dataclass(frozen=True)
class LearnedRecipe:
    """The cooling recipe optimised with the kinetics learned batch by batch.

    Attributes
    ----------
    recipe : Recipe
        Optimised with the estimate after the last batch (the next batch's recipe).
    kinetics : Estimate
        θ̂ and P after the last batch (9.1)–(9.2).
    quality : float
        J of ``recipe`` on the plant, noise free [µm].
    gap : float
        (J* − J) / |J*|, J* the plant's own optimum.
    learning : LearningResult
        Every batch of the learning.
    """

    recipe: Recipe
    kinetics: Estimate
    quality: float
    gap: float
    learning: LearningResult


def learn_recipe(
    n_batches: int = 5,
    *,
    rng: np.random.Generator | None = None,
    plant: TruePlant | None = None,
    model: ODEModel | None = None,
    recipe_settings: RecipeSettings | None = None,
) -> LearnedRecipe:
    """Learn the kinetics over ``n_batches`` on the plant and optimise the recipe with them.

    Batch-to-batch learning (Bombois (2013) §9.5,
    :func:`~crystallization.batches.batch_to_batch`) from the nominal kinetics;
    then the recipe is optimised once more with the final estimate. No figure
    is written.

    Parameters
    ----------
    n_batches : int
        Batches run on the plant (≥ 1).
    rng : numpy.random.Generator, optional
        Measurement noise of the batches (default seed 0).
    plant : TruePlant, optional
        Default :class:`~crystallization.plant.TruePlant`.
    model : ODEModel, optional
        Default :func:`~crystallization.plant.learning_model`.
    recipe_settings : RecipeSettings, optional

    Returns
    -------
    LearnedRecipe

    Examples
    --------
    >>> import numpy as np
    >>> from crystallization import learn_recipe
    >>> learned = learn_recipe(2, rng=np.random.default_rng(0))
    >>> len(learned.learning.records)
    2
    >>> bool(learned.gap < 0.02)
    True
    """
    rng = np.random.default_rng(0) if rng is None else _check_rng(rng)
    plant = plant or TruePlant()
    model = model or learning_model()
    learning = batch_to_batch(
        n_batches, rng=rng, plant=plant, model=model, recipe_settings=recipe_settings
    )
    optimizer = RecipeOptimizer(model, recipe_settings)
    recipe = optimizer.solve(learning.final.theta, start=learning.records[-1].recipe.rates)
    quality = recipe_quality(
        plant.model, recipe.profile, nucleation_penalty=optimizer.settings.nucleation_penalty
    )["quality"]
    gap = (learning.optimum_quality - quality) / abs(learning.optimum_quality)
    return LearnedRecipe(recipe, learning.final, float(quality), float(gap), learning)
