"""Identification and experiment design when the model structure is too simple.

- :mod:`~casadi_oed.bias.asymptotic` — :func:`asymptotic_model`: the limit θ* of the
  prediction-error estimate of a structure that cannot represent G0, as a function
  of the excitation spectrum, its bias on a control measure and the sandwich
  covariance Ψ⁻¹ Q Ψ⁻¹ / N of the misspecified estimate;
- :mod:`~casadi_oed.bias.design` — :func:`bias_aware_design`: the least costly
  spectrum keeping bias + spread of the measure below γ, and
  :func:`variance_only_design`, the full-order design it is compared with;
- :mod:`~casadi_oed.bias.detection` — :func:`undermodelling_check`: residual tests
  and an order check that say when the bias cannot be neglected;
- :mod:`~casadi_oed.bias.batch` — :func:`identify_batch`: many estimates at once,
  and :mod:`~casadi_oed.bias.validation` — :func:`validation_rate`, the Monte Carlo
  check of a design;
- :mod:`~casadi_oed.bias.scenario` — a reference problem (OE(2, 2) of a
  fourth-order plant).
"""

from .asymptotic import AsymptoticModel, AsymptoticSettings, asymptotic_model
from .batch import BatchEstimates, identify_batch
from .design import (
    BiasAwareDesign,
    BiasDesignSettings,
    bias_aware_design,
    variance_only_design,
)
from .detection import UndermodellingCheck, undermodelling_check
from .figures import plot_bias_design
from .requirement import Requirement
from .scenario import BiasScenario, undermodelled_oe_scenario
from .validation import ValidationRate, simulate_records, validation_rate

__all__ = [
    "AsymptoticModel",
    "AsymptoticSettings",
    "BatchEstimates",
    "BiasAwareDesign",
    "BiasDesignSettings",
    "BiasScenario",
    "Requirement",
    "UndermodellingCheck",
    "ValidationRate",
    "asymptotic_model",
    "bias_aware_design",
    "identify_batch",
    "plot_bias_design",
    "simulate_records",
    "undermodelled_oe_scenario",
    "undermodelling_check",
    "validation_rate",
    "variance_only_design",
]
