"""A small dense primal-dual interior-point method for the multiplier LMIs of the MIMO bracket.

The LMIs of :mod:`~casadi_oed.robustness.mimo_solve` have a few dozen scalar
multipliers and one Hermitian block of order 12–20. A general conic solver
handles the block in its real form (twice the order) and puts the dense scaling
of the PSD cone into a sparse KKT system, so each iteration costs a
factorisation of order ~600. Here the LMI stays complex Hermitian and each
iteration forms the m × m Schur complement of the multipliers directly (the
HKM direction with Mehrotra's predictor-corrector), an O(m n³ + m² n²) step of
about a millisecond. The LMIs of all frequencies of a grid (one shape) run as
one batch: every operation is one stacked numpy call, the members that have
converged leave the batch, and a member whose factorisation fails is stepped
on its own so that it cannot stop the others.

The problem solved is the standard dual form

    max bᵀy  s.t.  S = C − Σ_i y_i A_i ⪰ 0 (Hermitian),  s = c − Gᵀy ≥ 0,

with its primal min ⟨C, X⟩ + cᵀx s.t. Re⟨A_i, X⟩ + (G x)_i = b_i, X ⪰ 0, x ≥ 0
(the primal objective is the lower bound that the callers compare with their
certified level). Nothing here is trusted: the callers certify the returned
multipliers a posteriori and fall back to Clarabel when the run does not agree.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np

__all__ = ["DenseSDP", "DenseSolution", "dense_sdp", "dense_sdp_batch"]

_STEP = 0.98  # fraction of the way to the boundary of the cones


@dataclass(frozen=True)
class DenseSDP:
    """The data of max bᵀy s.t. C − Σ y_i A_i ⪰ 0, c − Gᵀy ≥ 0.

    Attributes
    ----------
    c_mat : numpy.ndarray, shape (n, n), Hermitian
    a_mats : numpy.ndarray, shape (m, n, n), Hermitian
    b : numpy.ndarray, shape (m,)
    c_lp : numpy.ndarray, shape (p,)
    g_lp : numpy.ndarray, shape (m, p)
    """

    c_mat: np.ndarray
    a_mats: np.ndarray
    b: np.ndarray
    c_lp: np.ndarray
    g_lp: np.ndarray


@dataclass(frozen=True)
class DenseSolution:
    """y, the primal objective (a bound on bᵀy at the optimum), the status and iterations."""

    y: np.ndarray
    primal_objective: float
    status: str
    iterations: int


def _herm(matrix: np.ndarray) -> np.ndarray:
    return 0.5 * (matrix + matrix.conj().swapaxes(-1, -2))


def _psd_step(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """The largest α ≤ 1 with x + α dx ⪰ 0 (x ≻ 0), per problem of the batch."""
    inverse = np.linalg.inv(np.linalg.cholesky(x))
    least = np.linalg.eigvalsh(_herm(inverse @ dx @ inverse.conj().swapaxes(-1, -2))).min(-1)
    return np.where(least >= 0, 1.0, np.minimum(1.0, -1.0 / np.minimum(least, -1e-300)))


def _lp_step(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    ratio = np.where(dx < 0, -x / np.where(dx < 0, dx, -1.0), np.inf)
    return np.minimum(1.0, ratio.min(axis=-1, initial=np.inf))


def _apply(y: np.ndarray, a_mats: np.ndarray) -> np.ndarray:
    """Σ_i y_i A_i per problem: (B, m) and (B, m, n, n) to (B, n, n)."""
    size, m, n = a_mats.shape[:3]
    return (y[:, None, :].astype(a_mats.dtype) @ a_mats.reshape(size, m, -1)).reshape(size, n, n)


def _vec(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    return (matrix @ vector[..., None])[..., 0]


class _Iterate:
    """The primal-dual points (X, x, y, S, s) of a batch of problems."""

    FIELDS = ("x_m", "s_m", "x_l", "s_l", "y")

    def __init__(self, problem: DenseSDP) -> None:
        n = problem.c_mat.shape[1]
        # a scaled identity start (infeasible): the residuals are driven to zero as μ is.
        scale = np.maximum(
            1.0, np.maximum(np.abs(problem.c_mat).max((1, 2)), np.abs(problem.b).max(1))
        )
        eye = np.eye(n, dtype=complex)
        self.x_m, self.s_m = scale[:, None, None] * eye, scale[:, None, None] * eye
        self.x_l = np.repeat(scale[:, None], problem.c_lp.shape[1], axis=1)
        self.s_l = self.x_l.copy()
        self.y = np.zeros(problem.b.shape)

    def take(self, index: np.ndarray) -> _Iterate:
        part = object.__new__(_Iterate)
        for name in self.FIELDS:
            setattr(part, name, getattr(self, name)[index])
        return part

    def put(self, index: np.ndarray, part: _Iterate) -> None:
        for name in self.FIELDS:
            getattr(self, name)[index] = getattr(part, name)

    def residuals(self, problem: DenseSDP, flat: np.ndarray) -> tuple[np.ndarray, ...]:
        size = self.x_m.shape[0]
        r_p = problem.b - _vec(flat, self.x_m.reshape(size, -1)).real
        r_p = r_p - _vec(problem.g_lp, self.x_l)
        r_dm = problem.c_mat - _apply(self.y, problem.a_mats) - self.s_m
        r_dl = problem.c_lp - _vec(problem.g_lp.swapaxes(1, 2), self.y) - self.s_l
        return r_p, r_dm, r_dl


def _directions(problem, flat, point, residuals):
    """The Schur complement of the HKM direction, and the solve for a target."""
    r_p, r_dm, r_dl = residuals
    s_inv = _herm(np.linalg.inv(point.s_m))
    size, m = problem.b.shape
    xas = point.x_m[:, None] @ problem.a_mats @ s_inv[:, None]
    schur = (flat @ xas.reshape(size, m, -1).swapaxes(1, 2)).real
    ratio = point.x_l / point.s_l
    schur = 0.5 * (schur + schur.swapaxes(1, 2))
    schur = schur + (problem.g_lp * ratio[:, None, :]) @ problem.g_lp.swapaxes(1, 2)
    trace = np.trace(schur, axis1=1, axis2=2)
    factor = np.linalg.cholesky(schur + (1e-14 * trace / m)[:, None, None] * np.eye(m))
    # the Cholesky factor checks that the Schur complement is positive definite (a
    # failure is the member's singularity); its inverse serves both right-hand sides.
    lower_inverse = np.linalg.inv(factor)

    def solve(target_m: np.ndarray, target_l: np.ndarray) -> tuple[np.ndarray, ...]:
        # dX = target_m − X dS S⁻¹ (symmetrised), dx = target_l − (x/s) ds
        inner = target_m - point.x_m @ r_dm @ s_inv
        rhs = r_p - _vec(flat, inner.reshape(size, -1)).real
        rhs = rhs - _vec(problem.g_lp, target_l - ratio * r_dl)
        dy = _vec(lower_inverse.swapaxes(1, 2), _vec(lower_inverse, rhs))
        ds_m = r_dm - _apply(dy, problem.a_mats)
        ds_l = r_dl - _vec(problem.g_lp.swapaxes(1, 2), dy)
        dx_m = _herm(target_m - point.x_m @ ds_m @ s_inv)
        return dy, dx_m, target_l - ratio * ds_l, ds_m, ds_l

    return solve, s_inv


def _step(point, direction, fraction):
    _, dx_m, dx_l, ds_m, ds_l = direction
    primal = np.minimum(_psd_step(point.x_m, dx_m), _lp_step(point.x_l, dx_l))
    dual = np.minimum(_psd_step(point.s_m, ds_m), _lp_step(point.s_l, ds_l))
    return np.minimum(1.0, fraction * primal), np.minimum(1.0, fraction * dual)


def _inner(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Re⟨first, second⟩ per problem (matrices (B, n, n) or vectors (B, p))."""
    axes = tuple(range(1, first.ndim))
    return np.sum(first.conj() * second, axis=axes).real


