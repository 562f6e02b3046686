"""Sequential design: design → run → estimate → redesign, with the estimate's coverage tracked.

Bombois (2013) §9.2 in a loop. A preliminary experiment (the template) is run
on the plant (a simulated plant at θ₀ with Gaussian measurement noise) and
estimated; then in each round the next experiment is designed at the current
estimate θ̂ with the information so far as prior information (9.2), run on
the plant, and θ is re-estimated from the new batch with the previous estimate
as Gaussian prior, P = (I_batch + P_prev⁻¹)⁻¹ (the recursive form of (9.1)–(9.2),
exact for a linear model). A round *covers* θ₀ when
(θ̂ − θ₀)ᵀ P⁻¹ (θ̂ − θ₀) ≤ χ²_level(k): over many runs the fraction covered
should be the level, within its binomial standard error √(level(1 − level)/n).
"""

from __future__ import annotations

import dataclasses
import functools
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import as_count, check_fields, count, known_fields, number
from ..errors import InputTypeError, SolverError
from ..identification import Estimate, Prior
from ..montecarlo import run_monte_carlo
from ..uncertainty import chi2_quantile
from .arguments import as_instance, as_optional
from .doe import DesignResult, DoESettings
from .estimation import Batch, EstimationSettings, estimate, simulate_batch
from .fisher import BatchExperiment
from .ode import ODEModel
from .optimal import optimal_design
from .space import DesignSpace

__all__ = [
    "CoverageStudy",
    "SequentialResult",
    "SequentialRound",
    "SequentialSettings",
    "sequential_coverage",
    "sequential_design",
]


@known_fields
@dataclass(frozen=True)
class SequentialSettings:
    """Rounds, coverage level and the settings of the design and the estimation.

    Parameters
    ----------
    n_rounds : int
        Designed experiments after the preliminary one.
    level : float
        Confidence level of the ellipsoid whose coverage is tracked.
    design : DoESettings
    estimation : EstimationSettings
    """

    n_rounds: int = 2
    level: float = 0.95
    design: DoESettings = field(default_factory=DoESettings)
    estimation: EstimationSettings = field(default_factory=EstimationSettings)

    def __post_init__(self) -> None:
        as_instance(self.design, "design", DoESettings)
        as_instance(self.estimation, "estimation", EstimationSettings)
        check_fields(
            self,
            {
                "n_rounds": count(1),
                "level": number(lower=0, upper=1, lower_open=True, upper_open=True),
            },
        )


@dataclass(frozen=True)
class SequentialRound:
    """One round: the design (None for the preliminary experiment), its batch, the estimate."""

    design: DesignResult | None
    batch: Batch
    estimate: Estimate
    covered: bool


@dataclass(frozen=True)
class SequentialResult:
    """Every round of a sequential design.

    Attributes
    ----------
    rounds : tuple of SequentialRound
        The preliminary experiment first.
    covered : numpy.ndarray of bool
        Whether each round's ellipsoid holds θ₀.
    """

    rounds: tuple[SequentialRound, ...]
    covered: np.ndarray

    @property
    def estimate(self) -> Estimate:
        """The last estimate."""
        return self.rounds[-1].estimate


def _covered(estimate: Estimate, theta_true: np.ndarray, threshold: float) -> bool:
    error = estimate.theta - theta_true
    return bool(error @ np.linalg.solve(estimate.covariance, error) <= threshold)


def _design_round(
    problem: tuple[Any, ...],
    start: Any,
    prior: np.ndarray,
    theta: np.ndarray,
    settings: DoESettings,
) -> DesignResult:
    """One round's design; if IPOPT fails, once more on the unit cube from the template.

    A loop must not stop at one unlucky start: the second attempt changes the
    two things that decide IPOPT's path, the start and the variables' scaling.
    """
    try:
        return optimal_design(
            *problem, start=start, prior_information=prior, theta=theta, settings=settings
        )
    except SolverError:
        scaled = dataclasses.replace(settings, scale_variables=not settings.scale_variables)
        return optimal_design(*problem, prior_information=prior, theta=theta, settings=scaled)


