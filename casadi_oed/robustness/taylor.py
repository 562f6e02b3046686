"""The Taylor worst-case measure (Bombois (2013), (6.18), Remark of 6.3.1; (9.8)–(9.9)).

For performance measures defined as a deviation V(θ) from the designed loop
[C G(θ̂)] (Hjalmarsson's framework, Bombois (2013) §6.2.2 Remark 2), a second-order Taylor
expansion V(θ) ≈ ½ (θ − θ̂)ᵀ V'' (θ − θ̂) turns "V ≤ ζ on U" into the LMI
ζ P_θ⁻¹ ⪰ R, linear in ζ and in P_θ⁻¹. V'' comes from CasADi's automatic
differentiation of the user's cost.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..errors import DimensionError, InputError, InputTypeError
from ..uncertainty import Ellipsoid, UncertaintyRegion
from .trust_region import maximize_quadratic_on_ball

__all__ = ["TaylorWorstCase", "taylor_worst_case"]


@dataclass(frozen=True)
class TaylorWorstCase:
    """Worst case of a cost's second-order model over U (6.18).

    Attributes
    ----------
    value : float
        ζ = max_{θ∈U} ½ (θ − θ̂)ᵀ V'' (θ − θ̂), the smallest ζ with ζ P_θ⁻¹ ⪰ R.
    theta : numpy.ndarray, shape (k,)
        A maximiser (on the boundary of U).
    hessian : numpy.ndarray, shape (k, k)
        V''(θ̂).
    gradient : numpy.ndarray, shape (k,)
        V'(θ̂) (zero for the deviation measures of Bombois (2013) §6.2 Remark 2).
    R : numpy.ndarray, shape (k, k)
        R = (χ/2) V'', the matrix of (6.18).
    cost_at_theta : float
        The true V(theta), to judge the quality of the approximation.
    """

    value: float
    theta: np.ndarray
    hessian: np.ndarray
    gradient: np.ndarray
    R: np.ndarray
    cost_at_theta: float


def taylor_worst_case(
    region: UncertaintyRegion | Ellipsoid,
    cost: Callable[[Any], Any] | ca.Function,
    model: str = "hessian",
) -> TaylorWorstCase:
    """Worst case over U of a user cost V(θ) from its CasADi Hessian (Bombois (2013), (6.18),
    (9.8)).

    Bombois (2013)'s convention (docs/conventions.rst, (9.8)–(9.9)): V(θ) ≈ ½ (θ − θ̂)ᵀ V'' (θ −
    θ̂), so
    V ≤ ζ on U ⇔ ζ P_θ⁻¹ ⪰ R with R = (χ/2) V'' (6.18), and
    ζ = (χ/2) λ_max(P_θ^{1/2} V'' P_θ^{1/2}). (MOOSE2 puts the factor 2 elsewhere.)

    Parameters
    ----------
    region : UncertaintyRegion or Ellipsoid
        D, or U alone: V is a function of θ, so only the ellipsoid is used.
    cost : casadi.Function or callable
        V: a CasADi Function of one input of size k and scalar output, or a Python
        callable mapping a CasADi SX vector θ to a scalar SX expression.
    model : {"hessian", "quadratic"}
        ``"hessian"``: the pure second-order term (Bombois (2013)'s (6.18)).
        ``"quadratic"``: V(θ̂) + V'ᵀδ + ½ δᵀV''δ, maximised exactly over U by a
        trust-region subproblem (for costs not minimal at θ̂).

    Returns
    -------
    TaylorWorstCase
    """
    if model not in ("hessian", "quadratic"):
        raise InputError(f"model must be 'hessian' or 'quadratic', got {model!r}")
    U = region.ellipsoid if isinstance(region, UncertaintyRegion) else region
    if not isinstance(U, Ellipsoid):
        raise InputTypeError(
            f"region must be an UncertaintyRegion or an Ellipsoid, got {type(region).__name__}"
        )
    k = U.dimension
    theta = ca.SX.sym("theta", k)
    try:
        expression = cost(theta)
    except Exception as error:  # user code: report which argument failed
        raise InputTypeError(
            "cost must be a casadi.Function or a callable on a CasADi SX vector of size "
            f"{k}; calling it failed with {type(error).__name__}: {error}"
        ) from error
    if isinstance(expression, list | tuple):
        expression = expression[0]
    if not hasattr(expression, "shape") or expression.shape != (1, 1):
        raise DimensionError(
            f"cost must return a scalar, got shape {getattr(expression, 'shape', None)}"
        )
    hessian_expr, gradient_expr = ca.hessian(expression, theta)
    evaluate = ca.Function("taylor", [theta], [expression, gradient_expr, hessian_expr])
    value0, gradient, hessian = (np.asarray(v, dtype=float) for v in evaluate(U.center))
    gradient, hessian = gradient.ravel(), 0.5 * (hessian + hessian.T)
    whitening = U.whitening()
    L = whitening.factor
    quadratic = 0.5 * L.T @ hessian @ L
    if model == "hessian":
        linear, constant = np.zeros(k), 0.0
    else:
        linear, constant = 0.5 * L.T @ gradient, float(value0.ravel()[0])
    x, value, _ = maximize_quadratic_on_ball(quadratic[None], linear[None], constant)
    theta_worst = whitening.theta(x[0])
    cost_at = float(np.asarray(evaluate(theta_worst)[0]).ravel()[0])
    return TaylorWorstCase(
        float(value[0]), theta_worst, hessian, gradient, 0.5 * U.chi2 * hessian, cost_at
    )
