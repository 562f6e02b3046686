"""Least costly experiment design (Bombois (2013), chapter 7).

- :mod:`~casadi_oed.design.problem` — :func:`least_costly_design`: the spectrum Φ_r
  as decision variable, the cost J_r (7.3), the constraints affine in Φ_r (7.6),
  solved with cvxpy/Clarabel, checked a posteriori on a denser grid and refined;
- :mod:`~casadi_oed.design.constraints` — the constraint and cost objects passed in
  (:class:`DesignConstraint` is the base class to extend);
- :mod:`~casadi_oed.design.mimo` — :func:`mimo_least_costly_design`: the matrix MA
  spectrum of a multivariable loop validating a controller over U by the
  multiplier LMI of J.09, bilinear and solved by alternation;
- :mod:`~casadi_oed.design.duration` — the trade-off with the length N: cost
  versus N, costless identification, the N a given spectrum needs.
"""

from .constraints import (
    SEED_RADIUS_FACTOR,
    ApplicationConstraint,
    ConstraintCheck,
    DesignConstraint,
    ExcitationCost,
    PowerBound,
    RobustPerformanceConstraint,
    WeightedVarianceConstraint,
)
from .duration import DurationStudy, cost_versus_duration, costless_duration, duration_to_match
from .mimo import MIMODesign, MIMODesignSettings, MIMORequirement, mimo_least_costly_design
from .problem import Design, LeastCostlyProblem, least_costly_design

__all__ = [
    "SEED_RADIUS_FACTOR",
    "ApplicationConstraint",
    "ConstraintCheck",
    "Design",
    "DesignConstraint",
    "DurationStudy",
    "ExcitationCost",
    "LeastCostlyProblem",
    "MIMODesign",
    "MIMODesignSettings",
    "MIMORequirement",
    "PowerBound",
    "RobustPerformanceConstraint",
    "WeightedVarianceConstraint",
    "cost_versus_duration",
    "costless_duration",
    "duration_to_match",
    "least_costly_design",
    "mimo_least_costly_design",
]
