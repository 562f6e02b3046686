"""Multivariable prediction-error identification (several inputs and outputs).

The structures derive from :class:`MultivariableStructure`
(:mod:`casadi_oed.multivariable.structure`): y = G(q, θ) u + H(q, θ) e with
u ∈ R^m, y ∈ R^p, H monic and e white with covariance Λ (Bombois (2013) §6.1
written for vectors). :func:`casadi_oed.identify` hands such a structure to the
multivariable prediction-error method.
"""

from .structure import MultivariableStructure

__all__ = ["MultivariableStructure"]
