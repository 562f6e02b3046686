"""The short-data design loop: scale an asymptotic design until it validates with probability α.

The least costly design of Bombois (2013) §7.2 rests on the asymptotic covariance
(6.7) and on the ellipsoid centred at θ_init; an experiment of N samples validates
the controller on the identified U(θ̂_N) only with some probability
(:func:`~casadi_oed.finite_sample.validation_probability`). This loop starts from the
asymptotic design and multiplies its excitation power (or its length N) by a scale
s until that probability reaches α.

Stopping rule. Each scale's probability is estimated with
:class:`~casadi_oed.finite_sample.RunSettings` runs and its Clopper–Pearson interval
decides: the lower bound >= α *certifies* the scale, the upper bound < α *rejects*
it; while the interval straddles α the runs are doubled, up to ``max_runs``, after
which the scale counts as rejected (only certified scales are ever returned). The
scale is bracketed by multiplying by ``growth`` from s = 1 (downwards if s = 1 is
already certified), then bisected geometrically until the certified and the
rejected scales are within a factor 1 + ``rtol``; the answer is the smallest
certified scale. Every scale uses the same seed (common random numbers), so the
estimates along the sequence differ by the scale, not by the noise. The interval
of the answer is a per-scale interval: several scales were looked at, so its
level is not a joint guarantee over the sequence (a fresh Monte Carlo run of the
answer, another seed, is the honest final check).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..checks import check_fields, count, known_fields, number, optional
from ..criteria import Criterion
from ..design import Design, RobustPerformanceConstraint
from ..errors import InputTypeError
from ..uncertainty import Ellipsoid
from .probability import (
    RunSettings,
    ScaleBy,
    ValidationProbability,
    _estimate,
    as_scale_by,
    probability_check,
    scale_design,
    validation_trial,
)

__all__ = ["ScalingSettings", "ScalingStep", "ShortDataDesign", "short_data_design"]


@known_fields
@dataclass(frozen=True)
class ScalingSettings:
    """The target and the search of :func:`short_data_design`.

    Parameters
    ----------
    alpha : float or None
        Target validation probability; None takes the constraint's α.
    by : ScaleBy or {"power", "samples"}
        Scale the excitation power (the cost) or the length N.
    growth : float
        Bracketing factor, > 1.
    rtol : float
        Bisection stops when certified / rejected scale <= 1 + rtol (> 0).
    max_scale : float
        The bracket never goes beyond this factor (or below its inverse), > 1.
    max_runs : int or None
        Runs an undecided estimate may grow to (doubling); None: 4 × n_runs.
    """

    alpha: float | None = None
    by: ScaleBy = ScaleBy.POWER
    growth: float = 2.0
    rtol: float = 0.1
    max_scale: float = 64.0
    max_runs: int | None = None

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "alpha": optional(number(lower=0.0, upper=1.0, lower_open=True, upper_open=True)),
                "growth": number(lower=1.0, lower_open=True),
                "rtol": number(lower=0.0, lower_open=True),
                "max_scale": number(lower=1.0, lower_open=True),
                "max_runs": optional(count(1)),
            },
        )
        object.__setattr__(self, "by", as_scale_by(self.by))


@dataclass(frozen=True)
class ScalingStep:
    """One scale the loop looked at.

    Attributes
    ----------
    scale : float
    cost : float
        J_r of the scaled design.
    n_samples : int
        N of the scaled design.
    probability : ValidationProbability
    decision : str
        ``"meets"``, ``"fails"`` or ``"undecided"`` (after the maximum runs: rejected).
    """

    scale: float
    cost: float
    n_samples: int
    probability: ValidationProbability
    decision: str

    @property
    def certified(self) -> bool:
        """The lower confidence bound reached α."""
        return self.decision == "meets"


@dataclass(frozen=True)
class ShortDataDesign:
    """The result of :func:`short_data_design`.

    Attributes
    ----------
    design : Design
        The smallest certified scaled design (its check is the validation probability);
        the largest scale tried when none was certified.
    scale : float
        Its scale.
    steps : tuple of ScalingStep
        Every scale evaluated, in order.
    alpha : float
        The target.
    by : ScaleBy
    reached : bool
        Whether a certified scale was found within ``max_scale``.
    base : Design
        The asymptotic design the loop started from.
    """

    design: Design
    scale: float
    steps: tuple[ScalingStep, ...]
    alpha: float
    by: ScaleBy
    reached: bool
    base: Design = field(repr=False)

    @property
    def probability(self) -> ValidationProbability:
        """The estimate at the returned scale."""
        return next(step.probability for step in self.steps if step.scale == self.scale)

    def criterion(self) -> Criterion:
        """Validation probability >= α at the returned scale, with the cost against the start."""
        step = next(step for step in self.steps if step.scale == self.scale)
        base = self.steps[0]
        detail = (
            f"scale {self.scale:.4g} by {self.by.value}: cost {step.cost:.4g} "
            f"(start {base.cost:.4g}), N = {step.n_samples}; "
            + step.probability.criterion(self.alpha).detail
        )
        return Criterion("short-data design", self.reached and step.certified, detail)

    def table(self) -> str:
        """The sequence of (scale, cost, N, probability, interval, decision) as text."""
        lines = ["scale      cost        N   validated   probability  interval          decision"]
        for step in self.steps:
            p = step.probability
            lines.append(
                f"{step.scale:<10.4g} {step.cost:<10.4g} {step.n_samples:<5d} "
                f"{p.validated:>4d}/{p.n_runs:<5d}  {p.probability:.3f}        "
                f"[{p.interval[0]:.3f}, {p.interval[1]:.3f}]    {step.decision}"
            )
        return "\n".join(lines)


@dataclass
class _Search:
    """Evaluates scales with growing runs and records the steps."""

    design: Design
    constraint: RobustPerformanceConstraint
    prior: Ellipsoid | None
    settings: ScalingSettings
    runs: RunSettings
    alpha: float
    steps: list[ScalingStep] = field(default_factory=list)

    def estimate(self, scaled: Design) -> ValidationProbability:
        trial = validation_trial(scaled, self.constraint, self.prior)
        limit = self.settings.max_runs or 4 * self.runs.n_runs
        total = self.runs
        estimate = _estimate(trial, total, np.random.SeedSequence(self.runs.seed))
        batch = 1
        while estimate.decision(self.alpha) == "undecided" and estimate.n_runs < limit:
            more = min(estimate.n_runs, limit - estimate.n_runs)
            extra = RunSettings(
                n_runs=more,
                confidence=self.runs.confidence,
                seed=self.runs.seed,
                n_jobs=self.runs.n_jobs,
                progress=self.runs.progress,
            )
            # batch b's runs use SeedSequence(seed, spawn_key=(b, i)): disjoint from batch 0's (i,)
            seed = np.random.SeedSequence(self.runs.seed, spawn_key=(batch,))
            estimate = estimate.combined(_estimate(trial, extra, seed))
            batch += 1
        return estimate

    def certified(self, scale: float) -> bool:
        scaled = scale_design(self.design, scale, self.settings.by)
        estimate = self.estimate(scaled)
        decision = estimate.decision(self.alpha)
        self.steps.append(ScalingStep(scale, scaled.cost, scaled.n_samples, estimate, decision))
        return decision == "meets"


def _bracket(search: _Search) -> tuple[float | None, float | None]:
    """(rejected, certified) scales around the answer; None where the bracket hit its limit."""
    growth, limit = search.settings.growth, search.settings.max_scale
    if search.certified(1.0):
        certified, scale = 1.0, 1.0 / growth
        while scale >= 1.0 / limit:
            if not search.certified(scale):
                return scale, certified
            certified, scale = scale, scale / growth
        return None, certified
    rejected, scale = 1.0, growth
    while scale <= limit:
        if search.certified(scale):
            return rejected, scale
        rejected, scale = scale, scale * growth
    return rejected, None


def short_data_design(
    design: Design,
    constraint: RobustPerformanceConstraint,
    *,
    prior: Ellipsoid | None = None,
    settings: ScalingSettings | None = None,
    runs: RunSettings | None = None,
) -> ShortDataDesign:
    """Scale an asymptotic design until its validation probability reaches α (module docstring).

    Parameters
    ----------
    design : Design
        The asymptotic least costly design (scale 1), e.g. with Bombois (2013)'s
        radius (``radius_factor=SEED_RADIUS_FACTOR``).
    constraint : RobustPerformanceConstraint
        The validation criterion (measure, controller, γ, ω, α of U).
    prior : Ellipsoid, optional
        The model's uncertainty the true system is drawn from (default: θ_init).
    settings : ScalingSettings, optional
        Target α, power or N, growth, tolerance, limits.
    runs : RunSettings, optional
        Runs per scale, seed, processes, interval level (default 300 runs).

    Returns
    -------
    ShortDataDesign
        The smallest certified scaled design and the sequence of
        (scale, cost, probability, interval). Warns (RuntimeWarning) and returns
        ``reached=False`` when no scale up to ``max_scale`` is certified.
    """
    settings = ScalingSettings() if settings is None else settings
    runs = RunSettings() if runs is None else runs
    if not isinstance(settings, ScalingSettings):
        raise InputTypeError(f"settings must be a ScalingSettings, got {type(settings).__name__}")
    if not isinstance(runs, RunSettings):
        raise InputTypeError(f"runs must be a RunSettings, got {type(runs).__name__}")
    validation_trial(design, constraint, prior)  # checks the inputs before any run
    alpha = constraint.alpha if settings.alpha is None else settings.alpha
    search = _Search(design, constraint, prior, settings, runs, alpha)
    rejected, certified = _bracket(search)
    if certified is None:
        warnings.warn(
            f"no scale up to max_scale={settings.max_scale} reached validation probability "
            f"{alpha} (lower confidence bound); returning the largest scale tried",
            RuntimeWarning,
            stacklevel=2,
        )
        return _result(search, 1.0 if rejected is None else rejected, reached=False)
    if rejected is not None:
        while certified / rejected > 1.0 + settings.rtol:
            middle = float(np.sqrt(rejected * certified))
            if search.certified(middle):
                certified = middle
            else:
                rejected = middle
    return _result(search, certified, reached=True)


def _result(search: _Search, scale: float, *, reached: bool) -> ShortDataDesign:
    step = next(step for step in search.steps if step.scale == scale)
    scaled = scale_design(search.design, scale, search.settings.by)
    scaled.checks.append(probability_check(step.probability, search.alpha))
    return ShortDataDesign(
        scaled,
        scale,
        tuple(search.steps),
        search.alpha,
        search.settings.by,
        reached,
        search.design,
    )
