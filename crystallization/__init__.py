"""Seeded batch cooling crystallisation of K₂SO₄ (Bombois (2013) §9.5).

Built on :mod:`casadi_oed.nonlinear`. :mod:`crystallization.model` holds the
two moment models of the reference cases: C6 (seeded and nucleated populations, Arrhenius kinetics,
time in seconds) and C6b (the published De Moraes et al. 2023 fit, size-dependent
growth, time in minutes), as :class:`~casadi_oed.nonlinear.ODEModel` objects;
:mod:`crystallization.estimation` their measurements and kinetic estimation with
a prior (9.1)–(9.2); :mod:`crystallization.excitation` the least costly
excitation of the cooling profile against D-optimal and binary ones;
:mod:`crystallization.plant` the "true" plant whose kinetics differ from the
nominal model's; :mod:`crystallization.recipe` the cooling recipe optimised by
IPOPT; :mod:`crystallization.batches` batch-to-batch learning (C.54);
:mod:`crystallization.ilc` the supersaturation ILC (C.48);
:mod:`crystallization.closed_loop` the crystalliser under :class:`mpc.MPC`;
:mod:`crystallization.informed` the informed NMPC's requirement and checks;
:mod:`crystallization.study` the study as named steps with typed results, and
:func:`~crystallization.study.learn_recipe`, the learned recipe in one call;
:mod:`crystallization.report` its tables and report parts;
:mod:`crystallization.main` the driver that writes the figures, and its
``casadi-oed demo`` step.
"""

from .batches import BatchRecord, LearningResult, batch_to_batch, plant_optimum
from .closed_loop import ClosedLoopBatch, run_closed_loop, sampled_model
from .estimation import (
    C6_MEASURED,
    C6_NOISE_VARIANCE,
    C6B_MEASURED,
    C6B_NOISE_VARIANCE,
    c6_experiment,
    c6b_experiment,
    estimate_kinetics,
)
from .excitation import ExcitationStudy, excitation_study
from .ilc import ILCResult, SupersaturationILC, measured_supersaturation, run_ilc
from .model import (
    C6_NOMINAL,
    C6B_NOMINAL,
    c6_linear_cooling,
    c6_model,
    c6b_hold_profile,
    c6b_model,
    metastable_limit,
    solubility,
)
from .plant import TRUE_KINETICS, TruePlant, learning_model, nominal_prior
from .recipe import Recipe, RecipeOptimizer, RecipeSettings, cooling_profile, recipe_quality
from .study import CrystallizationStudy, LearnedRecipe, learn_recipe, run_steps

__all__ = [
    "C6B_MEASURED",
    "C6B_NOISE_VARIANCE",
    "C6B_NOMINAL",
    "C6_MEASURED",
    "C6_NOISE_VARIANCE",
    "C6_NOMINAL",
    "TRUE_KINETICS",
    "BatchRecord",
    "ClosedLoopBatch",
    "CrystallizationStudy",
    "ExcitationStudy",
    "ILCResult",
    "LearnedRecipe",
    "LearningResult",
    "Recipe",
    "RecipeOptimizer",
    "RecipeSettings",
    "SupersaturationILC",
    "TruePlant",
    "batch_to_batch",
    "c6_experiment",
    "c6_linear_cooling",
    "c6_model",
    "c6b_experiment",
    "c6b_hold_profile",
    "c6b_model",
    "cooling_profile",
    "estimate_kinetics",
    "excitation_study",
    "learn_recipe",
    "learning_model",
    "measured_supersaturation",
    "metastable_limit",
    "nominal_prior",
    "plant_optimum",
    "recipe_quality",
    "run_closed_loop",
    "run_ilc",
    "run_steps",
    "sampled_model",
    "solubility",
]
