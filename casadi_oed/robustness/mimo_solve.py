"""The multiplier LMI (‡) of :mod:`~casadi_oed.robustness.mimo_lft`, solved per frequency.

Two implementations of the same LMI: :func:`cvxpy_bound`, one cvxpy Problem per
frequency built each time (the straightforward reference), and
:func:`clarabel_bound`, the conic data assembled with numpy and handed to
Clarabel directly (no modelling layer between the frequencies).
"""

from __future__ import annotations

import numpy as np

from ..errors import SolverError

__all__ = ["clarabel_bound", "cvxpy_bound", "lmi_terms", "solve_lmi"]


def cvxpy_bound(perf: np.ndarray, select_y: np.ndarray, phis: list[np.ndarray]) -> float:
    """γ² of (‡) with a cvxpy Problem built for this frequency (Clarabel)."""
    import cvxpy as cp

    t = cp.Variable()
    scales = cp.Variable(len(phis), nonneg=True)
    expr = perf.conj().T @ perf - t * (select_y.conj().T @ select_y)
    for row, phi in enumerate(phis):
        size = phi.shape[0]
        skew = cp.Variable((size, size))
        signs = -np.ones(size)
        signs[0] = 1.0
        expr = expr + scales[row] * (phi.conj().T @ np.diag(signs) @ phi)
        expr = expr + phi.conj().T @ (1j * (skew - skew.T)) @ phi
    problem = cp.Problem(cp.Minimize(t), [0.5 * (expr + expr.H) << 0])
    problem.solve(solver="CLARABEL")
    if problem.status not in ("optimal", "optimal_inaccurate"):
        raise SolverError(
            f"the multiplier LMI was not solved: cvxpy status {problem.status}",
            "cvxpy/Clarabel",
            str(problem.status),
        )
    return float(t.value)


def lmi_terms(phis: list[np.ndarray], scale: float = 1.0) -> tuple[np.ndarray, int]:
    """The Hermitian matrices multiplying the multiplier entries in (‡), stacked (v, n, n).

    First one per row s (x_s: Φ_sᴴ diag(1, −scale · I) Φ_s), then one per pair
    a < b of each row's S_s (i(φ_aᴴ φ_b − φ_bᴴ φ_a), φ the rows of Φ_s). Returns
    the stack and the number of x_s.
    """
    terms = []
    for phi in phis:
        signs = -scale * np.ones(phi.shape[0])
        signs[0] = 1.0
        terms.append(phi.conj().T @ (signs[:, None] * phi))
    for phi in phis:
        first, second = np.triu_indices(phi.shape[0], 1)
        half = 1j * phi[first].conj()[:, :, None] * phi[second][:, None, :]
        terms.extend(half + np.conj(np.swapaxes(half, -1, -2)))
    return np.array(terms), len(phis)


def _svec_index(size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows, columns and scales of Clarabel's PSD triangle (upper, column-major, √2 off)."""
    cols, rows = np.triu_indices(size)[::-1]
    order = np.lexsort((rows, cols))
    rows, cols = rows[order], cols[order]
    return rows, cols, np.where(rows == cols, 1.0, np.sqrt(2.0))


def _real_svec(matrices: np.ndarray, index: tuple[np.ndarray, ...]) -> np.ndarray:
    """svec of the real form [[Re, −Im], [Im, Re]] of Hermitian matrices (..., n, n)."""
    real, imag = matrices.real, matrices.imag
    top = np.concatenate([real, -imag], axis=-1)
    bottom = np.concatenate([imag, real], axis=-1)
    full = np.concatenate([top, bottom], axis=-2)
    rows, cols, scale = index
    return full[..., rows, cols] * scale


def solve_lmi(
    constant: np.ndarray,
    gain: np.ndarray,
    terms: np.ndarray,
    n_scales: int,
    *,
    normalise: bool = False,
) -> float:
    """min t s.t. constant − t·gain + Σ_c z_c terms_c ⪯ 0, z_1..z_n_scales ≥ 0, by Clarabel.

    The LMI enters in its real form (a Hermitian H ⪰ 0 if and only if
    [[Re H, −Im H], [Im H, Re H]] ⪰ 0); ``normalise`` adds Σ x_s = 1 (the
    homogeneous non-singularity test). Returns t, −inf when it is unbounded below.

    Raises
    ------
    SolverError
        If Clarabel stops without a solution.
    """
    import clarabel
    from scipy import sparse

    index = _svec_index(2 * constant.shape[0])
    n_var = 1 + terms.shape[0]
    a_lmi = np.concatenate([-_real_svec(gain, index)[:, None], _real_svec(terms, index).T], 1)
    a_pos = np.zeros((n_scales, n_var))
    a_pos[np.arange(n_scales), 1 + np.arange(n_scales)] = -1.0
    blocks = [a_lmi, a_pos]
    rhs = [-_real_svec(constant, index), np.zeros(n_scales)]
    cones = [clarabel.PSDTriangleConeT(2 * constant.shape[0]), clarabel.NonnegativeConeT(n_scales)]
    if normalise:
        total = np.zeros((1, n_var))
        total[0, 1 : 1 + n_scales] = 1.0
        blocks, rhs, cones = [total, *blocks], [np.ones(1), *rhs], [clarabel.ZeroConeT(1), *cones]
    cost = np.zeros(n_var)
    cost[0] = 1.0
    matrix = sparse.csc_matrix(np.vstack(blocks))
    hessian = sparse.csc_matrix((n_var, n_var))
    status = ""
    # a numerical failure at the tight tolerance is retried once with a looser one.
    for tolerance in (1e-10, 1e-8):
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = settings.tol_gap_rel = tolerance
        settings.max_threads = 1
        settings.chordal_decomposition_enable = False
        settings.direct_solve_method = "faer"
        solver = clarabel.DefaultSolver(hessian, cost, matrix, np.concatenate(rhs), cones, settings)
        solution = solver.solve()
        status = str(solution.status)
        if "DualInfeasible" in status:
            return -np.inf
        if "Solved" in status:
            return float(solution.x[0])
    raise SolverError(
        f"the multiplier LMI was not solved: Clarabel status {status}", "Clarabel", status
    )


def clarabel_bound(perf: np.ndarray, select_y: np.ndarray, phis: list[np.ndarray]) -> float:
    """γ² of (‡), the conic data assembled here and solved by Clarabel directly."""
    terms, n_scales = lmi_terms(phis)
    constant = perf.conj().T @ perf
    gain = select_y.conj().T @ select_y
    return solve_lmi(constant, gain, terms, n_scales)
