"""The multiplier LMI (‡) of :mod:`~casadi_oed.robustness.mimo_lft`, solved per frequency.

Implementations of the same LMI: :func:`cvxpy_bound`, one cvxpy Problem per
frequency built each time (the straightforward reference), and
:func:`clarabel_bound`, the data assembled with numpy and solved by the small
dense interior-point method of :mod:`~casadi_oed.robustness.mimo_ipm` on the
complex Hermitian form, or (its fallback, or with ``dense=False``) handed in
real form to Clarabel directly (no modelling layer between the frequencies).

Whatever the solver reports, the returned bound is **certified a posteriori**:
the solver's multipliers are kept and the least t with
constant − t·gain + Σ_c z_c terms_c ⪯ 0 *for those multipliers* is computed by an
eigenvalue problem (:func:`certified_level`). Any multipliers satisfying the
multiplier constraints (x_s ≥ 0) give a valid bound, so an inaccurate solve can
only loosen the bound, never make it fall below the worst case.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from ..errors import SolverError
from .mimo_ipm import DenseSDP, dense_sdp, dense_sdp_batch

_CHUNK = 64  # LMIs per batch of the dense interior-point method

__all__ = [
    "certified_level",
    "clarabel_bound",
    "cvxpy_bound",
    "lmi_data",
    "lmi_terms",
    "solve_lmi",
    "solve_lmi_batch",
    "solve_lmi_multipliers",
]


def certified_level(constant: np.ndarray, gain: np.ndarray, combination: np.ndarray) -> float:
    """The least t with constant + combination − t·gain ⪯ 0 (gain ⪰ 0), +inf if none.

    With gain = V diag(g, 0) Vᴴ split into its range (g > 0) and null space, the
    matrix M = constant + combination is [[M_rr, M_rn], [M_nr, M_nn]] in those
    coordinates; a finite t exists iff M_nn ≺ 0, and then
    t = λ_max(g^{-1/2}(M_rr − M_rn M_nn⁻¹ M_nr)g^{-1/2}) (a Schur complement).
    """
    matrix = constant + combination
    matrix = 0.5 * (matrix + matrix.conj().T)
    values, vectors = np.linalg.eigh(0.5 * (gain + gain.conj().T))
    in_range = values > 1e-12 * max(values.max(), 1e-300)
    rng_v, null_v = vectors[:, in_range], vectors[:, ~in_range]
    m_rr = rng_v.conj().T @ matrix @ rng_v
    if null_v.shape[1]:
        m_nn = null_v.conj().T @ matrix @ null_v
        if np.linalg.eigvalsh(m_nn).max() >= 0.0:
            return float(np.inf)
        m_rn = rng_v.conj().T @ matrix @ null_v
        m_rr = m_rr - m_rn @ np.linalg.solve(m_nn, m_rn.conj().T)
    scale = 1.0 / np.sqrt(values[in_range])
    reduced = scale[:, None] * m_rr * scale[None, :]
    return float(np.linalg.eigvalsh(0.5 * (reduced + reduced.conj().T)).max())


def cvxpy_bound(perf: np.ndarray, select_y: np.ndarray, phis: list[np.ndarray]) -> float:
    """γ² of (‡) with a cvxpy Problem built for this frequency (Clarabel), certified."""
    import cvxpy as cp

    t = cp.Variable()
    scales = cp.Variable(len(phis), nonneg=True)
    skews = [cp.Variable((phi.shape[0], phi.shape[0])) for phi in phis]
    constant = perf.conj().T @ perf
    gain = select_y.conj().T @ select_y
    expr = constant - t * gain
    for row, (phi, skew) in enumerate(zip(phis, skews, strict=True)):
        signs = -np.ones(phi.shape[0])
        signs[0] = 1.0
        expr = expr + scales[row] * (phi.conj().T @ np.diag(signs) @ phi)
        expr = expr + phi.conj().T @ (1j * (skew - skew.T)) @ phi
    problem = cp.Problem(cp.Minimize(t), [0.5 * (expr + expr.H) << 0])
    try:
        problem.solve(solver="CLARABEL")
    except cp.error.SolverError as error:
        raise SolverError(
            f"the multiplier LMI was not solved: cvxpy/Clarabel failed ({error})",
            "cvxpy/Clarabel",
            "failed",
        ) from error
    if problem.status not in ("optimal", "optimal_inaccurate"):
        raise SolverError(
            f"the multiplier LMI was not solved: cvxpy status {problem.status}",
            "cvxpy/Clarabel",
            str(problem.status),
        )
    combination = np.zeros_like(constant)
    for row, (phi, skew) in enumerate(zip(phis, skews, strict=True)):
        signs = -np.ones(phi.shape[0])
        signs[0] = 1.0
        weight = max(float(scales.value[row]), 0.0)
        combination = combination + weight * (phi.conj().T @ (signs[:, None] * phi))
        combination = combination + phi.conj().T @ (1j * (skew.value - skew.value.T)) @ phi
    level = certified_level(constant, gain, combination)
    if not np.isfinite(level):
        raise SolverError(
            "the multiplier LMI's cvxpy solution does not certify any bound (its multipliers "
            "are infeasible on the null space of the gain)",
            "cvxpy/Clarabel",
            str(problem.status),
        )
    return level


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


def _clarabel_solve(problem: tuple, tolerance: float, equilibrate: bool) -> tuple[str, Any]:
    """One Clarabel run on the assembled conic data: (status, solution)."""
    import clarabel

    hessian, cost, matrix, rhs, cones = problem
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = tolerance
    settings.max_threads = 1
    settings.chordal_decomposition_enable = False
    settings.direct_solve_method = "faer"
    settings.equilibrate_enable = equilibrate
    solution = clarabel.DefaultSolver(hessian, cost, matrix, rhs, cones, settings).solve()
    return str(solution.status), solution


def _conic_data(constant, gain, terms, n_scales, normalise):
    """Clarabel's (P, q, A, b, cones) of min t s.t. the LMI in real form, x_s ≥ 0."""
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
    return sparse.csc_matrix((n_var, n_var)), cost, matrix, np.concatenate(rhs), cones


