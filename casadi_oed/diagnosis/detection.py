"""The detection constraint (8.17) of the joint diagnosis design (Bombois (2013) §8.3).

J(G(θ), C_com, ω*) ≥ 1 for every θ of Ū(θ_H1, I_1, α1) makes the diagnosis
decide H1 with probability ≥ α1 when θ0 = θ_H1 (a sufficient condition for
(8.11), with the conservatism of one frequency ω*). J² ≥ 1 ⇔ θ̃ᵀ(N − D)θ̃ ≥ 0,
so by the lossless S-lemma (one quadratic constraint, δ = 0 strictly inside):
∃ s ≥ 0 : s (N − D) + blockdiag(X̃, −χ_α1) ⪰ 0, affine in the spectrum.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import check_fields, known_fields, number
from ..design.constraints import ConstraintCheck, DesignConstraint
from ..errors import InfeasibleDesignError, InputTypeError
from ..measures import Measure
from ..polynomials import controller_response
from ..uncertainty import Ellipsoid, chi2_quantile
from .admissible import best_case_performance

__all__ = ["DetectionConstraint"]


@known_fields
@dataclass
class DetectionConstraint(DesignConstraint):
    """J(G(θ), C, ω*) ≥ 1 for all θ in the designed ellipsoid, (8.17).

    S-lemma: ∃ s ≥ 0 with s (N − D) + blockdiag(X̃, −χ) ⪰ 0 in whitened
    coordinates (the multiplier sits on the constant form, so the LMI is affine
    in the spectrum).

    Parameters
    ----------
    measure : Measure
    controller : control.TransferFunction, (num, den) or number
        C(θ_com), the controller whose performance must fail on every plant of Ū.
    omega_star : float
        ω* in [0, π] rad/sample.
    alpha : float
        α1, the probability level of Ū.
    threshold : float
        The performance level (1 in Bombois (2013)).
    """

    measure: Measure
    controller: Any
    omega_star: float
    alpha: float = 0.9
    threshold: float = 1.0
    name: str = "detection (8.17)"

    def __post_init__(self) -> None:
        if not isinstance(self.measure, Measure):
            raise InputTypeError(
                f"measure must be a casadi_oed Measure, got {type(self.measure).__name__}"
            )
        check_fields(
            self,
            {
                "omega_star": number(lower=0.0, upper=np.pi),
                "alpha": number(lower=0.0, upper=1.0, lower_open=True, upper_open=True),
                "threshold": number(lower=0.0, lower_open=True),
            },
        )
        controller_response(self.controller, np.array([self.omega_star]))

    def _form(self, context: Any) -> np.ndarray:
        omega = np.array([float(self.omega_star)])
        fraction = context.structure.plant_fraction(omega)
        ratio = self.measure.ratio(omega, controller_response(self.controller, omega), fraction)
        nominal = float(ratio.evaluate(context.theta)[0])
        if nominal <= self.threshold:
            raise InfeasibleDesignError(
                f"omega_star = {self.omega_star:.4g}: the H1 model has J = {nominal:.6g} <= "
                f"{self.threshold:g} there, so no experiment can guarantee detection at this "
                "frequency; choose omega_star where J(θ_H1, ω) > 1",
                constraint=self.name,
                best_gamma=nominal,
            )
        k = context.structure.n_params
        shift = np.zeros((k + 1, k + 1))
        shift[:k, :k], shift[:k, k], shift[k, k] = context.transform, context.theta, 1.0
        numerator, denominator = ratio.congruence(shift).forms()
        form = numerator[0] - self.threshold**2 * denominator[0]
        return form / np.linalg.norm(form)

    def build(self, context: Any) -> list[cp.Constraint]:
        k = context.structure.n_params
        chi2 = chi2_quantile(self.alpha, k)
        form = context.data(self._form(context), symmetric=True)
        multiplier = cp.Variable(nonneg=True)
        ellipsoid = cp.bmat(
            [[context.information, np.zeros((k, 1))], [np.zeros((1, k)), -chi2 * np.ones((1, 1))]]
        )
        return [multiplier * form + ellipsoid >> 0]

    def check(self, context: Any, information: np.ndarray) -> ConstraintCheck:
        k = len(information)
        ellipsoid = Ellipsoid(context.theta, information, chi2_quantile(self.alpha, k))
        best = best_case_performance(
            ellipsoid, context.structure, self.controller, [self.omega_star], self.measure
        )[0]
        margin = self.threshold / best
        return ConstraintCheck(
            self.name, float(margin), bool(margin <= 1.0 + 1e-6), details={"best_case": float(best)}
        )
