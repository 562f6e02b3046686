"""Settings and results of the process MPC (frozen dataclasses, no option strings).

The optimal control problem of :class:`mpc.ProcessMPC` over N steps of length Δt is

    min  Σ_{k=0}^{N−1} [ ‖y_k − y_ref‖²_Q + ‖u_k − u_ref‖²_R + ‖u_k − u_{k−1}‖²_S + ℓ(x_k, u_k) ]
         + ‖x_N − x_ref‖²_P + m(x_N) + Σ ρ₁ ε + ρ₂ ε²
    s.t. x_0 = x(t), the model over each step (the transcription), u_{−1} the last input,
         hard bounds on x_1..x_N, z, u_k, y_k, u_k − u_{k−1},
         path constraints g(x_k, z_k, u_k, p) ≤ 0 (k = 0..N−1) and terminal ones at x_N,
         soft bounds and soft constraints relaxed by slacks ε ≥ 0 (one per row and stage),

with y_k = h(x_k, z_k, u_k, p). The L1 term ρ₁ ε is an exact penalty: when the
hard problem is feasible and ρ₁ exceeds the constraint's multiplier, the optimum
has ε = 0, so the soft bound holds exactly; the optional ρ₂ ε² smooths the
violation when it cannot be avoided.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from casadi_oed.checks import as_float_array, check_fields, count, flag, known_fields, number
from casadi_oed.checks import optional as optional_rule
from casadi_oed.errors import DimensionError, InputError, InputTypeError

from .validation import check_linear_solver

__all__ = [
    "Bounds",
    "FailurePolicy",
    "PathConstraint",
    "ProcessConstraints",
    "ProcessMPCSettings",
    "ProcessSolverSettings",
    "ProcessStep",
    "ProcessWeights",
    "References",
]


def _optional_array(value: Any, name: str) -> Any:
    if value is None:
        return None
    array = np.asarray(as_float_array(value, name, ndim=None), dtype=float)
    if array.ndim > 2:
        raise DimensionError(f"{name} must be a vector or a matrix, got shape {array.shape}")
    array.setflags(write=False)
    return array


def _optional_bound(value: Any, name: str) -> Any:
    """A bound vector: ±inf allowed (no bound), NaN and text refused."""
    if value is None:
        return None
    if isinstance(value, str | bytes) or (
        isinstance(value, list | tuple) and any(isinstance(v, str | bytes) for v in value)
    ):
        raise InputTypeError(f"{name} must be numbers (±inf for none), got text {value!r}")
    try:
        array = np.atleast_1d(np.asarray(value, dtype=float)).copy()
    except (TypeError, ValueError) as error:
        raise InputTypeError(f"{name} must be numbers, got {type(value).__name__}") from error
    if array.ndim != 1:
        raise DimensionError(f"{name} must be a vector, got shape {array.shape}")
    if np.any(np.isnan(array)):
        raise InputError(f"{name} contains NaN; use ±inf for no bound")
    array.setflags(write=False)
    return array


def fit_vector(value: Any, size: int, name: str, fill: float) -> np.ndarray:
    """``value`` (None, a scalar or a vector of ``size``) as a vector of ``size``."""
    if value is None:
        return np.full(size, fill)
    array = np.asarray(value, dtype=float).ravel()
    if array.size == 1:
        return np.full(size, float(array[0]))
    if array.size != size:
        raise DimensionError(f"{name} has shape {np.shape(value)} but expected ({size},)")
    return array.copy()


def fit_weight(value: Any, size: int, name: str) -> np.ndarray:
    """A weight (None, scalar, vector of ``size`` or ``size`` × ``size``) as a PSD matrix."""
    if value is None:
        return np.zeros((size, size))
    array = np.asarray(value, dtype=float)
    if array.ndim == 2 and array.shape != (size, size):
        raise DimensionError(f"{name} has shape {array.shape} but expected ({size}, {size})")
    matrix = array if array.ndim == 2 else np.diag(fit_vector(array, size, name, 0.0))
    symmetric = 0.5 * (matrix + matrix.T)
    if not np.allclose(matrix, matrix.T) or np.linalg.eigvalsh(symmetric).min() < -1e-12:
        raise InputError(f"{name} must be symmetric positive semidefinite")
    return symmetric


class FailurePolicy(enum.Enum):
    """What the closed loop does when a solve does not succeed."""

    #: Record the failed step (status in the log) and apply the solver's last iterate.
    RECORD = "record"
    #: Raise :class:`mpc.ProcessLoopError` carrying the log up to that step.
    RAISE = "raise"


@known_fields
@dataclass(frozen=True)
class Bounds:
    """Lower and upper bounds per channel (None: unbounded; ±inf entries for none).

    A scalar applies to every channel; otherwise one entry per channel of the group.
    """

    lower: Any = None
    upper: Any = None

    def __post_init__(self) -> None:
        check_fields(self, {"lower": _optional_bound, "upper": _optional_bound})

    def vectors(self, size: int, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) as vectors of ``size``; an error if lower > upper."""
        lower = fit_vector(self.lower, size, f"{name}.lower", -np.inf)
        upper = fit_vector(self.upper, size, f"{name}.upper", np.inf)
        if np.any(lower > upper):
            raise InputError(f"{name} must have lower <= upper, got {lower} and {upper}")
        return lower, upper


