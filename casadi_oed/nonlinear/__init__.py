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
multilevel (:mod:`~casadi_oed.nonlinear.multilevel`). Designs over a wider
:class:`~casadi_oed.nonlinear.space.DesignSpace` (initial states, duration,
sampling times) with the criteria of :mod:`~casadi_oed.nonlinear.optimality`
are :func:`~casadi_oed.nonlinear.optimal.optimal_design` (several experiments at
once), :func:`~casadi_oed.nonlinear.multistart.multistart_design`,
:func:`~casadi_oed.nonlinear.robust.robust_design`,
:func:`~casadi_oed.nonlinear.sequential.sequential_design` and
:func:`~casadi_oed.nonlinear.factorial.factorial_map`. Every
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
from .doe import DesignResult, DoESettings, ExperimentCost, SolverRecord
from .estimation import Batch, EstimationSettings, Estimator, estimate, simulate_batch
from .factorial import FactorialMap, factorial_figure, factorial_map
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
from .multistart import (
    MultiStartResult,
    MultiStartSettings,
    latin_hypercube_starts,
    multistart_design,
)
from .ode import ODEModel, ODEOptions
from .optimal import optimal_design
from .optimality import (
    AOptimal,
    DesignCriterion,
    DOptimal,
    EOptimal,
    LeastCost,
    ModifiedE,
    PseudoA,
    as_criterion,
)
from .predictors import LinearModel, NonlinearModel, PolynomialModel, PredictionModel, as_model
from .profiles import InputProfile, PiecewiseConstant, PiecewiseLinear, merged_grid
from .requirements import PathConstraints, ProfileCost, RequiredInformation, excitation_cost
from .robust import criterion_at, ellipsoid_samples, robust_design, sigma_points
from .scaling import scaled_to_requirement
from .sequential import (
    CoverageStudy,
    SequentialResult,
    SequentialRound,
    SequentialSettings,
    sequential_coverage,
    sequential_design,
)
from .space import DesignPoint, DesignSpace, SampleSelection, with_initial_state

__all__ = [
    "AOptimal",
    "Batch",
    "BatchExperiment",
    "BatchMultilevelDesign",
    "CoverageStudy",
    "DOptimal",
    "DesignCriterion",
    "DesignPoint",
    "DesignResult",
    "DesignSettings",
    "DesignSpace",
    "DoESettings",
    "EOptimal",
    "EstimationSettings",
    "Estimator",
    "ExperimentCost",
    "ExperimentDesign",
    "FactorialMap",
    "IdentifiabilityReport",
    "InformationResult",
    "InputProfile",
    "IntegrationError",
    "IntegratorSettings",
    "LeastCost",
    "LinearModel",
    "ModifiedE",
    "MultiStartResult",
    "MultiStartSettings",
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
    "PseudoA",
    "RequiredInformation",
    "SampleSelection",
    "SequentialResult",
    "SequentialRound",
    "SequentialSettings",
    "SolverRecord",
    "Trajectory",
    "as_criterion",
    "as_model",
    "batch_multilevel_design",
    "check_identifiable",
    "criterion_at",
    "describe_combination",
    "design_experiment",
    "ellipsoid_samples",
    "estimate",
    "excitation_cost",
    "factorial_figure",
    "factorial_map",
    "fisher_information",
    "identifiability",
    "latin_hypercube_starts",
    "least_costly_experiment",
    "merged_grid",
    "multilevel_design",
    "multistart_design",
    "optimal_design",
    "robust_design",
    "scaled_to_requirement",
    "sequential_coverage",
    "sequential_design",
    "sigma_points",
    "simulate_batch",
    "subsequence_information",
    "with_initial_state",
]