def _iterate(problem, flat, point, residuals, mu):
    """One Mehrotra predictor-corrector step of the HKM direction, in place."""
    solve, s_inv = _directions(problem, flat, point, residuals)
    affine = solve(-point.x_m, -point.x_l)
    primal, dual = _step(point, affine, 1.0)
    gap = _inner(point.x_m, point.s_m) + _inner(point.x_l, point.s_l)
    p3, d3 = primal[:, None, None], dual[:, None, None]
    gap_affine = _inner(point.x_m + p3 * affine[1], point.s_m + d3 * affine[3])
    gap_affine += _inner(
        point.x_l + primal[:, None] * affine[2], point.s_l + dual[:, None] * affine[4]
    )
    sigma_mu = (np.maximum(gap_affine, 0.0) / gap) ** 3 * mu
    target_m = sigma_mu[:, None, None] * s_inv - point.x_m - affine[1] @ affine[3] @ s_inv
    target_l = sigma_mu[:, None] / point.s_l - point.x_l - affine[2] * affine[4] / point.s_l
    direction = solve(target_m, target_l)
    primal, dual = _step(point, direction, _STEP)
    dy, dx_m, dx_l, ds_m, ds_l = direction
    point.x_m = _herm(point.x_m + primal[:, None, None] * dx_m)
    point.x_l = point.x_l + primal[:, None] * dx_l
    point.y = point.y + dual[:, None] * dy
    point.s_m = _herm(point.s_m + dual[:, None, None] * ds_m)
    point.s_l = point.s_l + dual[:, None] * ds_l


def _part(problem: DenseSDP, index: np.ndarray) -> DenseSDP:
    return DenseSDP(*(getattr(problem, name)[index] for name in DenseSDP.__dataclass_fields__))


