"""The plant of a closed loop, one sampling interval per call: ``Simulator.step(u) -> y``.

A :class:`Simulator` holds the true system, its noise and its sampling time Ts.
:meth:`Simulator.reset` puts it at rest and returns the first measurement y(0);
:meth:`Simulator.step` applies u(t) over one interval and returns y(t+1). Two
kinds of plant are simulated:

* a discrete-time plant in one-step-predictor form (a :class:`casadi_oed.Plant`,
  an mpc :class:`~casadi_oed.nonlinear.PredictionModel`, or a strictly proper
  discrete transfer function G with white output noise): y(t) = ŷ(t | t−1) + e(t),
  and the predictor state moves on with the measured (y(t), u(t)) — exactly
  y = G u + H e for an LTI plant, y = g(x) + e for a nonlinear one;
* a continuous-time :class:`~casadi_oed.nonlinear.ODEModel` under a zero-order
  hold of Ts: one integrator call per step, from the state reached at the end of
  the previous one (the history is never re-integrated); e is measurement noise.

The noise is the realisation ``noise`` when given, else drawn from ``rng`` with
variance σ_e² (the Plant's unless ``noise_variance`` says otherwise; 0 for a
model without one).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from casadi_oed.checks import as_float_array, as_number
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.experiment import Plant
from casadi_oed.nonlinear import IntegrationError, ODEModel, PredictionModel, as_model

from .validation import as_generator

__all__ = ["Simulator"]


class _PredictorPlant:
    """A discrete plant in predictor form: ŷ(t) from the state, z(t+1) from (y(t), u(t))."""

    def __init__(self, model: PredictionModel) -> None:
        self.model, self.theta = model, model.theta
        self.predictor = model.numeric_predictor()
        self.n_inputs = self.n_outputs = 1

    def reset(self) -> None:
        self.state = self.model.initial_state()
        self.input = 0.0

    def output(self) -> float:
        return self.predictor.output(self.state)

    def advance(self, y: float, u: float) -> None:
        self.state = self.predictor.update(self.state, y, u)
        self.input = u


class _SampledODE:
    """A continuous-time model under a zero-order hold: one integrator call per interval."""

    def __init__(self, model: ODEModel, interval: float, initial_input: float, output: Any):
        if model.n_inputs != 1:
            raise DimensionError(
                f"the simulator drives one input; the ODE model has {model.n_inputs} inputs"
            )
        names = list(model.output_names)
        if output is None and len(names) != 1:
            raise InputError(
                f"output must name the measured output of the ODE model, one of {names}"
            )
        if output is not None and output not in names:
            raise InputError(f"output must be one of the model's outputs {names}, got {output!r}")
        self.model, self.interval = model, float(interval)
        self.row = 0 if output is None else names.index(output)
        self.theta = model.check_theta(None)
        self.initial_input = float(initial_input)
        self.integrator = model.step_integrator(False)
        self.n_inputs = self.n_outputs = 1

    @property
    def state(self) -> np.ndarray:
        """The physical state x(t) (the integrator works on x/σ)."""
        return self._z * self.model.state_scale

    def reset(self) -> None:
        self._z = np.asarray(self.model.initial_function(self.theta)[0]).ravel()
        self.input, self.t_start = self.initial_input, 0.0

    def output(self) -> float:
        sensitivity = np.zeros(self.model.n_states * self.model.n_params)
        y = self.model.output_function(self._z, sensitivity, [self.input], self.theta)[0]
        return float(np.asarray(y).ravel()[self.row])

    def advance(self, y: float, u: float) -> None:
        del y  # measurement noise does not act on the plant
        parameters = np.concatenate([self.theta, [u], [u], [self.interval]])
        try:
            state = np.asarray(self.integrator(x0=self._z, p=parameters)["xf"]).ravel()
            failed = not np.all(np.isfinite(state))
        except RuntimeError:
            failed = True
        if failed:
            span = (self.t_start, self.t_start + self.interval)
            raise IntegrationError(
                f"the integrator failed on the hold t in [{span[0]:.6g}, {span[1]:.6g}] s "
                f"under u = {u:.6g}",
                time_span=span,
                parameters=self.model.physical(self.theta),
            )
        self._z, self.input = state, u
        self.t_start += self.interval


def _plant(plant: Any, sampling_time: float | None, initial_input: float, output: Any) -> Any:
    if isinstance(plant, ODEModel):
        if sampling_time is None:
            raise InputError("sampling_time (the hold interval Ts, s) is required for an ODEModel")
        return _SampledODE(plant, sampling_time, initial_input, output), None
    if isinstance(plant, Plant):
        return _PredictorPlant(as_model(plant)), plant.noise_variance
    if isinstance(plant, PredictionModel):
        return _PredictorPlant(plant), None
    try:  # a transfer function G (output error: y = G u + e), as mpc.MPC accepts
        return _PredictorPlant(as_model(plant)), None
    except InputTypeError as error:
        raise InputTypeError(
            f"plant must be a casadi_oed.Plant, an mpc PredictionModel (LinearModel, "
            f"PolynomialModel, NonlinearModel), an ODEModel or a strictly proper discrete "
            f"transfer function, got {type(plant).__name__}"
        ) from error


class Simulator:
    """The true system of a closed loop, stepped one sampling interval at a time.

    Parameters
    ----------
    plant : casadi_oed.Plant, PredictionModel, ODEModel or control.TransferFunction
        The true system (see the module). Discrete plants must be strictly proper.
    noise : array_like, optional
        The noise realisation e(0), e(1), ... (reproduces a run exactly); a run
        longer than it raises :class:`~casadi_oed.errors.DimensionError`.
    noise_variance : float, optional
        σ_e² when ``noise`` is not given (default: the Plant's, else 0).
    rng : numpy.random.Generator or int, optional
        Source of e when ``noise`` is not given and σ_e² > 0 (one draw per measurement).
    sampling_time : float, optional
        Ts in s: the hold interval of an ODEModel (required there); for a
        discrete plant only recorded.
    initial_input : float
        u(−1), the input held before the first step (what y(0) of an ODEModel is
        measured under).
    output : str, optional
        The measured output of an ODEModel with several outputs.

    Call :meth:`reset` (which returns y(0)) before the first :meth:`step`.

    Attributes
    ----------
    noise_variance : float or None
        σ_e² when known: stated, or the one the noise is drawn with.
    t : int
        Steps taken since :meth:`reset`.
    measurement : float or None
        The last y returned (None before :meth:`reset`).
    noise_used : list of float
        e of every measurement since :meth:`reset`.
    """

    def __init__(
        self,
        plant: Any,
        *,
        noise: Any = None,
        noise_variance: float | None = None,
        rng: np.random.Generator | int | None = None,
        sampling_time: float | None = None,
        initial_input: float = 0.0,
        output: str | None = None,
    ) -> None:
        if sampling_time is not None:
            sampling_time = as_number(sampling_time, "sampling_time", lower=0.0, lower_open=True)
        self.sampling_time = sampling_time
        self._plant, plant_variance = _plant(
            plant, sampling_time, as_number(initial_input, "initial_input"), output
        )
        self._noise = None if noise is None else as_float_array(noise, "noise")
        if noise_variance is not None:
            noise_variance = as_number(noise_variance, "noise_variance", lower=0.0)
        variance = noise_variance if noise_variance is not None else (plant_variance or 0.0)
        if self._noise is None:
            if variance > 0 and rng is None:
                raise InputError(
                    "rng is required (a Generator or a seed) when the noise variance > 0"
                )
        # σ_e² is known when it is stated, or when the noise is drawn from the Plant's.
        known = noise_variance if self._noise is not None else variance
        self.noise_variance = None if known is None else float(known)
        self._rng = as_generator(rng)
        self.t, self.noise_used = 0, []
        self.measurement: float | None = None

    @property
    def noise(self) -> np.ndarray | None:
        """The noise realisation the measurements use (None: drawn one at a time)."""
        return None if self._noise is None else self._noise.copy()

    def prepare(self, n_steps: int) -> np.ndarray:
        """Fix the noise of the next ``n_steps`` measurements (from y(0)); returns it.

        A given realisation is checked to be long enough; otherwise the n_steps
        values are drawn at once, σ_e · (one vector of standard normals of
        ``rng``) — the definition of a seeded run.

        Raises
        ------
        DimensionError
            If the given realisation is shorter than ``n_steps``.
        """
        if self._noise is not None:
            if self._noise.size < n_steps:
                raise DimensionError(f"noise has {self._noise.size} samples, n_steps={n_steps}")
        elif not self.noise_variance:
            self._noise = np.zeros(n_steps)
        else:
            self._noise = np.sqrt(self.noise_variance) * self._rng.standard_normal(n_steps)
        return self._noise[:n_steps].copy()

    @property
    def n_inputs(self) -> int:
        """Inputs u of the plant (1)."""
        return self._plant.n_inputs

    @property
    def n_outputs(self) -> int:
        """Measured outputs y (1)."""
        return self._plant.n_outputs

    @property
    def state(self) -> np.ndarray:
        """The plant's state now: the predictor state z(t), or the ODE's physical x(t)."""
        return np.array(self._plant.state, dtype=float)

    @property
    def output(self) -> float:
        """The noise-free output at the current step (ŷ(t | t−1), or h(x(t)))."""
        return self._plant.output()

    def _draw(self) -> float:
        t = len(self.noise_used)
        if self._noise is not None:
            if t >= self._noise.size:
                raise DimensionError(
                    f"noise has {self._noise.size} samples; measurement {t} needs more"
                )
            return float(self._noise[t])
        if not self.noise_variance:
            return 0.0
        return float(np.sqrt(self.noise_variance) * self._rng.standard_normal())

    def _measure(self) -> float:
        e = self._draw()
        self.noise_used.append(e)
        self.measurement = self._plant.output() + e
        return self.measurement

    def reset(self) -> float:
        """Back to rest at t = 0; returns y(0)."""
        self._plant.reset()
        self.t = 0
        self.noise_used: list[float] = []
        return self._measure()

    def step(self, u: float) -> float:
        """Apply u(t) over one interval; returns y(t+1).

        Raises
        ------
        InputError
            If u is not a finite number.
        """
        if self.measurement is None:
            raise InputError("the simulator has not started: call reset() first")
        if isinstance(u, str | bytes | bool | np.bool_):
            raise InputTypeError(f"u must be a number, got {type(u).__name__} {u!r}")
        value = float(u)
        if not np.isfinite(value):
            raise InputError(f"u must be a finite number, got {u!r} at step {self.t}")
        self._plant.advance(self.measurement, value)
        self.t += 1
        return self._measure()
