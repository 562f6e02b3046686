"""Parameter scenarios for robust (multi-stage) MPC taken from the identified ellipsoid.

The uncertainty region of an identification is the ellipsoid
U = {θ : (θ − θ̂)ᵀ P⁻¹ (θ − θ̂) ≤ χ²_k(α)} (Bombois (2013) (6.8)), which holds
the true θ with probability α when θ̂ ~ N(θ₀, P). :func:`scenarios_from_ellipsoid`
turns U into a finite set of parameter values with weights:

* :attr:`ScenarioMethod.AXES` — θ̂ and the 2k vertices θ̂ ± √(χ²_k(α) λᵢ) vᵢ along
  the principal axes (λᵢ, vᵢ the eigenpairs of P): every vertex lies on the
  boundary of U, and the set is the cross-polytope inscribed in U. Its stated
  coverage is α, the probability of the ellipsoid it spans.
* :attr:`ScenarioMethod.SAMPLED` — n values drawn from N(θ̂, P) and kept when
  they lie in U (rejection): every scenario lies in U, and the fraction of the
  draws kept is the Monte Carlo estimate of Pr(U) (≈ α, binomial standard error
  √(α(1 − α)/n_drawn)), stated with the set.

Weights are equal (each scenario is as likely as the others in a multi-stage
tree with one branching); the estimate may come from an identification
(:class:`casadi_oed.Estimate`), an :class:`casadi_oed.Ellipsoid`, a pair
(θ̂, P) or a state estimator with estimated parameters (its p̂_e and their
covariance block).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

from casadi_oed.checks import as_count, as_flag, as_float_array, as_number
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.identification import Estimate
from casadi_oed.uncertainty import Ellipsoid

__all__ = ["ParameterScenarios", "ScenarioMethod", "scenarios_from_ellipsoid"]

#: Draws at most this many times n_samples before giving up (α is at least ~1e-3 then).
_MAX_DRAW_FACTOR = 1000


class ScenarioMethod(Enum):
    """How :func:`scenarios_from_ellipsoid` picks the scenarios."""

    AXES = "axes"
    """θ̂ and the 2k vertices along the principal axes of U."""
    SAMPLED = "sampled"
    """n draws from N(θ̂, P) inside U."""


@dataclass(frozen=True)
class ParameterScenarios:
    """A finite set of parameter values with weights and the coverage it stands for.

    Attributes
    ----------
    points : numpy.ndarray, shape (S, k)
        The scenarios θ⁽ˢ⁾ (the first is θ̂ when the method is AXES with the centre).
    weights : numpy.ndarray, shape (S,)
        Nonnegative, summing to 1.
    ellipsoid : casadi_oed.Ellipsoid
        U they were taken from.
    method : ScenarioMethod
    coverage : float
        AXES: α, the probability of U; SAMPLED: the fraction of draws inside U.
    n_drawn : int
        SAMPLED: the draws made (0 for AXES).
    """

    points: np.ndarray
    weights: np.ndarray
    ellipsoid: Ellipsoid
    method: ScenarioMethod
    coverage: float
    n_drawn: int = 0

    @property
    def alpha(self) -> float:
        """The probability level of U."""
        return float(self.ellipsoid.alpha)

    @property
    def coverage_standard_error(self) -> float:
        """√(α(1 − α)/n_drawn), the binomial standard error of a SAMPLED coverage (0 for AXES)."""
        if self.n_drawn == 0:
            return 0.0
        return float(np.sqrt(self.alpha * (1.0 - self.alpha) / self.n_drawn))

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def full_parameters(self, nominal: Any, indices: Any) -> np.ndarray:
        """(S, n_p) parameter vectors: ``nominal`` with entries ``indices`` set to each scenario."""
        nominal = as_float_array(nominal, "nominal")
        indices = np.asarray(indices, dtype=int).ravel()
        if indices.size != self.points.shape[1]:
            raise DimensionError(
                f"indices must have {self.points.shape[1]} entries (one per scenario "
                f"parameter), got {indices.size}"
            )
        if indices.size and (indices.min() < 0 or indices.max() >= nominal.size):
            raise InputError(f"indices must lie in 0..{nominal.size - 1}, got {indices.tolist()}")
        full = np.tile(nominal, (len(self), 1))
        full[:, indices] = self.points
        return full


def as_generator(rng: Any) -> np.random.Generator:
    """A numpy Generator from a Generator, a nonnegative integer seed or None."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (
        isinstance(rng, int | np.integer) and not isinstance(rng, bool) and rng >= 0
    ):
        return np.random.default_rng(rng)
    raise InputTypeError(f"rng must be a numpy Generator, a seed >= 0 or None, got {rng!r}")


