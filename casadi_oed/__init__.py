"""casadi-oed: identification for control and least costly experiment design.

Conventions (Bombois (2013), Part II; docs/conventions.rst): discrete time, ω in rad/sample;
polynomials in z⁻¹ ascending; θ stacks a, b, c, d, f; closed loop
u = r − C_id y; two-sided spectra; P_θ⁻¹ is the information of all N samples.
``controller_id`` always names the controller running the identification loop
(C_id), ``controller`` the one being validated or designed.

The names below are the public API; the subpackages ``robustness``, ``design``,
``nonlinear``, ``bias`` (models too simple for the plant) and ``channel``
(equalisation of a telecommunication channel, training sequences) hold more, and the
base classes users extend are exported here:
:class:`ParametricModel` (models), :class:`Measure` (performance measures),
:class:`Spectrum` (excitation spectra), :class:`DesignConstraint` (design
constraints). ``casadi_oed.cases`` (reference problems, the Landau benchmark)
and ``casadi_oed.demo`` (the main job) are data and scripts, imported by name.
"""

from importlib.metadata import PackageNotFoundError, version

from .design import (
    SEED_RADIUS_FACTOR,
    ApplicationConstraint,
    Design,
    DesignConstraint,
    DurationStudy,
    ExcitationCost,
    LeastCostlyProblem,
    MIMODesign,
    MIMODesignSettings,
    MIMORequirement,
    PowerBound,
    RobustPerformanceConstraint,
    WeightedVarianceConstraint,
    cost_versus_duration,
    costless_duration,
    duration_to_match,
    least_costly_design,
    mimo_least_costly_design,
)
from .errors import (
    DimensionError,
    InfeasibleDesignError,
    InputError,
    InputTypeError,
    MonteCarloError,
    NotInformativeError,
    OEDError,
    SolverError,
    UnstableModelError,
)
from .experiment import Dataset, Experiment, Plant, simulate
from .identification import Estimate, IdentificationSettings, Prior, identify
from .information import information_matrix
from .informativity import (
    InformativityResult,
    informative_without_excitation,
    is_informative,
    minimum_sinusoids,
)
from .measures import (
    ComplementarySensitivity,
    ControlSensitivity,
    FourBlock,
    Measure,
    ProcessSensitivity,
    RelativeModelError,
    Sensitivity,
)
from .models import ParametricModel
from .montecarlo import MonteCarloResult, run_monte_carlo
from .multichannel_signals import (
    MatrixMASpectrum,
    MultisineLayout,
    multisine_channels,
    prbs_channels,
)
from .multivariable import (
    MIMOARX,
    FrequencyUncertainty,
    MultivariableEstimate,
    MultivariableSettings,
    MultivariableStructure,
    identify_multivariable,
)
from .nonparametric import (
    FrequencyResponseEstimate,
    empirical_transfer_function,
    spectral_analysis,
)
from .order_selection import OrderSearch, arx_order_search, estimate_delay
from .plotting import (
    plot_bode_matrix,
    plot_bode_uncertainty,
    plot_ellipsoid,
    plot_mimo_bracket,
    plot_nyquist_uncertainty,
    plot_residual_tests,
    plot_signals,
    plot_spectra,
    save_figure,
)
from .prediction import Comparison, compare, fit_percent, predict
from .residuals import ResidualAnalysis, residual_tests
from .robustness import (
    DeconvolutionSetting,
    Equaliser,
    FIRWorstCaseH2,
    H2WorstCase,
    MIMOBracketSettings,
    MIMORobustStability,
    MIMOValidationReport,
    MIMOWorstCase,
    RobustStability,
    TaylorWorstCase,
    ValidationReport,
    WorstCasePerformance,
    fir_h2_worst_case,
    h2_performance,
    h2_worst_case,
    is_robustly_stable,
    mimo_robust_stability,
    mimo_worst_case,
    taylor_worst_case,
    validate_controller,
    validate_mimo_controller,
    worst_case_performance,
)
from .signals import crest_factor, multisine, prbs, random_binary, random_gaussian
from .spectra import DesignedSpectrum, MASpectrum, MultisineSpectrum, Spectrum, WhiteSpectrum
from .structures import ARMAX, ARX, BJ, FIR, OE, PolynomialStructure, structure_from_dict
from .subspace import SubspaceEstimate, SubspaceOptions, subspace_identify
from .uncertainty import Ellipsoid, FrequencyEllipses, UncertaintyRegion