@known_fields
@dataclass(frozen=True)
class PathConstraint:
    """lower ≤ g(x, z, u, p) ≤ upper at every stage (path) or at x_N (terminal).

    Parameters
    ----------
    expression : casadi.SX or casadi.MX
        g in the model's symbols (``model.symbols``); a terminal constraint may use x and p only.
    lower, upper : float or array_like
        Bounds per row (default −inf ≤ g ≤ 0).
    soft : bool
        Relax with a slack per row and stage, penalised by ``penalty`` ε + ``quadratic`` ε².
    penalty, quadratic : float
        ρ₁ > 0 (exact L1 penalty) and ρ₂ ≥ 0.
    name : str
        Used in logs and messages.
    """

    expression: Any
    lower: Any = -np.inf
    upper: Any = 0.0
    soft: bool = False
    penalty: float = 1e3
    quadratic: float = 0.0
    name: str = "g"

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "lower": _optional_bound,
                "upper": _optional_bound,
                "soft": flag(),
                "penalty": number(lower=0.0, lower_open=True),
                "quadratic": number(lower=0.0),
            },
        )
        if not isinstance(self.name, str) or not self.name:
            raise InputTypeError(f"name must be non-empty text, got {self.name!r}")


@known_fields
@dataclass(frozen=True)
class ProcessConstraints:
    """Hard and soft bounds and general constraints of :class:`mpc.ProcessMPC`.

    Parameters
    ----------
    states, algebraic, inputs, outputs : Bounds, optional
        Hard bounds on x (at x_1..x_N and, with ``bound_collocation_points``, inside each
        step), z, u and y.
    rates : Bounds, optional
        Hard bounds on u_k − u_{k−1} (the first against the input applied last).
    soft_states, soft_outputs : Bounds, optional
        Soft bounds on x_1..x_N and on y_0..y_{N−1}, relaxed by slacks.
    soft_penalty, soft_quadratic : float
        ρ₁ > 0 and ρ₂ ≥ 0 of the soft bounds (every row).
    path, terminal : tuple of PathConstraint
        General constraints at every stage k = 0..N−1 and at x_N.
    """

    states: Bounds | None = None
    algebraic: Bounds | None = None
    inputs: Bounds | None = None
    outputs: Bounds | None = None
    rates: Bounds | None = None
    soft_states: Bounds | None = None
    soft_outputs: Bounds | None = None
    soft_penalty: float = 1e3
    soft_quadratic: float = 0.0
    path: tuple[PathConstraint, ...] = ()
    terminal: tuple[PathConstraint, ...] = ()

    def __post_init__(self) -> None:
        for name in (
            "states",
            "algebraic",
            "inputs",
            "outputs",
            "rates",
            "soft_states",
            "soft_outputs",
        ):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Bounds):
                raise InputTypeError(f"{name} must be a Bounds or None, got {type(value).__name__}")
        check_fields(
            self,
            {"soft_penalty": number(lower=0.0, lower_open=True), "soft_quadratic": number(lower=0)},
        )
        for name in ("path", "terminal"):
            value = getattr(self, name)
            if isinstance(value, PathConstraint):
                value = (value,)
            if not isinstance(value, tuple | list) or not all(
                isinstance(item, PathConstraint) for item in value
            ):
                raise InputTypeError(f"{name} must be a tuple of PathConstraint, got {value!r}")
            object.__setattr__(self, name, tuple(value))


