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
from .state_space import StateSpaceParametrisation, StateSpaceStructure
from .state_space_fit import identifiable_covariance, identify_state_space, select_state_order
from .structure import MultivariableStructure

__all__ = [
    "MIMOARX",
    "FrequencyUncertainty",
    "MultivariableEstimate",
    "MultivariableSettings",
    "MultivariableStructure",
    "identify_multivariable",
]
# The innovations-form state space, its subspace start and its refinement.
__all__ += [
    "StateSpaceParametrisation",
    "StateSpaceStructure",
    "identifiable_covariance",
    "identify_state_space",
    "select_state_order",
]
