"""Seeded batch cooling crystallisation of K₂SO₄ (seed 9.5, C.54) on :mod:`casadi_oed.nonlinear`.

:mod:`crystallization.model` holds the two moment models of
``cases/README.md``: C6 (seeded and nucleated populations, Arrhenius kinetics,
time in seconds) and C6b (the published De Moraes et al. 2023 fit, size-dependent
growth, time in minutes), as :class:`~casadi_oed.nonlinear.ODEModel` objects;
:mod:`crystallization.estimation` their measurements and kinetic estimation with
a prior (9.1)–(9.2); :mod:`crystallization.excitation` the least costly
excitation of the cooling profile against D-optimal and binary ones.
"""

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

__all__ = [
    "C6B_MEASURED",
    "C6B_NOISE_VARIANCE",
    "C6B_NOMINAL",
    "C6_MEASURED",
    "C6_NOISE_VARIANCE",
    "C6_NOMINAL",
    "ExcitationStudy",
    "c6_experiment",
    "c6_linear_cooling",
    "c6_model",
    "c6b_experiment",
    "c6b_hold_profile",
    "c6b_model",
    "estimate_kinetics",
    "excitation_study",
    "metastable_limit",
    "solubility",
]
