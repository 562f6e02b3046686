"""Closed-loop simulation: a short loop over a :class:`mpc.Simulator` and a controller.

One step of :func:`simulate_closed_loop` at time t:

1. the controller gets y(t) (or y − G_init r under stealth excitation) and the
   reference preview r_ref(t+1), ..., and returns u(t); an excitation r(t), if
   any, is part of u(t): added in the classical setting (the controller is told
   with ``set_applied_input``), or by the :class:`mpc.Stealth` wrapper — the one
   way to run a stealth experiment;
2. u(t), r(t), what the controller saw and its solver record go into the
   :class:`mpc.ClosedLoopLog`;
3. every observer (:mod:`mpc.observers`: the information collected,
   re-identification, the user's) is called with ``observe(t, log)``;
4. the simulator applies u(t) and returns y(t+1).

A run starts from a reset controller: its ``reset()`` (if it has one) is called
first, so the same object run twice gives the same run (an :class:`mpc.MPC` keeps
its current θ, the last :meth:`~mpc.MPC.update_parameters`, which is the model and
not its state). ``ClosedLoopSettings(reset_controller=False)`` continues from the
controller's state instead (e.g. one set with ``MPC.reset(state=...)``).

An exception in the middle of a run does not lose it: the error raised carries
the steps done so far as ``error.log`` (a casadi_oed error is re-raised with the
attribute added; any other is wrapped in :class:`ClosedLoopError`). A loop that
diverges — y or u non-finite or beyond ``ClosedLoopSettings.divergence_bound``
in magnitude — stops with :class:`DivergenceError` (a ClosedLoopError, so it
carries the log too) at the first such step, instead of running on to overflow.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tqdm import tqdm

from casadi_oed.checks import (
    as_count,
    check_fields,
    check_keys,
    flag,
    known_fields,
    number,
    optional,
)
from casadi_oed.errors import DimensionError, InputError, InputTypeError, OEDError

from .controller import MPC
from .dimensions import check_shapes
from .information import InformationTracker
from .linear import DiscreteFilter, as_controller, excitation_in_slack, input_bounds_of
from .log import LOG_ARRAYS, ClosedLoopLog
from .observers import InformationRecorder, Observer, Reidentification, Reidentifier
from .simulator import Simulator
from .stealth import Stealth
from .validation import as_signal

__all__ = [
    "LOG_ARRAYS",
    "ClosedLoopError",
    "ClosedLoopSettings",
    "DivergenceError",
    "Reidentification",
    "leakage",
    "simulate_closed_loop",
]


class ClosedLoopError(OEDError, RuntimeError):
    """A closed-loop simulation stopped by an error that is not a casadi_oed one.

    Attributes
    ----------
    log : ClosedLoopLog
        The steps completed before the error.
    """

    def __init__(self, message: str, log: ClosedLoopLog) -> None:
        super().__init__(message)
        self.log = log


class DivergenceError(ClosedLoopError):
    """The closed loop diverged: y or u non-finite or beyond the divergence bound.

    Attributes
    ----------
    log : ClosedLoopLog
        The steps completed before the divergent one.
    step : int
        The step at which it was detected.
    signal : str
        "y" or "u".
    value : float
        The offending value.
    """

    def __init__(
        self, message: str, log: ClosedLoopLog, *, step: int, signal: str, value: float
    ) -> None:
        super().__init__(message, log)
        self.step, self.signal, self.value = step, signal, value


@known_fields
@dataclass(frozen=True)
class ClosedLoopSettings:
    """How :func:`simulate_closed_loop` runs and records a loop.

    Parameters
    ----------
    sampling_time : float, optional
        Ts > 0 in s, recorded in the log (and its :meth:`~mpc.ClosedLoopLog.dataset`).
    metadata : dict
        Stored in the log (text keys).
    progress : bool
        Show a progress bar (tqdm, on stderr).
    divergence_bound : float or None
        |y| or |u| above it (or non-finite) stops the run with
        :class:`DivergenceError`; None: only non-finite values do. The default
        10⁹ is far beyond any physical signal of the cases and far below
        overflow.
    reset_controller : bool
        Call the controller's ``reset()`` before the first step (the module
        docstring); False continues from its current state.
    """

    sampling_time: float | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    progress: bool = False
    divergence_bound: float | None = 1e9
    reset_controller: bool = True

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "sampling_time": optional(number(lower=0.0, lower_open=True)),
                "progress": flag(),
                "divergence_bound": optional(number(lower=0.0, lower_open=True)),
                "reset_controller": flag(),
            },
        )
        object.__setattr__(self, "metadata", check_keys(self.metadata, "metadata", self.metadata))


class _AddedExcitation:
    """u(t) = C[y](t) + r_a(t): the classical setting (the controller sees y, and is told u).

    r_a is r clipped to the controller's slack (:func:`mpc.linear.excitation_in_slack`:
    the bounds are physical). With r = 0 this is the bare controller.
    """

    def __init__(self, controller: Any, excitation: np.ndarray) -> None:
        self.controller, self.excitation = controller, excitation
        self.bounds = input_bounds_of(controller)
        self.preview = int(getattr(controller, "preview", 1))
        self._t = 0
        self.last_feedback = self.last_excitation = self.last_controller_output = 0.0

    @property
    def last_solution(self) -> Any:
        return getattr(self.controller, "last_solution", None)

    def step(self, y: float, reference: Any) -> float:
        output = float(self.controller.step(y, reference))
        applied = excitation_in_slack(self.excitation[self._t], output, self.bounds)
        u = output + applied
        if applied != 0.0 and callable(getattr(self.controller, "set_applied_input", None)):
            self.controller.set_applied_input(u)
        self._t += 1
        self.last_feedback, self.last_excitation, self.last_controller_output = y, applied, output
        return u

    def reset(self) -> None:
        """Restart the excitation and reset the controller (if it can be)."""
        self._t = 0
        self.last_feedback = self.last_excitation = self.last_controller_output = 0.0
        if callable(getattr(self.controller, "reset", None)):
            self.controller.reset()

    def metadata(self) -> dict[str, Any]:
        return {}


def _series(value: Any, n: int, name: str, extra: int = 0) -> np.ndarray:
    """A signal of at least n + extra samples (scalars held, short arrays padded)."""
    array = as_signal(value, name)
    if array.size == 1:
        return np.full(n + extra, array[0])
    if array.size < n:
        raise DimensionError(f"{name} has {array.size} samples, the simulation needs {n}")
    if array.size < n + extra:
        array = np.concatenate([array, np.full(n + extra - array.size, array[-1])])
    return array


def _loop(controller: Any, excitation: Any, n: int) -> Any:
    """The controller with its excitation: a Stealth wrapper, or r added to its output."""
    loop = as_controller(controller)
    if isinstance(loop, Stealth):
        if excitation is not None:
            raise InputError(
                "excitation is given twice: the controller is a Stealth wrapper with its own r; "
                "pass excitation=None"
            )
        return loop
    r = np.zeros(n) if excitation is None else as_signal(excitation, "excitation")
    return _AddedExcitation(loop, np.concatenate([r, np.zeros(max(0, n - r.size))])[:n])


def _observers(
    loop: Any, information: Any, reidentify: Any, observers: Sequence[Any]
) -> list[Observer]:
    """Information first (read before a re-identification changes θ), then the others."""
    inner = loop.controller
    own = isinstance(inner, MPC) and inner.information is not None
    found: list[Observer] = []
    if information is not None:
        found.append(InformationRecorder(information, advance=True))
    elif own:
        found.append(InformationRecorder(inner.information.tracker, advance=False))
    if reidentify is not None:
        found.append(Reidentifier(reidentify, inner))
    for index, observer in enumerate(observers):
        if not callable(getattr(observer, "observe", None)):
            raise InputTypeError(
                f"observers[{index}] must have a method observe(step, log), "
                f"got {type(observer).__name__}"
            )
        found.append(observer)
    return found


def _check_divergence(
    log: ClosedLoopLog, t: int, signal: str, value: float, bound: float | None
) -> None:
    """Stop a loop whose y or u is non-finite or beyond ``bound`` (module docstring)."""
    if np.isfinite(value) and (bound is None or abs(value) <= bound):
        return
    limit = "" if bound is None else f" or |{signal}| > divergence_bound={bound:g}"
    raise DivergenceError(
        f"the closed loop diverged at step {t}: {signal} = {value!r} (non-finite{limit}); "
        f"the log holds the {t} steps before (error.log)",
        log.head(t),
        step=t,
        signal=signal,
        value=float(value),
    )


def _record(log: ClosedLoopLog, t: int, loop: Any, u: float) -> None:
    log.u[t], log.r[t] = u, loop.last_excitation
    log.feedback[t], log.controller_output[t] = loop.last_feedback, loop.last_controller_output
    solution = loop.last_solution
    if solution is not None:
        log.status[t], log.fallback[t] = solution.status, solution.fallback
        log.success[t], log.iterations[t] = solution.success, solution.iterations
        log.output_slack[t] = solution.output_slack
        log.information_slack[t] = solution.information_slack


def simulate_closed_loop(
    plant: Any,
    controller: Any,
    n_steps: int,
    *,
    reference: Any = 0.0,
    noise: Any = None,
    noise_variance: float | None = None,
    rng: np.random.Generator | int | None = None,
    excitation: Any = None,
    information: InformationTracker | None = None,
    reidentify: Reidentification | None = None,
    observers: Sequence[Observer] = (),
    settings: ClosedLoopSettings | None = None,
) -> ClosedLoopLog:
    """Run ``controller`` on ``plant`` for ``n_steps`` samples.

    Parameters
    ----------
    plant : casadi_oed.Plant, PredictionModel or control.TransferFunction
        The true system (LTI polynomial, state space, CasADi nonlinear, or a
        discrete transfer function G with white output noise), simulated by a
        :class:`mpc.Simulator`. It must be strictly proper.
    controller : MPC, Stealth, LinearController, or any ``(y, reference) -> u``
        A :class:`mpc.Stealth` wrapper runs a stealth experiment (its own r).
    n_steps : int
    reference : float or array_like
        r_ref(t), t = 0, 1, ...; held after its end. The controller at t gets
        r_ref(t+1), ..., r_ref(t+P), P its ``preview`` (1 by default).
    noise : array_like, shape (n_steps,), optional
        The noise realisation e (reproduces a run exactly).
    noise_variance : float, optional
        σ_e² when ``noise`` is not given (default: the Plant's, or 0 for a model);
        with ``noise``, the variance it was drawn with (recorded in the log).
    rng : numpy.random.Generator or int, optional
        Source of e when ``noise`` is not given and σ_e² > 0.
    excitation : array_like, optional
        r(t) added to the controller output (0 after its end), clipped to the
        controller's input bounds (:func:`mpc.linear.excitation_in_slack`: the
        bounds are physical); the log's ``r`` is the applied part.
    information : InformationTracker, optional
        Accumulate Σ ψψᵀ/σ² of the run (otherwise taken from the MPC's
        information constraint, if any).
    reidentify : Reidentification, optional
        Identify every K samples and update the MPC's model (none by default).
    observers : sequence of objects with ``observe(step, log)``
        Called after each step, after the information and re-identification.
    settings : ClosedLoopSettings, optional
        Ts, metadata and the progress bar.

    Returns
    -------
    ClosedLoopLog

    Raises
    ------
    InputError, InputTypeError, DimensionError
        Bad arguments, controller and plant of different dimensions, or a
        non-finite input; raised mid-run, the error carries ``log`` (the steps done).
    ClosedLoopError
        Any other error during the run, with ``log``.
    """
    settings = ClosedLoopSettings() if settings is None else settings
    if not isinstance(settings, ClosedLoopSettings):
        raise InputTypeError(
            f"settings must be a ClosedLoopSettings, got {type(settings).__name__}"
        )
    n = as_count(n_steps, "n_steps", 1)
    simulator = Simulator(
        plant,
        noise=noise,
        noise_variance=noise_variance,
        rng=rng,
        sampling_time=settings.sampling_time,
    )
    e = simulator.prepare(n)
    loop = _loop(controller, excitation, n)
    check_shapes(loop.controller, "controller", simulator, "plant")
    if settings.reset_controller:
        # Before the observers are built: an MPC's reset gives it a new information tracker.
        loop.reset()
    ref = _series(reference, n, "reference", extra=loop.preview + 1)
    found = _observers(loop, information, reidentify, observers)
    inner = loop.controller
    constraint = inner.information if isinstance(inner, MPC) else None
    log = ClosedLoopLog.empty(
        n,
        metadata=settings.metadata,
        sampling_time=simulator.sampling_time,
        noise_variance=simulator.noise_variance,
    )
    if constraint is not None:
        log.requirement = np.asarray(constraint.requirement)
    log.reference[:], log.noise[:] = ref[:n], e
    t, y = 0, simulator.reset()
    try:
        for t in tqdm(range(n), desc="closed loop", unit="step", disable=not settings.progress):
            _check_divergence(log, t, "y", y, settings.divergence_bound)
            clock = time.perf_counter()
            u = float(loop.step(y, ref[t + 1 : t + 1 + loop.preview]))
            log.solve_time[t] = time.perf_counter() - clock
            if not np.isfinite(u):
                raise InputError(f"the controller returned a non-finite input at step {t}: {u!r}")
            _check_divergence(log, t, "u", u, settings.divergence_bound)
            log.y[t] = y
            _record(log, t, loop, u)
            for observer in found:
                observer.observe(t, log)
            if t + 1 < n:
                y = simulator.step(u)
    except DivergenceError:
        raise
    except OEDError as error:
        error.log = log.head(t)
        raise
    except Exception as error:
        raise ClosedLoopError(
            f"the closed loop failed at step {t}: {error}", log.head(t)
        ) from error
    log.metadata.update(loop.metadata())
    return log


def leakage(excited: ClosedLoopLog, unexcited: ClosedLoopLog, g0: Any) -> dict[str, float]:
    """How much of r leaks into the loop under stealth excitation (Bombois (2013) §7.4).

    Compares a stealth-excited run with the unexcited run of the same noise:
    with G_init = G0, u − r = u_e and y − G0 r = y_e exactly; otherwise the
    differences measure the leakage (G0 − G_init) r seen by the controller.

    Returns
    -------
    dict
        ``input``: ‖(u − r) − u_e‖ / ‖r‖, ``output``: ‖(y − G0 r) − y_e‖ / ‖G0 r‖,
        and the maxima of both differences.
    """
    if excited.n_steps != unexcited.n_steps:
        raise DimensionError(
            f"the runs have {excited.n_steps} and {unexcited.n_steps} steps; they must match"
        )
    g0_filter = DiscreteFilter(g0)
    g0_r = np.array([g0_filter.step(value) for value in excited.r])
    du = excited.u - excited.r - unexcited.u
    dy = excited.y - g0_r - unexcited.y
    return {
        "input": float(np.linalg.norm(du) / max(np.linalg.norm(excited.r), 1e-300)),
        "output": float(np.linalg.norm(dy) / max(np.linalg.norm(g0_r), 1e-300)),
        "input_max": float(np.abs(du).max()),
        "output_max": float(np.abs(dy).max()),
    }
