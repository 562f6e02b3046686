"""Multivariable prediction-error identification (several inputs and outputs).

The structures derive from :class:`MultivariableStructure`
(:mod:`casadi_oed.multivariable.structure`): y = G(q, θ) u + H(q, θ) e with
u ∈ R^m, y ∈ R^p, H monic and e white with covariance Λ (Bombois (2013) §6.1
written for vectors). :func:`identify_multivariable` — also reached through
:func:`casadi_oed.identify` — minimises log det of the sample covariance of the
prediction errors and returns a :class:`MultivariableEstimate` with P_θ.
:class:`MIMOARX` is the multivariable ARX structure with matrix polynomials.
"""

from .estimate import FrequencyUncertainty, MultivariableEstimate
from .mimo_arx import MIMOARX
from .pem import MultivariableSettings, identify_multivariable
from .structure import MultivariableStructure

__all__ = [
    "MIMOARX",
    "FrequencyUncertainty",
    "MultivariableEstimate",
    "MultivariableSettings",
    "MultivariableStructure",
    "identify_multivariable",
]

# MISO polynomial structures and the multivariable information matrix.
from .information import (
    LineSpectrum,
    check_channels_informative,
    multivariable_information,
    multivariable_information_from_data,
)
from .miso import MISOARMAX, MISOARX, MISOBJ, MISOOE, MISOPolynomial

__all__ += [
    "MISOARMAX",
    "MISOARX",
    "MISOBJ",
    "MISOOE",
    "LineSpectrum",
    "MISOPolynomial",
    "check_channels_informative",
    "multivariable_information",
    "multivariable_information_from_data",
]
