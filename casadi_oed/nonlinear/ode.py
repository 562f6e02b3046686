"""Continuous-time CasADi ODE models with parameters θ and exact output sensitivities.

The model is

    dx/dt = f(x, u, p),    y = h(x, u, p),    x(t0) = x0(p),

with physical parameters p (named), inputs u(t) given as a
:class:`~casadi_oed.nonlinear.profiles.InputProfile` and outputs sampled at
chosen times. The parameter vector θ that estimation, information and design
work with is derived from p: some parameters may be *fixed* (known, left out
of θ) and positive ones may be estimated as ``log p`` (then the parameter is
named ``"log p"``, the information and covariance are relative, and estimates
stay positive). This is the continuous-time counterpart of the discrete-time
predictors of :mod:`casadi_oed.nonlinear.predictors` and follows their style:
CasADi Functions compiled once per model (cached properties) and re-called with
numbers.

Integration runs on a grid (profile knots ∪ sampling times, see
:func:`~casadi_oed.nonlinear.profiles.merged_grid`) on the state z = x / σ,
scaled by ``state_scale`` σ so that CVODES' tolerances mean the same for every
state. A piecewise constant input restarts CVODES at its jumps, one call per
hold with the samples inside as output times (holds with one sample pattern
chained by ``mapaccum``); a piecewise linear input is integrated in a single
call with the input as a piecewise linear control. When an NLP differentiates
with respect to the profile, every grid step is one call of the same
integrator in normalised time τ ∈ [0, 1], with h = b − a and the input's end
values as parameters (:mod:`~casadi_oed.nonlinear.trajectories`). One Function
call simulates the whole experiment; the integrators are built once per grid.

Sensitivities ∂y/∂θ come from the forward sensitivity equations integrated with
the state (S = ∂z/∂θ, dS/dτ = g_z S + g_θ, S(0) = ∂z0/∂θ), so CVODES' error
control covers them too; ∂y/∂θ = h_x σ S + h_θ. They are exact up to the
integration tolerance (checked against central differences in the tests).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from ..checks import as_flag, as_float_array, known_fields
from ..errors import DimensionError, InputError, InputTypeError
from ..models import ParametricModel, register_model_kind
from .arguments import as_names, as_values
from .integration import IntegrationError, IntegratorSettings, Trajectory
from .ode_description import column, describe, distinct_names, rebuild_arguments
from .profiles import InputProfile, merged_grid
from .trajectories import CompiledTrajectories

__all__ = ["ODEModel", "ODEOptions"]


@known_fields
@dataclass(frozen=True)
class ODEOptions:
    """How an :class:`ODEModel` is scaled, bounded and named.

    Attributes
    ----------
    state_scale : array_like, optional
        Typical magnitude σ of each state (default 1); the integrator works on x/σ.
    input_bounds : tuple of array_like, optional
        (lower, upper) per input; profiles outside raise :class:`InputError`.
    name : str
        Used in CasADi Function names and messages.
    """

    state_scale: Any = None
    input_bounds: tuple[Any, Any] | None = None
    name: str = "ode"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InputTypeError(f"name must be non-empty text, got {self.name!r}")
        bounds = self.input_bounds
        if bounds is not None and (
            isinstance(bounds, str | bytes) or not hasattr(bounds, "__len__") or len(bounds) != 2
        ):
            raise InputTypeError(f"input_bounds must be a pair (lower, upper), got {bounds!r}")


class ODEModel(CompiledTrajectories, ParametricModel):
    """dx/dt = f(x, u, p), y = h(x, u, p), x(t0) = x0(p), with θ derived from p.

    Parameters
    ----------
    rhs : callable or casadi.Function
        f(x, u, p) → dx/dt: a Python function of CasADi column symbols (x, u, p)
        returning an expression or a list of expressions, or a Function with
        these three inputs.
    output : callable or casadi.Function
        h(x, u, p) → y, same conventions.
    initial_state : callable, casadi.Function or array_like
        x0(p) (the initial state may depend on the parameters) or fixed numbers.
    states, inputs, parameters, outputs : sequence of str
        Names, in vector order.
    nominal : mapping or array_like
        Nominal values of every parameter p (physical units); fixed parameters
        keep them.
    log_parameters : sequence of str
        Parameters estimated as log p (must be positive).
    fixed : sequence of str
        Parameters held at their nominal value (not in θ).
    settings : IntegratorSettings, optional
    options : ODEOptions, optional
        State scaling, input bounds and the model's name (:class:`ODEOptions`).
    """

    def __init__(
        self,
        rhs: Callable[..., Any] | ca.Function,
        output: Callable[..., Any] | ca.Function,
        initial_state: Callable[..., Any] | ca.Function | Any,
        *,
        states: Sequence[str],
        inputs: Sequence[str],
        parameters: Sequence[str],
        outputs: Sequence[str],
        nominal: Mapping[str, float] | Any,
        log_parameters: Sequence[str] = (),
        fixed: Sequence[str] = (),
        settings: IntegratorSettings | None = None,
        options: ODEOptions | None = None,
    ) -> None:
        options = ODEOptions() if options is None else options
        if not isinstance(options, ODEOptions):
            raise InputTypeError(f"options must be an ODEOptions, got {type(options).__name__}")
        state_scale, input_bounds, name = options.state_scale, options.input_bounds, options.name
        self.state_names = distinct_names(states, "states")
        self.input_names = distinct_names(inputs, "inputs")
        self.all_parameter_names = distinct_names(parameters, "parameters")
        self.output_names = distinct_names(outputs, "outputs")
        self.name = str(name)
        self.settings = settings or IntegratorSettings()
        if not isinstance(self.settings, IntegratorSettings):
            raise InputTypeError("settings must be an IntegratorSettings")
        n_all = len(self.all_parameter_names)
        if isinstance(nominal, Mapping):
            nominal = as_values(nominal, "nominal", self.all_parameter_names)
            missing = set(self.all_parameter_names) - set(nominal)
            if missing:
                raise InputError(f"nominal lacks values for {sorted(missing)}")
            nominal = [nominal[n] for n in self.all_parameter_names]
        self.nominal = as_float_array(nominal, "nominal")
        if self.nominal.size != n_all:
            raise DimensionError(f"nominal must have {n_all} entries, got {self.nominal.size}")
        log_parameters, fixed = as_names(log_parameters, "log_parameters"), as_names(fixed, "fixed")
        for what, group in (("log_parameters", log_parameters), ("fixed", fixed)):
            unknown = set(group) - set(self.all_parameter_names)
            if unknown:
                raise InputError(f"{what} names unknown parameters {sorted(unknown)}")
        self.log_parameters = tuple(n for n in self.all_parameter_names if n in set(log_parameters))
        self.fixed = tuple(n for n in self.all_parameter_names if n in set(fixed))
        for index, label in enumerate(self.all_parameter_names):
            if label in self.log_parameters and self.nominal[index] <= 0:
                raise InputError(
                    f"parameter {label} is estimated as a logarithm but its nominal value "
                    f"{self.nominal[index]} is not positive"
                )
        self.free_names = tuple(n for n in self.all_parameter_names if n not in self.fixed)
        n_x = len(self.state_names)
        self.state_scale = (
            np.ones(n_x) if state_scale is None else as_float_array(state_scale, "state_scale")
        )
        if self.state_scale.size != n_x or np.any(self.state_scale <= 0):
            raise InputError(f"state_scale must have {n_x} positive entries")
        self.input_bounds = self._check_bounds(input_bounds)
        #: The CasADi Functions f(x, u, p), h(x, u, p), x0(p) in the physical parameters.
        self.base_functions = self._build_base(rhs, output, initial_state)
        self._function_cache: dict[tuple[Any, ...], ca.Function] = {}

    # -- construction -----------------------------------------------------------------
    def _check_bounds(self, bounds: tuple[Any, Any] | None) -> tuple[np.ndarray, np.ndarray]:
        n_u = len(self.input_names)
        if bounds is None:
            return np.full(n_u, -np.inf), np.full(n_u, np.inf)
        ends = []
        for end in bounds:
            # Infinite ends are allowed (no bound), text and NaN are not.
            if isinstance(end, str | bytes) or (
                isinstance(end, list | tuple) and any(isinstance(v, str | bytes) for v in end)
            ):
                raise InputTypeError(f"input_bounds must be numbers, got {bounds!r}")
            try:
                value = np.asarray(end, dtype=float)
            except (TypeError, ValueError) as error:
                raise InputTypeError(f"input_bounds must be numbers, got {bounds!r}") from error
            if value.size not in (1, n_u):
                raise DimensionError(
                    f"input_bounds must be two numbers or two vectors of {n_u}, got {bounds!r}"
                )
            ends.append(np.broadcast_to(value.ravel(), (n_u,)).copy())
        lower, upper = ends
        if np.any(np.isnan(lower)) or np.any(np.isnan(upper)) or np.any(lower > upper):
            raise InputError(f"input_bounds must satisfy lower <= upper, got {lower}, {upper}")
        return lower, upper

    def _build_base(self, rhs: Any, output: Any, initial_state: Any) -> dict[str, ca.Function]:
        x = ca.SX.sym("x", len(self.state_names))
        u = ca.SX.sym("u", len(self.input_names))
        p = ca.SX.sym("p", len(self.all_parameter_names))
        if isinstance(initial_state, ca.Function) or callable(initial_state):
            x0 = column(initial_state(p))
        else:
            x0 = column(as_float_array(initial_state, "initial_state"))
        functions = {
            "rhs": ca.Function("rhs", [x, u, p], [column(rhs(x, u, p))], ["x", "u", "p"], ["dx"]),
            "output": ca.Function(
                "output", [x, u, p], [column(output(x, u, p))], ["x", "u", "p"], ["y"]
            ),
            "initial_state": ca.Function("initial_state", [p], [x0], ["p"], ["x0"]),
        }
        for label, function, size in (
            ("rhs", functions["rhs"], x.numel()),
            ("output", functions["output"], len(self.output_names)),
            ("initial_state", functions["initial_state"], x.numel()),
        ):
            if function.numel_out(0) != size:
                raise DimensionError(
                    f"{label} returns {function.numel_out(0)} entries, expected {size}"
                )
        return functions

    def with_fixed(
        self, fixed: Sequence[str], values: Mapping[str, float] | None = None
    ) -> ODEModel:
        """The same model with (more) parameters fixed, optionally at new nominal values."""
        nominal = dict(zip(self.all_parameter_names, self.nominal, strict=True))
        nominal.update(as_values(values or {}, "values", self.all_parameter_names))
        fixed = as_names(fixed, "fixed")
        return self._rebuild(nominal=nominal, fixed=tuple(set(self.fixed) | set(fixed)))

    def with_nominal(self, values: Mapping[str, float]) -> ODEModel:
        """The same model with new nominal values (e.g. a mis-specified plant)."""
        nominal = dict(zip(self.all_parameter_names, self.nominal, strict=True))
        nominal.update(as_values(values, "values", self.all_parameter_names))
        return self._rebuild(nominal=nominal)

    def with_settings(self, settings: IntegratorSettings) -> ODEModel:
        """The same model integrated with other settings (tolerances, method)."""
        if not isinstance(settings, IntegratorSettings):
            raise InputTypeError("settings must be an IntegratorSettings")
        return self._rebuild(settings=settings)

    def _rebuild(self, **changes: Any) -> ODEModel:
        arguments = {
            "states": self.state_names,
            "inputs": self.input_names,
            "parameters": self.all_parameter_names,
            "outputs": self.output_names,
            "nominal": self.nominal,
            "log_parameters": self.log_parameters,
            "fixed": self.fixed,
            "settings": self.settings,
            "options": ODEOptions(self.state_scale, self.input_bounds, self.name),
        }
        arguments.update(changes)
        base = self.base_functions
        return ODEModel(base["rhs"], base["output"], base["initial_state"], **arguments)

    # -- parameters ---------------------------------------------------------------------
    @property
    def n_params(self) -> int:
        """Number k of free parameters θ."""
        return len(self.free_names)

    @property
    def parameter_names(self) -> list[str]:
        """Names of θ: ``"log kg"`` for a log-parameter, the plain name otherwise."""
        return [f"log {n}" if n in self.log_parameters else n for n in self.free_names]

    @property
    def n_states(self) -> int:
        """Number of states x."""
        return len(self.state_names)

    @property
    def n_inputs(self) -> int:
        """Number of inputs u."""
        return len(self.input_names)

    @property
    def n_outputs(self) -> int:
        """Number of outputs y."""
        return len(self.output_names)

    def theta_from(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """θ from physical values (a mapping of some parameters; the rest nominal)."""
        physical = dict(zip(self.all_parameter_names, self.nominal, strict=True))
        physical.update(as_values(values or {}, "values", self.all_parameter_names))
        theta = []
        for label in self.free_names:
            value = float(physical[label])
            if label in self.log_parameters:
                if value <= 0:
                    raise InputError(f"log-parameter {label} must be positive, got {value}")
                value = float(np.log(value))
            theta.append(value)
        return np.asarray(theta)

    @property
    def nominal_theta(self) -> np.ndarray:
        """θ at the nominal parameter values."""
        return self.theta_from()

    def physical(self, theta: Any = None) -> dict[str, float]:
        """Every physical parameter value at θ (the nominal θ if None)."""
        theta = self.check_theta(theta)
        values = np.asarray(self.parameter_function(theta)).ravel()
        return dict(zip(self.all_parameter_names, values.tolist(), strict=True))

    def check_theta(self, theta: Any = None, name: str = "theta") -> np.ndarray:
        """θ as a finite vector of length :attr:`n_params` (the nominal θ if None)."""
        if theta is None:
            return self.nominal_theta
        return super().check_theta(theta, name)

    @cached_property
    def parameter_function(self) -> ca.Function:
        """CasADi Function θ ↦ p (all physical parameters)."""
        theta = ca.SX.sym("theta", self.n_params)
        entries = []
        for index, label in enumerate(self.all_parameter_names):
            if label in self.fixed:
                entries.append(ca.SX(float(self.nominal[index])))
            else:
                j = self.free_names.index(label)
                entries.append(ca.exp(theta[j]) if label in self.log_parameters else theta[j])
        return ca.Function("parameters", [theta], [ca.vertcat(*entries)], ["theta"], ["p"])

    # -- compiled functions ----------------------------------------------------------------
    @cached_property
    def initial_function(self) -> ca.Function:
        """CasADi Function θ ↦ (z0, vec S0) with z0 = x0/σ and S0 = ∂z0/∂θ."""
        theta = ca.SX.sym("theta", self.n_params)
        z0 = self.base_functions["initial_state"](self.parameter_function(theta))
        z0 = z0 / ca.DM(self.state_scale)
        return ca.Function(
            "initial", [theta], [z0, ca.vec(ca.jacobian(z0, theta))], ["theta"], ["z0", "S0"]
        )

    @cached_property
    def output_function(self) -> ca.Function:
        """CasADi Function (z, vec S, u, θ) ↦ (y, vec ∂y/∂θ) at one sample."""
        z = ca.SX.sym("z", self.n_states)
        sens = ca.SX.sym("S", self.n_states * self.n_params)
        u = ca.SX.sym("u", self.n_inputs)
        theta = ca.SX.sym("theta", self.n_params)
        x = ca.DM(self.state_scale) * z
        y = self.base_functions["output"](x, u, self.parameter_function(theta))
        dy = ca.jacobian(y, z) @ ca.reshape(sens, self.n_states, self.n_params)
        dy = dy + ca.jacobian(y, theta)
        return ca.Function(
            "output", [z, sens, u, theta], [y, ca.vec(dy)], ["z", "S", "u", "theta"], ["y", "dy"]
        )

    # -- simulation ----------------------------------------------------------------------
    def check_profile(self, profile: InputProfile) -> None:
        """Raise :class:`InputError` if the profile does not fit the model or its bounds."""
        if not isinstance(profile, InputProfile):
            raise InputTypeError(f"profile must be an InputProfile, got {type(profile).__name__}")
        if profile.n_inputs != self.n_inputs:
            raise DimensionError(
                f"profile has {profile.n_inputs} input column(s), {self.name} has "
                f"{self.n_inputs} ({', '.join(self.input_names)})"
            )
        lower, upper = self.input_bounds
        for position, label in enumerate(self.input_names):
            values = profile.values[:, position]
            bad = np.flatnonzero((values < lower[position]) | (values > upper[position]))
            if bad.size:
                row = bad[0]
                time = profile.times[row]
                raise InputError(
                    f"input {label} = {values[row]:.6g} at t = {time:.6g} lies outside the "
                    f"input bounds [{lower[position]:.6g}, {upper[position]:.6g}] "
                    f"({bad.size} value(s) outside)"
                )

    def simulate(
        self,
        profile: InputProfile,
        sampling_times: Any,
        theta: Any = None,
        sensitivities: bool = False,
    ) -> Trajectory:
        """Simulate the model under ``profile`` and sample it.

        Parameters
        ----------
        profile : InputProfile
        sampling_times : array_like
            Strictly increasing times in the profile's span.
        theta : array_like, optional
            Parameter vector θ (nominal by default).
        sensitivities : bool
            Also return ∂y/∂θ (forward sensitivity equations).

        Raises
        ------
        InputError
            A profile outside the input bounds, or sampling times outside it.
        IntegrationError
            The integrator failed (the message names the time span and p).
        """
        self.check_profile(profile)
        sensitivities = as_flag(sensitivities, "sensitivities")
        theta = self.check_theta(theta)
        grid, positions = merged_grid(profile, sampling_times)
        start, end = self.input_ends(profile, grid)
        z0, s0 = (np.asarray(v).ravel() for v in self.initial_function(theta))
        initial = np.concatenate([z0, s0]) if sensitivities else z0
        function = self.trajectory_function(profile, grid, sensitivities)
        try:
            columns = np.asarray(function(initial, theta, start, end))
        except RuntimeError as error:
            raise self._locate_failure(grid, theta, start, end, initial, sensitivities) from error
        if not np.all(np.isfinite(columns)):
            raise self._locate_failure(grid, theta, start, end, initial, sensitivities)
        return self._sample(
            np.asarray(sampling_times, dtype=float),
            np.column_stack([initial, columns]),
            np.column_stack([start[:, :1], end]),
            positions,
            theta,
            sensitivities,
        )

    def symbolic_samples(
        self,
        profile: InputProfile,
        sampling_times: Any,
        theta: Any,
        values: Any = None,
        sensitivities: bool = False,
    ) -> tuple[ca.MX, ca.MX | None]:
        """Outputs (n_y × samples) and, if asked, vec ∂y/∂θ ((n_y·k) × samples) as CasADi MX.

        θ and/or the profile ``values`` may be MX symbols (estimation: θ;
        design: the values); the integrators are the cached ones of
        :meth:`trajectory_function`, so NLPs built on this are built once.
        Symbolic values use the ``restart`` trajectory (derivatives with
        respect to the profile).
        """
        self.check_profile(profile)
        grid, positions = merged_grid(profile, sampling_times)
        theta = ca.MX(theta) if not isinstance(theta, ca.MX) else theta
        symbolic = values is not None and isinstance(values, (ca.MX, ca.SX))
        values = profile.values if values is None else values
        start, end = self.input_ends(profile, grid, ca.MX(values))
        z0, s0 = self.initial_function(theta)
        initial = ca.vertcat(z0, s0) if sensitivities else z0
        function = self.trajectory_function(profile, grid, sensitivities, restart=symbolic)
        everything = ca.horzcat(initial, function(initial, theta, start, end))
        inputs = ca.horzcat(start[:, 0], end)
        n_x, k = self.n_states, self.n_params
        picked = [int(i) for i in positions]
        sampled, sampled_inputs = everything[:, picked], inputs[:, picked]
        sens = sampled[n_x:, :] if sensitivities else ca.MX.zeros(n_x * k, len(picked))
        y, dy = self.output_function.map(len(picked))(sampled[:n_x, :], sens, sampled_inputs, theta)
        return y, (dy if sensitivities else None)

    def symbolic_segment(
        self, profile: InputProfile, sampling_times: Any, theta: Any, initial: ca.MX
    ) -> tuple[ca.MX, ca.MX]:
        """Outputs at ``sampling_times`` (n_y × samples) and the scaled end state, from ``initial``.

        For multiple shooting: ``initial`` is the scaled state z = x/σ at
        ``profile.start`` (a decision variable), the samples lie in
        (start, end] and may be none.
        """
        times = np.asarray(sampling_times, dtype=float).ravel()
        extended = np.union1d(times, [profile.end])
        grid, positions = merged_grid(profile, extended)
        start, end = self.input_ends(profile, grid, ca.MX(profile.values))
        function = self.trajectory_function(profile, grid, False, restart=True)
        everything = ca.horzcat(initial, function(initial, theta, start, end))
        inputs = ca.horzcat(start[:, 0], end)
        picked = [int(positions[np.searchsorted(extended, t)]) for t in times]
        zeros = ca.MX.zeros(self.n_states * self.n_params, len(picked))
        y = ca.MX(self.n_outputs, 0)
        if picked:
            y, _ = self.output_function.map(len(picked))(
                everything[: self.n_states, picked], zeros, inputs[:, picked], theta
            )
        return y, everything[:, -1]

    def _sample(
        self,
        times: np.ndarray,
        everything: np.ndarray,
        inputs: np.ndarray,
        positions: np.ndarray,
        theta: np.ndarray,
        sensitivities: bool,
    ) -> Trajectory:
        """Outputs (and their sensitivities) at the grid points ``positions``."""
        everything, inputs = everything[:, positions], inputs[:, positions]
        n_x, k = self.n_states, self.n_params
        sens = everything[n_x:] if sensitivities else np.zeros((n_x * k, positions.size))
        evaluate = self.output_function.map(positions.size)
        y, dy = (np.asarray(v) for v in evaluate(everything[:n_x], sens, inputs, theta))
        derivative = None
        if sensitivities:
            derivative = dy.T.reshape(positions.size, k, self.n_outputs).transpose(0, 2, 1)
        return Trajectory(
            times=times,
            states=(everything[:n_x] * self.state_scale[:, None]).T,
            outputs=y.T,
            inputs=inputs.T,
            sensitivities=derivative,
        )

    def _locate_failure(
        self,
        grid: np.ndarray,
        theta: np.ndarray,
        start: np.ndarray,
        end: np.ndarray,
        initial: np.ndarray,
        sensitivities: bool,
    ) -> IntegrationError:
        """Re-run step by step (restarting at each) to name the step where integration fails."""
        step = self.step_integrator(sensitivities)
        physical = self.physical(theta)
        described = ", ".join(f"{n}={v:.6g}" for n, v in physical.items())
        state = initial
        for index in range(grid.size - 1):
            parameters = np.concatenate(
                [theta, start[:, index], end[:, index], [grid[index + 1] - grid[index]]]
            )
            try:
                state = np.asarray(step(x0=state, p=parameters)["xf"]).ravel()
                failed = not np.all(np.isfinite(state))
            except RuntimeError:
                failed = True
            if failed:
                span = (float(grid[index]), float(grid[index + 1]))
                return IntegrationError(
                    f"{self.method_name} failed to integrate {self.name} on t in "
                    f"[{span[0]:.6g}, {span[1]:.6g}] at parameters {described}",
                    time_span=span,
                    parameters=physical,
                )
        return IntegrationError(
            f"{self.method_name} failed to integrate {self.name} over "
            f"[{grid[0]:.6g}, {grid[-1]:.6g}] at parameters {described} (in one call; "
            "restarting at every step it succeeds: try tighter tolerances)",
            time_span=(float(grid[0]), float(grid[-1])),
            parameters=physical,
        )

    @property
    def method_name(self) -> str:
        """Name of the integrator plugin, upper case (for messages)."""
        return self.settings.method.upper()

    # -- saving -------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (CasADi Functions as ``serialize()`` strings)."""
        return describe(self)

    @classmethod
    def from_dict(cls, description: dict[str, Any]) -> ODEModel:
        """Inverse of :meth:`to_dict`."""
        functions, keywords = rebuild_arguments(description)
        keywords["options"] = ODEOptions(**keywords["options"])
        keywords["settings"] = IntegratorSettings(**keywords["settings"])
        return cls(*functions, **keywords)

    def __repr__(self) -> str:
        return (
            f"ODEModel({self.name!r}: states {list(self.state_names)}, "
            f"theta {self.parameter_names})"
        )


register_model_kind("ode", ODEModel.from_dict)
