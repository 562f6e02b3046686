"""The design space of a nonlinear experiment: input profile, initial states, duration, samples.

Bombois (2013) chapter 9 designs the input of a batch; a practitioner also
chooses where the batch starts, how long it lasts and when it is sampled. A
:class:`DesignSpace` says which of these are decision variables and within
which bounds:

* the values of the template's input profile (its knots are kept), within the
  model's input bounds or tighter ones;
* initial states x(t0) of named states (replacing the model's x0(p) for those
  states; their sensitivity to θ is then zero);
* the duration: the profile's knots and the sampling times are stretched by
  duration / template duration (the template's times are fractions of the
  experiment);
* the sampling: a weight w_i ∈ [0, 1] per candidate sampling time of the
  template, Σ w_i ≤ budget (the relaxed, convex selection of Atkinson, Donev
  and Tobias, Optimum Experimental Designs (2007), chapter 9); the information
  is Σ_i w_i ψ_iᵀ Σ⁻¹ ψ_i. :attr:`SampleSelection.rounding` turns the relaxed
  weights into an integer selection of the ``budget`` largest ones.

A :class:`DesignPoint` is one experiment's values of every design variable;
:meth:`DesignSpace.realise` turns it into the model (with the designed initial
state) and the :class:`~casadi_oed.nonlinear.fisher.BatchExperiment` to run.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..checks import as_count, as_flag, as_float_array, as_number, check_keys, known_fields
from ..errors import DimensionError, InputError, InputTypeError
from .arguments import as_instance
from .fisher import BatchExperiment
from .integration import IntegratorSettings
from .ode import ODEModel, ODEOptions

__all__ = [
    "DesignLayout",
    "DesignPoint",
    "DesignSpace",
    "SampleSelection",
    "with_initial_state",
]


def _bound_pair(value: Any, name: str) -> tuple[float, float]:
    """A finite (lower, upper) pair with lower ≤ upper."""
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != 2:
        raise InputTypeError(f"{name} must be a pair (lower, upper), got {value!r}")
    lower = as_number(value[0], f"{name} lower")
    upper = as_number(value[1], f"{name} upper")
    if lower > upper:
        raise InputError(
            f"{name} is an infeasible bound set: lower {lower:g} > upper {upper:g} "
            "(lower <= upper is allowed)"
        )
    return lower, upper


@known_fields
@dataclass(frozen=True)
class SampleSelection:
    """Which candidate sampling times to measure: relaxed weights in [0, 1] with a budget.

    Parameters
    ----------
    budget : int
        Σ w_i ≤ budget (at least 1, at most the number of candidates).
    rounding : bool
        Report the integer selection of the ``budget`` largest weights (ties to
        the earlier time) as the design; its information is evaluated with
        weights 0/1. The relaxed optimum bounds the criterion of every integer
        selection with the same other design variables.
    """

    budget: int = 1
    rounding: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "budget", as_count(self.budget, "budget", 1))
        object.__setattr__(self, "rounding", as_flag(self.rounding, "rounding"))


@known_fields
@dataclass(frozen=True)
class DesignSpace:
    """Which variables of an experiment are designed, with their bounds.

    Parameters
    ----------
    inputs : bool
        Design the input profile's values (the template's knots are kept).
    input_bounds : pair of array_like, optional
        (lower, upper) per input, inside the model's input bounds (default:
        the model's). Must be finite for a multi-start or a factorial map.
    initial_states : mapping of str to (lower, upper)
        States whose initial value is designed, with its bounds.
    duration : (lower, upper), optional
        Design the experiment's duration within these bounds.
    sampling : SampleSelection, optional
        Select the sampling times among the template's (candidates).
    """

    inputs: bool = True
    input_bounds: tuple[Any, Any] | None = None
    initial_states: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    duration: tuple[float, float] | None = None
    sampling: SampleSelection | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", as_flag(self.inputs, "inputs"))
        states = check_keys(self.initial_states, "initial_states", self.initial_states)
        object.__setattr__(
            self,
            "initial_states",
            {key: _bound_pair(value, f"initial_states[{key!r}]") for key, value in states.items()},
        )
        if self.duration is not None:
            lower, upper = _bound_pair(self.duration, "duration")
            if lower <= 0:
                raise InputError(f"duration bounds must be positive, got ({lower:g}, {upper:g})")
            object.__setattr__(self, "duration", (lower, upper))
        if self.input_bounds is not None:
            pair = self.input_bounds
            if isinstance(pair, str | bytes) or not hasattr(pair, "__len__") or len(pair) != 2:
                raise InputTypeError(f"input_bounds must be a pair (lower, upper), got {pair!r}")
            ends = tuple(np.atleast_1d(as_float_array(end, "input_bounds", None)) for end in pair)
            if ends[0].shape != ends[1].shape or np.any(ends[0] > ends[1]):
                raise InputError(
                    f"input_bounds is an infeasible bound set: lower {ends[0].tolist()} > upper "
                    f"{ends[1].tolist()} somewhere (lower <= upper is allowed)"
                )
            object.__setattr__(self, "input_bounds", ends)
        if self.sampling is not None:
            as_instance(self.sampling, "sampling", SampleSelection)

    # -- layout of the design vector --------------------------------------------------------
    def layout(self, model: ODEModel, template: BatchExperiment) -> DesignLayout:
        """The design vector of one experiment: names, bounds and the template's values."""
        return DesignLayout.build(self, model, template)


