"""The cvxpy solve every LMI design of the toolbox shares: Clarabel, then Clarabel
with a small static regularisation (docs/conventions.rst, "Numerics")."""

from __future__ import annotations

import warnings

import cvxpy as cp

__all__ = ["ACCEPTED", "solve_with_clarabel"]

#: Statuses taken as solved; the a-posteriori checks decide whether a design holds.
ACCEPTED = ("optimal", "optimal_inaccurate")


def solve_with_clarabel(problem: cp.Problem) -> str:
    """Solve ``problem`` and return its status (accepted, infeasible, or the last failure).

    Near-degenerate optima sometimes stop Clarabel with a numerical error; the
    regularised retry solves them.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Solution may be inaccurate", UserWarning)
        for options in ({}, {"static_regularization_constant": 1e-7}):
            try:
                problem.solve(solver=cp.CLARABEL, **options)
            except cp.error.SolverError:
                continue
            if problem.status in ACCEPTED or problem.status.startswith("infeasible"):
                return str(problem.status)
    return str(problem.status)
