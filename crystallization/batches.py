"""Batch-to-batch model learning of the crystalliser (Bombois (2013) §9.1–9.2, 9.5, C.54).

Each batch plays the role of Bombois (2013)'s interval (chapter 9, footnote of 9.5).
Before batch i the model holds the estimate θ̂_i with covariance P_i; then

1. the recipe is re-optimised on the model at θ̂_i
   (:class:`~crystallization.recipe.RecipeOptimizer`);
2. the batch runs on the true plant (:class:`~crystallization.plant.TruePlant`)
   and measures C and L10 every 60 s;
3. the kinetics are re-estimated, criterion (9.1), and the covariance follows
   (9.2). By default every batch so far is fitted at once with the first
   prior N(θ̂_1, P_1): θ̂_{i+1} is the mode of the whole posterior and
   P_{i+1} = (P_1⁻¹ + Σ_{j≤i} I_j(θ̂_{i+1}))⁻¹. Bombois (2013)'s literal recursion
   (``refit_all=False``) fits batch i only, with the Gaussian prior N(θ̂_i, P_i)
   of the earlier ones, P_{i+1} = (I_i(θ̂_{i+1}) + P_i⁻¹)⁻¹. The two agree for a
   model linear in θ; for C6 the recursion freezes each batch's information at
   the estimate of its time, and its covariance is optimistic: over seeds 0–11
   its normalised error (θ̂ − θ0)ᵀP⁻¹(θ̂ − θ0) after five batches averages 25
   instead of 4, against 6.5 when every batch is refitted
   (``benchmarks/bench_learning_coverage.py``), which is why it is not the
   default. Even refitted, P stays somewhat optimistic along the weakly informed
   nucleation direction (9 of 12 seeds inside the 95 % ellipsoid).

As in C.54 no excitation is added: the recipe's own variation from batch to
batch is the excitation. The record of each batch holds the quality the
recipe achieved *on the plant* (noise free), its gap to the true-plant
optimum J* — the recipe optimised with the true kinetics, evaluated on the
plant — and the covariance.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from casadi_oed.checks import as_count
from casadi_oed.errors import InputTypeError
from casadi_oed.identification import Estimate, Prior
from casadi_oed.nonlinear import Batch, EstimationSettings, ODEModel
from casadi_oed.nonlinear.arguments import as_instance, as_optional

from .estimation import estimate_kinetics
from .plant import TruePlant, learning_model, nominal_prior
from .recipe import Recipe, RecipeOptimizer, RecipeSettings, recipe_quality

__all__ = ["BatchRecord", "LearningResult", "batch_to_batch", "plant_optimum"]


@dataclass(frozen=True)
class BatchRecord:
    """One batch of the learning.

    Attributes
    ----------
    number : int
        1, 2, …
    theta : numpy.ndarray
        θ̂_i the recipe was optimised with.
    covariance : numpy.ndarray
        P_i of θ̂_i.
    recipe : Recipe
    batch : Batch
        The plant's measurements.
    achieved : dict
        :func:`~crystallization.recipe.recipe_quality` of the recipe on the plant.
    gap : float
        (J* − J_plant) / |J*|.
    """

    number: int
    theta: np.ndarray
    covariance: np.ndarray
    recipe: Recipe
    batch: Batch
    achieved: dict[str, float]
    gap: float


@dataclass(frozen=True)
class LearningResult:
    """Batch-to-batch learning, batch by batch.

    Attributes
    ----------
    records : list of BatchRecord
    optimum : Recipe
        The recipe optimised with the true kinetics.
    optimum_quality : float
        J* of that recipe on the plant.
    final : Estimate
        The estimate after the last batch (θ̂_{n+1}, P_{n+1}).
    theta_true : numpy.ndarray
        θ0 in the model's coordinates.
    """

    records: list[BatchRecord]
    optimum: Recipe
    optimum_quality: float
    final: Estimate
    theta_true: np.ndarray = field(repr=False)

    @property
    def gaps(self) -> np.ndarray:
        """Relative gap to J* per batch."""
        return np.array([r.gap for r in self.records])

    @property
    def qualities(self) -> np.ndarray:
        """J achieved on the plant per batch (µm)."""
        return np.array([r.achieved["quality"] for r in self.records])

    def batches_to_reach(self, tolerance: float = 0.02) -> int | None:
        """First batch from which every later gap stays within ``tolerance`` (None: never)."""
        inside = self.gaps <= tolerance
        for index in range(inside.size):
            if np.all(inside[index:]):
                return index + 1
        return None


def plant_optimum(
    plant: TruePlant, optimizer: RecipeOptimizer, start: Any = None
) -> tuple[Recipe, float]:
    """The recipe optimised with the plant's own kinetics and its quality on the plant."""
    theta = plant.theta(optimizer.model)
    recipe = optimizer.solve(theta, start=start)
    quality = recipe_quality(
        plant.model, recipe.profile, nucleation_penalty=optimizer.settings.nucleation_penalty
    )["quality"]
    return recipe, quality


