"""The validation probability of a designed experiment, by Monte Carlo over the model's uncertainty.

A least costly design (Bombois (2013) §7.2) guarantees the robust-performance
criterion (7.5) on the ellipsoid it predicts, centred at θ_init, with the asymptotic
covariance (6.7). What the user meets is different: one experiment of N samples, a
model θ̂_N identified from it, and the controller validated on the identified
ellipsoid U(θ̂_N) (6.8) with :func:`~casadi_oed.robustness.validate_controller` —
the check of Bombois (2013) §6.2.2. Whether that succeeds is random; this module
estimates its probability: each run draws the true system (θ_init, or from the
current estimate's ellipsoid), the excitation and the noise, identifies, and
validates. The runs go through :func:`~casadi_oed.montecarlo.run_monte_carlo`
(parallel, seeded: run i always gets the same generator, so two designs compared
with the same seed see the same noise, common random numbers).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
from scipy import stats

from ..checks import as_count, as_number, check_fields, count, flag, known_fields, number, optional
from ..criteria import Criterion
from ..design import ConstraintCheck, Design, RobustPerformanceConstraint
from ..errors import (
    DimensionError,
    InputError,
    InputTypeError,
    NotInformativeError,
    SolverError,
    UnstableModelError,
)
from ..experiment import Plant, simulate
from ..identification import identify
from ..information import information_matrix
from ..montecarlo import run_monte_carlo
from ..robustness import validate_controller
from ..spectra import DesignedSpectrum
from ..structures import PolynomialStructure
from ..uncertainty import Ellipsoid, UncertaintyRegion

__all__ = [
    "RunSettings",
    "ScaleBy",
    "ValidationProbability",
    "binomial_interval",
    "scale_design",
    "validation_probability",
]

#: Draws of the true system tried before giving up on a prior with unstable members.
_DRAWS = 1000


class ScaleBy(Enum):
    """What the short-data loop scales: the excitation power or the length N."""

    POWER = "power"
    SAMPLES = "samples"


def as_scale_by(value: Any, name: str = "by") -> ScaleBy:
    """A :class:`ScaleBy` from itself or its value (``"power"``, ``"samples"``)."""
    if isinstance(value, ScaleBy):
        return value
    allowed = [member.value for member in ScaleBy]
    if not isinstance(value, str):
        raise InputTypeError(f"{name} must be a ScaleBy or one of {allowed}, got {value!r}")
    try:
        return ScaleBy(value)
    except ValueError as error:
        raise InputError(f"{name}={value!r} is not allowed; allowed: {allowed}") from error


@known_fields
@dataclass(frozen=True)
class RunSettings:
    """How many Monte Carlo runs, where, and the level of the binomial interval.

    Parameters
    ----------
    n_runs : int
        Runs per probability estimate, >= 1.
    confidence : float
        Two-sided level of the Clopper–Pearson interval, in (0, 1).
    seed : int
        Root seed of :func:`~casadi_oed.montecarlo.run_monte_carlo`, >= 0.
    n_jobs : int or None
        Processes (None: all cores; 1: serially in this process).
    progress : bool
        Show the progress bar.
    """

    n_runs: int = 300
    confidence: float = 0.95
    seed: int = 0
    n_jobs: int | None = None
    progress: bool = False

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "n_runs": count(1),
                "confidence": number(lower=0.0, upper=1.0, lower_open=True, upper_open=True),
                "seed": count(0),
                "n_jobs": optional(count(1)),
                "progress": flag(),
            },
        )


def binomial_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Clopper–Pearson interval of a binomial probability (exact, conservative).

    Parameters
    ----------
    successes, trials : int
        0 <= successes <= trials, trials >= 1.
    confidence : float
        Two-sided level in (0, 1).

    Returns
    -------
    tuple of float
        (lower, upper): P(p < lower) and P(p > upper) are each at most (1 − confidence)/2.
    """
    trials = as_count(trials, "trials", 1)
    successes = as_count(successes, "successes", 0)
    if successes > trials:
        raise InputError(f"successes must be <= trials = {trials}, got {successes}")
    level = as_number(
        confidence, "confidence", lower=0.0, upper=1.0, lower_open=True, upper_open=True
    )
    tail = (1.0 - level) / 2.0
    lower = 0.0 if successes == 0 else stats.beta.ppf(tail, successes, trials - successes + 1)
    upper = (
        1.0 if successes == trials else stats.beta.ppf(1 - tail, successes + 1, trials - successes)
    )
    return float(lower), float(upper)


