"""A smooth, closed-form design rule for the tests (the PID rule is a Nelder–Mead minimax)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from casadi_oed.iterative import ControllerRule
from casadi_oed.structures import BJ, PolynomialStructure

#: The first-order plant of case D2: G = 0.36 z⁻¹/(1 − 0.7 z⁻¹), H = 1/(1 − 0.5 z⁻¹).
FIRST_ORDER = BJ(nb=1, nc=0, nd=1, nf=1, nk=1)
THETA0 = np.array([0.36, -0.5, -0.7])
VARIANCE = 0.1


@dataclass(frozen=True)
class PolePlacementPI(ControllerRule):
    """C = (r0 + r1 z⁻¹)/(1 − z⁻¹) placing both closed-loop poles of b z⁻¹/(1 + f z⁻¹) at p.

    (1 − z⁻¹)(1 + f z⁻¹) + b z⁻¹(r0 + r1 z⁻¹) = (1 − p z⁻¹)² gives
    r0 = (1 − f − 2p)/b, r1 = (p² + f)/b.
    """

    pole: float = 0.6

    def gains(self, structure: PolynomialStructure, theta: Any, start: Any = None) -> np.ndarray:
        p = structure.polynomials(theta)
        b, f = p["b"][structure.nk], p["f"][1]
        return np.array([(1 - f - 2 * self.pole) / b, (self.pole**2 + f) / b])

    def analytic_jacobian(self, theta: np.ndarray) -> np.ndarray:
        """∂(r0, r1)/∂(b1, d1, f1)."""
        b, f = theta[0], theta[2]
        r0, r1 = (1 - f - 2 * self.pole) / b, (self.pole**2 + f) / b
        return np.array([[-r0 / b, 0.0, -1.0 / b], [-r1 / b, 0.0, 1.0 / b]])
