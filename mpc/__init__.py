"""mpc: receding-horizon control through IPOPT, the information constraint, stealth
excitation and closed-loop simulation (seed 7.4).

Conventions (DESIGN.md §3): discrete time, polynomials in z⁻¹ ascending, θ in the
order a, b, c, d, f of :mod:`casadi_oed`. This package imports from
:mod:`casadi_oed`, never the reverse.
"""

from casadi_oed.nonlinear import LinearModel, NonlinearModel, PolynomialModel, PredictionModel

from .application import ApplicationCost
from .controller import MPC
from .information import InformationConstraint, InformationTracker
from .reference import C5Problem, c5_problem
from .settings import (
    InformationSettings,
    MPCSettings,
    MPCSolution,
    Pacing,
    PSDFormulation,
    SolverSettings,
)
from .simulation import (
    ClosedLoopLog,
    leakage,
    plot_closed_loop,
    plot_information,
    plot_solver,
    simulate_closed_loop,
)
from .stealth import DiscreteFilter, LinearController, Stealth

__all__ = [
    "MPC",
    "ApplicationCost",
    "C5Problem",
    "ClosedLoopLog",
    "DiscreteFilter",
    "InformationConstraint",
    "InformationSettings",
    "InformationTracker",
    "LinearController",
    "LinearModel",
    "MPCSettings",
    "MPCSolution",
    "NonlinearModel",
    "PSDFormulation",
    "Pacing",
    "PolynomialModel",
    "PredictionModel",
    "SolverSettings",
    "Stealth",
    "c5_problem",
    "leakage",
    "plot_closed_loop",
    "plot_information",
    "plot_solver",
    "simulate_closed_loop",
]
