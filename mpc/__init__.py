"""mpc: receding-horizon control through IPOPT, the information constraint, stealth
excitation and closed-loop simulation (Bombois (2013) §7.4).

Conventions: discrete time, polynomials in z⁻¹ ascending, θ in the order
a, b, c, d, f of :mod:`casadi_oed`. This package imports from :mod:`casadi_oed`,
never the reverse. Its parts:

* model — the prediction models, the CasADi model family of
  :mod:`casadi_oed.nonlinear`, re-exported here;
* controller — :class:`MPC` (:mod:`mpc.controller`), its information constraint
  (:mod:`mpc.information`), the stealth wrapper (:mod:`mpc.stealth`) and the
  linear controllers (:mod:`mpc.linear`);
* estimation — the estimators of the process loop, :class:`ExtendedKalmanFilter`
  and :class:`MovingHorizonEstimator` on an :class:`EstimationModel`
  (:mod:`mpc.estimation`, :mod:`mpc.mhe`, :mod:`mpc.sampled_model`), driven by
  :func:`run_with_estimator` (:mod:`mpc.estimation_run`), and the parameter
  scenarios of the identified ellipsoid (:mod:`mpc.scenarios`);
* simulator — :class:`Simulator` (:mod:`mpc.simulator`: plant, noise, Ts,
  ``step(u) -> y``), driven by :func:`simulate_closed_loop`
  (:mod:`mpc.simulation`) with the observers of :mod:`mpc.observers`;
* data — :class:`ClosedLoopLog` and its save/load (:mod:`mpc.log`);
* graphics — :mod:`mpc.graphics`.

The case C5 problem lives in :mod:`mpc.reference` and the demo step in
:mod:`mpc.demo`; the iterative scheme of Bombois (2013) chapter 9 with the MPC in
the loop in :mod:`mpc.iterative`.
"""

from casadi_oed.nonlinear import LinearModel, NonlinearModel, PolynomialModel, PredictionModel

from .application import ApplicationCost
from .controller import MPC
from .estimation import (
    EstimatorPrior,
    EstimatorRecord,
    ExtendedKalmanFilter,
    FullStateFeedback,
    NoiseCovariances,
    StateEstimator,
)
from .estimation_run import (
    EstimationRun,
    LoopEstimator,
    plot_estimation,
    predict_open_loop,
    run_with_estimator,
)
from .graphics import plot_closed_loop, plot_information, plot_solver
from .information import InformationConstraint, InformationTracker
from .iterative import MPCLoop, MPCRule, run_iterative_mpc
from .linear import DiscreteFilter, LinearController, excitation_in_slack, input_bounds_of
from .log import ClosedLoopLog
from .mhe import MHESettings, MovingHorizonEstimator
from .observers import InformationRecorder, Observer, Reidentification, Reidentifier
from .process_settings import FailurePolicy
from .sampled_model import Discretisation, EstimationModel, estimation_model
from .scenarios import ParameterScenarios, ScenarioMethod, scenarios_from_ellipsoid
from .settings import (
    InformationSettings,
    MPCSettings,
    MPCSolution,
    Pacing,
    PSDFormulation,
    SolverMethod,
    SolverSettings,
)
from .simulation import (
    ClosedLoopError,
    ClosedLoopSettings,
    DivergenceError,
    leakage,
    simulate_closed_loop,
)
from .simulator import Simulator
from .stealth import SlackFit, Stealth, fit_excitation_to_slack

__all__ = [
    "MPC",
    "ApplicationCost",
    "ClosedLoopError",
    "ClosedLoopLog",
    "ClosedLoopSettings",
    "DiscreteFilter",
    "Discretisation",
    "DivergenceError",
    "EstimationModel",
    "EstimationRun",
    "EstimatorPrior",
    "EstimatorRecord",
    "ExtendedKalmanFilter",
    "FailurePolicy",
    "FullStateFeedback",
    "InformationConstraint",
    "InformationRecorder",
    "InformationSettings",
    "InformationTracker",
    "LinearController",
    "LinearModel",
    "LoopEstimator",
    "MHESettings",
    "MPCLoop",
    "MPCRule",
    "MPCSettings",
    "MPCSolution",
    "MovingHorizonEstimator",
    "NoiseCovariances",
    "NonlinearModel",
    "Observer",
    "PSDFormulation",
    "Pacing",
    "ParameterScenarios",
    "PolynomialModel",
    "PredictionModel",
    "Reidentification",
    "Reidentifier",
    "ScenarioMethod",
    "Simulator",
    "SlackFit",
    "SolverMethod",
    "SolverSettings",
    "StateEstimator",
    "Stealth",
    "estimation_model",
    "excitation_in_slack",
    "fit_excitation_to_slack",
    "input_bounds_of",
    "leakage",
    "plot_closed_loop",
    "plot_estimation",
    "plot_information",
    "plot_solver",
    "predict_open_loop",
    "run_iterative_mpc",
    "run_with_estimator",
    "scenarios_from_ellipsoid",
    "simulate_closed_loop",
]
