"""Batched trust-region subproblems and ratios of quadratic forms on the unit ball.

The exact worst case of Bombois (2013) §6.3.1 reduces, in whitened parameter coordinates
x (θ = θ̂ + L x, L Lᵀ = χ P_θ, so θ ∈ U ⇔ ‖x‖ ≤ 1), to

    ζ* = max_{‖x‖ ≤ 1}  n(x) / d(x),      n, d ≥ 0 quadratic in x,

at every frequency. :func:`maximize_ratio_on_ball` solves it by Dinkelbach's
iteration ζ ← n(x_ζ)/d(x_ζ), x_ζ = argmax_{‖x‖≤1} n(x) − ζ d(x): Newton's method
on the convex decreasing function φ(ζ) = max (n − ζ d), started from the left, so
every iterate is a ratio actually attained at a point of the ball (a certified
lower bound) and the sequence increases monotonically to ζ*. Each step is a
trust-region subproblem (TRS) solved by :func:`maximize_quadratic_on_ball`: one
symmetric eigendecomposition per problem (batched ``numpy.linalg.eigh``) and a
vectorised, monotone Newton iteration on the secular equation, including the
hard case (the linear term orthogonal to the top eigenspace).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..errors import SolverError

__all__ = ["maximize_quadratic_on_ball", "maximize_ratio_on_ball"]

_NEWTON_STEPS = 100


def maximize_quadratic_on_ball(
    quadratic: np.ndarray, linear: np.ndarray, constant: np.ndarray | float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """max xᵀ Q x + 2 qᵀ x + c over ‖x‖ ≤ 1, for a batch of problems.

    The global maximiser satisfies (λ I − Q) x = q with λ ≥ max(λ_max(Q), 0) and
    λ (1 − ‖x‖) = 0 (the TRS optimality conditions). Writing λ = λ_max(Q) + s,
    x̂_i = q̂_i / (gap_i + s) in the eigenbasis of Q with gap_i = λ_max − μ_i ≥ 0,
    the secular equation ‖x̂(s)‖ = 1 is solved by Newton's method on
    1/‖x̂(s)‖ − 1, which is concave and increasing in s, from a starting point
    left of the root, so the iterates increase monotonically (Moré & Sorensen).
    Using s rather than λ keeps gap_i + s exact when s is tiny (near the hard
    case). In the hard case (q̂ vanishes on the top eigenspace and ‖x̂(0)‖ < 1)
    the missing norm is added along the top eigenvector, which keeps x on the
    boundary without changing the value.

    Parameters
    ----------
    quadratic : numpy.ndarray, shape (..., k, k)
        Symmetric Q (any inertia).
    linear : numpy.ndarray, shape (..., k)
        q.
    constant : float or numpy.ndarray, shape (...)
        c.

    Returns
    -------
    x : numpy.ndarray, shape (..., k)
        A global maximiser (on the sphere whenever one exists there).
    value : numpy.ndarray, shape (...)
        The maximum.
    multiplier : numpy.ndarray, shape (...)
        λ ≥ 0 (0 for an interior maximiser).
    """
    quadratic = 0.5 * (quadratic + np.swapaxes(quadratic, -1, -2))
    mu, vectors = np.linalg.eigh(quadratic)
    q_hat = np.einsum("...ji,...j->...i", vectors, linear)
    top = mu[..., -1]
    gap = np.maximum(top[..., None] - mu, 0.0)
    size = np.maximum(np.abs(mu).max(axis=-1), np.linalg.norm(linear, axis=-1))
    size = np.where(size > 0, size, 1.0)
    s_min = np.maximum(-top, 0.0)

    zero_q = q_hat == 0.0

    def secular(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        denominator = gap + s[..., None]
        with np.errstate(divide="ignore", invalid="ignore"):
            x_hat = np.where(zero_q, 0.0, q_hat / denominator)
            square = x_hat**2
            slope = np.where(zero_q, 0.0, square / denominator)
        return x_hat, square.sum(axis=-1), slope.sum(axis=-1)

    # Start left of the root: ψ(s) ≥ q̂_i²/(gap_i + s)² ≥ 1 for s ≤ |q̂_i| − gap_i.
    shape = top.shape
    s = np.maximum(s_min, np.max(np.abs(q_hat) - gap, axis=-1)).reshape(-1)
    _, psi_min, _ = secular(s_min)
    boundary = psi_min >= 1.0  # otherwise interior (λ = 0) or the hard case at s = 0
    # Newton on the problems still moving only (flattened batch, compressed each step).
    flat_gap, flat_q = gap.reshape(-1, gap.shape[-1]), q_hat.reshape(-1, gap.shape[-1])
    flat_zero = zero_q.reshape(-1, gap.shape[-1])
    active = np.flatnonzero(boundary.reshape(-1))
    resolution = 4 * np.finfo(float).eps
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(_NEWTON_STEPS):
            if active.size == 0:
                break
            denominator = flat_gap[active] + s[active, None]
            zero_active = flat_zero[active]
            x_part = np.where(zero_active, 0.0, flat_q[active] / denominator)
            square = x_part**2
            psi = square.sum(axis=-1)
            slope = np.where(zero_active, 0.0, square / denominator).sum(axis=-1)
            # h(s) = ψ^{-1/2} − 1, h'(s) = ψ^{-3/2} Σ q̂²/(gap + s)³ = ψ^{-3/2} slope.
            step = psi * (np.sqrt(psi) - 1.0) / slope
            moving = (psi > 1.0) & np.isfinite(step) & (step > resolution * s[active])
            active = active[moving]
            s[active] += step[moving]
    s = s.reshape(shape)
    s = np.where(boundary, s, s_min)
    x_hat, psi, _ = secular(s)
    # Fill the hard case (and round-off) along the top eigenvector when λ > 0 or
    # when the top eigenvalue is zero (the value then does not change).
    needs_boundary = (top + s > 0.0) | (np.abs(top) <= 1e-14 * size)
    deficit = np.where(needs_boundary, np.clip(1.0 - psi, 0.0, None), 0.0)
    x_hat[..., -1] += np.where(x_hat[..., -1] < 0, -1.0, 1.0) * np.sqrt(deficit)
    norm = np.linalg.norm(x_hat, axis=-1)
    x_hat = x_hat / np.maximum(norm, 1.0)[..., None]
    x = np.einsum("...ij,...j->...i", vectors, x_hat)
    value = np.einsum("...i,...i->...", mu * x_hat, x_hat) + 2 * np.einsum(
        "...i,...i->...", q_hat, x_hat
    )
    return x, value + constant, top + s


def _split(form: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x̃ᵀ M x̃ with x̃ = [x; 1] as xᵀ Q x + 2 qᵀ x + c."""
    return form[..., :-1, :-1], form[..., :-1, -1], form[..., -1, -1]