try:
    __version__ = version("casadi-oed")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "ARMAX",
    "ARX",
    "BJ",
    "FIR",
    "MIMOARX",
    "OE",
    "SEED_RADIUS_FACTOR",
    "ApplicationConstraint",
    "Comparison",
    "ComplementarySensitivity",
    "ControlSensitivity",
    "Dataset",
    "DeconvolutionSetting",
    "Design",
    "DesignConstraint",
    "DesignedSpectrum",
    "DimensionError",
    "DurationStudy",
    "Ellipsoid",
    "Equaliser",
    "Estimate",
    "ExcitationCost",
    "Experiment",
    "FIRWorstCaseH2",
    "FourBlock",
    "FrequencyEllipses",
    "FrequencyResponseEstimate",
    "FrequencyUncertainty",
    "H2WorstCase",
    "IdentificationSettings",
    "InfeasibleDesignError",
    "InformativityResult",
    "InputError",
    "InputTypeError",
    "LeastCostlyProblem",
    "MASpectrum",
    "MIMOBracketSettings",
    "MIMODesign",
    "MIMODesignSettings",
    "MIMORequirement",
    "MIMORobustStability",
    "MIMOValidationReport",
    "MIMOWorstCase",
    "MatrixMASpectrum",
    "Measure",
    "MonteCarloError",
    "MonteCarloResult",
    "MultisineLayout",
    "MultisineSpectrum",
    "MultivariableEstimate",
    "MultivariableSettings",
    "MultivariableStructure",
    "NotInformativeError",
    "OEDError",
    "OrderSearch",
    "ParametricModel",
    "Plant",
    "PolynomialStructure",
    "PowerBound",
    "Prior",
    "ProcessSensitivity",
    "RelativeModelError",
    "ResidualAnalysis",
    "RobustPerformanceConstraint",
    "RobustStability",
    "Sensitivity",
    "SolverError",
    "Spectrum",
    "SubspaceEstimate",
    "SubspaceOptions",
    "TaylorWorstCase",
    "UncertaintyRegion",
    "UnstableModelError",
    "ValidationReport",
    "WeightedVarianceConstraint",
    "WhiteSpectrum",
    "WorstCasePerformance",
    "__version__",
    "arx_order_search",
    "compare",
    "cost_versus_duration",
    "costless_duration",
    "crest_factor",
    "duration_to_match",
    "empirical_transfer_function",
    "estimate_delay",
    "fir_h2_worst_case",
    "fit_percent",
    "h2_performance",
    "h2_worst_case",
    "identify",
    "identify_multivariable",
    "information_matrix",
    "informative_without_excitation",
    "is_informative",
    "is_robustly_stable",
    "least_costly_design",
    "mimo_least_costly_design",
    "mimo_robust_stability",
    "mimo_worst_case",
    "minimum_sinusoids",
    "multisine",
    "multisine_channels",
    "plot_bode_matrix",
    "plot_bode_uncertainty",
    "plot_ellipsoid",
    "plot_mimo_bracket",
    "plot_nyquist_uncertainty",
    "plot_residual_tests",
    "plot_signals",
    "plot_spectra",
    "prbs",
    "prbs_channels",
    "predict",
    "random_binary",
    "random_gaussian",
    "residual_tests",
    "run_monte_carlo",
    "save_figure",
    "simulate",
    "spectral_analysis",
    "structure_from_dict",
    "subspace_identify",
    "taylor_worst_case",
    "validate_controller",
    "validate_mimo_controller",
    "worst_case_performance",
]
