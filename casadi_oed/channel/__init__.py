"""Equalisation of an identified telecommunication channel (Bombois (2013) chapter 12, J.13, J.22).

- :mod:`~casadi_oed.channel.equalisers` — the nominal (Wiener) FIR deconvolution
  filter of a model and the robust one that minimises the worst-case H2 bound over
  D (:func:`~casadi_oed.h2_worst_case`, (6.14)–(6.17));
- :mod:`~casadi_oed.channel.training` — the training sequence of least expected
  equalisation degradation at a given power (the application cost (9.8), P_θ⁻¹
  of (6.6)) and one Monte Carlo run against white noise;
- :mod:`~casadi_oed.channel.least_costly` — the cheapest training sequence that
  guarantees the equalisation degradation ≤ γ on U ((9.8)–(9.9), the least costly
  design (7.4)–(7.5));
- :mod:`~casadi_oed.channel.figures` — their figures.

The problem (delay, variances, quadrature grid) is a
:class:`~casadi_oed.robustness.DeconvolutionSetting`; filters are
:class:`~casadi_oed.robustness.Equaliser` objects (re-exported here).
"""

from ..robustness.h2 import DeconvolutionSetting, Equaliser
from .equalisers import (
    RobustEqualiser,
    equaliser_error,
    nominal_equaliser,
    robust_equaliser,
    wiener_normal_equations,
)
from .figures import plot_equalisation, plot_training_spectrum
from .least_costly import DegradationRequirement, LeastCostlyTraining, least_costly_training
from .training import (
    TrainingDesign,
    TrainingSetting,
    degradation_trial,
    design_training_sequence,
    equalisation_degradation,
    equalisation_hessian,
)

__all__ = [
    "DeconvolutionSetting",
    "DegradationRequirement",
    "Equaliser",
    "LeastCostlyTraining",
    "RobustEqualiser",
    "TrainingDesign",
    "TrainingSetting",
    "degradation_trial",
    "design_training_sequence",
    "equalisation_degradation",
    "equalisation_hessian",
    "equaliser_error",
    "least_costly_training",
    "nominal_equaliser",
    "plot_equalisation",
    "plot_training_spectrum",
    "robust_equaliser",
    "wiener_normal_equations",
]