def _ellipsoid_of(source: Any, alpha: float | None) -> Ellipsoid:
    """U from an Estimate, an Ellipsoid, (θ̂, P) or an estimator with estimated parameters."""
    level = 0.95 if alpha is None else alpha
    if isinstance(source, Ellipsoid):
        if alpha is not None:
            raise InputError("alpha must be None for an Ellipsoid (it has its own χ²), got alpha")
        if source.alpha is None:
            raise InputError("the Ellipsoid must state its alpha (probability level), got None")
        return source
    if isinstance(source, Estimate):
        return Ellipsoid.from_covariance(source.theta, source.covariance, level)
    augmented = getattr(source, "augmented", None)
    if augmented is not None and hasattr(source, "covariance"):
        n_x = augmented.n_x
        if augmented.n_e == 0:
            raise InputError("the estimator estimates no parameters: no ellipsoid to sample")
        theta = np.asarray(source.parameters)[augmented.estimated]
        return Ellipsoid.from_covariance(theta, source.covariance[n_x:, n_x:], level)
    if isinstance(source, tuple | list) and len(source) == 2:
        theta = as_float_array(source[0], "theta")
        return Ellipsoid.from_covariance(theta, source[1], level)
    raise InputTypeError(
        "estimate must be a casadi_oed.Estimate, an Ellipsoid, a pair (theta, covariance) or "
        f"an estimator with estimated parameters, got {type(source).__name__}"
    )


def scenarios_from_ellipsoid(
    estimate: Any,
    alpha: float | None = None,
    *,
    method: ScenarioMethod = ScenarioMethod.AXES,
    n_samples: int = 50,
    include_center: bool = True,
    rng: np.random.Generator | int | None = None,
) -> ParameterScenarios:
    """Parameter scenarios with weights from the ellipsoid U of an estimate.

    Parameters
    ----------
    estimate : Estimate, Ellipsoid, (theta, covariance) or state estimator
        θ̂ and P (see the module text).
    alpha : float, optional
        Probability level of U, 0 < α < 1 (default 0.95; None for an Ellipsoid).
    method : ScenarioMethod
    n_samples : int
        SAMPLED: scenarios to keep (≥ 1).
    include_center : bool
        AXES: put θ̂ first (2k + 1 scenarios) or leave it out (2k).
    rng : numpy.random.Generator or int, optional
        SAMPLED: the random generator or its seed.

    Returns
    -------
    ParameterScenarios
    """
    if alpha is not None:
        alpha = as_number(alpha, "alpha", lower=0.0, upper=1.0, lower_open=True, upper_open=True)
    if not isinstance(method, ScenarioMethod):
        raise InputTypeError(f"method must be a ScenarioMethod (AXES or SAMPLED), got {method!r}")
    ellipsoid = _ellipsoid_of(estimate, alpha)
    if method is ScenarioMethod.AXES:
        center = as_flag(include_center, "include_center")
        values, vectors = np.linalg.eigh(np.linalg.inv(ellipsoid.information))
        half_axes = (vectors * np.sqrt(ellipsoid.chi2 * values)).T  # row i: √(χ² λᵢ) vᵢ
        offsets = np.vstack([half_axes, -half_axes])
        if center:
            offsets = np.vstack([np.zeros(ellipsoid.dimension), offsets])
        points = ellipsoid.center + offsets
        weights = np.full(len(points), 1.0 / len(points))
        return ParameterScenarios(points, weights, ellipsoid, method, float(ellipsoid.alpha))
    n = as_count(n_samples, "n_samples", 1)
    generator = as_generator(rng)
    factor = np.linalg.cholesky(np.linalg.inv(ellipsoid.information))
    kept, drawn, batch = [], 0, max(n, 64)
    while sum(len(block) for block in kept) < n:
        if drawn >= _MAX_DRAW_FACTOR * n:
            raise InputError(f"alpha = {ellipsoid.alpha} keeps too few draws inside U")
        draws = (
            ellipsoid.center + generator.standard_normal((batch, ellipsoid.dimension)) @ factor.T
        )
        inside = ellipsoid.distance(draws) <= 1.0
        kept.append(draws[inside])
        drawn += batch
    points = np.vstack(kept)
    accepted = points.shape[0]
    points = points[:n]
    weights = np.full(n, 1.0 / n)
    return ParameterScenarios(points, weights, ellipsoid, method, accepted / drawn, drawn)
