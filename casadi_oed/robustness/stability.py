"""Robust stability over the identified uncertainty region (Bombois (2013) §6.3.2), exactly.

C stabilises every plant of D = {G(z, θ) : θ ∈ U} (6.9) iff the nominal loop is
stable and no closed-loop pole crosses the unit circle (or escapes through
z = ∞) as θ moves in U. The closed-loop characteristic polynomial
P(z⁻¹, θ) = A F C_den + B C_num is affine in θ for every structure with na = 0 or
nf = 0, so "P(e^{jω}, θ) = 0 for some θ ∈ U" is the question whether a pair of real
affine equations has a solution in an ellipsoid: in whitened coordinates
θ = θ̂ + L x (L Lᵀ = χ P_θ, U the unit ball) the minimum-norm solution ρ(ω) is
closed form, and the stability margin is min_ω ρ(ω).

This module also holds what the robustness tools share: input checks, the
whitening, and the ellipsoid's quadratic form B of (6.17).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_float_array
from ..errors import DimensionError, InputError, InputTypeError, UnstableModelError
from ..polynomials import (
    characteristic_polynomial,
    check_controller_dimensions,
    tf_to_polynomials,
)
from ..structures import PolynomialStructure
from ..uncertainty import Ellipsoid, UncertaintyRegion

__all__ = [
    "RobustStability",
    "ellipsoid_form",
    "is_robustly_stable",
    "parametric_closed_loop_poles",
    "parametric_closed_loop_polynomial",
]


# -- inputs and coordinates ---------------------------------------------------------
def check_structure(structure: Any) -> PolynomialStructure:
    if not isinstance(structure, PolynomialStructure):
        raise InputTypeError(
            f"structure must be a PolynomialStructure (ARX, ARMAX, OE, BJ, FIR), got "
            f"{type(structure).__name__}"
        )
    if structure.na and structure.nf:
        raise InputError(
            f"structure {structure!r} has na > 0 and nf > 0: G = B/(AF) is not "
            "linear-fractional in θ, the exact analysis needs na = 0 or nf = 0"
        )
    return structure


def check_ellipsoid(ellipsoid: Any, structure: PolynomialStructure) -> Ellipsoid:
    if not isinstance(ellipsoid, Ellipsoid):
        raise InputTypeError(f"U must be an Ellipsoid, got {type(ellipsoid).__name__}")
    if ellipsoid.dimension != structure.n_params:
        raise DimensionError(
            f"U has dimension {ellipsoid.dimension} but {structure!r} has "
            f"{structure.n_params} parameters ({', '.join(structure.parameter_names)})"
        )
    return ellipsoid


def check_region(region: Any, controller: Any = None) -> tuple[Ellipsoid, PolynomialStructure]:
    """(U, structure) of the region D = {G(θ) : θ ∈ U} (6.9), checked.

    ``controller``, when given, must be a SISO controller for the structure.

    Raises
    ------
    InputTypeError
        If ``region`` is not an :class:`~casadi_oed.UncertaintyRegion`.
    DimensionError
        If U does not match the structure or the controller is MIMO.
    """
    if not isinstance(region, UncertaintyRegion):
        raise InputTypeError(
            f"region must be an UncertaintyRegion D = UncertaintyRegion(ellipsoid, structure) "
            f"(an Ellipsoid alone does not say which structure it describes), got "
            f"{type(region).__name__}"
        )
    structure = check_structure(region.structure)
    ellipsoid = check_ellipsoid(region.ellipsoid, structure)
    if controller is not None:
        check_controller_dimensions(
            controller, "controller", structure.n_inputs, structure.n_outputs
        )
    return ellipsoid, structure


def ellipsoid_form(ellipsoid: Ellipsoid) -> np.ndarray:
    """B with θ ∈ U ⇔ θ̃ᵀ B θ̃ ≤ 0 (θ̃ = [θ; 1]): the matrix of (6.17), linear in P_θ⁻¹.

    B = [[P⁻¹, −P⁻¹ θ̂], [−θ̂ᵀ P⁻¹, θ̂ᵀ P⁻¹ θ̂ − χ]]. With a measure's
    ``QuadraticRatio.constraint_matrix(ζ)`` = A_ζ, J² ≤ ζ on U ⇔ ∃ τ ≥ 0 with
    A_ζ − τ B ⪯ 0 (S-lemma, exact: U has an interior point).
    """
    information, center = ellipsoid.information, ellipsoid.center
    k = center.size
    out = np.empty((k + 1, k + 1))
    out[:k, :k] = information
    out[:k, k] = out[k, :k] = -information @ center
    out[k, k] = center @ information @ center - ellipsoid.chi2
    return out


# -- the closed-loop characteristic polynomial ---------------------------------------
def parametric_closed_loop_polynomial(
    structure: PolynomialStructure, controller: Any
) -> tuple[np.ndarray, np.ndarray]:
    """P(z⁻¹, θ) = A F C_den + B C_num = p_0 + Σ_j θ_j p_j (affine in θ, z⁻¹ ascending).

    Parameters
    ----------
    structure : PolynomialStructure
        With na = 0 or nf = 0 (then A F is affine in θ).
    controller : control.TransferFunction, (num, den) in z⁻¹, or number

    Returns
    -------
    constant : numpy.ndarray, shape (d + 1,)
        p_0.
    rows : numpy.ndarray, shape (k, d + 1)
        p_j, one row per parameter.
    """
    structure = check_structure(structure)
    c_num, c_den = tf_to_polynomials(controller, "controller")

    def polynomial(theta: np.ndarray) -> np.ndarray:
        p = structure.polynomials(theta)
        return characteristic_polynomial(p["b"], np.convolve(p["a"], p["f"]), c_num, c_den)

    k = structure.n_params
    constant = polynomial(np.zeros(k))
    rows = np.array([polynomial(np.eye(k)[j]) - constant for j in range(k)]).reshape(k, -1)
    return constant, rows


def parametric_closed_loop_poles(
    structure: PolynomialStructure, controller: Any, theta: Any
) -> np.ndarray:
    """Closed-loop poles (roots in z of P(z⁻¹, θ)) for one θ (k,) or many (p, k).

    Returns
    -------
    numpy.ndarray, complex, shape (d,) or (p, d)
        ``inf`` entries where the leading coefficient vanishes (a pole escaping
        to infinity, an ill-posed loop).
    """
    constant, rows = parametric_closed_loop_polynomial(structure, controller)
    theta = as_float_array(theta, "theta", ndim=None)
    single = theta.ndim == 1
    theta = np.atleast_2d(theta)
    if theta.shape[-1] != structure.n_params:
        raise DimensionError(
            f"theta must have {structure.n_params} columns for {structure!r}, got {theta.shape}"
        )
    coefficients = constant + theta @ rows
    degree = coefficients.shape[1] - 1
    if degree == 0:
        poles = np.zeros((theta.shape[0], 0), dtype=complex)
        return poles[0] if single else poles
    lead = coefficients[:, :1]
    ill_posed = np.abs(lead[:, 0]) <= 1e-14 * np.abs(coefficients).max(axis=1)
    lead = np.where(ill_posed[:, None], 1.0, lead)
    companion = np.zeros((theta.shape[0], degree, degree))
    companion[:, 0, :] = -coefficients[:, 1:] / lead
    companion[:, np.arange(1, degree), np.arange(degree - 1)] = 1.0
    poles = np.linalg.eigvals(companion).astype(complex)
    poles[ill_posed] = np.inf
    return poles[0] if single else poles


def check_nominal_stability(
    structure: PolynomialStructure, controller: Any, center: np.ndarray
) -> None:
    poles = parametric_closed_loop_poles(structure, controller, center)
    radius = float(np.max(np.abs(poles))) if poles.size else 0.0
    if not radius < 1.0:
        raise UnstableModelError(
            f"the nominal closed loop [C G(θ̂)] is unstable (largest closed-loop pole modulus "
            f"{radius:.6g} >= 1); validation over U needs a controller that stabilises the "
            "identified model"
        )


def two_equations(rows: np.ndarray) -> tuple[np.ndarray, ...]:
    """r x̃ = b + A x for complex rows r (n, k+1): b (n, 2), and the SVD u, σ, vᵀ of A (n, 2, k)."""
    matrix = np.stack([rows[:, :-1].real, rows[:, :-1].imag], axis=1)  # (n, 2, k)
    offset = np.stack([rows[:, -1].real, rows[:, -1].imag], axis=1)  # (n, 2)
    return (offset, *np.linalg.svd(matrix, full_matrices=False))


def min_norm_root(
    rows: np.ndarray, system: tuple[np.ndarray, ...] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """min ‖x‖ s.t. r x̃ = 0 (x̃ = [x; 1], r complex (n, k+1)): two real affine equations.

    Returns ρ² = ‖x*‖² (``inf`` when no real solution exists), x* (n, k) and the
    conditioning σ_min/σ_max of the 2 × k system. ``system`` is
    ``two_equations(rows)`` when already computed.
    """
    offset, u, sigma, vt = two_equations(rows) if system is None else system
    rhs = -offset
    coefficients = np.einsum("nji,nj->ni", u, rhs)
    # Singular values below 1e-11 σ_max are rank deficiency (rounding), not data: the
    # equations along them must hold on their own (right-hand side ≈ 0) or have no
    # solution at all.
    rank = sigma > 1e-11 * sigma[:, :1]
    kept = np.where(rank, coefficients, 0.0)
    residual = np.linalg.norm(rhs - np.einsum("nij,nj->ni", u, kept), axis=1)
    scale = np.maximum(np.linalg.norm(rhs, axis=1), np.finfo(float).tiny)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.where(rank, coefficients / np.where(rank, sigma, 1.0), 0.0)
    inconsistent = residual > 1e-10 * scale
    rho2 = np.where(inconsistent, np.inf, np.sum(y**2, axis=1))
    x = np.einsum("nij,ni->nj", vt, y)
    conditioning = sigma[:, -1] / np.maximum(sigma[:, 0], np.finfo(float).tiny)
    if vt.shape[2] == 1:
        conditioning = np.zeros_like(conditioning)
    return rho2, x, conditioning


# -- robust stability ---------------------------------------------------------------
@dataclass(frozen=True)
class RobustStability:
    """Outcome of :func:`is_robustly_stable`; truthy when C stabilises all of D.

    Attributes
    ----------
    stable : bool
        Every plant G(θ), θ ∈ U, is stabilised (``margin > 1``).
    margin : float
        The largest scaling s such that C stabilises every θ of the ellipsoid with
        χ replaced by s² χ (``inf`` if no θ at all destabilises the loop).
    frequency : float
        ω* where the first closed-loop pole reaches the unit circle at scaling
        ``margin`` (``inf`` if it escapes through z = ∞, the loop becoming ill posed).
    theta : numpy.ndarray or None
        The θ on the boundary of the ``margin``-scaled ellipsoid with a pole at e^{jω*}.
    """

    stable: bool
    margin: float
    frequency: float
    theta: np.ndarray | None

    def __bool__(self) -> bool:
        return self.stable

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (non-finite numbers as ``None``)."""
        return {
            "stable": self.stable,
            "margin": finite_or_none(self.margin),
            "frequency": finite_or_none(self.frequency),
            "theta": None if self.theta is None else self.theta.tolist(),
        }


def finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def is_robustly_stable(
    region: UncertaintyRegion, controller: Any, n_grid: int = 4096
) -> RobustStability:
    """Whether C stabilises every plant of D = {G(θ) : θ ∈ U} (Bombois (2013) §6.3.2), exactly.

    The nominal loop must be stable. Then, the roots of P(z⁻¹, θ) = A F C_den + B C_num
    being continuous in θ, some θ ∈ U destabilises the loop iff P(e^{jω}, θ) = 0 for
    some ω ∈ [0, π] and θ ∈ U, or the leading coefficient P(0, θ) vanishes (a pole
    through z = ∞). In whitened coordinates each condition is an affine system
    (two real equations for 0 < ω < π, one at ω = 0, π and z = ∞) whose
    minimum-norm solution ρ(ω) is closed form; the margin is min_ω ρ(ω) (the
    issue's sqrt(min_ω min δᵀP⁻¹δ / χ)). ρ² is minimised on a grid of ``n_grid``
    frequencies, densified around the angles of the nominal closed-loop poles
    (ρ can only vary on the scale 1 − |p| of the poles nearest to the circle),
    then every local minimum of ρ² and of the conditioning of the 2 × k system
    (where ρ can dip sharply between grid points) is refined by a bounded Brent
    search on its bracket; ω = 0, π and z = ∞ are evaluated exactly.

    Parameters
    ----------
    region : UncertaintyRegion
        D: the ellipsoid U (6.8) and the model structure (na = 0 or nf = 0).
    controller : control.TransferFunction, (num, den) in z⁻¹, or number
    n_grid : int
        Number of grid intervals on [0, π] (at least 16).

    Returns
    -------
    RobustStability

    Raises
    ------
    UnstableModelError
        If C does not stabilise G(θ̂).
    DimensionError
        If U does not match the structure.
    """
    U, structure = check_region(region, controller)
    if isinstance(n_grid, bool) or not isinstance(n_grid, int | np.integer) or n_grid < 16:
        raise InputError(f"n_grid must be an integer >= 16, got {n_grid!r}")
    check_nominal_stability(structure, controller, U.center)
    whitening = U.whitening()
    constant, rows = parametric_closed_loop_polynomial(structure, controller)
    polynomials = whitening.transform.T @ np.vstack([rows, constant])  # (k+1, d+1)

    def evaluate(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        values = np.polynomial.polynomial.polyval(points, polynomials.T)  # (k+1, n)
        return min_norm_root(values.T.astype(complex))

    # Real points: z = ∞ (z⁻¹ = 0), ω = 0 (z⁻¹ = 1) and ω = π (z⁻¹ = −1), exactly.
    # z = ∞ first: if P does not depend on z at all, ties go to the ill-posed loop.
    special = np.array([0.0, 1.0, -1.0])
    special_rho2, special_x, _ = evaluate(special)
    special_omega = np.array([np.inf, 0.0, np.pi])

    grid = _stability_grid(structure, controller, U.center, n_grid)
    rho2, _, conditioning = evaluate(np.exp(-1j * grid))
    # Local minima of ρ², and of the conditioning where the system is nearly (not
    # numerically exactly, see min_norm_root) rank deficient: there ρ may dip
    # between grid points.
    ill = np.where((conditioning > 1e-9) & (conditioning < 1e-2), conditioning, np.inf)
    candidates = np.union1d(_local_minima(rho2), _local_minima(ill))
    best_rho2, best_omega, best_x = np.inf, np.nan, None
    if candidates.size:
        low = grid[np.maximum(candidates - 1, 0)]
        high = grid[np.minimum(candidates + 1, grid.size - 1)]
        low = np.where(candidates == 0, 0.0, low)
        high = np.where(candidates == grid.size - 1, np.pi, high)

        def rho2_at(omega: np.ndarray) -> np.ndarray:
            return evaluate(np.exp(-1j * omega))[0]

        omega_star = _golden_section(rho2_at, low, high)
        omega_star = np.where(rho2_at(omega_star) < rho2[candidates], omega_star, grid[candidates])
        values, x_star, _ = evaluate(np.exp(-1j * omega_star))
        best = int(np.argmin(values))
        best_rho2, best_omega, best_x = float(values[best]), float(omega_star[best]), x_star[best]
    order = int(np.argmin(special_rho2))
    if special_rho2[order] <= best_rho2:
        best_rho2, best_omega, best_x = (
            float(special_rho2[order]),
            float(special_omega[order]),
            special_x[order],
        )
    margin = float(np.sqrt(best_rho2))
    theta = None if not np.isfinite(margin) else whitening.theta(best_x)
    return RobustStability(bool(margin > 1.0), margin, best_omega, theta)


def _stability_grid(
    structure: PolynomialStructure, controller: Any, center: np.ndarray, n_grid: int
) -> np.ndarray:
    """Uniform grid on (0, π), plus 65 points within ±5 (1 − |p|) of each nominal pole angle."""
    parts = [np.linspace(0.0, np.pi, n_grid + 1)[1:-1]]
    for pole in parametric_closed_loop_poles(structure, controller, center):
        angle, width = abs(float(np.angle(pole))), 5.0 * max(1.0 - abs(pole), 1e-9)
        if abs(pole) > 0.5 and width < np.pi / n_grid * 8:
            parts.append(np.linspace(angle - width, angle + width, 65))
    grid = np.unique(np.concatenate(parts))
    return grid[(grid > 0.0) & (grid < np.pi)]


def _golden_section(
    function: Any, low: np.ndarray, high: np.ndarray, iterations: int = 120
) -> np.ndarray:
    """Vectorised golden-section minimisation of ``function`` on each [low_i, high_i].

    Runs until the brackets are a few ulps wide (no relative x-tolerance as in
    Brent's method: ρ has V-shaped minima of width ~ 1 − |p| near lightly damped
    poles, where an x error turns linearly into a margin error).
    """
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = low.astype(float), high.astype(float)
    x1, x2 = b - ratio * (b - a), a + ratio * (b - a)
    f1, f2 = function(x1), function(x2)
    for _ in range(iterations):
        left = f1 <= f2  # the minimum is in [a, x2]
        a, b = np.where(left, a, x1), np.where(left, x2, b)
        if np.all(b - a <= 4 * np.finfo(float).eps * np.maximum(np.abs(b), 1.0)):
            break
        new_x1, new_x2 = (
            np.where(left, b - ratio * (b - a), x2),
            np.where(left, x1, a + ratio * (b - a)),
        )
        fresh = np.where(left, new_x1, new_x2)
        value = function(fresh)
        f1, f2 = np.where(left, value, f2), np.where(left, f1, value)
        x1, x2 = new_x1, new_x2
    return np.where(f1 <= f2, x1, x2)


def _local_minima(values: np.ndarray) -> np.ndarray:
    """Indices of the local minima of a sampled function (finite values only).

    Minima that are flat to 1e-9 relative against both neighbours are rounding
    noise on a plateau (refining them gains nothing): only the lowest is kept.
    """
    padded = np.concatenate([[np.inf], values, [np.inf]])
    finite = np.isfinite(values)
    is_min = (values < padded[:-2]) & (values <= padded[2:]) & finite
    with np.errstate(invalid="ignore"):
        rise = np.maximum(padded[:-2], padded[2:]) - values
    flat = is_min & (rise <= 1e-9 * np.abs(values))
    keep = is_min & ~flat
    if np.any(flat):
        keep[np.flatnonzero(flat)[np.argmin(values[flat])]] = True
    return np.flatnonzero(keep)
