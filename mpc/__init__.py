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

Process MPC (state-space, several inputs and outputs, continuous or discrete time)
has the same four parts:

* model — :class:`ProcessModel` (:mod:`mpc.process_model`: ODE/DAE or discrete-time
  map, named channels with units, from CasADi expressions, matrices or an
  :class:`~casadi_oed.nonlinear.ODEModel`);
* controller — :class:`ProcessMPC` (:mod:`mpc.process_controller`) with its settings
  (:mod:`mpc.process_settings`), the transcriptions :class:`Collocation` and
  :class:`MultipleShooting` (:mod:`mpc.transcription`) and the NLP built once
  (:mod:`mpc.process_nlp`); with a :class:`ScenarioSet` (:mod:`mpc.multistage`) it
  is the robust multi-stage MPC, and :func:`compare_over_plants`
  (:mod:`mpc.multistage_study`) judges a bound over plants drawn from U;
* simulator — :class:`ProcessSimulator` and :func:`run_process_loop`
  (:mod:`mpc.process_simulation`);
* data — :class:`ProcessLog` (:mod:`mpc.process_log`); graphics —
  :func:`plot_process_loop` (:mod:`mpc.process_graphics`).

do-mpc's CSTR and batch bioreactor examples are written out in :mod:`mpc.process_cases`.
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
from .multistage import ScenarioSet
from .multistage_study import BoundStudy, compare_over_plants, plot_bound_traces
from .observers import InformationRecorder, Observer, Reidentification, Reidentifier
from .process_controller import ProcessMPC
from .process_graphics import plot_process_loop
from .process_log import ProcessLog
from .process_model import ProcessModel
from .process_settings import (
    Bounds,
    FailurePolicy,
    PathConstraint,
    ProcessConstraints,
    ProcessMPCSettings,
    ProcessSolverSettings,
    ProcessStep,
    ProcessWeights,
    References,
)
from .process_simulation import ProcessLoopError, ProcessSimulator, run_process_loop
from .sampled_model import Discretisation, EstimationModel, estimation_model
from .scenarios import ParameterScenarios, ScenarioMethod, scenarios_from_ellipsoid
from .settings import (
    InformationSettings,
    MPCSettings,
    MPCSolution,
    Pacing,
    PSDFormulation,
    Sensitivities,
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
from .transcription import (
    Collocation,
    CollocationSettings,
    MultipleShooting,
    ShootingSettings,
    Transcription,
)

__all__ = [
    "MPC",
    "ApplicationCost",
    "BoundStudy",
    "Bounds",
    "ClosedLoopError",
    "ClosedLoopLog",
    "ClosedLoopSettings",
    "Collocation",
    "CollocationSettings",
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
    "MultipleShooting",
    "NoiseCovariances",
    "NonlinearModel",
    "Observer",
    "PSDFormulation",
    "Pacing",
    "ParameterScenarios",
    "PathConstraint",
    "PolynomialModel",
    "PredictionModel",
    "ProcessConstraints",
    "ProcessLog",
    "ProcessLoopError",
    "ProcessMPC",
    "ProcessMPCSettings",
    "ProcessModel",
    "ProcessSimulator",
    "ProcessSolverSettings",
    "ProcessStep",
    "ProcessWeights",
    "References",
    "Reidentification",
    "Reidentifier",
    "ScenarioMethod",
    "ScenarioSet",
    "Sensitivities",
    "ShootingSettings",
    "Simulator",
    "SlackFit",
    "SolverMethod",
    "SolverSettings",
    "StateEstimator",
    "Stealth",
    "Transcription",
    "compare_over_plants",
    "estimation_model",
    "excitation_in_slack",
    "fit_excitation_to_slack",
    "input_bounds_of",
    "leakage",
    "plot_bound_traces",
    "plot_closed_loop",
    "plot_estimation",
    "plot_information",
    "plot_process_loop",
    "plot_solver",
    "predict_open_loop",
    "run_iterative_mpc",
    "run_process_loop",
    "run_with_estimator",
    "scenarios_from_ellipsoid",
    "simulate_closed_loop",
]
