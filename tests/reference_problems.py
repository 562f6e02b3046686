"""Reference problems with known answers, built once and reused by every test module
(the habit of cvxpy's ``solver_test_helpers``).

The numbers come from :mod:`casadi_oed.cases` (``docs/cases.rst``, computed
independently of this project); this module only turns them into the objects
the toolbox takes — structures, ellipsoids, constraints — so that each test
quotes the case by name and none re-types its numbers.
"""

from __future__ import annotations

import numpy as np

import casadi_oed as oed
from casadi_oed.cases import case_c2, case_c3, case_c4

__all__ = [
    "C2",
    "C2_STRUCTURE",
    "C2_THETA",
    "C3",
    "C4",
    "C4_STRUCTURE",
    "c2_ellipsoid",
    "c3_constraint",
]

#: Case C2: OE G0 = 0.36 z⁻¹/(1 − 0.7 z⁻¹), worst-case |T| over a PE ellipsoid.
C2 = case_c2()
C2_STRUCTURE = oed.OE(nb=1, nf=1, nk=C2.nk)
C2_THETA = np.array(C2.theta0, dtype=float)
#: Case C3: least costly open-loop input on the C2 plant (minimum powers per M).
C3 = case_c3()
#: Case C4: application (Taylor) constraint on an FIR(2), closed form.
C4 = case_c4()
C4_STRUCTURE = oed.FIR(nb=2, nk=1)


def c2_ellipsoid() -> oed.Ellipsoid:
    """U of case C2: centred at θ0, P⁻¹ = N·I_F, χ²₀.₉₅(2)."""
    return oed.Ellipsoid(C2_THETA, C2.inverse_covariance, C2.chi2_quantile, C2.alpha)


def c3_constraint(
    omega: np.ndarray | None = None, factor: float = 1.05
) -> oed.RobustPerformanceConstraint:
    """Case C3's requirement: worst-case |T(θ)| ≤ factor·|T(θ0)| on ``omega`` (C = 1).

    Default ``omega``: C3's 40 frequencies ``linspace(1e-3, π, 40)``.
    """
    omega = np.asarray(C3.omega) if omega is None else np.asarray(omega)
    g, _ = C2_STRUCTURE.freqresp(C2_THETA, omega)
    bound = factor * np.abs(g / (1 + g))
    # Case C3 is Bombois (2013)'s (7.5): the ellipsoid of radius √χ_α around θ_init.
    return oed.RobustPerformanceConstraint(
        oed.ComplementarySensitivity(), 1.0, bound, omega, radius_factor=oed.SEED_RADIUS_FACTOR
    )


def notched_constraint() -> oed.RobustPerformanceConstraint:
    """|T(θ)| ≤ γ on three frequencies, γ = |T(θ0)|·(1.05 − 0.03 e^{−((ω−0.8)/0.1)²}) (C = 1).

    The notch at ω = 0.8 lies between the grid points, so the design solved on
    the grid alone fails the dense check there and refinement is needed. (A
    smooth requirement such as 1.05|T0| would not do: γ is exact between grid
    points, so it holds in between and the check finds nothing to add.)
    """

    def notched(omega: np.ndarray) -> np.ndarray:
        g, _ = C2_STRUCTURE.freqresp(C2_THETA, omega)
        return np.abs(g / (1 + g)) * (1.05 - 0.03 * np.exp(-(((omega - 0.8) / 0.1) ** 2)))

    coarse = np.array([0.05, 1.5, 3.0])
    return oed.RobustPerformanceConstraint(oed.ComplementarySensitivity(), 1.0, notched, coarse)