def _measures(problem, point, residuals):
    """Primal and dual objectives, relative infeasibility and gap, per problem."""
    primal = _inner(problem.c_mat, point.x_m) + _inner(problem.c_lp, point.x_l)
    dual = np.sum(problem.b * point.y, axis=1)
    b_norm = 1.0 + np.linalg.norm(problem.b, axis=1)
    c_norm = 1.0 + np.linalg.norm(problem.c_mat, axis=(1, 2))
    infeasible = np.maximum(
        np.linalg.norm(residuals[0], axis=1) / b_norm,
        (np.linalg.norm(residuals[1], axis=(1, 2)) + np.linalg.norm(residuals[2], axis=1)) / c_norm,
    )
    return primal, dual, infeasible, np.abs(primal - dual) / (1.0 + np.abs(dual))


def _advance(problem, flat, point, tolerance, statuses):
    """One iteration on the problems without a status; returns the still active ones.

    ``flat`` is the conjugated (B, m, n²) stack of the A_i.
    """
    residuals = point.residuals(problem, flat)
    primal, _, infeasible, gap = _measures(problem, point, residuals)
    done = (infeasible < tolerance) & (gap < tolerance)
    statuses[done] = "solved"
    nu = problem.c_mat.shape[1] + problem.c_lp.shape[1]
    mu = (_inner(point.x_m, point.s_m) + _inner(point.x_l, point.s_l)) / nu
    live = np.flatnonzero(~done)
    if live.size == 0:
        return live, primal
    whole = live.size == done.size
    part = problem if whole else _part(problem, live)
    sub = point if whole else point.take(live)
    with contextlib.suppress(np.linalg.LinAlgError):
        _iterate(part, flat[live], sub, tuple(r[live] for r in residuals), mu[live])
        if not whole:
            point.put(live, sub)
        return live, primal
    # one problem of the batch turned numerically singular: step each on its own.
    for index in live:
        one = np.array([index])
        single = point.take(one)
        try:
            _iterate(
                _part(problem, one), flat[one], single, tuple(r[one] for r in residuals), mu[one]
            )
            point.put(one, single)
        except np.linalg.LinAlgError:
            # near the optimum X or S can become numerically singular before the
            # tight tolerance is met: a point already accurate to √tolerance is kept.
            close = max(infeasible[index], gap[index]) < np.sqrt(tolerance)
            statuses[index] = "almost" if close else "failed"
    return np.flatnonzero(statuses == ""), primal


def dense_sdp_batch(
    problem: DenseSDP, *, tolerance: float = 1e-10, max_iter: int = 60
) -> list[DenseSolution]:
    """Solve a batch of dense SDPs of one shape (leading axis B) by the HKM method.

    Parameters
    ----------
    problem : DenseSDP
        Every array with a leading batch axis.
    tolerance : float
        Relative primal and dual infeasibility and duality gap at which to stop.
    max_iter : int

    Returns
    -------
    list of DenseSolution
        ``status`` is ``"solved"``, ``"almost"`` (stopped by a singular
        factorisation within √tolerance of it) or ``"max_iter"`` / ``"failed"``
        (the last iterate is returned; the caller certifies it or falls back).
    """
    size = problem.b.shape[0]
    point = _Iterate(problem)
    statuses = np.full(size, "", dtype=object)
    iterations = np.zeros(size, dtype=int)
    objective = np.zeros(size)
    active = np.arange(size)
    flat = problem.a_mats.reshape(*problem.b.shape, -1).conj()
    part, part_flat, sub = problem, flat, point
    for iteration in range(max_iter):
        before = statuses.copy()
        part_statuses = statuses[active]
        live, primal = _advance(part, part_flat, sub, tolerance, part_statuses)
        statuses[active], objective[active] = part_statuses, primal
        iterations[(statuses != before)] = iteration
        if live.size < active.size:
            # the batch shrinks: keep the finished points, carry on with the rest.
            point.put(active, sub)
            active = active[live]
            part, part_flat, sub = _part(problem, active), flat[active], point.take(active)
        if active.size == 0:
            break
    point.put(active, sub)
    statuses[statuses == ""] = "max_iter"
    iterations[statuses == "max_iter"] = max_iter
    return [
        DenseSolution(point.y[i], float(objective[i]), str(statuses[i]), int(iterations[i]))
        for i in range(size)
    ]


def dense_sdp(problem: DenseSDP, *, tolerance: float = 1e-10, max_iter: int = 60) -> DenseSolution:
    """Solve one dense SDP (arrays without the batch axis): :func:`dense_sdp_batch` of one."""
    batch = DenseSDP(*(getattr(problem, name)[None] for name in DenseSDP.__dataclass_fields__))
    return dense_sdp_batch(batch, tolerance=tolerance, max_iter=max_iter)[0]