def _dense_problem(constant, gain, terms, n_scales, normalise):
    """(‡) as :class:`DenseSDP` in y = (t, z), and the map back: y = offset + basis @ w.

    S = −constant + t·gain − Σ z_c terms_c ⪰ 0, z_s ≥ 0 (s < n_scales), max −t;
    ``normalise`` eliminates z_0 = 1 − Σ_{s≥1} z_s.
    """
    m = 1 + terms.shape[0]
    a_mats = np.concatenate([-gain[None], terms], axis=0).astype(complex)
    b = np.zeros(m)
    b[0] = -1.0
    g_lp = np.zeros((m, n_scales))
    g_lp[1 + np.arange(n_scales), np.arange(n_scales)] = -1.0
    offset, basis = np.zeros(m), np.eye(m)
    if normalise:
        offset[1] = 1.0
        basis = np.delete(basis, 1, axis=1)
        basis[1, 1:n_scales] = -1.0
    c_mat = (-constant - np.tensordot(offset, a_mats, axes=(0, 0))).astype(complex)
    problem = DenseSDP(
        c_mat,
        np.tensordot(basis.T, a_mats, axes=(1, 0)),
        basis.T @ b,
        -g_lp.T @ offset,
        basis.T @ g_lp,
    )
    return problem, offset, basis


def _certified_run(constant, gain, terms, n_scales, x):
    """The certified level of a run's variables x = (t, z) and its z, +inf if x is unusable."""
    if x.size != 1 + terms.shape[0] or not np.all(np.isfinite(x)):
        return np.inf, None
    weights = x[1:].copy()
    weights[:n_scales] = np.maximum(weights[:n_scales], 0.0)
    return certified_level(constant, gain, np.einsum("c,cij->ij", weights, terms)), weights


def _runs(constant, gain, terms, n_scales, normalise, tolerance, dense):
    """Each run's (status, converged, x, dual objective): the dense IPM, then Clarabel."""
    if dense:
        problem, offset, basis = _dense_problem(constant, gain, terms, n_scales, normalise)
        solution = dense_sdp(problem, tolerance=1e-2 * tolerance)
        x = offset + basis @ solution.y
        # the primal objective bounds max −t; the offset's share of bᵀy is −offset[0] = 0.
        converged = solution.status in ("solved", "almost")
        yield f"dense {solution.status}", converged, x, -solution.primal_objective
    data = _conic_data(constant, gain, terms, n_scales, normalise)
    for equilibrate in (False, True):
        status, solution = _clarabel_solve(data, tolerance, equilibrate)
        converged = status in ("Solved", "AlmostSolved")
        yield status, converged, np.asarray(solution.x), solution.obj_val_dual


def solve_lmi(
    constant: np.ndarray,
    gain: np.ndarray,
    terms: np.ndarray,
    n_scales: int,
    *,
    normalise: bool = False,
    dense: bool = True,
) -> float:
    """min t of the LMI, certified: :func:`solve_lmi_multipliers` without the multipliers."""
    return solve_lmi_multipliers(constant, gain, terms, n_scales, normalise=normalise, dense=dense)[
        0
    ]