@dataclass(frozen=True)
class ValidationProbability:
    """P(the controller validates on the identified ellipsoid), estimated by Monte Carlo.

    Attributes
    ----------
    validated : int
        Runs in which the controller validated.
    n_runs : int
        Runs counted (an identification that fails counts as not validated).
    confidence : float
        Level of :attr:`interval`.
    interval : tuple of float
        Clopper–Pearson interval of the probability.
    failed_identifications : int
        Runs whose identification raised (counted as not validated).
    """

    validated: int
    n_runs: int
    confidence: float
    interval: tuple[float, float]
    failed_identifications: int = 0

    @property
    def probability(self) -> float:
        """The estimate validated / n_runs."""
        return self.validated / self.n_runs

    @property
    def standard_error(self) -> float:
        """√(p(1 − p)/n) of the estimate."""
        p = self.probability
        return float(np.sqrt(p * (1.0 - p) / self.n_runs))

    def decision(self, alpha: float) -> str:
        """``"meets"`` (lower bound >= α), ``"fails"`` (upper bound < α) or ``"undecided"``."""
        alpha = as_number(alpha, "alpha", lower=0.0, upper=1.0, lower_open=True, upper_open=True)
        if self.interval[0] >= alpha:
            return "meets"
        return "fails" if self.interval[1] < alpha else "undecided"

    def criterion(self, alpha: float) -> Criterion:
        """The verdict "validation probability >= α" (None while undecided)."""
        verdict = {"meets": True, "fails": False, "undecided": None}[self.decision(alpha)]
        low, high = self.interval
        detail = (
            f"{self.validated}/{self.n_runs} = {self.probability:.3f} ± {self.standard_error:.3f}"
            f", {self.confidence:.0%} interval [{low:.3f}, {high:.3f}] against α = {alpha}"
        )
        return Criterion("validation probability", verdict, detail)

    def combined(self, other: ValidationProbability) -> ValidationProbability:
        """The estimate over the runs of both (independent runs of the same experiment)."""
        validated, runs = self.validated + other.validated, self.n_runs + other.n_runs
        return ValidationProbability(
            validated,
            runs,
            self.confidence,
            binomial_interval(validated, runs, self.confidence),
            self.failed_identifications + other.failed_identifications,
        )


@dataclass(frozen=True)
class _Trial:
    """One run: true system, experiment, identification, validation (picklable)."""

    design: Design
    measure: Any
    controller: Any
    omega: np.ndarray
    gamma: np.ndarray
    alpha: float
    prior: Ellipsoid | None

    def true_system(self, rng: np.random.Generator) -> Plant:
        structure, variance = self.design.structure, self.design.noise_variance
        if self.prior is None:
            return Plant(structure, self.design.theta_init, variance)
        factor = np.linalg.cholesky(self.prior.covariance)
        for _ in range(_DRAWS):  # N(θ̂, P) restricted to the ellipsoid and to stable plants
            theta = self.prior.center + factor @ rng.standard_normal(self.prior.dimension)
            if self.prior.contains(theta):
                try:
                    return Plant(structure, theta, variance)
                except UnstableModelError:
                    continue
        raise UnstableModelError(f"no stable plant in {_DRAWS} draws from the prior ellipsoid")

    def __call__(self, rng: np.random.Generator, index: int) -> dict[str, Any]:
        plant = self.true_system(rng)
        r = self.design.realize(rng=rng)
        data = simulate(plant, r, controller=self.design.controller_id, rng=rng)
        try:
            estimate = identify(self.design.structure, data)
        except (NotInformativeError, SolverError):
            return {"validated": False, "identified": False}
        region = UncertaintyRegion(estimate.ellipsoid(self.alpha), self.design.structure)
        report = validate_controller(
            region, self.controller, self.omega, self.gamma, measure=self.measure
        )
        return {"validated": bool(report.passed), "identified": True}


@dataclass(frozen=True)
class _Nominal:
    """The two fields of a design context that a constraint's γ(ω) reads."""

    structure: PolynomialStructure
    theta: np.ndarray


def _check_inputs(design: Any, constraint: Any, prior: Any) -> None:
    if not isinstance(design, Design):
        raise InputTypeError(f"design must be a casadi_oed Design, got {type(design).__name__}")
    if not isinstance(constraint, RobustPerformanceConstraint):
        raise InputTypeError(
            f"constraint must be the RobustPerformanceConstraint the controller is validated "
            f"against, got {type(constraint).__name__}"
        )
    if prior is not None:
        if not isinstance(prior, Ellipsoid):
            raise InputTypeError(f"prior must be an Ellipsoid or None, got {type(prior).__name__}")
        if prior.dimension != design.structure.n_params:
            raise DimensionError(
                f"prior must have dimension {design.structure.n_params} (the design's "
                f"parameters), got {prior.dimension}"
            )


def validation_trial(
    design: Design, constraint: RobustPerformanceConstraint, prior: Ellipsoid | None = None
) -> _Trial:
    """The picklable trial ``trial(rng, index) -> {"validated", "identified"}`` of one run.

    Parameters
    ----------
    design, constraint, prior
        As in :func:`validation_probability`.

    Returns
    -------
    callable
        For :func:`~casadi_oed.montecarlo.run_monte_carlo`.
    """
    _check_inputs(design, constraint, prior)
    omega = np.asarray(constraint.omega, dtype=float)
    gamma = constraint.bound(_Nominal(design.structure, design.theta_init), omega)
    return _Trial(
        design, constraint.measure, constraint.controller, omega, gamma, constraint.alpha, prior
    )


