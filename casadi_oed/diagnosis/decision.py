"""The diagnosis test (8.2)–(8.5): excite with r_det, identify, decide H0/H1 by (8.3).

H0: G0 ∈ D_adm(C(θ_com)) (the performance drop comes from the disturbance);
H1: G0 ∉ D_adm(C(θ_com)) (a control-relevant plant change), (8.2). The rule
(8.3) decides H1 when the identified Ĝ_N^det lies outside D_adm. Its accuracy is
Pr_H0 (8.4) and the detection rate Pr_H1 (8.5); 1 − Pr_H0 is the false-alarm
rate. :func:`diagnosis_rate` estimates the probability of deciding H1 by Monte
Carlo (per-run seeds spawned from one ``SeedSequence``, as
:func:`casadi_oed.run_monte_carlo`), :func:`predicted_rate` from the asymptotic
distribution θ̂ ~ N(θ0, I(θ0, Φ_r,det)⁻¹) of Bombois (2013) §8.2.2: two independent paths.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_count, as_flag, as_float_array, inverse_of_positive_definite
from ..errors import DimensionError, InputError, InputTypeError
from ..experiment import Dataset, Plant, simulate
from ..identification import Estimate, Prior, identify
from ..structures import PolynomialStructure
from .admissible import AdmissibleSet, DecisionReliability

__all__ = ["Diagnosis", "RateEstimate", "diagnose", "diagnosis_rate", "predicted_rate"]


@dataclass(frozen=True)
class Diagnosis:
    """Outcome of one diagnosis (8.3).

    Attributes
    ----------
    hypothesis : str
        ``"H0"`` (disturbance change: retune or wait) or ``"H1"`` (plant change:
        re-identify, Bombois (2013) §8.2.3).
    performance : float
        J(Ĝ_N^det, C(θ_com)) (8.1).
    estimate : Estimate
        θ̂_N^det with P_θ, to be used as the prior (8.6)–(8.7) of a re-identification.
    reliability : DecisionReliability or None
        A-posteriori reliability, when asked for.
    """

    hypothesis: str
    performance: float
    estimate: Estimate
    reliability: DecisionReliability | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "hypothesis": self.hypothesis,
            "performance": self.performance,
            "estimate": self.estimate.to_dict(),
            "reliability": None if self.reliability is None else self.reliability.to_dict(),
        }


def _check_admissible(admissible: Any) -> None:
    if not isinstance(admissible, AdmissibleSet):
        raise InputTypeError(
            f"admissible must be an AdmissibleSet, got {type(admissible).__name__}"
        )


def diagnose(
    data: Dataset,
    admissible: AdmissibleSet,
    *,
    structure: PolynomialStructure | None = None,
    prior: Prior | Estimate | None = None,
    theta_init: Any = None,
    with_reliability: bool = False,
    rng: np.random.Generator | int | None = None,
) -> Diagnosis:
    """Identify Ĝ_N^det from the diagnosis data and apply the decision rule (8.3).

    Parameters
    ----------
    data : Dataset
        Closed-loop data {u, y}_det collected with r_det in the loop [C(θ_com) G0].
    admissible : AdmissibleSet
        D_adm(C(θ_com)).
    structure : PolynomialStructure, optional
        Full-order structure (default ``admissible.structure``).
    prior : Prior or Estimate, optional
        Passed to :func:`casadi_oed.identify`.
    theta_init : array_like, optional
        Start of the prediction-error search (e.g. θ_com).
    with_reliability : bool
        Also compute :meth:`AdmissibleSet.reliability` (≈ 1 s).
    rng : numpy.random.Generator or int, optional
        For the sampled reliability.

    Returns
    -------
    Diagnosis
    """
    _check_admissible(admissible)
    with_reliability = as_flag(with_reliability, "with_reliability")
    structure = admissible.structure if structure is None else structure
    if structure != admissible.structure:
        raise InputError(
            f"structure {structure!r} differs from the admissible set's {admissible.structure!r}"
        )
    estimate = identify(structure, data, prior=prior, theta_init=theta_init)
    performance = admissible.performance(estimate.theta)
    hypothesis = "H0" if performance < admissible.threshold else "H1"
    reliability = None
    if with_reliability:
        reliability = admissible.reliability(estimate.theta, estimate.covariance, rng=rng)
    return Diagnosis(hypothesis, performance, estimate, reliability)


@dataclass(frozen=True)
class RateEstimate:
    """The probability of deciding H1 for one true system, with its sampling error.

    For a true system in D_adm it is the false-alarm rate 1 − Pr_H0 (8.4); outside,
    the detection rate Pr_H1 (8.5).

    Attributes
    ----------
    rate : float
        Fraction of runs (or samples) deciding H1.
    n : int
        Number of runs (or samples).
    standard_error : float
        Binomial standard error sqrt(p(1 − p)/n) at p = ``rate`` (floored at 1/n
        so that rate 0 or 1 keeps a nonzero error).
    performance : numpy.ndarray
        J(Ĝ, C) of every run.
    """

    rate: float
    n: int
    standard_error: float
    performance: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "rate": self.rate,
            "n": self.n,
            "standard_error": self.standard_error,
            "performance": self.performance.tolist(),
        }


def _rate(decisions: np.ndarray, performance: np.ndarray) -> RateEstimate:
    n = decisions.size
    rate = float(decisions.mean())
    error = max(np.sqrt(rate * (1.0 - rate) / n), 1.0 / n)
    return RateEstimate(rate, n, float(error), performance)


def diagnosis_rate(
    plant: Plant,
    admissible: AdmissibleSet,
    excitation: Callable[[np.random.Generator], np.ndarray] | Any,
    n_runs: int,
    *,
    seed: int = 0,
    theta_init: Any = None,
) -> RateEstimate:
    """Monte Carlo estimate of Pr{decide H1} for the true system ``plant``, (8.4)–(8.5).

    Run i draws its noise (and its excitation, if ``excitation`` is random) from
    child i of ``SeedSequence(seed)``, simulates the loop [C(θ_com) G0] of
    ``admissible.controller`` (u = r − C y), identifies in the full-order
    ``admissible.structure`` and applies (8.3) with the refined supremum.

    Parameters
    ----------
    plant : Plant
        The true system (G0, H0, σ_e²) at diagnosis time.
    admissible : AdmissibleSet
    excitation : array_like or callable
        r_det, the same record in every run, or ``excitation(rng) -> r``.
    n_runs : int
        Number of runs (≥ 1).
    seed : int
        Root seed.
    theta_init : array_like, optional
        Start of every identification (default: the true θ0, which avoids the
        local minima of the search without changing the minimiser near θ0).

    Returns
    -------
    RateEstimate
    """
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant must be a Plant, got {type(plant).__name__}")
    _check_admissible(admissible)
    n_runs = as_count(n_runs, "n_runs", 1)
    seed = as_count(seed, "seed", 0)
    start = plant.theta if theta_init is None else plant.structure.check_theta(theta_init)
    fixed = None if callable(excitation) else as_float_array(excitation, "excitation")
    children = np.random.SeedSequence(seed).spawn(n_runs)
    decisions = np.empty(n_runs, dtype=bool)
    performance = np.empty(n_runs)
    for index, child in enumerate(children):
        rng = np.random.default_rng(child)
        r = fixed if fixed is not None else as_float_array(excitation(rng), "excitation(rng)")
        data = simulate(plant, r, controller=admissible.controller, rng=rng)
        estimate = identify(plant.structure, data, theta_init=start)
        performance[index] = admissible.performance(estimate.theta)
        decisions[index] = performance[index] >= admissible.threshold
    return _rate(decisions, performance)


def predicted_rate(
    admissible: AdmissibleSet,
    theta: Any,
    information: Any,
    n_samples: int = 20000,
    *,
    rng: np.random.Generator | int | None = None,
) -> RateEstimate:
    """Pr{G(θ̂) ∉ D_adm} for θ̂ ~ N(θ, information⁻¹), by sampling (Bombois (2013) §8.2.2,
    (8.10)–(8.11)).

    Parameters
    ----------
    admissible : AdmissibleSet
    theta : array_like, shape (k,)
        θ0 (or its two-scenario stand-in θ_H0/θ_H1 when designing).
    information : array_like, shape (k, k)
        I(θ0, Φ_r,det), e.g. from :func:`casadi_oed.information_matrix` (6.6).
    n_samples : int
    rng : numpy.random.Generator or int, optional

    Returns
    -------
    RateEstimate
        Membership is decided on the grid of ``admissible`` (no refinement).
    """
    _check_admissible(admissible)
    theta = admissible.structure.check_theta(theta)
    information = as_float_array(information, "information", ndim=2)
    if information.shape != (theta.size, theta.size):
        raise DimensionError(f"information must be {theta.size}x{theta.size}")
    # An indefinite matrix has no Gaussian: numpy would warn and sample anyway.
    covariance = inverse_of_positive_definite(information, "information")
    n_samples = as_count(n_samples, "n_samples", 1)
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    samples = generator.multivariate_normal(theta, covariance, size=n_samples)
    curve = admissible.performance_curve(samples).max(axis=1)
    outside = ~((curve < admissible.threshold) & admissible.is_stabilised(samples))
    return _rate(outside, curve)
