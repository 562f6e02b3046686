"""Settings and results of :mod:`mpc` (frozen dataclasses, no option strings).

:class:`SolverSettings` and :class:`MPCSettings` configure :class:`mpc.MPC`;
:class:`MPCSolution` records one of its steps; :class:`InformationSettings`
(with the enumerations :class:`PSDFormulation` and :class:`Pacing`) configures
:class:`mpc.InformationConstraint` — see :mod:`mpc.information` for what the
options mean.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from casadi_oed.checks import check_fields, count, flag, known_fields, number, optional
from casadi_oed.errors import InputError, InputTypeError

from .validation import as_bounds, check_linear_solver

__all__ = [
    "InformationSettings",
    "MPCSettings",
    "MPCSolution",
    "PSDFormulation",
    "Pacing",
    "Sensitivities",
    "SolverMethod",
    "SolverSettings",
]


class SolverMethod(enum.Enum):
    """Which solver :class:`MPC` uses for its problem without the information constraint."""

    #: A QP solver (qpOASES, :mod:`mpc.qp`) when that problem is a convex QP
    #: (a prediction affine in u), IPOPT otherwise.
    AUTO = "auto"
    #: IPOPT always (told its Hessian and Jacobians are constant for a QP).
    NLP = "nlp"


@known_fields
@dataclass(frozen=True)
class SolverSettings:
    """Solver settings of :class:`MPC`: IPOPT's, and when to use a QP solver (output silenced).

    Parameters
    ----------
    tolerance, acceptable_tolerance : float
        ``ipopt.tol`` and ``ipopt.acceptable_tol``.
    max_iterations : int
        ``ipopt.max_iter``.
    max_cpu_time : float or None
        ``ipopt.max_cpu_time`` in seconds (None: no limit).
    warm_start : bool
        Start from the shifted previous plan (otherwise from u(t−1) held).
    linear_solver : str
        ``ipopt.linear_solver`` (MUMPS ships with CasADi).
    method : SolverMethod
        AUTO (default): the plain MPC of a model affine in u as a QP (qpOASES,
        exact, hot-started; ``max_iterations`` bounds its working-set changes)
        and IPOPT for the rest; NLP: IPOPT for everything. The information
        constraint is always solved by IPOPT.
    """

    tolerance: float = 1e-8
    acceptable_tolerance: float = 1e-6
    max_iterations: int = 500
    max_cpu_time: float | None = None
    warm_start: bool = True
    linear_solver: str = "mumps"
    method: SolverMethod = SolverMethod.AUTO

    def __post_init__(self) -> None:
        if not isinstance(self.method, SolverMethod):
            raise InputTypeError(
                f"method must be a SolverMethod (SolverMethod.AUTO or SolverMethod.NLP), "
                f"got {self.method!r}"
            )
        check_fields(
            self,
            {
                "tolerance": number(lower=0.0, lower_open=True),
                "acceptable_tolerance": number(lower=0.0, lower_open=True),
                "max_iterations": count(0),
                "max_cpu_time": optional(number(lower=0.0, lower_open=True)),
                "warm_start": flag(),
                # IPOPT's answer to a linear solver it lacks is Invalid_Option on the first
                # solve and a crash of the process on the next: refuse it here.
                "linear_solver": check_linear_solver,
            },
        )

    def options(self, quadratic: bool) -> dict[str, Any]:
        """The ``nlpsol`` options."""
        options: dict[str, Any] = {
            "expand": True,
            "print_time": False,
            "error_on_fail": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.tol": self.tolerance,
            "ipopt.acceptable_tol": self.acceptable_tolerance,
            "ipopt.max_iter": int(self.max_iterations),
            "ipopt.linear_solver": self.linear_solver,
        }
        if self.max_cpu_time is not None:
            options["ipopt.max_cpu_time"] = float(self.max_cpu_time)
        if quadratic:
            options.update(
                {
                    "ipopt.hessian_constant": "yes",
                    "ipopt.jac_c_constant": "yes",
                    "ipopt.jac_d_constant": "yes",
                }
            )
        return options


@known_fields
@dataclass(frozen=True)
class MPCSettings:
    """Tracking MPC problem (see the module docstring for the cost).

    Parameters
    ----------
    prediction_horizon : int
        N_p ≥ 1.
    control_horizon : int or None
        N_c in [1, N_p] (None: N_p).
    output_weight : float
        q > 0 on (ŷ − r)².
    input_weight, input_target : float
        ρ_u ≥ 0 on (u − ū)².
    rate_weight : float
        ρ_Δ ≥ 0 on Δu² (Δu of the first move is u(t) − u(t−1)).
    input_bounds, output_bounds : (float, float)
        (lower, upper); ±inf for none. Output bounds are soft.
    rate_bounds : (float, float)
        (lower, upper) on each planned move u(t+i) − u(t+i−1), hard, with
        lower ≤ 0 ≤ upper (holding the input is always allowed); ±inf for none.
        E.g. (−r, 0) for monotone cooling at most r per sample.
    slack_weight, slack_quadratic_weight : float
        σ₁, σ₂ of the output-slack penalty.
    solver : SolverSettings
    """

    prediction_horizon: int = 10
    control_horizon: int | None = None
    output_weight: float = 1.0
    input_weight: float = 0.0
    input_target: float = 0.0
    rate_weight: float = 0.0
    input_bounds: tuple[float, float] = (-np.inf, np.inf)
    output_bounds: tuple[float, float] = (-np.inf, np.inf)
    rate_bounds: tuple[float, float] = (-np.inf, np.inf)
    slack_weight: float = 1e3
    slack_quadratic_weight: float = 1e3
    solver: SolverSettings = field(default_factory=SolverSettings)

    def __post_init__(self) -> None:
        rules = {
            "prediction_horizon": count(1),
            "control_horizon": optional(count(1)),
            "output_weight": number(lower=0.0, lower_open=True),
            "input_target": number(),
            "input_bounds": as_bounds,
            "output_bounds": as_bounds,
            "rate_bounds": as_bounds,
        }
        for name in ("input_weight", "rate_weight", "slack_weight", "slack_quadratic_weight"):
            rules[name] = number(lower=0.0)
        check_fields(self, rules)
        horizon, control = self.prediction_horizon, self.control_horizon
        if control is not None and control > horizon:
            raise InputError(
                f"control_horizon must be an integer in [1, prediction_horizon={horizon}] or "
                f"None, got {control!r}"
            )
        low_rate, high_rate = self.rate_bounds
        if not low_rate <= 0.0 <= high_rate:
            raise InputError(
                f"rate_bounds must be (lower, upper) with lower <= 0 <= upper, "
                f"got {self.rate_bounds!r}"
            )
        if not isinstance(self.solver, SolverSettings):
            raise InputTypeError(f"solver must be SolverSettings, got {type(self.solver).__name__}")

    @property
    def moves(self) -> int:
        """N_c (N_p when ``control_horizon`` is None)."""
        return int(self.control_horizon or self.prediction_horizon)


@dataclass
class MPCSolution:
    """One MPC step.

    Attributes
    ----------
    u : float
        The input applied (first planned move, clipped to the bounds).
    plan : numpy.ndarray, shape (N_c,)
        Planned moves u(t), ..., u(t+N_c−1).
    predicted_output : numpy.ndarray, shape (N_p,)
        ŷ(t+1), ..., ŷ(t+N_p) along the plan.
    output_slack : float
        Largest predicted output-bound violation along the plan (0 if none).
    information_slack : float
        s of the information constraint (nan when it was not active).
    status : str
        IPOPT's return status of the solve whose plan is used, "Solve_Succeeded"
        for a solved QP, "qpoases: " and its status for a failed one (or the
        fallback).
    success : bool
        Whether a solve succeeded (False: the previous plan was applied).
    fallback : str
        "" (none), "retry from the other start", "plain MPC" or "previous plan".
    solve_time : float
        Wall time of the whole step's solving, seconds.
    iterations : int
        IPOPT iterations (qpOASES working-set changes), summed over the attempts.
    cost : float
        NLP objective of the used plan (nan for the previous plan).
    information_active : bool
        Whether the information constraint was in the NLP.
    """

    u: float
    plan: np.ndarray
    predicted_output: np.ndarray
    output_slack: float
    information_slack: float
    status: str
    success: bool
    fallback: str
    solve_time: float
    iterations: int
    cost: float
    information_active: bool


class PSDFormulation(enum.Enum):
    """How the matrix inequality W ⪰ 0 enters the NLP."""

    #: Every principal minor of W ≥ 0 (2^k − 1 polynomial constraints; k ≤ 4).
    MINORS = "minors"
    #: W = L Lᵀ with L lower triangular, diag L ≥ 0 (k(k+1)/2 equalities).
    CHOLESKY = "cholesky"


class Pacing(enum.Enum):
    """How the requirement at the end of the window is brought into the horizon."""

    #: I_c + Σ_plan ψψᵀ/σ² ⪰ β(t) R with β(t) the fraction of the window that
    #: ends inside the horizon: the information must stay on a linear schedule.
    SCHEDULE = "schedule"
    #: I_c + φ(t) Σ_plan ψψᵀ/σ² ⪰ R, φ(t) = remaining / planned window samples:
    #: the remaining samples are assumed to add information at the planned rate.
    EXTRAPOLATE = "extrapolate"


class Sensitivities(enum.Enum):
    """How the planned sensitivities ψ(t+k) enter the NLP of the information constraint."""

    #: Propagated along the planned inputs inside the NLP: exact, but the NLP's
    #: Hessian then holds second derivatives of the whole sensitivity recursion.
    EXACT = "exact"
    #: ψ(t+k) linearised in the planned inputs at the step's start plan (the
    #: shifted previous plan, or it plus the dither) and kept fixed within the
    #: step, ψ ≈ ψ(u₀) + ∂ψ/∂u (u − u₀): a Gauss–Newton-like model of the
    #: information that is quadratic in u. The collected information is always
    #: the exact one (:class:`mpc.InformationTracker`), so a plan's error is
    #: corrected at the next step.
    LINEARISED = "linearised"


@known_fields
@dataclass(frozen=True)
class InformationSettings:
    """Settings of :class:`InformationConstraint`.

    Parameters
    ----------
    pacing : Pacing
        SCHEDULE (default) or EXTRAPOLATE (see the module docstring).
    slack_weight, slack_quadratic_weight : float
        ρ₁ and ρ₂ of the penalty ρ₁ s + ρ₂ s² on the relative shortfall s.
    formulation : PSDFormulation or None
        None: MINORS for k ≤ 3, CHOLESKY otherwise.
    dither : float or None
        Amplitude of the ±alternating start pattern; None: half the input range
        (1 if the inputs are unbounded).
    regularisation : float
        ε of the whitening T = (R + ε λ_max(R) I)^{-1/2} (R may be singular).
    backoff : float
        δ ≥ 0: the NLP targets (1 + δ) R (a soft constraint ends slightly short
        of its target when meeting it exactly costs more than the penalty).
    multistart : bool
        Solve from both starts (warm and dithered) at every step and keep the
        better local optimum (twice the work; escapes plateaus where the warm
        start is a poor local optimum of the non-convex problem).
    lead : float
        SCHEDULE pacing aims to meet the requirement after (1 − lead) N samples:
        a receding horizon plans excitation late in its horizon and then
        postpones it, so the realised information lags the plans; the last
        lead·N samples are the reserve that absorbs this lag.
    sensitivities : Sensitivities
        EXACT (default) or LINEARISED planned sensitivities (see
        :class:`Sensitivities`).
    """

    pacing: Pacing = Pacing.SCHEDULE
    slack_weight: float = 1e4
    slack_quadratic_weight: float = 1e4
    formulation: PSDFormulation | None = None
    dither: float | None = None
    regularisation: float = 1e-6
    backoff: float = 0.01
    lead: float = 0.1
    multistart: bool = False
    sensitivities: Sensitivities = Sensitivities.EXACT

    def __post_init__(self) -> None:
        if not isinstance(self.pacing, Pacing):
            raise InputTypeError(f"pacing must be a Pacing, got {self.pacing!r}")
        if not isinstance(self.sensitivities, Sensitivities):
            raise InputTypeError(
                "sensitivities must be a Sensitivities (Sensitivities.EXACT or "
                f"Sensitivities.LINEARISED), got {self.sensitivities!r}"
            )
        if self.formulation is not None and not isinstance(self.formulation, PSDFormulation):
            raise InputTypeError(
                f"formulation must be a PSDFormulation or None, got {self.formulation!r}"
            )
        check_fields(
            self,
            {
                "slack_weight": number(lower=0.0),
                "slack_quadratic_weight": number(lower=0.0),
                "dither": optional(number(lower=0.0, lower_open=True)),
                "regularisation": number(lower=0.0, upper=1.0, lower_open=True, upper_open=True),
                "backoff": number(lower=0.0),
                "lead": number(lower=0.0, upper=1.0, upper_open=True),
                "multistart": flag(),
            },
        )
