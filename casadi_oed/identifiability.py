"""Which parameter directions a record identifies (Bombois (2013) §6.1, 11.2): the tests behind
:func:`~casadi_oed.identify`'s NotInformativeError.

The information Σ ψψᵀ/σ² is judged after Jacobi scaling (invariant to parameter
units) and on the steady part of the record: the predictor's start-up transient
depends on the unknown state at t = 0 and would make a sinusoid or a constant look
informative.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import NotInformativeError
from .polynomials import max_root_modulus
from .structures import PolynomialStructure

__all__ = [
    "MIN_STEADY_FACTOR",
    "check_informative",
    "describe_direction",
    "steady_state_start",
    "uninformative_directions",
]


def uninformative_directions(information: np.ndarray, tolerance: float = 1e-10) -> np.ndarray:
    """Unit vectors (columns) spanning the directions an information matrix cannot see.

    The matrix is scaled to unit diagonal first (Jacobi), so the test is
    invariant to the units of the parameters; eigenvalues below ``tolerance``
    times the largest count as zero.
    """
    scale = np.sqrt(np.abs(np.diag(information)))
    largest = scale.max() if scale.size else 0.0
    # Near-zero columns are scaled like the largest one, so they show up as tiny eigenvalues.
    scale[scale <= np.sqrt(tolerance) * largest] = largest if largest > 0 else 1.0
    values, vectors = np.linalg.eigh(information / np.outer(scale, scale))
    small = (values <= tolerance * values.max()) if values.max() > 0 else np.ones_like(values, bool)
    directions = vectors[:, small] / scale[:, None]
    return directions / np.linalg.norm(directions, axis=0) if directions.size else directions


def describe_direction(direction: np.ndarray, names: list[str]) -> str:
    """A direction in parameter space as text, e.g. ``+0.707*a1 -0.707*b1``."""
    return " ".join(f"{c:+.3g}*{names[i]}" for i, c in enumerate(direction) if abs(c) > 1e-3)


MIN_STEADY_FACTOR = 2
"""The steady part of a record decides informativity when it has >= 2k samples."""

_TRANSIENT_DECAY = 1e-8
"""Start-up transients count as decayed below this fraction of their initial size."""


def steady_state_start(structure: PolynomialStructure, theta: Any) -> int:
    """First sample at which the predictor's start-up transient has decayed.

    ψ(t, θ) is made of y, u, ε filtered by D/(C F), B D/(C F²), 1/C² … (all
    started at rest) and shifted by up to the model's lags. The part due to the
    unknown signals before t = 0 is a free response of these filters: a sum of
    modes t^m ρ^t (m < 4, ρ the largest root modulus of C and F) after the
    numerator and shift lags. It is below :data:`_TRANSIENT_DECAY` of its size
    from the returned sample on; FIR and ARX predictors settle after their lags.

    Parameters
    ----------
    structure : PolynomialStructure
    theta : array_like, shape (k,)
        Where the predictor is evaluated (its C and F must be stable).

    Returns
    -------
    int
        t₀ ≥ 0.
    """
    polynomials = structure.polynomials(theta)
    lags = sum(structure.orders.values())
    radius = max(max_root_modulus(polynomials["c"]), max_root_modulus(polynomials["f"]))
    if radius <= 0.0:
        return int(lags)
    if radius >= 1.0:
        return np.iinfo(np.int64).max // 2
    # Smallest t with (t + 1)^3 ρ^t <= decay: iterate t = (3 ln(t + 1) − ln decay)/(−ln ρ),
    # a contraction from t = 0 (the fixed point is approached from below).
    # (Python floats: 200 NumPy scalar operations would cost more than the fit of a short record.)
    rate, settle, decay = -math.log(radius), 0.0, math.log(_TRANSIENT_DECAY)
    for _ in range(200):
        previous, settle = settle, (3.0 * math.log1p(settle) - decay) / rate
        if settle == previous:
            break
    return int(lags + math.ceil(settle))


def check_informative(
    structure: PolynomialStructure,
    information: np.ndarray,
    theta: np.ndarray,
    tolerance: float,
    where: str = "",
) -> None:
    """Raise NotInformativeError naming the directions the data cannot identify."""
    directions = uninformative_directions(information, tolerance)
    if not directions.shape[1]:
        return
    names = structure.parameter_names
    described = [describe_direction(column, names) for column in directions.T]
    why = (
        f" {where}; the excitation is not persistently exciting enough for this structure "
        "(Bombois (2013) §11.2: e.g. one sinusoid carries 2 directions, a constant 1)"
        if where
        else ""
    )
    raise NotInformativeError(
        f"the data are not informative for {structure!r}{why}: {directions.shape[1]} "
        f"parameter direction(s) cannot be identified: " + "; ".join(described),
        directions=directions,
        parameter_names=names,
        theta=theta,
    )
