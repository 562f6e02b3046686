"""Iterative model/controller improvement over n intervals (Bombois (2013) chapter 9).

- :mod:`~casadi_oed.iterative.rules` — the fixed design rule C(·) (the PID rule
  of :mod:`casadi_oed.control_design`, unrounded) and its gain Jacobian;
- :mod:`~casadi_oed.iterative.cost` — the modelling-error cost V(θ, θ̂) (9.7) and
  its CasADi Hessian V'' for (9.8)–(9.9);
- :mod:`~casadi_oed.iterative.problem` — the n-interval design (9.12) with slack
  variables and T_max, and the "identify once, then control" baseline;
- :mod:`~casadi_oed.iterative.planner` — the plan in force at each interval (with
  or without the receding-horizon redesign), its excitation, C(M_i)'s gains;
- :mod:`~casadi_oed.iterative.loop` — how one interval is simulated, measured and
  re-identified: the pluggable loop (the linear controller's here, the MPC's in
  :mod:`mpc.iterative`);
- :mod:`~casadi_oed.iterative.scheme` — the scheme run on a true system, with or
  without the receding-horizon redesign, over any such loop.
"""

from .cost import ModellingErrorCost, modelling_error
from .loop import Interval, IntervalLoop, IntervalOutcome, LinearLoop, measured_costs
from .planner import IntervalPlanner, realize_excitation
from .problem import IterativePlan, IterativeSettings, iterative_design, smallest_gamma
from .rules import ControllerRule, PIDRule, PolePlacementPI
from .scheme import (
    IntervalRecord,
    IterativeRun,
    excitation_cost,
    run_inputs,
    run_iterative,
    validate_interval,
)

__all__ = [
    "ControllerRule",
    "Interval",
    "IntervalLoop",
    "IntervalOutcome",
    "IntervalPlanner",
    "IntervalRecord",
    "IterativePlan",
    "IterativeRun",
    "IterativeSettings",
    "LinearLoop",
    "ModellingErrorCost",
    "PIDRule",
    "PolePlacementPI",
    "excitation_cost",
    "iterative_design",
    "measured_costs",
    "modelling_error",
    "realize_excitation",
    "run_inputs",
    "run_iterative",
    "smallest_gamma",
    "validate_interval",
]