def validation_probability(
    design: Design,
    constraint: RobustPerformanceConstraint,
    *,
    prior: Ellipsoid | None = None,
    settings: RunSettings | None = None,
) -> ValidationProbability:
    """P(one experiment of ``design`` validates the controller), by Monte Carlo.

    Each run draws the true system, realises the designed excitation
    (:meth:`Design.realize`, ``design.n_samples`` samples), simulates the
    experiment (open or closed loop as designed), identifies θ̂_N (6.4) and
    validates ``constraint.controller`` on U(θ̂_N) at level ``constraint.alpha``
    against γ(ω) on ``constraint.omega`` (:func:`~casadi_oed.validate_controller`):
    the criterion the design guarantees asymptotically on the ellipsoid around θ_init.

    Parameters
    ----------
    design : Design
        The experiment (spectrum, N, setting, C_id, σ_e², structure, θ_init).
    constraint : RobustPerformanceConstraint
        Measure, controller, γ(ω), frequencies and α of the validation.
    prior : Ellipsoid, optional
        The model's own uncertainty: true systems drawn from N(center, P) restricted
        to this ellipsoid (and to stable plants). By default the true system is
        θ_init, the design's own assumption.
    settings : RunSettings, optional
        Runs, seed, processes and interval level (default 300 runs, seed 0, all cores).

    Returns
    -------
    ValidationProbability
        The count, its Clopper–Pearson interval and :meth:`~ValidationProbability.decision`.
    """
    trial = validation_trial(design, constraint, prior)
    settings = RunSettings() if settings is None else settings
    if not isinstance(settings, RunSettings):
        raise InputTypeError(f"settings must be a RunSettings, got {type(settings).__name__}")
    return _estimate(trial, settings, np.random.SeedSequence(settings.seed))


def _estimate(
    trial: _Trial, settings: RunSettings, seed: np.random.SeedSequence
) -> ValidationProbability:
    result = run_monte_carlo(
        trial,
        settings.n_runs,
        seed=seed,
        n_jobs=settings.n_jobs,
        progress=settings.progress,
        raise_on_failure=True,
    )
    validated = int(np.count_nonzero(result.stack("validated")))
    failed = int(np.count_nonzero(~result.stack("identified").astype(bool)))
    interval = binomial_interval(validated, settings.n_runs, settings.confidence)
    return ValidationProbability(validated, settings.n_runs, settings.confidence, interval, failed)


def scale_design(design: Design, scale: float, by: ScaleBy | str = ScaleBy.POWER) -> Design:
    """The design with its spectrum (or its length N) multiplied by ``scale``.

    ``ScaleBy.POWER`` multiplies Φ_r, hence the cost J_r (linear in Φ_r, (7.3));
    ``ScaleBy.SAMPLES`` multiplies N (rounded up; J_r, a power, is unchanged). The
    information P⁻¹ (6.6) is recomputed for the scaled experiment. The checks of
    the original design do not carry over: the result has none until a check
    (e.g. the short-data loop's validation probability) is attached.

    Parameters
    ----------
    design : Design
    scale : float
        > 0.
    by : ScaleBy or {"power", "samples"}

    Returns
    -------
    Design
    """
    if not isinstance(design, Design):
        raise InputTypeError(f"design must be a casadi_oed Design, got {type(design).__name__}")
    scale = as_number(scale, "scale", lower=0.0, lower_open=True)
    by = as_scale_by(by)
    spectrum, cost, n_samples = design.spectrum, design.cost, design.n_samples
    if by is ScaleBy.POWER:
        spectrum = DesignedSpectrum(spectrum.parametrization, scale * spectrum.coefficients)
        cost = scale * cost
    else:
        n_samples = int(np.ceil(scale * n_samples - 1e-9))
    experiment = design.experiment.with_samples(n_samples)
    solver = {"name": "scaled", "scale": scale, "by": by.value, "from": design.solver}
    return dataclasses.replace(
        design,
        spectrum=spectrum,
        cost=float(cost),
        n_samples=n_samples,
        information=information_matrix(experiment, spectrum),
        checks=[],
        solver=solver,
    )


def probability_check(estimate: ValidationProbability, alpha: float) -> ConstraintCheck:
    """The estimate as a design check: ratio α / lower bound (≤ 1: certified)."""
    low = estimate.interval[0]
    ratio = np.inf if low == 0.0 else alpha / low
    details = {
        "probability": estimate.probability,
        "interval": list(estimate.interval),
        "n_runs": estimate.n_runs,
        "confidence": estimate.confidence,
    }
    return ConstraintCheck("validation probability", float(ratio), low >= alpha, details=details)