def maximize_ratio_on_ball(
    numerator: np.ndarray,
    denominator: np.ndarray,
    parts_at: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    denominator_floor: np.ndarray | None = None,
    tolerance: float = 1e-12,
    max_iterations: int = 200,
    accept_tolerance: float = 1e-6,
    start: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """max over ‖x‖ ≤ 1 of n(x)/d(x) = x̃ᵀ N x̃ / x̃ᵀ D x̃ (x̃ = [x; 1]), Dinkelbach's iteration.

    The denominator must be positive on the ball (the caller removes the
    frequencies where it vanishes; the worst case is infinite there). The
    iteration starts from the best of x = 0 and ±(the normalised gradient of
    n/d at 0). With ``denominator_floor`` d_min ≤ min_{‖x‖≤1} d(x), each step
    also gives a certified upper bound: φ(ζ) = max (n − ζ d) is convex and
    φ(ζ) ≤ φ(ζ_j) − (ζ − ζ_j) d_min, so ζ* ≤ ζ_j + φ(ζ_j)/d_min, and the
    iteration stops when that bound is within ``tolerance`` of the attained
    ratio (without a floor: when ζ stops increasing by more than ``tolerance``).
    Rounding can stop the bracket from closing to ``tolerance`` (a step that no
    longer raises ζ nor lowers the bound): such a problem, or one still open
    after ``max_iterations``, is returned with its bracket when the bracket is
    within ``accept_tolerance`` (relative); only a wider one is a failure.
    A ``start`` (points of the ball, e.g. the maximisers at nearby frequencies)
    is one more candidate for the first iterate: the iteration then starts
    closer to ζ* and needs fewer steps; the answer is the same maximum to
    ``tolerance``, as from any start.

    Parameters
    ----------
    numerator, denominator : numpy.ndarray, shape (n, k+1, k+1)
        Real symmetric positive semidefinite N and D.
    parts_at : callable
        ``parts_at(x, index) -> (n(x), d(x))`` for the problems ``index``
        (integer array of length m) at points x of shape (m, k), evaluated
        directly (more accurate than through N and D).
    denominator_floor : numpy.ndarray, shape (n,), optional
        A positive lower bound of d on the ball.
    tolerance : float
        Relative accuracy at which the iteration stops.
    max_iterations : int
    accept_tolerance : float
        Relative width of the bracket [ζ, upper] accepted when the iteration
        stalls or runs out of iterations (the answer is then ζ to that accuracy).
    start : numpy.ndarray, shape (n, k), optional
        A candidate first iterate per problem (rows of norm > 1 are scaled onto the ball).

    Returns
    -------
    zeta : numpy.ndarray, shape (n,)
        The maximal ratio, attained at ``x`` (a lower bound, exact to rounding).
    x : numpy.ndarray, shape (n, k)
        A maximiser.
    upper : numpy.ndarray, shape (n,)
        The certified upper bound (``zeta`` itself without a floor).
    iterations : int

    Raises
    ------
    SolverError
        If some problem stalls, or is still open after ``max_iterations``, with a
        bracket wider than ``accept_tolerance``.
    """
    n, size, _ = numerator.shape
    q_num, l_num, c_num = _split(numerator)
    q_den, l_den, c_den = _split(denominator)
    everything = np.arange(n)
    # Start: x = 0 and ±∇(n/d)(0)/‖·‖, ∇(n/d)(0) ∝ d(0) ∇n(0) − n(0) ∇d(0).
    gradient = c_den[:, None] * l_num - c_num[:, None] * l_den
    norm = np.linalg.norm(gradient, axis=1, keepdims=True)
    direction = np.divide(gradient, norm, out=np.zeros_like(gradient), where=norm > 0)
    x = np.zeros((n, size - 1))
    top, bottom = parts_at(x, everything)
    zeta = top / bottom
    candidates = [direction, -direction]
    if start is not None:
        lengths = np.linalg.norm(start, axis=1, keepdims=True)
        candidates.append(start / np.maximum(lengths, 1.0))
    for candidate in candidates:
        top, bottom = parts_at(candidate, everything)
        better = top / bottom > zeta
        x[better], zeta[better] = candidate[better], (top / bottom)[better]
    upper = np.full(n, np.inf)
    active = everything  # problems still moving; converged ones are dropped
    for iteration in range(1, max_iterations + 1):
        z = zeta[active]
        candidate, model, _ = maximize_quadratic_on_ball(
            q_num[active] - z[:, None, None] * q_den[active],
            l_num[active] - z[:, None] * l_den[active],
            c_num[active] - z * c_den[active],
        )
        top, bottom = parts_at(candidate, active)
        new = top / bottom
        improved = new > z
        x[active[improved]] = candidate[improved]
        zeta[active[improved]] = new[improved]
        scale = np.maximum(zeta[active], np.finfo(float).tiny)
        if denominator_floor is None:
            converged = np.where(improved, new - z, 0.0) <= tolerance * scale
        else:
            phi = np.maximum(np.maximum(top - z * bottom, model), 0.0)  # φ(ζ_j) ≥ 0
            previous = upper[active]
            upper[active] = np.minimum(previous, z + phi / denominator_floor[active])
            gap = upper[active] - zeta[active]
            converged = gap <= tolerance * scale
            # A step that neither raises ζ nor lowers the bound is at rounding level:
            # accept a narrow bracket now, flag a wide one.
            stalled = ~improved & (upper[active] >= previous)
            if np.any(stalled & ~converged & (gap > accept_tolerance * scale)):
                _raise_open(active[stalled & ~converged], zeta, upper, "stalled", iteration)
            converged |= stalled
        active = active[~converged]
        if active.size == 0:
            break
    else:
        gap = upper[active] - zeta[active]
        wide = gap > accept_tolerance * np.maximum(zeta[active], np.finfo(float).tiny)
        if np.any(wide):
            _raise_open(active[wide], zeta, upper, "max_iterations", max_iterations)
    # (upper < ζ only by rounding, when ζ rose by an ulp after φ reached 0.)
    upper = zeta.copy() if denominator_floor is None else np.maximum(upper, zeta)
    return zeta, x, upper, iteration


def _raise_open(
    problems: np.ndarray, zeta: np.ndarray, upper: np.ndarray, status: str, iterations: int
) -> None:
    first = problems[0]
    raise SolverError(
        f"Dinkelbach iteration {'stalled' if status == 'stalled' else 'did not converge'} "
        f"after {iterations} iterations at {problems.size} problem(s) (first index {first}, "
        f"ζ = {zeta[first]:.12g}, upper bound {upper[first]:.12g}, relative gap "
        f"{(upper[first] - zeta[first]) / max(zeta[first], np.finfo(float).tiny):.3g})",
        solver="dinkelbach",
        status=status,
    )
