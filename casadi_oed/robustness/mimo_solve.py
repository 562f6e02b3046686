"""The multiplier LMI (‡) of :mod:`~casadi_oed.robustness.mimo_lft`, solved per frequency.

Two implementations of the same LMI: :func:`cvxpy_bound`, one cvxpy Problem per
frequency (the reference, built each time), and :func:`clarabel_bound`, the
conic data assembled in numpy and handed to Clarabel directly (the fast path:
no modelling layer, the basis of the multipliers built once per frequency with
vectorised outer products).
"""

from __future__ import annotations

import numpy as np

from ..errors import SolverError

__all__ = ["clarabel_bound", "cvxpy_bound"]


def cvxpy_bound(perf: np.ndarray, select_y: np.ndarray, xi: np.ndarray) -> float:
    """γ² of (‡) with a cvxpy Problem built for this frequency (Clarabel)."""
    import cvxpy as cp

    k_plus, q, _ = xi.shape
    t = cp.Variable()
    x = cp.Variable((q, q), hermitian=True)
    expr = perf.conj().T @ perf - t * (select_y.conj().T @ select_y)
    expr = expr + xi[0].conj().T @ x @ xi[0]
    for a in range(1, k_plus):
        expr = expr - xi[a].conj().T @ x @ xi[a]
    constraints = [x >> 0]
    for a in range(k_plus):
        for b in range(a + 1, k_plus):
            g = cp.Variable((q, q), complex=True)
            term = xi[a].conj().T @ g @ xi[b]
            expr = expr + term + term.H
            constraints.append(g + g.H == 0)
    constraints.append(0.5 * (expr + expr.H) << 0)
    problem = cp.Problem(cp.Minimize(t), constraints)
    problem.solve(solver="CLARABEL")
    if problem.status not in ("optimal", "optimal_inaccurate"):
        raise SolverError(f"the multiplier LMI was not solved: cvxpy status {problem.status}")
    return float(t.value)
