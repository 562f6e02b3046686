"""CasADi models with parameters θ: one family for estimation, experiment design and MPC.

:mod:`casadi_oed.nonlinear.predictors` holds the discrete-time models in
one-step-predictor form (linear state space, polynomial structures, nonlinear
state update) with their CasADi sensitivities ψ = ∂ŷ/∂θ; :mod:`mpc` controls
them and re-exports them. :mod:`casadi_oed.nonlinear.ode` holds the
continuous-time ODE models dx/dt = f(x, u, p) with input profiles
(:mod:`~casadi_oed.nonlinear.profiles`) and exact forward sensitivities. Every
model derives from :class:`casadi_oed.models.ParametricModel`, so estimates and
ellipsoids of these models are the same :class:`~casadi_oed.Estimate` /
:class:`~casadi_oed.Ellipsoid` as for the linear core.
"""

from .estimation import Batch, EstimationSettings, Estimator, estimate, simulate_batch
from .fisher import (
    Experiment,
    IdentifiabilityReport,
    InformationResult,
    check_identifiable,
    describe_combination,
    fisher_information,
    identifiability,
)
from .integration import IntegrationError, IntegratorSettings, Trajectory
from .ode import ODEModel
from .predictors import LinearModel, NonlinearModel, PolynomialModel, PredictionModel, as_model
from .profiles import InputProfile, PiecewiseConstant, PiecewiseLinear, merged_grid

__all__ = [
    "Batch",
    "EstimationSettings",
    "Estimator",
    "Experiment",
    "IdentifiabilityReport",
    "InformationResult",
    "InputProfile",
    "IntegrationError",
    "IntegratorSettings",
    "LinearModel",
    "NonlinearModel",
    "ODEModel",
    "PiecewiseConstant",
    "PiecewiseLinear",
    "PolynomialModel",
    "PredictionModel",
    "Trajectory",
    "as_model",
    "check_identifiable",
    "describe_combination",
    "estimate",
    "fisher_information",
    "identifiability",
    "merged_grid",
    "simulate_batch",
]
