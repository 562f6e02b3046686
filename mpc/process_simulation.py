"""The true plant of a process closed loop and the loop itself.

:class:`ProcessSimulator` integrates a :class:`~mpc.process_model.ProcessModel`
(the plant: its own parameters, possibly not the controller's) over one sampling
interval with the input held (CVODES, IDAS for a DAE, tolerance 1e-10 as do-mpc's
simulator template), and returns the measurement y = h(x, z, u, p) + e with
optional Gaussian noise e of a given standard deviation per output (seeded).
:func:`run_process_loop` drives controller and plant for T steps, with full state
feedback or an estimator, and returns a :class:`~mpc.process_log.ProcessLog`.
A failed solve is recorded (or raised, per
:class:`~mpc.process_settings.FailurePolicy`); an exception inside a step
raises :class:`ProcessLoopError` carrying the log of the steps before.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import as_count, as_float_array, as_number
from casadi_oed.errors import DimensionError, InputError, InputTypeError, OEDError, SolverError

from .process_controller import ProcessMPC
from .process_log import ProcessLog
from .process_model import ProcessModel
from .process_settings import FailurePolicy

__all__ = ["ProcessLoopError", "ProcessSimulator", "run_process_loop"]


class ProcessLoopError(OEDError, RuntimeError):
    """A process closed loop stopped at a step; ``log`` holds the steps before it.

    Attributes
    ----------
    log : ProcessLog
        The partial log (``log.error`` says why it stopped).
    step : int
        The step that failed.
    """

    def __init__(self, message: str, log: ProcessLog, step: int) -> None:
        super().__init__(message)
        self.log = log
        self.step = step


class ProcessSimulator:
    """The true plant: ``reset(x0)``, then ``step(u) -> y`` once per sampling interval.

    Parameters
    ----------
    model : ProcessModel
        The plant model.
    t_step : float
        Sampling interval (unused by a discrete-time model).
    p : array_like, optional
        The plant's parameters (default: the model's nominal values).
    noise : array_like, optional
        Standard deviation of the measurement noise per output (default none).
    seed : int, optional
        Seed of the noise generator.
    tolerance : float
        Relative and absolute tolerance of CVODES/IDAS.
    """

    def __init__(
        self,
        model: ProcessModel,
        t_step: float,
        *,
        p: Any = None,
        noise: Any = None,
        seed: int | None = None,
        tolerance: float = 1e-10,
    ) -> None:
        if not isinstance(model, ProcessModel):
            raise InputTypeError(f"model must be a ProcessModel, got {type(model).__name__}")
        self.model = model
        self.t_step = as_number(t_step, "t_step", lower=0.0, lower_open=True)
        self.p = model.parameters_or_nominal(p)
        self.noise = np.zeros(model.n_outputs)
        if noise is not None:
            given = as_float_array(noise, "noise", None)
            self.noise = (
                np.full(model.n_outputs, float(given.ravel()[0]))
                if given.size == 1
                else model.check(given, "y", "noise")
            )
        if np.any(self.noise < 0):
            raise InputError(f"noise must be standard deviations >= 0, got {self.noise}")
        self.seed = None if seed is None else as_count(seed, "seed")
        self._step = model.step_function(self.t_step, tolerance=tolerance)
        self._output = model.functions["output"]
        self._z_solver = self._algebraic_solver()
        self.reset(np.zeros(model.n_states))

    def _algebraic_solver(self) -> ca.Function | None:
        """z from 0 = g(x, z, u, p) (Newton's method), for the DAE's outputs."""
        model = self.model
        if not model.n_algebraic:
            return None
        s = model.symbols
        residual = ca.Function(
            "residual",
            [s["z"], ca.vertcat(s["x"], s["u"], s["p"])],
            [model.expressions["algebraic"]],
        )
        return ca.rootfinder("algebraic", "newton", residual)

    @property
    def n_inputs(self) -> int:
        """Number of inputs of the plant."""
        return self.model.n_inputs

    @property
    def n_outputs(self) -> int:
        """Number of measured outputs."""
        return self.model.n_outputs

    def reset(self, x0: Any, *, z0: Any = None) -> None:
        """Start again from state ``x0`` (and algebraic guess ``z0``); the noise restarts."""
        self.x = self.model.check(x0, "x", "x0")
        self.z = np.zeros(self.model.n_algebraic) if z0 is None else self.model.check(z0, "z", "z0")
        self.time = 0.0
        self.rng = np.random.default_rng(self.seed)

    def measure(self, u: np.ndarray) -> np.ndarray:
        """y = h(x, z, u, p) + e at the current state."""
        if self._z_solver is not None:
            self.z = np.asarray(self._z_solver(self.z, np.concatenate([self.x, u, self.p]))).ravel()
        y = np.asarray(self._output(self.x, self.z, u, self.p)).ravel()
        return y + self.noise * self.rng.standard_normal(y.size)

    def step(self, u: Any) -> np.ndarray:
        """Apply ``u`` over one interval; the measurement at the new state (with u held)."""
        u = self.model.check(u, "u", "u")
        try:
            x = np.asarray(self._step(self.x, u, self.p)).ravel()
        except RuntimeError as error:
            raise SolverError(
                f"the plant's integrator failed at t = {self.time:g} with u = {u}: {error}",
                "cvodes",
                "integration failed",
            ) from error
        if not np.all(np.isfinite(x)):
            raise SolverError(
                f"the plant's state became non-finite at t = {self.time:g}", "cvodes", "non-finite"
            )
        self.x, self.time = x, self.time + self.t_step
        return self.measure(u)


def _bounds_of(controller: ProcessMPC) -> dict[str, Any]:
    con, sizes = controller.constraints, controller.model.sizes
    bounds = {}
    for key, item, group in (("x", con.states, "x"), ("u", con.inputs, "u")):
        if item is not None:
            bounds[key] = item.vectors(sizes[group], key)
    return bounds


def run_process_loop(
    controller: ProcessMPC,
    plant: ProcessSimulator,
    steps: int,
    *,
    x0: Any,
    estimator: Callable[[np.ndarray, np.ndarray], Any] | None = None,
    p: Any = None,
) -> ProcessLog:
    """Closed loop of ``controller`` on ``plant`` for ``steps`` sampling intervals.

    Parameters
    ----------
    controller : ProcessMPC
    plant : ProcessSimulator
        Reset to ``x0`` first.
    steps : int
        T ≥ 1.
    x0 : array_like
        Initial state of the plant.
    estimator : callable, optional
        ``estimator(y, u_previous) -> x̂`` the state given to the controller, or
        ``-> (x̂, p̂)`` with the parameter estimate the controller then predicts with (a
        multi-stage MPC moves its scenario set to centre p̂); default: full state
        feedback (the plant's true state, as do-mpc's ``StateFeedback``).
    p : array_like, optional
        The parameters the controller predicts with when the estimator gives none
        (default: the model's nominal; a multi-stage MPC: its scenarios).

    Returns
    -------
    ProcessLog
        A failed solve is recorded (``success`` False, IPOPT's status) and its input
        applied; with ``FailurePolicy.RAISE`` it raises instead.

    Raises
    ------
    ProcessLoopError
        When a step raises (or fails under ``FailurePolicy.RAISE``); ``.log`` keeps the
        steps before.
    """
    if not isinstance(controller, ProcessMPC):
        raise InputTypeError(f"controller must be a ProcessMPC, got {type(controller).__name__}")
    if not isinstance(plant, ProcessSimulator):
        raise InputTypeError(f"plant must be a ProcessSimulator, got {type(plant).__name__}")
    if (plant.model.n_states, plant.n_inputs) != (controller.n_states, controller.n_inputs):
        raise DimensionError(
            f"plant has {plant.model.n_states} states and {plant.n_inputs} inputs but controller "
            f"has {controller.n_states} states and {controller.n_inputs} inputs"
        )
    if estimator is not None and not callable(estimator):
        raise InputTypeError(f"estimator must be callable or None, got {type(estimator).__name__}")
    steps = as_count(steps, "steps", 1)
    plant.reset(x0)
    rows: list[dict[str, Any]] = []
    details = {
        "names": {k: list(controller.model.names[k]) for k in ("x", "u", "y")},
        "units": {k: list(controller.model.units[k]) for k in ("x", "u", "y")},
        "bounds": _bounds_of(controller),
    }
    sizes = controller.model.sizes
    y = plant.measure(controller.u_previous)
    for t in range(steps):
        try:
            rows.append(_one_step(controller, plant, y, estimator, p))
        except Exception as error:
            log = ProcessLog.from_rows(rows, sizes, **details, error=f"step {t}: {error}")
            raise ProcessLoopError(
                f"the closed loop stopped at step {t}: {error}", log, t
            ) from error
        row = rows[-1]
        if not row["success"] and controller.settings.on_failure is FailurePolicy.RAISE:
            message = f"the solve at step {t} failed with status {row['status']!r}"
            log = ProcessLog.from_rows(rows, sizes, **details, error=message)
            raise ProcessLoopError(message, log, t) from SolverError(
                message, "ipopt", row["status"]
            )
        y = plant.step(row["u"])
    return ProcessLog.from_rows(rows, sizes, **details)


def _one_step(
    controller: ProcessMPC, plant: ProcessSimulator, y: np.ndarray, estimator: Any, p: Any
) -> dict[str, Any]:
    x_true = plant.x.copy()
    x_hat = x_true if estimator is None else estimator(y, controller.u_previous)
    if isinstance(x_hat, tuple):
        if len(x_hat) != 2:
            raise InputTypeError(
                f"estimator must return x̂ or a pair (x̂, p̂), got a tuple of {len(x_hat)}"
            )
        x_hat, p = x_hat
    result = controller.step(x_hat, p=p)
    return {
        "time": plant.time,
        "x": x_true,
        "y": y,
        "u": result.u,
        "x_estimate": np.asarray(x_hat, dtype=float).ravel(),
        "solve_time": result.solve_time,
        "cpu_time": result.cpu_time,
        "iterations": result.iterations,
        "success": result.success,
        "objective": result.objective,
        "penalty": result.penalty,
        "max_violation": result.max_violation,
        "status": result.status,
    }
