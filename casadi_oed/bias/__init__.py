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
- :mod:`~casadi_oed.bias.batch` — :func:`identify_batch`: many estimates at once
  (Monte Carlo).
"""

from .asymptotic import AsymptoticModel, AsymptoticSettings, asymptotic_model
from .batch import BatchEstimates, identify_batch
from .design import (
    BiasAwareDesign,
    BiasDesignSettings,
    Requirement,
    bias_aware_design,
    variance_only_design,
)

__all__ = [
    "AsymptoticModel",
    "AsymptoticSettings",
    "BatchEstimates",
    "BiasAwareDesign",
    "BiasDesignSettings",
    "Requirement",
    "asymptotic_model",
    "bias_aware_design",
    "identify_batch",
    "variance_only_design",
]