def batch_to_batch(
    n_batches: int,
    *,
    rng: np.random.Generator,
    plant: TruePlant | None = None,
    model: ODEModel | None = None,
    prior: Prior | None = None,
    recipe_settings: RecipeSettings | None = None,
    estimation_settings: EstimationSettings | None = None,
    refit_all: bool = True,
) -> LearningResult:
    """Run ``n_batches`` of recipe redesign and re-estimation on the true plant (C.54).

    Parameters
    ----------
    n_batches : int
        Batches to run (≥ 1).
    rng : numpy.random.Generator
        Measurement noise of the batches.
    plant : TruePlant, optional
        Default :class:`TruePlant` (the mis-specified kinetics of
        :data:`~crystallization.plant.TRUE_KINETICS`).
    model : ODEModel, optional
        The model learned; default :func:`~crystallization.plant.learning_model`.
    prior : Prior, optional
        θ̂_1 and P_1⁻¹; default :func:`~crystallization.plant.nominal_prior`
        (the nominal kinetics: the mis-specified start).
    recipe_settings, estimation_settings : optional
    refit_all : bool
        Re-estimate from all batches so far with the first prior (default), or
        from the last batch with the chained prior N(θ̂_i, P_i) (Bombois (2013)'s
        recursion; see the module docstring for why it is not the default).

    Returns
    -------
    LearningResult
    """
    n_batches = as_count(n_batches, "n_batches", 1)
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    plant = as_optional(plant, "plant", TruePlant, TruePlant)
    model = as_optional(model, "model", ODEModel, learning_model)
    prior = as_optional(prior, "prior", Prior, lambda: nominal_prior(model))
    if recipe_settings is not None:
        as_instance(recipe_settings, "recipe_settings", RecipeSettings)
    if estimation_settings is not None:
        as_instance(estimation_settings, "estimation_settings", EstimationSettings)
    if not isinstance(refit_all, bool):
        raise InputTypeError(f"refit_all must be a bool, got {type(refit_all).__name__}")
    optimizer = RecipeOptimizer(model, recipe_settings)
    penalty = optimizer.settings.nucleation_penalty
    optimum, best = plant_optimum(plant, optimizer)
    current: Prior | Estimate = prior
    records, start = [], None
    for number in range(1, int(n_batches) + 1):
        recipe = optimizer.solve(current.theta, start=start)
        batch = plant.run(recipe.profile, rng=rng)
        achieved = recipe_quality(plant.model, recipe.profile, nucleation_penalty=penalty)
        records.append(
            BatchRecord(
                number=number,
                theta=current.theta.copy(),
                covariance=np.linalg.inv(current.information),
                recipe=recipe,
                batch=batch,
                achieved=achieved,
                gap=(best - achieved["quality"]) / abs(best),
            )
        )
        current = estimate_kinetics(
            model,
            [record.batch for record in records] if refit_all else batch,
            prior=prior if refit_all else current,
            theta_init=current.theta,
            settings=estimation_settings,
        )
        start = recipe.rates
    return LearningResult(
        records=records,
        optimum=optimum,
        optimum_quality=best,
        final=current,
        theta_true=plant.theta(model),
    )
