"""What a design must guarantee: a control measure below a bound with probability α."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_frequencies, as_number
from ..errors import InputError, InputTypeError
from ..measures import Measure

__all__ = ["Requirement"]


@dataclass(frozen=True, eq=False)
class Requirement:
    """J(G(θ̂_N), C, ω) ≤ γ(ω) on a grid, to hold with probability α.

    Parameters
    ----------
    measure : Measure
        E.g. :class:`~casadi_oed.RelativeModelError` (without a reference: the
        distance to the true G0, whose J at G0 is 0, so J(G(θ*)) is the bias).
    omega : array_like
        Frequencies (rad/sample, in (0, π]) of the constraint grid.
    gamma : float or array_like
        γ > 0, a number or one value per frequency of ``omega``.
    controller : object
        C of the measure (any form :func:`~casadi_oed.polynomials.controller_response`
        takes); 1.0 for measures that do not use it.
    alpha : float
        Probability level.
    """

    measure: Measure
    omega: Any
    gamma: Any = 1.0
    controller: Any = 1.0
    alpha: float = 0.95

    def __post_init__(self) -> None:
        if not isinstance(self.measure, Measure):
            raise InputTypeError(
                f"measure must be a casadi_oed Measure, got {type(self.measure).__name__}"
            )
        omega = as_frequencies(self.omega)
        if np.any(omega <= 0) or np.any(omega > np.pi):
            raise InputError(f"omega must lie in (0, π] (rad/sample), got {omega.min():g}..")
        gamma = np.atleast_1d(np.asarray(self.gamma, dtype=object))
        if gamma.size not in (1, omega.size):
            raise InputError(f"gamma must be a number or {omega.size} values, got {gamma.size}")
        values = np.array([as_number(g, "gamma", lower=0.0, lower_open=True) for g in gamma])
        object.__setattr__(self, "omega", omega)
        object.__setattr__(self, "gamma", np.broadcast_to(values, omega.shape).copy())
        object.__setattr__(
            self,
            "alpha",
            as_number(self.alpha, "alpha", lower=0.0, upper=1.0, lower_open=True, upper_open=True),
        )

    def bound(self, omega: np.ndarray) -> np.ndarray:
        """γ on other frequencies (linear interpolation in log ω)."""
        if np.all(self.gamma == self.gamma[0]):
            return np.full(omega.shape, self.gamma[0])
        return np.interp(np.log(omega), np.log(self.omega), self.gamma)

    def with_omega(self, omega: np.ndarray) -> Requirement:
        """The same requirement on another grid (γ interpolated)."""
        return Requirement(self.measure, omega, self.bound(omega), self.controller, self.alpha)
