"""The cvxpy solve every LMI design of the toolbox shares: Clarabel, then Clarabel
with a small static regularisation (docs/conventions.rst, "Numerics")."""

from __future__ import annotations

import warnings
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import SolverError
from ..spectra import Spectrum

__all__ = ["ACCEPTED", "LIFT_TOLERANCE", "nonnegative_solution", "solve_with_clarabel"]

#: Statuses taken as solved; the a-posteriori checks decide whether a design holds.
ACCEPTED = ("optimal", "optimal_inaccurate")
#: Largest positivity residual, relative to the largest coefficient (or to 1, the
#: unit-power reference, for weaker spectra), taken for the solver's tolerance and
#: removed (Clarabel's feasibility tolerance is 1e-8).
LIFT_TOLERANCE = 1e-5


def nonnegative_solution(spectrum: Spectrum, solved: Any, solver: str) -> tuple[np.ndarray, float]:
    """The solved coefficients with their positivity residual removed, and its size.

    The positivity constraint holds only to the solver's tolerance: an optimal MA
    spectrum that touches zero may dip to −1e-9 of its peak, which
    :func:`~casadi_oed.information.information_matrix` refuses.
    :meth:`Spectrum.nonnegative` lifts it; raising Φ_r never lowers the
    information (6.6), so constraints that held still hold.

    Raises
    ------
    SolverError
        If the residual is larger than :data:`LIFT_TOLERANCE`: not a tolerance.
    """
    solved = np.asarray(solved, dtype=float)
    coefficients = spectrum.nonnegative(solved)
    lift = float(np.abs(coefficients - solved).max())
    # The problems are scaled so that the unit-power reference spectrum gives unit
    # information: the solver's tolerance is absolute for spectra below unit power.
    scale = max(float(np.abs(solved).max()), 1.0)
    if lift > LIFT_TOLERANCE * scale:
        raise SolverError(
            f"{solver} returned a spectrum that is negative by {lift:.3g} somewhere "
            f"(coefficients up to {scale:.3g}): more than a tolerance residual",
            solver=solver,
            status="negative_spectrum",
        )
    return coefficients, lift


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