def sequential_design(
    model: ODEModel,
    template: BatchExperiment,
    space: DesignSpace | None = None,
    criterion: Any = "D",
    *,
    theta_true: Any = None,
    rng: np.random.Generator,
    settings: SequentialSettings | None = None,
) -> SequentialResult:
    """Run the design → run → estimate → redesign loop on a simulated plant at ``theta_true``.

    Parameters
    ----------
    model : ODEModel
        The model; its nominal θ is the first guess.
    template : BatchExperiment
        The preliminary experiment, and the template of every design.
    space, criterion
        As for :func:`~casadi_oed.nonlinear.optimal.optimal_design`.
    theta_true : array_like, optional
        The plant's θ₀ (the nominal θ by default).
    rng : numpy.random.Generator
        The measurement noise.
    settings : SequentialSettings, optional
    """
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    settings = as_optional(settings, "settings", SequentialSettings, SequentialSettings)
    theta_true = model.check_theta(theta_true)
    threshold = chi2_quantile(settings.level, model.n_params)
    batch = simulate_batch(model, template, theta_true, rng=rng)
    current = estimate(model, batch, settings=settings.estimation)
    rounds = [SequentialRound(None, batch, current, _covered(current, theta_true, threshold))]
    start = None
    for _ in range(settings.n_rounds):
        information = np.linalg.inv(current.covariance)
        design = _design_round(
            (model, template, space, criterion),
            start,
            0.5 * (information + information.T),
            current.theta,
            settings.design,
        )
        designed, experiment = design.models[0], design.experiments[0]
        batch = simulate_batch(designed, experiment, theta_true, rng=rng)
        prior = Prior(current.theta, information)
        current = estimate(
            designed, batch, theta_init=current.theta, prior=prior, settings=settings.estimation
        )
        rounds.append(
            SequentialRound(design, batch, current, _covered(current, theta_true, threshold))
        )
        start = design.point
    return SequentialResult(tuple(rounds), np.array([r.covered for r in rounds]))


@dataclass(frozen=True)
class CoverageStudy:
    """Coverage of the sequential design's ellipsoids over independent runs.

    Attributes
    ----------
    covered : numpy.ndarray of bool, shape (n_runs, n_rounds + 1)
    level : float
    failures : dict of int to str
        Runs that failed (their error), left out of the fractions.
    """

    covered: np.ndarray
    level: float
    failures: dict[int, str]

    @property
    def fraction(self) -> np.ndarray:
        """Fraction covered per round."""
        return self.covered.mean(axis=0)

    @property
    def standard_error(self) -> float:
        """Binomial standard error √(level(1 − level)/n) of a fraction."""
        return float(np.sqrt(self.level * (1 - self.level) / self.covered.shape[0]))


@functools.lru_cache(maxsize=4)
def _model_from(description: str) -> ODEModel:
    """One model per process and description: its compiled integrators serve every run."""
    return ODEModel.from_dict(json.loads(description))


def _coverage_trial(spec: dict[str, Any], rng: np.random.Generator, index: int) -> dict[str, Any]:
    model = _model_from(spec["model"])
    result = sequential_design(
        model,
        spec["template"],
        spec["space"],
        spec["criterion"],
        theta_true=spec["theta_true"],
        rng=rng,
        settings=spec["settings"],
    )
    return {"covered": result.covered.astype(float), "theta": result.estimate.theta}


def sequential_coverage(
    model: ODEModel,
    template: BatchExperiment,
    space: DesignSpace | None = None,
    criterion: Any = "D",
    *,
    n_runs: int = 100,
    seed: int = 0,
    n_jobs: int = 1,
    theta_true: Any = None,
    settings: SequentialSettings | None = None,
) -> CoverageStudy:
    """:func:`sequential_design` ``n_runs`` times (through the Monte Carlo engine), coverage
    per round."""
    settings = as_optional(settings, "settings", SequentialSettings, SequentialSettings)
    n_runs = as_count(n_runs, "n_runs", 1)
    spec = {
        "model": json.dumps(as_instance(model, "model", ODEModel).to_dict()),
        "template": as_instance(template, "template", BatchExperiment),
        "space": space,
        "criterion": criterion,
        "theta_true": model.check_theta(theta_true),
        "settings": settings,
    }
    runs = run_monte_carlo(
        functools.partial(_coverage_trial, spec),
        n_runs,
        seed=seed,
        n_jobs=n_jobs,
        progress=False,
        retries=0,
    )
    failures = {int(i): text.strip().splitlines()[-1] for i, text in runs.failures.items()}
    return CoverageStudy(runs.stack("covered") > 0.5, settings.level, failures)