@dataclass(frozen=True)
class DesignPoint:
    """One experiment's design: the profile values, initial states, duration, sample weights.

    Attributes
    ----------
    values : numpy.ndarray, shape (n_values, n_inputs)
    initial_states : dict of str to float
        The designed initial states (empty if none is designed).
    duration : float
    weights : numpy.ndarray, shape (n_candidates,)
        Sample weights (all ones when the sampling is not designed).
    """

    values: np.ndarray
    initial_states: dict[str, float]
    duration: float
    weights: np.ndarray


@dataclass(frozen=True)
class DesignLayout:
    """Position, name and bounds of every design variable of one experiment (internal)."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    start: np.ndarray
    space: DesignSpace
    template: BatchExperiment
    states: tuple[int, ...]
    state_labels: tuple[str, ...]
    model_bounds: tuple[np.ndarray, np.ndarray]

    @classmethod
    def build(cls, space: DesignSpace, model: ODEModel, template: BatchExperiment) -> DesignLayout:
        """Check ``space`` against the model and the template; lay out the vector."""
        as_instance(space, "space", DesignSpace)
        as_instance(model, "model", ODEModel)
        as_instance(template, "template", BatchExperiment)
        model.check_profile(template.profile)
        names: list[str] = []
        lower: list[float] = []
        upper: list[float] = []
        start: list[float] = []
        profile = template.profile
        bounds = _input_bounds(space, model)
        if space.inputs:
            for j, label in enumerate(model.input_names):
                for i in range(profile.n_values):
                    names.append(f"{label}[{i}]")
                    lower.append(bounds[0][j])
                    upper.append(bounds[1][j])
                    start.append(profile.values[i, j])
        states = []
        x0 = np.asarray(model.base_functions["initial_state"](model.nominal)).ravel()
        for label, (low, high) in space.initial_states.items():
            if label not in model.state_names:
                raise InputError(
                    f"initial_states names {label!r}, not a state of {model.name}: "
                    f"{list(model.state_names)}"
                )
            index = model.state_names.index(label)
            states.append(index)
            names.append(f"{label}(0)")
            lower.append(low)
            upper.append(high)
            start.append(float(np.clip(x0[index], low, high)))
        if space.duration is not None:
            names.append("duration")
            lower.append(space.duration[0])
            upper.append(space.duration[1])
            start.append(float(np.clip(profile.end - profile.start, *space.duration)))
        if space.sampling is not None:
            n = template.sampling_times.size
            if space.sampling.budget > n:
                raise InputError(
                    f"sampling budget {space.sampling.budget} exceeds the {n} candidate "
                    "sampling times of the template (1 to that number is allowed)"
                )
            names.extend(f"w[{i}]" for i in range(n))
            lower.extend([0.0] * n)
            upper.extend([1.0] * n)
            start.extend([space.sampling.budget / n] * n)
        if not names:
            raise InputError("the design space designs nothing: set inputs, initial_states, ...")
        return cls(
            tuple(names),
            np.asarray(lower),
            np.asarray(upper),
            np.clip(np.asarray(start), lower, upper),
            space,
            template,
            tuple(states),
            tuple(space.initial_states),
            bounds,
        )

    @property
    def size(self) -> int:
        """Number of design variables of one experiment."""
        return len(self.names)

    def split(self, vector: Any) -> tuple[Any, Any, Any, Any]:
        """(values matrix, initial states, duration, weights) of a numeric or symbolic vector.

        Undesigned parts take the template's values (duration ratio 1, weights 1).
        """
        profile, template = self.template.profile, self.template
        position = 0
        symbolic = isinstance(vector, ca.MX | ca.SX)
        if self.space.inputs:
            n = profile.n_values * profile.n_inputs
            piece = vector[position : position + n]
            shape = (profile.n_values, profile.n_inputs)
            values = ca.reshape(piece, *shape) if symbolic else np.reshape(piece, shape, order="F")
            position += n
        else:
            values = ca.DM(profile.values) if symbolic else profile.values
        states = vector[position : position + len(self.states)]
        position += len(self.states)
        duration = profile.end - profile.start
        if self.space.duration is not None:
            duration = vector[position]
            position += 1
        weights = np.ones(template.sampling_times.size)
        if self.space.sampling is not None:
            weights = vector[position : position + weights.size]
        return values, states, duration, weights

    def point(self, vector: Any) -> DesignPoint:
        """The :class:`DesignPoint` of a numeric design vector."""
        vector = np.clip(as_float_array(vector, "design vector"), self.lower, self.upper)
        if vector.size != self.size:
            raise DimensionError(f"design vector has {vector.size} entries, expected {self.size}")
        values, states, duration, weights = self.split(vector)
        names = self.state_labels
        return DesignPoint(
            values=np.array(values, dtype=float),
            initial_states={n: float(v) for n, v in zip(names, states, strict=True)},
            duration=float(duration),
            weights=np.array(weights, dtype=float),
        )

    def vector(self, point: DesignPoint) -> np.ndarray:
        """The design vector of a :class:`DesignPoint` (inverse of :meth:`point`)."""
        as_instance(point, "point", DesignPoint)
        parts = []
        if self.space.inputs:
            parts.append(np.asarray(point.values, dtype=float).ravel("F"))
        parts.append([point.initial_states[label] for label in self.state_labels])
        if self.space.duration is not None:
            parts.append([point.duration])
        if self.space.sampling is not None:
            parts.append(point.weights)
        return np.concatenate([np.asarray(p, dtype=float) for p in parts])

    def realise(
        self, model: ODEModel, point: DesignPoint, *, selected: bool = True
    ) -> tuple[ODEModel, BatchExperiment]:
        """The model with the designed initial state and the experiment of ``point``.

        With ``selected`` the experiment samples only the times of positive
        weight (an integer selection); its noise is the template's.
        """
        template = self.template
        profile = template.profile
        ratio = point.duration / (profile.end - profile.start)
        times = profile.start + ratio * (profile.times - profile.start)
        samples = profile.start + ratio * (template.sampling_times - profile.start)
        if selected:
            samples = samples[point.weights > 0.5]
        designed = type(profile)(times, point.values)
        experiment = BatchExperiment(designed, samples, template.noise_variance, template.outputs)
        if point.initial_states:
            model = with_initial_state(model, point.initial_states)
        return model, experiment


def _input_bounds(space: DesignSpace, model: ODEModel) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = model.input_bounds
    if space.input_bounds is None:
        return lower, upper
    n = model.n_inputs
    try:
        low, high = (np.broadcast_to(end, (n,)).astype(float) for end in space.input_bounds)
    except ValueError as error:
        raise DimensionError(
            f"input_bounds must be two numbers or two vectors of {n} (one per input)"
        ) from error
    if np.any(low < lower) or np.any(high > upper):
        raise InputError(
            f"input_bounds [{low.tolist()}, {high.tolist()}] lie outside the model's input "
            f"bounds [{lower.tolist()}, {upper.tolist()}] (only tighter bounds are allowed)"
        )
    return low, high


def with_initial_state(model: ODEModel, values: Mapping[str, float]) -> ODEModel:
    """``model`` with x(t0) of the named states set to numbers (the rest still x0(p)).

    Parameters
    ----------
    model : ODEModel
    values : mapping of str to float
        Initial value per state name.
    """
    as_instance(model, "model", ODEModel)
    values = check_keys(values, "values", model.state_names)
    values = {key: as_number(value, f"values[{key!r}]") for key, value in values.items()}
    base = model.base_functions
    p = ca.SX.sym("p", len(model.all_parameter_names))
    x0 = base["initial_state"](p)
    entries = [x0[i] for i in range(model.n_states)]
    for label, value in values.items():
        entries[model.state_names.index(label)] = ca.SX(value)
    initial = ca.Function("initial_state", [p], [ca.vertcat(*entries)], ["p"], ["x0"])
    designed = ODEModel(
        base["rhs"],
        base["output"],
        initial,
        states=model.state_names,
        inputs=model.input_names,
        parameters=model.all_parameter_names,
        outputs=model.output_names,
        nominal=model.nominal,
        log_parameters=model.log_parameters,
        fixed=model.fixed,
        settings=model.settings,
        options=ODEOptions(model.state_scale, model.input_bounds, model.name),
    )
    _share_integrators(model, designed, values)
    return designed


def settings_variant(model: ODEModel, settings: IntegratorSettings) -> ODEModel:
    """``model.with_settings(settings)``, made once per model and settings.

    The variant keeps its compiled integrators: an estimator or a design check built
    again and again on the same model (a Monte Carlo study) reuses them.
    """
    key = ("checking model", settings)
    cache = model._function_cache
    if key not in cache:
        cache[key] = model.with_settings(settings)
    return cache[key]


#: Cache entries of an ODEModel that take the initial state as an input (the integrators of
#: :mod:`~casadi_oed.nonlinear.trajectories`): the same for every x(t0).
_STATE_FREE = ("step", "trajectory", "hold_step", "hold")


def _share_integrators(model: ODEModel, designed: ODEModel, values: Mapping[str, float]) -> None:
    """Give ``designed`` (``model`` with another x(t0)) the integrators ``model`` compiled.

    Their dynamics, parameters, scaling and settings are the same: a loop that designs
    an initial state per round or per run (a sequential design, a coverage study)
    would otherwise compile every integrator again for each design. The models of
    other integrator settings already made from ``model`` are carried over the same way.
    """
    source, target = model._function_cache, designed._function_cache
    for key, function in source.items():
        if key[0] in _STATE_FREE:
            target[key] = function
    for key, variant in list(source.items()):
        if key[0] == "checking model":
            target[key] = with_initial_state(variant, values)