def solve_lmi_multipliers(
    constant: np.ndarray,
    gain: np.ndarray,
    terms: np.ndarray,
    n_scales: int,
    *,
    normalise: bool = False,
    tolerance: float = 1e-8,
    agreement: float = 1e-6,
    dense: bool = True,
) -> tuple[float, np.ndarray]:
    """min t s.t. constant − t·gain + Σ_c z_c terms_c ⪯ 0, z_1..z_n_scales ≥ 0.

    ``normalise`` adds Σ x_s = 1 (the homogeneous non-singularity test). The
    returned t is the certified level of the solver's multipliers
    (:func:`certified_level`), so it is a valid bound whatever the solver's
    accuracy. A run is accepted when its certified level, its primal t and its
    dual objective agree to ``agreement`` relative to max(1, |t|) (so γ = √t is
    tight to about half that). With ``dense`` the small dense interior-point
    method of :mod:`~casadi_oed.robustness.mimo_ipm` (complex Hermitian form,
    a Schur complement of the multipliers per iteration) runs first; then
    Clarabel on the real form ([[Re H, −Im H], [Im H, Re H]] ⪰ 0 iff H ⪰ 0),
    ``tolerance`` its gap tolerance, without equilibration (fewer iterations on
    these small dense LMIs), then with it. If no run is accepted the least
    certified level is returned with a RuntimeWarning (valid, possibly loose).

    Returns
    -------
    level : float
        The certified t.
    weights : numpy.ndarray, shape (V,)
        The multipliers z certifying it (z_s clipped at 0).

    Raises
    ------
    SolverError
        If no run gives multipliers that certify a finite level.
    """
    best, best_weights, statuses = np.inf, None, []
    runs = _runs(constant, gain, terms, n_scales, normalise, tolerance, dense)
    for status, converged, x, dual_objective in runs:
        statuses.append(status)
        level, weights = _certified_run(constant, gain, terms, n_scales, x)
        if not np.isfinite(level):
            continue
        if level < best:
            best, best_weights = level, weights
        spread = max(abs(level - x[0]), abs(level - dual_objective))
        if converged and spread <= agreement * max(1.0, abs(x[0])):
            return level, weights
    if np.isfinite(best):
        warnings.warn(
            "the multiplier LMI's solves did not converge to agreement (statuses "
            f"{', '.join(statuses)}): the bound returned is certified but may be loose",
            RuntimeWarning,
            stacklevel=3,
        )
        return float(best), best_weights
    raise SolverError(
        f"the multiplier LMI was not solved: statuses {', '.join(statuses)}",
        "Clarabel",
        statuses[-1],
    )


def solve_lmi_batch(
    constants: np.ndarray,
    gains: np.ndarray,
    terms: np.ndarray,
    n_scales: int,
    *,
    normalise: bool = False,
    agreement: float = 1e-6,
) -> list[tuple[float, np.ndarray | None]]:
    """:func:`solve_lmi_multipliers` (dense) for a batch of LMIs of one shape at once.

    The dense interior-point method runs on the whole batch (one numpy call per
    operation for all of them); each member is certified and accepted exactly
    as by :func:`solve_lmi_multipliers`, and a member not accepted is solved
    again by Clarabel (``dense=False``), the lesser certified level kept. A
    member that no run certifies gives (inf, None) instead of raising.

    Parameters
    ----------
    constants, gains : numpy.ndarray, shape (B, n, n)
    terms : numpy.ndarray, shape (B, V, n, n)
    n_scales : int
    normalise : bool
    agreement : float

    Returns
    -------
    list of (float, numpy.ndarray or None)
        The certified level and its multipliers per member.
    """
    built = [
        _dense_problem(constant, gain, term, n_scales, normalise)
        for constant, gain, term in zip(constants, gains, terms, strict=True)
    ]
    solutions = []
    # chunks bound the memory of the stacked (B, m, n, n) arrays on long grids.
    for first in range(0, len(built), _CHUNK):
        chunk = built[first : first + _CHUNK]
        batch = DenseSDP(
            *(
                np.stack([getattr(b[0], name) for b in chunk])
                for name in DenseSDP.__dataclass_fields__
            )
        )
        solutions.extend(dense_sdp_batch(batch, tolerance=1e-10))
    results = []
    for member, ((_, offset, basis), solution) in enumerate(zip(built, solutions, strict=True)):
        x = offset + basis @ solution.y
        constant, gain, term = constants[member], gains[member], terms[member]
        level, weights = _certified_run(constant, gain, term, n_scales, x)
        spread = max(abs(level - x[0]), abs(level + solution.primal_objective))
        if solution.status in ("solved", "almost") and spread <= agreement * max(1.0, abs(x[0])):
            results.append((level, weights))
            continue
        try:
            other = solve_lmi_multipliers(
                constant, gain, term, n_scales, normalise=normalise, dense=False
            )
        except SolverError:
            other = (np.inf, None)
        results.append(other if other[0] <= level else (level, weights))
    return results


def lmi_data(
    perf: np.ndarray, select_y: np.ndarray, phis: list[np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """constant 𝒫ᴴ𝒫, gain J_yᴴJ_y, the terms and the number of x_s of (‡)."""
    terms, n_scales = lmi_terms(phis)
    return perf.conj().T @ perf, select_y.conj().T @ select_y, terms, n_scales


def clarabel_bound(
    perf: np.ndarray, select_y: np.ndarray, phis: list[np.ndarray], *, dense: bool = True
) -> float:
    """γ² of (‡), the data assembled here, solved by the dense IPM or Clarabel, certified.

    ``dense`` False: Clarabel only (the direct conic path without the dense IPM).
    """
    constant, gain, terms, n_scales = lmi_data(perf, select_y, phis)
    return solve_lmi(constant, gain, terms, n_scales, dense=dense)
