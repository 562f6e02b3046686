"""The fixed controller-design rules C(θ̂) that validation, the demo and the
iterative schemes share (Bombois (2013) §7.1: "a fixed control design method").

Today one rule: :func:`tune_pid`, the discrete PID with integral action and the
largest modulus margin subject to a closed-loop pole radius. A controller
designed from an identified model with such a rule is what
:func:`casadi_oed.validate_controller` checks against the uncertainty region.
Conventions (docs/conventions.rst): polynomials in z⁻¹ ascending, ``b`` after the
``nk`` delays, the loop u = r − C y.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import control
import numpy as np
import numpy.polynomial.polynomial as npoly
from scipy import optimize

from .checks import as_float_array
from .errors import InfeasibleDesignError, InputError, InputTypeError
from .loops import check_grid, closed_loop_poles
from .polynomials import (
    add_polynomials,
    plant_polynomials,
    polynomial_on_circle,
    transfer_function,
)
from .structures import PolynomialStructure

__all__ = ["INTEGRATOR", "PID_POLE_RADIUS", "pid_for_model", "tune_pid"]

#: Default design requirement of :func:`tune_pid`: every closed-loop pole in |z| <= 0.9.
PID_POLE_RADIUS = 0.9
#: The PID denominator 1 − z⁻¹: integral action and nothing else.
INTEGRATOR: tuple[float, ...] = (1.0, -1.0)


def tune_pid(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    nk: int,
    pole_radius: float = PID_POLE_RADIUS,
    *,
    n_grid: int = 2048,
    start: Sequence[float] | None = None,
) -> np.ndarray:
    """Discrete PID with the largest modulus margin and poles in |z| ≤ ``pole_radius``.

    Structure: C = (r0 + r1 z⁻¹ + r2 z⁻²)/(1 − z⁻¹) (integral action by
    construction, order 2, only pole besides z = 1 is z = 0) around the plant
    G = z^-nk B/A. Problem:

        minimise ‖S‖∞  subject to  max |closed-loop pole| ≤ ``pole_radius``,

    solved by Nelder–Mead on ‖S‖∞ (grid of ``n_grid`` frequencies) plus the
    exact penalty 100·max(0, ρ − pole_radius), ρ the spectral radius, started at
    the pure integral controller 0.005/(1 − z⁻¹) and restarted once from its
    result. Deterministic. This is the fixed control design method C(θ̂) of
    Bombois (2013) §7.1 used by the demo on identified models.

    Parameters
    ----------
    a, b : sequence of float
        Plant polynomials in z⁻¹ (``b`` after the ``nk`` delays).
    nk : int
        Plant delay.
    pole_radius : float, optional
        Required bound on the closed-loop pole moduli, in (0, 1).
    n_grid : int, optional
        Frequencies on [0, π] used for ‖S‖∞ during the search.
    start : sequence of 3 floats, optional
        Starting gains (r0, r1, r2); the search is local, so a controller known
        to work on a nearby plant (e.g. the one tuned on the previous model) is
        the safer start. Default: the integral controller 0.005/(1 − z⁻¹).

    Returns
    -------
    numpy.ndarray
        The unrounded (r0, r1, r2).

    Raises
    ------
    InfeasibleDesignError
        If the search ends with poles outside ``pole_radius``.
    """
    if not (isinstance(pole_radius, int | float) and 0.0 < pole_radius < 1.0):
        raise InputError(f"pole_radius must be in (0, 1), got {pole_radius!r}")
    n_grid = check_grid(n_grid)
    a_full, b_full = plant_polynomials(a, b, nk)
    den_c = np.array(INTEGRATOR)
    w = np.linspace(0.0, np.pi, n_grid)
    a_w = polynomial_on_circle(np.convolve(a_full, den_c), w)
    b_w = polynomial_on_circle(b_full, w)

    # The loop's characteristic polynomial A D_c + z^-nk B r, formed as closed_loop_poles
    # forms it (D_c padded to the numerator's length, the sum trimmed) but without
    # re-checking the plant at each of the search's ~10⁴ evaluations.
    loop_denominator = np.convolve(a_full, np.pad(den_c, (0, 1)))
    z = np.exp(-1j * w)  # polynomial_on_circle's points, computed once

    def radius(r: np.ndarray) -> float:
        characteristic = npoly.polytrim(add_polynomials(loop_denominator, np.convolve(b_full, r)))
        if characteristic[0] == 0.0:  # ill-posed loop: closed_loop_poles says why
            return float(np.abs(closed_loop_poles(a, b, nk, (r, den_c))).max())
        return float(np.abs(np.roots(characteristic)).max())

    def cost(r: np.ndarray) -> float:
        s_inf = float(np.max(np.abs(a_w / (a_w + b_w * npoly.polyval(z, r)))))
        return s_inf + 100.0 * max(0.0, radius(r) - pole_radius)

    x = np.array([0.005, 0.0, 0.0]) if start is None else as_float_array(start, "start")
    if x.shape != (3,):
        raise InputError(f"start must hold 3 gains (r0, r1, r2), got shape {x.shape}")
    opts = {"maxiter": 20000, "maxfev": 20000, "xatol": 1e-10, "fatol": 1e-12}
    x = optimize.minimize(cost, x, method="Nelder-Mead", options={**opts, "adaptive": True}).x
    x = optimize.minimize(cost, x, method="Nelder-Mead", options=opts).x
    if radius(x) > pole_radius + 1e-6:
        raise InfeasibleDesignError(
            f"no PID found with closed-loop poles in |z| <= {pole_radius} "
            f"(best spectral radius {radius(x):.4f})",
            constraint="closed-loop pole radius",
        )
    return x


def pid_for_model(
    structure: PolynomialStructure,
    theta: Any,
    *,
    pole_radius: float = PID_POLE_RADIUS,
    start: Sequence[float] | None = None,
    decimals: int = 6,
) -> control.TransferFunction:
    """C(θ): :func:`tune_pid` on the plant G(θ) = z^-nk B/(A F) of a model.

    This is the fixed design rule of Bombois (2013) §7.1 applied to a model: validation
    (6.13) checks the controller it gives on θ̂ against D, and least costly
    designs (7.6) constrain the performance of the controller it gives.

    Parameters
    ----------
    structure : PolynomialStructure
    theta : array_like
        The model's parameters (e.g. θ̂ of an :class:`~casadi_oed.Estimate`).
    pole_radius : float, optional
        Closed-loop poles of the design model in |z| ≤ ``pole_radius``.
    start : sequence of 3 floats, optional
        Starting gains (the search is local; a controller known to work on a
        nearby plant is the safe start).
    decimals : int, optional
        The gains are rounded to this many decimals, so that the controller a
        report prints is the controller that was validated.

    Returns
    -------
    control.TransferFunction
        C = (r0 + r1 z⁻¹ + r2 z⁻²)/(1 − z⁻¹), ``dt=True``.
    """
    if not isinstance(structure, PolynomialStructure):
        raise InputTypeError(
            f"structure must be a PolynomialStructure, got {type(structure).__name__}"
        )
    p = structure.polynomials(structure.check_theta(theta))
    nk = structure.nk
    gains = tune_pid(np.convolve(p["a"], p["f"]), p["b"][nk:], nk, pole_radius, start=start)
    return transfer_function(np.round(gains, decimals), INTEGRATOR)
