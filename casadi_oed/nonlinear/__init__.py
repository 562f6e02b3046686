"""CasADi models with parameters θ: one family for estimation, experiment design and MPC.

:mod:`casadi_oed.nonlinear.predictors` holds the discrete-time models in
one-step-predictor form (linear state space, polynomial structures, nonlinear
state update) with their CasADi sensitivities ψ = ∂ŷ/∂θ; :mod:`mpc` controls
them and re-exports them. :mod:`casadi_oed.nonlinear.ode` holds the
continuous-time ODE models dx/dt = f(x, u, p) with input profiles
(:mod:`~casadi_oed.nonlinear.profiles`) and exact forward sensitivities, with
their Fisher information and identifiability (:mod:`~casadi_oed.nonlinear.fisher`),
IPOPT estimation (:mod:`~casadi_oed.nonlinear.estimation`) and experiment design,
criterion-optimal and least costly (:mod:`~casadi_oed.nonlinear.design`) or
multilevel (:mod:`~casadi_oed.nonlinear.multilevel`). Every
model derives from :class:`casadi_oed.models.ParametricModel`, so estimates and
ellipsoids of these models are the same :class:`~casadi_oed.Estimate` /
:class:`~casadi_oed.Ellipsoid` as for the linear core.
"""

from .design import (
    DesignSettings,
    ExperimentDesign,
    design_experiment,
    least_costly_experiment,
)
from .estimation import Batch, EstimationSettings, Estimator, estimate, simulate_batch
from .fisher import (
    BatchExperiment,
    IdentifiabilityReport,
    InformationResult,
    check_identifiable,
    describe_combination,
    fisher_information,
    identifiability,
)
from .integration import IntegrationError, IntegratorSettings, Trajectory
from .multilevel import (
    BatchMultilevelDesign,
    MultilevelDesign,
    batch_multilevel_design,
    multilevel_design,
    subsequence_information,
)
from .ode import ODEModel, ODEOptions
from .predictors import LinearModel, NonlinearModel, PolynomialModel, PredictionModel, as_model
from .profiles import InputProfile, PiecewiseConstant, PiecewiseLinear, merged_grid
from .requirements import PathConstraints, ProfileCost, RequiredInformation, excitation_cost
from .scaling import scaled_to_requirement
from .space import DesignPoint, DesignSpace, SampleSelection, with_initial_state

__all__ = [
    "Batch",
    "BatchExperiment",
    "BatchMultilevelDesign",
    "DesignPoint",
    "DesignSettings",
    "DesignSpace",
    "EstimationSettings",
    "Estimator",
    "ExperimentDesign",
    "IdentifiabilityReport",
    "InformationResult",
    "InputProfile",
    "IntegrationError",
    "IntegratorSettings",
    "LinearModel",
    "MultilevelDesign",
    "NonlinearModel",
    "ODEModel",
    "ODEOptions",
    "PathConstraints",
    "PiecewiseConstant",
    "PiecewiseLinear",
    "PolynomialModel",
    "PredictionModel",
    "ProfileCost",
    "RequiredInformation",
    "SampleSelection",
    "Trajectory",
    "as_model",
    "batch_multilevel_design",
    "check_identifiable",
    "describe_combination",
    "design_experiment",
    "estimate",
    "excitation_cost",
    "fisher_information",
    "identifiability",
    "least_costly_experiment",
    "merged_grid",
    "multilevel_design",
    "scaled_to_requirement",
    "simulate_batch",
    "subsequence_information",
    "with_initial_state",
]
