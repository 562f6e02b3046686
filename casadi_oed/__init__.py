"""casadi-oed: identification for control and least costly experiment design.

Conventions (seed Part II; DESIGN.md §3): discrete time, ω in rad/sample;
polynomials in z⁻¹ ascending; θ stacks a, b, c, d, f; closed loop
u = r − C_id y; two-sided spectra; P_θ⁻¹ is the information of all N samples.
"""

from .design import Design, LeastCostlyProblem, least_costly_design
from .design.constraints import (
    ApplicationConstraint,
    ExcitationCost,
    PowerBound,
    RobustPerformanceConstraint,
    WeightedVarianceConstraint,
)
from .errors import (
    DimensionError,
    InfeasibleDesignError,
    InputError,
    InputTypeError,
    NotInformativeError,
    OEDError,
    SolverError,
    UnstableModelError,
)
from .experiment import Dataset, Plant, simulate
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
    ProcessSensitivity,
    QuadraticRatio,
    RelativeModelError,
    Sensitivity,
)
from .robustness import (
    ValidationReport,
    WorstCasePerformance,
    measure_ratio,
    validate_controller,
    worst_case_performance,
)
from .robustness.stability import RobustStability, is_robustly_stable
from .robustness.taylor import TaylorWorstCase, taylor_worst_case
from .spectra import MASpectrum, MultisineSpectrum, WhiteSpectrum
from .structures import ARMAX, ARX, BJ, FIR, OE, PolynomialStructure, structure_from_dict
from .uncertainty import Ellipsoid, FrequencyEllipses, UncertaintyRegion, chi2_quantile

__all__ = [
    "ARMAX",
    "ARX",
    "BJ",
    "FIR",
    "OE",
    "ApplicationConstraint",
    "ComplementarySensitivity",
    "ControlSensitivity",
    "Dataset",
    "Design",
    "DimensionError",
    "Ellipsoid",
    "Estimate",
    "ExcitationCost",
    "FourBlock",
    "FrequencyEllipses",
    "IdentificationSettings",
    "InfeasibleDesignError",
    "InformativityResult",
    "InputError",
    "InputTypeError",
    "LeastCostlyProblem",
    "MASpectrum",
    "MultisineSpectrum",
    "NotInformativeError",
    "OEDError",
    "Plant",
    "PolynomialStructure",
    "PowerBound",
    "Prior",
    "ProcessSensitivity",
    "QuadraticRatio",
    "RelativeModelError",
    "RobustPerformanceConstraint",
    "RobustStability",
    "Sensitivity",
    "SolverError",
    "TaylorWorstCase",
    "UncertaintyRegion",
    "UnstableModelError",
    "ValidationReport",
    "WeightedVarianceConstraint",
    "WhiteSpectrum",
    "WorstCasePerformance",
    "chi2_quantile",
    "identify",
    "information_matrix",
    "informative_without_excitation",
    "is_informative",
    "is_robustly_stable",
    "least_costly_design",
    "measure_ratio",
    "minimum_sinusoids",
    "simulate",
    "structure_from_dict",
    "taylor_worst_case",
    "validate_controller",
    "worst_case_performance",
]
