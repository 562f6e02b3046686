"""A loop of plant, state estimator and input policy: the estimators beside full state feedback.

:func:`run_with_estimator` drives a plant (an :class:`mpc.EstimationModel` of the
truth, e.g. CVODES at tight tolerance, measuring the channels the estimator
gets) with measurement noise; each step the estimator turns y(t) and u(t−1) into
(x̂(t|t), p̂) and the policy — a controller's ``(t, x̂, p̂) -> u`` or a fixed input
sequence (an open-loop run) — chooses u(t). The run keeps true and estimated
states side by side (:class:`EstimationRun`), and :func:`predict_open_loop` is the
model run from the prior without any measurement, the yardstick of what the
correction buys. :class:`LoopEstimator` plugs the same estimators into the
process MPC's closed loop (:func:`mpc.run_process_loop`) in place of full state
feedback.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from casadi_oed.checks import as_count, as_flag, as_float_array
from casadi_oed.criteria import Criterion
from casadi_oed.errors import DimensionError, InputTypeError

from .estimation import EstimatorRecord, StateEstimator
from .sampled_model import EstimationModel, column
from .scenarios import as_generator

__all__ = [
    "EstimationRun",
    "LoopEstimator",
    "plot_estimation",
    "predict_open_loop",
    "run_with_estimator",
]


@dataclass
class EstimationRun:
    """True and estimated trajectories of :func:`run_with_estimator` (row t: time t·Ts).

    Attributes
    ----------
    states, estimates : numpy.ndarray, shape (T, n_x)
        x(t) and x̂(t|t).
    parameters : numpy.ndarray, shape (T, n_p)
        p̂ after y(t).
    inputs : numpy.ndarray, shape (T, n_u)
        u(t), chosen from x̂(t|t).
    outputs : numpy.ndarray, shape (T, n_y)
        The noisy y(t).
    records : list of EstimatorRecord
    state_names : tuple of str
    covariances : numpy.ndarray, shape (T, n_z, n_z), optional
        The estimator's covariance of (x̂, p̂_e) after each update, when it has one.
    estimated : tuple of int
        Indices into p of the estimated parameters p_e (the order of the covariance).
    parameter_names : tuple of str
    """

    states: np.ndarray
    estimates: np.ndarray
    parameters: np.ndarray
    inputs: np.ndarray
    outputs: np.ndarray
    records: list[EstimatorRecord] = field(default_factory=list)
    state_names: tuple[str, ...] = ()
    covariances: np.ndarray | None = None
    estimated: tuple[int, ...] = ()
    parameter_names: tuple[str, ...] = ()

    def state_standard_errors(self) -> np.ndarray:
        """√diag of the state block of each covariance, shape (T, n_x) (NaN without one)."""
        n_x = self.states.shape[1]
        if self.covariances is None:
            return np.full(self.states.shape, np.nan)
        return np.sqrt(np.diagonal(self.covariances, axis1=1, axis2=2)[:, :n_x])

    def rms_error(self, skip: int = 0) -> np.ndarray:
        """√(mean over t ≥ skip of (x̂ − x)²) per state."""
        skip = as_count(skip, "skip", 0)
        if skip >= self.states.shape[0]:
            raise DimensionError(f"skip must be below the {self.states.shape[0]} steps, got {skip}")
        error = self.estimates[skip:] - self.states[skip:]
        return np.sqrt(np.mean(error**2, axis=0))

    def summary(self, skip: int = 0) -> list[Criterion]:
        """RMS state errors (measurements) and whether every estimator step succeeded."""
        rms = self.rms_error(skip)
        failed = [record.step for record in self.records if not record.success]
        items = [
            Criterion(f"RMS error {name}", None, f"{value:.4g} (steps >= {skip})")
            for name, value in zip(self.state_names, rms, strict=True)
        ]
        detail = "all steps succeeded" if not failed else f"failed at steps {failed}"
        items.append(Criterion("estimator steps", not failed, detail))
        return items


def _check_estimator(estimator: Any) -> None:
    if not callable(getattr(estimator, "update", None)):
        raise InputTypeError(
            f"estimator must have update(y, u) (a StateEstimator), got {type(estimator).__name__}"
        )


def _policy(policy: Any, n_steps: int, n_u: int) -> Callable[[int, np.ndarray, np.ndarray], Any]:
    if callable(policy):
        return policy
    inputs = as_float_array(policy, "policy", ndim=2)
    if inputs.shape != (n_steps, n_u):
        raise DimensionError(
            f"policy must be a callable (t, x_hat, p_hat) -> u or inputs of shape "
            f"({n_steps}, {n_u}), got shape {inputs.shape}"
        )
    return lambda t, state, parameters: inputs[t]


def run_with_estimator(
    plant: EstimationModel,
    estimator: StateEstimator,
    policy: Any,
    n_steps: int,
    *,
    x0: Any,
    parameters: Any,
    noise_std: Any,
    rng: np.random.Generator | int | None = None,
) -> EstimationRun:
    """Run plant, estimator and policy for ``n_steps`` samples.

    Parameters
    ----------
    plant : EstimationModel
        The truth; its outputs are what the estimator measures.
    estimator : StateEstimator
        ``update(y, u) -> (x̂, p̂)`` (:class:`mpc.ExtendedKalmanFilter`,
        :class:`mpc.MovingHorizonEstimator`, :class:`mpc.FullStateFeedback`).
    policy : callable or array_like
        ``policy(t, x̂, p̂) -> u(t)``, or the inputs, shape (n_steps, n_u).
    n_steps : int
    x0, parameters : array_like
        The plant's initial state and (true) parameters.
    noise_std : array_like
        Standard deviation of the white Gaussian noise on each output.
    rng : numpy.random.Generator or int, optional
    """
    if not isinstance(plant, EstimationModel):
        raise InputTypeError(f"plant must be an mpc.EstimationModel, got {type(plant).__name__}")
    _check_estimator(estimator)
    n_steps = as_count(n_steps, "n_steps", 1)
    x = column(x0, plant.n_states, "x0")
    p = column(parameters, plant.n_parameters, "parameters")
    std = column(np.broadcast_to(noise_std, (plant.n_outputs,)), plant.n_outputs, "noise_std")
    choose, generator = _policy(policy, n_steps, plant.n_inputs), as_generator(rng)
    rows: dict[str, list[np.ndarray]] = {key: [] for key in ("x", "xh", "p", "u", "y")}
    previous, covariances = None, []
    for t in range(n_steps):
        held = np.zeros(plant.n_inputs) if previous is None else previous
        y = plant.measure(x, held, p) + std * generator.standard_normal(plant.n_outputs)
        state, estimate = estimator.update(y, previous)
        u = column(choose(t, state, estimate), plant.n_inputs, f"u({t}) of the policy")
        if hasattr(estimator, "covariance"):
            covariances.append(np.array(estimator.covariance, dtype=float))
        for key, value in zip(rows, (x, state, estimate, u, y), strict=True):
            rows[key].append(np.array(value, dtype=float))
        x, previous = plant.step(x, u, p), u
    augmented = getattr(estimator, "augmented", None)
    return EstimationRun(
        *(np.array(rows[key]) for key in rows),
        records=list(getattr(estimator, "records", [])),
        state_names=plant.state_names,
        covariances=np.array(covariances) if covariances else None,
        estimated=tuple(int(i) for i in getattr(augmented, "estimated", ())),
        parameter_names=plant.parameter_names,
    )


class LoopEstimator:
    """A state estimator as the hook ``estimator(y, u_previous) -> x̂`` of the process loop.

    The process loop measures every output of its plant and hands the estimator
    the controller's u(t−1) from the first step on; this adapter passes only the
    measured outputs on, ``None`` as the input of the first call (the prior is the
    estimate before y(0)), and keeps p̂ (and the estimator's covariance) after
    each step in :attr:`parameters` (:attr:`covariances`). By default the hook
    returns x̂ only and the controller keeps predicting with its own p; with
    ``feed_parameters`` it returns (x̂, p̂) and the controller predicts with p̂.

    Parameters
    ----------
    estimator : StateEstimator
    outputs : sequence of int, optional
        Indices of the plant's outputs the estimator measures (default: all).
    feed_parameters : bool
        Return (x̂, p̂) so that :func:`mpc.run_process_loop` hands p̂ to the controller.
    """

    def __init__(
        self,
        estimator: StateEstimator,
        *,
        outputs: Sequence[int] | None = None,
        feed_parameters: bool = False,
    ) -> None:
        _check_estimator(estimator)
        self.feed_parameters = as_flag(feed_parameters, "feed_parameters")
        if outputs is not None:
            if isinstance(outputs, str) or not all(
                isinstance(i, int | np.integer) and not isinstance(i, bool) and i >= 0
                for i in outputs
            ):
                raise InputTypeError(f"outputs must be output indices >= 0, got {outputs!r}")
            outputs = [int(i) for i in outputs]
        self.estimator, self.outputs = estimator, outputs
        self.parameters: list[np.ndarray] = []
        self.covariances: list[np.ndarray] = []

    def __call__(self, y: Any, u_previous: Any) -> Any:
        """x̂(t|t) (or (x̂, p̂) with ``feed_parameters``) from y(t) and u(t−1)."""
        y = np.asarray(y, dtype=float).ravel()
        if self.outputs is not None:
            if max(self.outputs) >= y.size:
                raise DimensionError(
                    f"outputs {self.outputs} index a y of {y.size} entries beyond its end"
                )
            y = y[self.outputs]
        state, parameters = self.estimator.update(y, u_previous if self.parameters else None)
        self.parameters.append(np.asarray(parameters, dtype=float))
        if hasattr(self.estimator, "covariance"):
            self.covariances.append(np.array(self.estimator.covariance, dtype=float))
        return (state, self.parameters[-1].copy()) if self.feed_parameters else state


def predict_open_loop(model: EstimationModel, x0: Any, parameters: Any, inputs: Any) -> np.ndarray:
    """x(t) of ``model`` from ``x0`` under ``inputs`` (shape (T, n_u)), no correction: (T, n_x)."""
    if not isinstance(model, EstimationModel):
        raise InputTypeError(f"model must be an mpc.EstimationModel, got {type(model).__name__}")
    x = column(x0, model.n_states, "x0")
    p = column(parameters, model.n_parameters, "parameters")
    inputs = as_float_array(inputs, "inputs", ndim=2)
    if inputs.shape[1] != model.n_inputs:
        raise DimensionError(f"inputs must have {model.n_inputs} columns, got {inputs.shape[1]}")
    states = [x]
    for u in inputs[:-1]:
        states.append(model.step(states[-1], u, p))
    return np.array(states)


def plot_estimation(
    runs: Mapping[str, EstimationRun],
    *,
    sampling_time: float = 1.0,
    open_loop: np.ndarray | None = None,
    parameter: int | None = None,
    measured: Sequence[int] = (),
    true_parameter: float | None = None,
    errors: bool = False,
    ax: Any = None,
) -> Any:
    """True against estimated states of runs of the same plant, one axis per state.

    Parameters
    ----------
    runs : mapping of label -> EstimationRun
        Runs of the same plant (the first one's true states in black, its ±2 s.e.
        band shaded).
    sampling_time : float
        Ts for the time axis.
    open_loop : numpy.ndarray, shape (T, n_x), optional
        The prediction without correction, dashed.
    parameter : int, optional
        Index into p of an estimated parameter, drawn in a last axis.
    measured : sequence of int
        Indices of the states that are the measured outputs, in the outputs' order
        (their measurements drawn as dots).
    true_parameter : float, optional
        The parameter's true value, drawn in black.
    errors : bool
        Draw the errors x̂ − x (and p̂ − p) around zero instead of the values.
    ax : sequence of Axes, optional

    Returns
    -------
    numpy.ndarray of Axes
    """
    import matplotlib.pyplot as plt

    if not runs or not all(isinstance(run, EstimationRun) for run in runs.values()):
        raise InputTypeError("runs must be a non-empty mapping of label -> EstimationRun")
    first = next(iter(runs.values()))
    n_x = first.states.shape[1]
    rows = n_x + (parameter is not None)
    if ax is None:
        _, ax = plt.subplots(rows, 1, sharex=True, figsize=(8, 1.7 * rows + 0.6))
    axes = np.atleast_1d(ax)
    time = np.arange(first.states.shape[0]) * sampling_time
    errors = bool(errors)
    for i in range(n_x):
        truth = first.states[:, i]
        offset = truth if errors else 0.0
        _state_axis(axes[i], time, first, i, offset)
        if i in measured:
            values = first.outputs[:, list(measured).index(i)] - offset
            axes[i].plot(time, values, ".", color="0.6", ms=3, label="measured", zorder=1)
        if open_loop is not None:
            axes[i].plot(time, open_loop[:, i] - offset, "--", color="0.5", label="open loop")
        for label, run in runs.items():
            axes[i].plot(time, run.estimates[:, i] - offset, lw=1.2, label=label)
    if parameter is not None:
        _parameter_axis(axes[n_x], time, runs, parameter, true_parameter, errors)
    handles = {}
    for axis in axes:
        for handle, label in zip(*axis.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    axes[0].legend(handles.values(), handles.keys(), loc="best", fontsize=7, ncol=3)
    axes[-1].set_xlabel("time")
    return axes


def _state_axis(axis: Any, time: np.ndarray, run: EstimationRun, i: int, offset: Any) -> None:
    """The truth (or zero) and the first run's ±2 s.e. band on state i's axis."""
    se = run.state_standard_errors()[:, i]
    truth = run.states[:, i] - offset
    axis.plot(time, truth, color="black", lw=2.0, label="true")
    centre = run.estimates[:, i] - offset
    axis.fill_between(time, centre - 2 * se, centre + 2 * se, alpha=0.2, lw=0, label="±2 s.e.")
    name = run.state_names[i] if run.state_names else f"x{i}"
    axis.set_ylabel(f"{name} error" if np.ndim(offset) else name)


def _parameter_axis(
    axis: Any,
    time: np.ndarray,
    runs: Mapping[str, EstimationRun],
    parameter: int,
    true_value: float | None,
    errors: bool,
) -> None:
    """Estimates of p[parameter] (the first run's band), against the true value."""
    first = next(iter(runs.values()))
    offset = true_value if errors and true_value is not None else 0.0
    if true_value is not None:
        axis.axhline(true_value - offset, color="black", lw=2.0, label="true")
    for label, run in runs.items():
        axis.plot(time, run.parameters[:, parameter] - offset, lw=1.2, label=label)
    if first.covariances is not None and parameter in first.estimated:
        row = first.states.shape[1] + first.estimated.index(parameter)
        se = np.sqrt(first.covariances[:, row, row])
        centre = first.parameters[:, parameter] - offset
        axis.fill_between(time, centre - 2 * se, centre + 2 * se, alpha=0.2, lw=0)
    name = first.parameter_names[parameter] if first.parameter_names else f"p{parameter}"
    axis.set_ylabel(f"{name} error" if offset else name)
