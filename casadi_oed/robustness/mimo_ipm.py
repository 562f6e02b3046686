"""A small dense primal-dual interior-point method for the multiplier LMIs of the MIMO bracket.

The LMIs of :mod:`~casadi_oed.robustness.mimo_solve` have a few dozen scalar
multipliers and one Hermitian block of order 12–20. A general conic solver
handles the block in its real form (twice the order) and puts the dense scaling
of the PSD cone into a sparse KKT system, so each iteration costs a
factorisation of order ~600. Here the LMI stays complex Hermitian and each
iteration forms the m × m Schur complement of the multipliers directly (the
HKM direction with Mehrotra's predictor-corrector), an O(m n³ + m² n²) step of
about a millisecond.

The problem solved is the standard dual form

    max bᵀy  s.t.  S = C − Σ_i y_i A_i ⪰ 0 (Hermitian),  s = c − Gᵀy ≥ 0,

with its primal min ⟨C, X⟩ + cᵀx s.t. Re⟨A_i, X⟩ + (G x)_i = b_i, X ⪰ 0, x ≥ 0
(the primal objective is the lower bound that the callers compare with their
certified level). Nothing here is trusted: the callers certify the returned
multipliers a posteriori and fall back to Clarabel when the run does not agree.
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import os
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

__all__ = ["DenseSDP", "DenseSolution", "dense_sdp", "one_blas_thread"]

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


def _psd_step(x: np.ndarray, dx: np.ndarray) -> float:
    """The largest α ≤ 1 with x + α dx ⪰ 0 (x ≻ 0)."""
    inverse = np.linalg.inv(np.linalg.cholesky(x))
    least = np.linalg.eigvalsh(_herm(inverse @ dx @ inverse.conj().T)).min()
    return 1.0 if least >= 0 else min(1.0, -1.0 / least)


def _lp_step(x: np.ndarray, dx: np.ndarray) -> float:
    negative = dx < 0
    return 1.0 if not np.any(negative) else min(1.0, float(np.min(-x[negative] / dx[negative])))


class _Iterate:
    """The primal-dual point (X, x, y, S, s) and its residuals."""

    def __init__(self, problem: DenseSDP) -> None:
        n, p = problem.c_mat.shape[0], problem.c_lp.size
        # a scaled identity start (infeasible): the residuals are driven to zero as μ is.
        scale = max(1.0, float(np.abs(problem.c_mat).max()), float(np.abs(problem.b).max()))
        self.x_m, self.s_m = scale * np.eye(n, dtype=complex), scale * np.eye(n, dtype=complex)
        self.x_l, self.s_l = np.full(p, scale), np.full(p, scale)
        self.y = np.zeros(problem.b.size)

    def residuals(self, problem: DenseSDP, flat: np.ndarray) -> tuple[np.ndarray, ...]:
        r_p = problem.b - (flat.conj() @ self.x_m.reshape(-1)).real - problem.g_lp @ self.x_l
        r_dm = problem.c_mat - np.tensordot(self.y, problem.a_mats, axes=(0, 0)) - self.s_m
        r_dl = problem.c_lp - problem.g_lp.T @ self.y - self.s_l
        return r_p, r_dm, r_dl


def _directions(problem, flat, point, residuals):
    """The Schur complement of the HKM direction, and the solve for a target."""
    r_p, r_dm, r_dl = residuals
    s_inv = _herm(np.linalg.inv(point.s_m))
    m = problem.b.size
    xas = np.matmul(np.matmul(point.x_m[None], problem.a_mats), s_inv[None])
    schur = (flat.conj() @ xas.reshape(m, -1).T).real
    ratio = point.x_l / point.s_l
    schur = 0.5 * (schur + schur.T) + (problem.g_lp * ratio) @ problem.g_lp.T
    factor = np.linalg.cholesky(schur + 1e-14 * np.trace(schur) / m * np.eye(m))

    def solve(target_m: np.ndarray, target_l: np.ndarray) -> tuple[np.ndarray, ...]:
        # dX = target_m − X dS S⁻¹ (symmetrised), dx = target_l − (x/s) ds
        inner = target_m - point.x_m @ r_dm @ s_inv
        rhs = r_p - (flat.conj() @ inner.reshape(-1)).real
        rhs = rhs - problem.g_lp @ (target_l - ratio * r_dl)
        dy = np.linalg.solve(factor.conj().T, np.linalg.solve(factor, rhs))
        ds_m = r_dm - np.tensordot(dy, problem.a_mats, axes=(0, 0))
        ds_l = r_dl - problem.g_lp.T @ dy
        dx_m = _herm(target_m - point.x_m @ ds_m @ s_inv)
        return dy, dx_m, target_l - ratio * ds_l, ds_m, ds_l

    return solve, s_inv


def _step(point, direction, fraction):
    _, dx_m, dx_l, ds_m, ds_l = direction
    primal = min(_psd_step(point.x_m, dx_m), _lp_step(point.x_l, dx_l))
    dual = min(_psd_step(point.s_m, ds_m), _lp_step(point.s_l, ds_l))
    return min(1.0, fraction * primal), min(1.0, fraction * dual)


def _iterate(problem, flat, point, residuals, mu):
    """One Mehrotra predictor-corrector step of the HKM direction, in place."""
    solve, s_inv = _directions(problem, flat, point, residuals)
    affine = solve(-point.x_m, -point.x_l)
    primal, dual = _step(point, affine, 1.0)
    gap = np.vdot(point.x_m, point.s_m).real + point.x_l @ point.s_l
    gap_affine = np.vdot(point.x_m + primal * affine[1], point.s_m + dual * affine[3]).real
    gap_affine += (point.x_l + primal * affine[2]) @ (point.s_l + dual * affine[4])
    sigma = (max(gap_affine, 0.0) / gap) ** 3
    target_m = sigma * mu * s_inv - point.x_m - affine[1] @ affine[3] @ s_inv
    target_l = sigma * mu / point.s_l - point.x_l - affine[2] * affine[4] / point.s_l
    direction = solve(target_m, target_l)
    primal, dual = _step(point, direction, _STEP)
    dy, dx_m, dx_l, ds_m, ds_l = direction
    point.x_m, point.x_l = _herm(point.x_m + primal * dx_m), point.x_l + primal * dx_l
    point.y = point.y + dual * dy
    point.s_m, point.s_l = _herm(point.s_m + dual * ds_m), point.s_l + dual * ds_l


def dense_sdp(problem: DenseSDP, *, tolerance: float = 1e-10, max_iter: int = 60) -> DenseSolution:
    """Solve the dense SDP by the HKM predictor-corrector method.

    Parameters
    ----------
    problem : DenseSDP
    tolerance : float
        Relative primal and dual infeasibility and duality gap at which to stop.
    max_iter : int

    Returns
    -------
    DenseSolution
        ``status`` is ``"solved"``, ``"almost"`` (stopped by a singular
        factorisation within √tolerance of it) or ``"max_iter"`` / ``"failed"``
        (the last iterate is returned; the caller certifies it or falls back).
    """
    flat = problem.a_mats.reshape(problem.b.size, -1)
    point = _Iterate(problem)
    nu = problem.c_mat.shape[0] + problem.c_lp.size
    b_norm, c_norm = 1.0 + np.linalg.norm(problem.b), 1.0 + np.linalg.norm(problem.c_mat)
    for iteration in range(max_iter):
        residuals = point.residuals(problem, flat)
        primal = np.vdot(problem.c_mat, point.x_m).real + problem.c_lp @ point.x_l
        dual = problem.b @ point.y
        infeasible = max(
            np.linalg.norm(residuals[0]) / b_norm,
            (np.linalg.norm(residuals[1]) + np.linalg.norm(residuals[2])) / c_norm,
        )
        gap = abs(primal - dual) / (1.0 + abs(dual))
        if infeasible < tolerance and gap < tolerance:
            return DenseSolution(point.y, float(primal), "solved", iteration)
        mu = (np.vdot(point.x_m, point.s_m).real + point.x_l @ point.s_l) / nu
        try:
            _iterate(problem, flat, point, residuals, mu)
        except np.linalg.LinAlgError:
            # near the optimum X or S can become numerically singular before the
            # tight tolerance is met: a point already accurate to √tolerance is kept.
            close = max(infeasible, gap) < np.sqrt(tolerance)
            return DenseSolution(point.y, float(primal), "almost" if close else "failed", iteration)
    primal = np.vdot(problem.c_mat, point.x_m).real + problem.c_lp @ point.x_l
    return DenseSolution(point.y, float(primal), "max_iter", max_iter)


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with one OpenBLAS thread (numpy's bundled library), then restore.

    The per-frequency LMIs make thousands of BLAS calls on matrices of order
    ~16; on a loaded machine OpenBLAS threads contend for the cores and each such
    call is several times slower than single-threaded. Without numpy's bundled
    OpenBLAS (another BLAS) the block runs unchanged.
    """
    folder = os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs")
    library = None
    for path in sorted(glob.glob(os.path.join(folder, "libscipy_openblas*.so"))):
        library = ctypes.CDLL(path)
    setter = getattr(library, "scipy_openblas_set_num_threads64_", None)
    getter = getattr(library, "scipy_openblas_get_num_threads64_", None)
    if setter is None or getter is None:
        yield
        return
    previous = getter()
    setter(1)
    try:
        yield
    finally:
        setter(previous)
