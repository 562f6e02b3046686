"""Designed estimation experiments for the C6b kinetics: least costly vs D-optimal vs binary.

The least costly excitation (seed chapter 7, (7.4)–(7.7), for a nonlinear
model) of the cooling profile: the smallest deviation from the recipe,
J = ∫ (T − T_recipe)² dt, whose batch divides the variance of every growth
parameter by ``variance_divisor`` while keeping the solution supersaturated
(S ≥ ``min_supersaturation`` g/L; the kinetics use |S|). It is compared with
the D-optimal profile at ``budget_factor`` times that cost and with a random
binary sequence of ±``binary_amplitude`` K around the recipe, each scaled
(u_recipe + s (u − u_recipe), s up to the input bounds) to meet the same
requirement when it can (:func:`~casadi_oed.nonlinear.scaled_to_requirement`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from casadi_oed.errors import InfeasibleDesignError, InputError, InputTypeError
from casadi_oed.nonlinear import (
    ExperimentDesign,
    IntegrationError,
    ODEModel,
    PathConstraints,
    PiecewiseConstant,
    ProfileCost,
    RequiredInformation,
    design_experiment,
    excitation_cost,
    fisher_information,
    least_costly_experiment,
    scaled_to_requirement,
)

from .estimation import c6b_experiment

__all__ = ["ExcitationStudy", "admissible_sequences", "excitation_study"]


@dataclass(frozen=True)
class ExcitationStudy:
    """The three excitations of one requirement.

    Attributes
    ----------
    required : RequiredInformation
    least_costly : ExperimentDesign
    d_optimal : ExperimentDesign
        At ``budget_factor`` × the least costly cost.
    d_optimal_scaled_cost : float or None
        Cost of the D-optimal profile scaled to just meet the requirement
        (None: no scaling within the input bounds meets it).
    binary_cost : float
        Cost of the binary sequence as drawn.
    binary_scaled_cost : float or None
        The same after scaling to the requirement (None: cannot meet it within
        the input bounds, or the scaled profile undersaturates and the
        integration fails).
    binary_profile : PiecewiseConstant or None
        The binary sequence as drawn.
    """

    required: RequiredInformation
    least_costly: ExperimentDesign
    d_optimal: ExperimentDesign
    d_optimal_scaled_cost: float | None
    binary_cost: float
    binary_scaled_cost: float | None
    binary_profile: PiecewiseConstant | None = None


def excitation_study(
    model: ODEModel,
    recipe: PiecewiseConstant,
    *,
    rng: np.random.Generator,
    variance_divisor: float = 2.0,
    start_amplitude: float = 2.0,
    binary_amplitude: float = 10.0,
    budget_factor: float = 2.0,
    min_supersaturation: float = 0.5,
) -> ExcitationStudy:
    """Least costly, D-optimal and binary excitations of a C6b recipe (see the module).

    Parameters
    ----------
    model : ODEModel
        A C6b model (:func:`crystallization.c6b_model`) with the kinetics to
        estimate free, e.g. ``fixed=["ka", "kb", "kc", "kd", "k1", "kg"]``.
    recipe : PiecewiseConstant
        The nominal temperature holds (°C); the designs keep its knots.
    rng : numpy.random.Generator
        Draws the binary start of the designs (±``start_amplitude``) and the
        binary sequence.
    """
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if variance_divisor <= 1 or budget_factor <= 0:
        raise InputError("variance_divisor must be > 1 and budget_factor > 0")
    nominal = fisher_information(model, c6b_experiment(recipe)).information
    required = RequiredInformation(variances=np.diag(np.linalg.inv(nominal)) / variance_divisor)
    cost = ProfileCost(recipe)
    constraints = PathConstraints(output_bounds={"S": (min_supersaturation, np.inf)})
    signs = rng.choice([-1.0, 1.0], recipe.values.shape)
    start = c6b_experiment(recipe.with_values(recipe.values + start_amplitude * signs))
    least_costly = least_costly_experiment(model, start, required, cost, constraints=constraints)
    d_optimal = design_experiment(
        model,
        start,
        criterion="D",
        cost=cost,
        budget=budget_factor * least_costly.cost,
        constraints=constraints,
    )
    binary = recipe.with_values(
        recipe.values + binary_amplitude * rng.choice([-1.0, 1.0], recipe.values.shape)
    )

    def scaled_cost(experiment_profile: PiecewiseConstant) -> float | None:
        try:
            profile, _ = scaled_to_requirement(
                model, start.with_profile(experiment_profile), recipe, required
            )
        except (InfeasibleDesignError, IntegrationError):
            # Not within the input bounds (or the scaled profile dissolves the crystals).
            return None
        return excitation_cost(model, start.with_profile(profile), cost)

    return ExcitationStudy(
        required=required,
        least_costly=least_costly,
        d_optimal=d_optimal,
        d_optimal_scaled_cost=scaled_cost(d_optimal.profile),
        binary_cost=excitation_cost(model, start.with_profile(binary), cost),
        binary_scaled_cost=scaled_cost(binary),
        binary_profile=binary,
    )


def admissible_sequences(
    model: ODEModel,
    recipe: PiecewiseConstant,
    levels: Any,
    *,
    min_supersaturation: float = 0.5,
) -> tuple[int, int]:
    """How many of the level sequences recipe + (one level per hold) keep S ≥ S_min.

    Every one of the mⁿ sequences (m levels, n holds of the recipe) is
    simulated; one is admissible when it integrates and S ≥
    ``min_supersaturation`` at every minute (the path constraint of the least
    costly design). This is the test a multilevel excitation (Forgione et al.
    2014) or a random sequence of these levels would have to pass: their
    realisations are drawn without any path constraint.

    Returns
    -------
    admissible, total : int
    """
    levels = np.asarray(levels, dtype=float).ravel()
    if levels.size < 2 or not np.all(np.isfinite(levels)):
        raise InputError(f"levels must hold at least 2 finite values, got {levels}")
    times = np.arange(1.0, recipe.times[-1] + 1e-9, 1.0)
    row = list(model.output_names).index("S")
    admissible = total = 0
    for sequence in itertools.product(levels, repeat=recipe.values.shape[0]):
        total += 1
        profile = recipe.with_values(recipe.values + np.array(sequence)[:, None])
        try:
            supersaturation = model.simulate(profile, times).outputs[:, row]
        except (IntegrationError, InputError):
            # Blown up (the |S| kinetics past saturation) or outside the input bounds.
            continue
        admissible += int(supersaturation.min() >= min_supersaturation)
    return admissible, total
