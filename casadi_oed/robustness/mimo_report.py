"""Validation of a multivariable controller over D with the worst-case brackets.

Bombois (2013) §6.2.2 validates a controller when the worst-case performance over
D stays below the designer's bound. For multivariable loops the worst case is
known only within a bracket [lower, upper] (:func:`~casadi_oed.robustness.mimo_worst_case`),
so each criterion has three outcomes: **pass** when upper ≤ bound at every
frequency (certified), **FAIL** when lower > bound at some frequency (a plant of D
attains the violation), and **undecided** otherwise (reported as a
:class:`~casadi_oed.criteria.Criterion` with ``passed=None`` and the word
"undecided" in its detail).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import check_keys
from ..criteria import Criterion
from ..errors import InputError, InputTypeError
from .mimo import (
    MIMOBracketSettings,
    MIMORobustStability,
    MIMOWorstCase,
    mimo_robust_stability,
    mimo_worst_case,
)
from .mimo_lft import MIMO_TRANSFERS

__all__ = ["MIMOValidationReport", "validate_mimo_controller"]


@dataclass(frozen=True)
class MIMOValidationReport:
    """The brackets, the robust-stability bound and the criteria of one validation.

    Attributes
    ----------
    brackets : dict of str to MIMOWorstCase
        One per validated transfer.
    bounds : dict of str to numpy.ndarray
        The bound of each transfer on the grid (F,).
    stability : MIMORobustStability
    criteria : list of Criterion
        One per transfer, then robust stability.
    """

    brackets: dict[str, MIMOWorstCase]
    bounds: dict[str, np.ndarray]
    stability: MIMORobustStability
    criteria: list[Criterion]

    @property
    def verdicts(self) -> dict[str, str]:
        """``"pass"``, ``"fail"`` or ``"undecided"`` per transfer."""
        return {name: _verdict(self.brackets[name], self.bounds[name]) for name in self.brackets}

    @property
    def validated(self) -> bool:
        """True when every transfer passes and robust stability is certified."""
        return all(v == "pass" for v in self.verdicts.values()) and self.stability.certified


def _verdict(bracket: MIMOWorstCase, bound: np.ndarray) -> str:
    if np.all(bracket.upper <= bound):
        return "pass"
    if np.any(bracket.lower > bound):
        return "fail"
    return "undecided"


def _bound_on(value: Any, name: str, size: int) -> np.ndarray:
    if isinstance(value, bool | str):
        raise InputTypeError(f"bounds[{name!r}] must be a positive number or array, got {value!r}")
    try:
        array = np.broadcast_to(np.asarray(value, dtype=float), (size,)).copy()
    except (TypeError, ValueError) as error:
        raise InputError(
            f"bounds[{name!r}] must be a positive number or an array of {size} values, "
            f"got {value!r}"
        ) from error
    if not np.all(np.isfinite(array)) or np.any(array <= 0):
        raise InputError(f"bounds[{name!r}] must be positive and finite, got {value!r}")
    return array


def _criterion(name: str, bracket: MIMOWorstCase, bound: np.ndarray) -> Criterion:
    verdict = _verdict(bracket, bound)
    worst = int(np.argmax(bracket.upper / bound))
    detail = (
        f"{verdict}: max upper/bound {bracket.upper[worst] / bound[worst]:.4g} at "
        f"ω = {bracket.omega[worst]:.4g}, max lower/bound {np.max(bracket.lower / bound):.4g}, "
        f"median relative gap {np.median(bracket.gap):.3g}"
    )
    passed = {"pass": True, "fail": False, "undecided": None}[verdict]
    return Criterion(f"worst case of {name} over D within its bound", passed, detail)


def validate_mimo_controller(
    structure: Any,
    ellipsoid: Any,
    controller: Any,
    omega: Any,
    bounds: dict[str, Any],
    *,
    settings: MIMOBracketSettings | None = None,
) -> MIMOValidationReport:
    """Validate a MIMO controller over D: a bracket per transfer, μ, and the criteria.

    Parameters
    ----------
    structure, ellipsoid, controller, omega, settings
        As for :func:`~casadi_oed.robustness.mimo_worst_case`.
    bounds : dict
        Transfer name (``"four_block"``, ``"sensitivity"``,
        ``"complementary_sensitivity"``, ``"relative_error"``) to its bound on
        sup_D σ_max: a positive number or an array on ``omega``.

    Returns
    -------
    MIMOValidationReport
    """
    bounds = check_keys(bounds, "bounds", MIMO_TRANSFERS)
    if not bounds:
        raise InputError(f"bounds must name at least one of {', '.join(MIMO_TRANSFERS)}")
    size = np.atleast_1d(np.asarray(omega)).size
    checked = {name: _bound_on(value, name, size) for name, value in bounds.items()}
    brackets = {
        name: mimo_worst_case(
            structure, ellipsoid, controller, omega, transfer=name, settings=settings
        )
        for name in checked
    }
    stability = mimo_robust_stability(structure, ellipsoid, controller, omega, settings=settings)
    criteria = [_criterion(name, brackets[name], checked[name]) for name in checked]
    mu = float(np.max(stability.mu_upper))
    criteria.append(
        Criterion(
            "robust stability over D (μ bound < 1 on the grid, nominal loop stable)",
            stability.certified if stability.certified else None,
            f"max μ upper bound {mu:.4g}"
            + ("" if stability.certified else " (undecided: the sufficient condition fails)"),
        )
    )
    return MIMOValidationReport(brackets, checked, stability, criteria)
