"""Seeded batch cooling crystallisation of K₂SO₄ (seed 9.5, C.54) on :mod:`casadi_oed.nonlinear`.

:mod:`crystallization.model` holds the two moment models of
``cases/README.md``: C6 (seeded and nucleated populations, Arrhenius kinetics,
time in seconds) and C6b (the published De Moraes et al. 2023 fit, size-dependent
growth, time in minutes), as :class:`~casadi_oed.nonlinear.ODEModel` objects.
"""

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
    "C6B_NOMINAL",
    "C6_NOMINAL",
    "c6_linear_cooling",
    "c6_model",
    "c6b_hold_profile",
    "c6b_model",
    "metastable_limit",
    "solubility",
]
