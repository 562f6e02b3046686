"""Multivariable prediction-error identification (several inputs and outputs).

The structures derive from :class:`MultivariableStructure`
(:mod:`casadi_oed.multivariable.structure`): y = G(q, θ) u + H(q, θ) e with
u ∈ R^m, y ∈ R^p, H monic and e white with covariance Λ (Bombois (2013) §6.1
written for vectors). :func:`identify_multivariable` — also reached through
:func:`casadi_oed.identify` — minimises log det of the sample covariance of the
prediction errors and returns a :class:`MultivariableEstimate` with P_θ.
:class:`MIMOARX` is the multivariable ARX structure with matrix polynomials;
:class:`MISOARX`, :class:`MISOARMAX`, :class:`MISOOE` and :class:`MISOBJ` the
multiple-input single-output polynomial structures (one B_i, F_i and delay per
input). :func:`multivariable_information` is the information matrix (6.6) in
the frequency domain for any of them, affine in the matrix spectrum Φ_r.
"""

from .estimate import FrequencyUncertainty, MultivariableEstimate
from .information import (
    LineSpectrum,
    check_channels_informative,
    multivariable_information,
    multivariable_information_from_data,
)
from .mimo_arx import MIMOARX
from .miso import MISOARMAX, MISOARX, MISOBJ, MISOOE, MISOPolynomial
from .pem import MultivariableSettings, identify_multivariable
from .state_space import StateSpaceParametrisation, StateSpaceStructure
from .state_space_fit import identifiable_covariance, identify_state_space, select_state_order
from .structure import MultivariableStructure

__all__ = [
    "MIMOARX",
    "MISOARMAX",
    "MISOARX",
    "MISOBJ",
    "MISOOE",
    "FrequencyUncertainty",
    "LineSpectrum",
    "MISOPolynomial",
    "MultivariableEstimate",
    "MultivariableSettings",
    "MultivariableStructure",
    "StateSpaceParametrisation",
    "StateSpaceStructure",
    "check_channels_informative",
    "identifiable_covariance",
    "identify_multivariable",
    "identify_state_space",
    "multivariable_information",
    "multivariable_information_from_data",
    "select_state_order",
]
