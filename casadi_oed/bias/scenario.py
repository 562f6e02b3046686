"""A reference problem for bias studies: an OE(2, 2) model of a fourth-order plant.

G0 = B0/F0 has a slow, well-damped pole pair (radius 0.85 at ±0.25 rad/sample)
that dominates the response and a resonance (radius 0.9 at ±1.6 rad/sample) an
OE(2, 2) model cannot represent; the output noise is white, σ² = 0.02. The
requirement asks for a relative model error |W (G − G0)/G| ≤ 1 (W = 3, i.e. 33 %)
on the band 0.2..1.0 rad/sample, where the resonance already bends G0, with
probability α = 0.95, from N = 1000 samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..experiment import Plant
from ..measures import RelativeModelError
from ..structures import OE
from .requirement import Requirement

__all__ = ["BiasScenario", "undermodelled_oe_scenario"]


@dataclass(frozen=True, eq=False)
class BiasScenario:
    """A true system, the too-simple structure to identify and what the model must meet."""

    plant: Plant
    structure: OE
    requirement: Requirement
    n_samples: int


def undermodelled_oe_scenario(noise_variance: float = 0.02) -> BiasScenario:
    """The reference problem of the module (OE(2, 2) for a fourth-order OE plant)."""
    slow = np.real(np.poly(0.85 * np.exp([0.25j, -0.25j])))
    resonance = np.real(np.poly(0.9 * np.exp([1.6j, -1.6j])))
    denominator = np.convolve(slow, resonance)
    numerator = np.array([0.1, 0.25, 0.15, 0.05])
    plant = Plant(OE(nb=4, nf=4), np.concatenate([numerator, denominator[1:]]), noise_variance)
    omega = np.logspace(np.log10(0.2), 0.0, 10)
    requirement = Requirement(RelativeModelError(weight=3.0), omega, 1.0, alpha=0.95)
    return BiasScenario(plant, OE(nb=2, nf=2), requirement, 1000)