@known_fields
@dataclass(frozen=True)
class ProcessWeights:
    """Weights of the tracking cost (a scalar, a vector per channel, or a matrix).

    Parameters
    ----------
    outputs : Q on y_k − y_ref, k = 0..N−1 (p channels).
    terminal : P on x_N − x_ref (n channels).
    inputs : R on u_k − u_ref (m channels).
    rates : S on u_k − u_{k−1} (m channels).
    """

    outputs: Any = None
    terminal: Any = None
    inputs: Any = None
    rates: Any = None

    def __post_init__(self) -> None:
        check_fields(
            self, {name: _optional_array for name in ("outputs", "terminal", "inputs", "rates")}
        )


@known_fields
@dataclass(frozen=True)
class References:
    """Set points: y_ref (p), x_ref (n, for the terminal cost), u_ref (m); None: zeros."""

    outputs: Any = None
    states: Any = None
    inputs: Any = None

    def __post_init__(self) -> None:
        check_fields(self, {name: _optional_array for name in ("outputs", "states", "inputs")})


@known_fields
@dataclass(frozen=True)
class ProcessSolverSettings:
    """IPOPT settings of :class:`mpc.ProcessMPC` (its output silenced).

    Parameters
    ----------
    tolerance, acceptable_tolerance : float
        ``ipopt.tol`` and ``ipopt.acceptable_tol`` (IPOPT's defaults 1e-8, 1e-6).
    max_iterations : int
        ``ipopt.max_iter`` (IPOPT's default 3000).
    max_cpu_time : float or None
        ``ipopt.max_cpu_time`` in seconds.
    linear_solver : str
        ``ipopt.linear_solver``.
    warm_start : bool
        Start each solve from the previous solution (otherwise from x(t) and u(t−1) held).
    shift : bool
        With ``warm_start``, shift the previous solution by one step first.
    warm_start_duals : bool
        Also pass the previous multipliers with ``ipopt.warm_start_init_point`` (and
        IPOPT's warm-start bound pushes at 1e-9, so the previous point is kept).
    barrier_start : float or None
        ``ipopt.mu_init`` (IPOPT's default 0.1); a small value with ``warm_start_duals``
        starts the barrier near where the previous solve ended.
    """

    tolerance: float = 1e-8
    acceptable_tolerance: float = 1e-6
    max_iterations: int = 3000
    max_cpu_time: float | None = None
    linear_solver: str = "mumps"
    warm_start: bool = True
    shift: bool = False
    warm_start_duals: bool = False
    barrier_start: float | None = None

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "tolerance": number(lower=0.0, lower_open=True),
                "acceptable_tolerance": number(lower=0.0, lower_open=True),
                "max_iterations": count(0),
                "max_cpu_time": optional_rule(number(lower=0.0, lower_open=True)),
                "linear_solver": check_linear_solver,
                "warm_start": flag(),
                "shift": flag(),
                "warm_start_duals": flag(),
                "barrier_start": optional_rule(number(lower=0.0, lower_open=True)),
            },
        )

    def options(self) -> dict[str, Any]:
        """The ``nlpsol`` options."""
        options: dict[str, Any] = {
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
        if self.warm_start_duals:
            options["ipopt.warm_start_init_point"] = "yes"
            for push in (
                "bound_push",
                "bound_frac",
                "slack_bound_push",
                "slack_bound_frac",
                "mult_bound_push",
            ):
                options[f"ipopt.warm_start_{push}"] = 1e-9
        if self.barrier_start is not None:
            options["ipopt.mu_init"] = float(self.barrier_start)
        return options


@known_fields
@dataclass(frozen=True)
class ProcessMPCSettings:
    """Horizon, sampling time, scaling and solver of :class:`mpc.ProcessMPC`.

    Parameters
    ----------
    horizon : int
        N ≥ 1 steps.
    t_step : float
        Δt > 0 (the model's time unit); unused by a discrete-time model.
    state_scale, input_scale, algebraic_scale : array_like, optional
        Typical magnitudes: the NLP's variables are x/σ_x, u/σ_u, z/σ_z and the model
        defects are divided by σ_x (do-mpc's ``mpc.scaling``).
    bound_collocation_points : bool
        Hard state bounds also at the points inside each step.
    solver : ProcessSolverSettings
    on_failure : FailurePolicy
        What :func:`mpc.run_process_loop` does with a failed solve.
    robust_horizon : int
        R, 1 ≤ R ≤ N, of a multi-stage MPC (one with scenarios): the inputs u_0..u_{R−1}
        are shared by every scenario branch (non-anticipativity); R = 1 is do-mpc's
        ``n_robust = 1``. Each branch keeps its parameters over the whole horizon, so
        R > 1 means the scenario is revealed only after R steps (more cautious), not
        do-mpc's tree of ``n_robust = R`` whose parameters may switch at every
        branching (S^R branches). Unused by the nominal MPC.
    """

    horizon: int = 20
    t_step: float = 1.0
    state_scale: Any = None
    input_scale: Any = None
    algebraic_scale: Any = None
    bound_collocation_points: bool = True
    solver: ProcessSolverSettings = field(default_factory=ProcessSolverSettings)
    on_failure: FailurePolicy = FailurePolicy.RECORD
    robust_horizon: int = 1

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "horizon": count(1),
                "robust_horizon": count(1),
                "t_step": number(lower=0.0, lower_open=True),
                "state_scale": _optional_array,
                "input_scale": _optional_array,
                "algebraic_scale": _optional_array,
                "bound_collocation_points": flag(),
            },
        )
        for name in ("state_scale", "input_scale", "algebraic_scale"):
            value = getattr(self, name)
            if value is not None and np.any(value <= 0):
                raise InputError(f"{name} must be positive, got {value}")
        if self.robust_horizon > self.horizon:
            raise InputError(
                f"robust_horizon must lie in 1..horizon = {self.horizon}, got {self.robust_horizon}"
            )
        if not isinstance(self.solver, ProcessSolverSettings):
            raise InputTypeError(
                f"solver must be a ProcessSolverSettings, got {type(self.solver).__name__}"
            )
        if not isinstance(self.on_failure, FailurePolicy):
            raise InputTypeError(
                f"on_failure must be a FailurePolicy (RECORD or RAISE), got {self.on_failure!r}"
            )


@dataclass(frozen=True)
class ProcessStep:
    """One solve of :class:`mpc.ProcessMPC`.

    Attributes
    ----------
    u : numpy.ndarray, shape (m,)
        The input to apply now, u_0.
    states : numpy.ndarray, shape (N + 1, n)
        The predicted states x_0..x_N.
    inputs : numpy.ndarray, shape (N, m)
        The planned inputs.
    success : bool
        IPOPT's ``success``.
    status : str
        IPOPT's return status.
    iterations : int
    solve_time, cpu_time : float
        Wall and CPU time of the solver call (s).
    objective : float
    penalty : float
        The soft-constraint part of the objective, Σ ρ₁ ε + ρ₂ ε².
    max_violation : float
        The largest slack ε over the horizon (0 when every soft bound holds).
    scenario_states : numpy.ndarray or None, shape (S, N + 1, n)
        A multi-stage MPC's predicted states in every scenario branch (``states`` is the
        first branch's); None for the nominal MPC.
    """

    u: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time: float
    cpu_time: float
    objective: float
    penalty: float
    max_violation: float
    scenario_states: np.ndarray | None = None
