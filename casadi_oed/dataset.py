"""Input–output data sets Z^N of one or several experiments (Bombois (2013) §6.1).

:class:`Dataset` carries u, y (and the excitation r, the noise realisation, the
identification controller C_id when known), the sampling time, names and units;
it detrends, splits into estimation and validation parts, merges several
experiments into one (:meth:`Dataset.merge`) and is saved losslessly without
pickle (NPZ or JSON).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import detrend as remove_trend

from .checks import as_float_array, as_number, known_fields
from .errors import DimensionError, InputError, InputTypeError
from .files import file_fields, load_arrays, required, save_arrays
from .polynomials import tf_to_polynomials

__all__ = ["Dataset"]

_FORMAT_VERSION = 1
_CONTROLLER_ARRAYS = ("controller_numerator", "controller_denominator")


@known_fields
@dataclass(frozen=True)
class Dataset:
    """Input–output data Z^N = {u(t), y(t)} of one experiment.

    Parameters
    ----------
    u, y : array_like, shape (N,) or (N, m) and (N,) or (N, p)
        Measured inputs and outputs, one column per channel.
    r : array_like, shape like u, optional
        The excitation, when known.
    noise : array_like, shape like y, optional
        The noise realisation (simulations only).
    controller : (numerator, denominator) in z⁻¹, optional
        C_id of a closed-loop experiment.
    metadata : dict
        Free JSON-serialisable description.
    sampling_time : float, optional
        Ts in seconds; models identified from the data then carry ``dt = Ts``
        and plots use Hz. ``None`` (the default) is an unspecified sampling
        time, python-control's ``dt=True``: the data are discrete-time and every
        frequency stays in rad/sample. A number is not the default because it
        would claim a unit the data do not have (``Ts = 1`` would turn
        rad/sample into "Hz" on the plots); :attr:`sampling_time` is always
        present, ``None`` saying "unknown".
    noise_variance : float, optional
        σ_e² of the noise e when it is known (a simulation: :func:`casadi_oed.simulate`
        records the plant's), ``None`` otherwise. Keyword argument.
    names, units : tuple of 2 entries
        Names and units of the input and of the output channels, for labels:
        (input, output). An entry is a string for a single channel and a
        sequence of one string per channel otherwise; the default names of
        several channels are numbered (``u1, u2, ...``) and the default units
        are empty. :attr:`input_names`, :attr:`output_names`,
        :attr:`input_units` and :attr:`output_units` always give one per channel.
    boundaries : tuple of int
        Samples at which a new experiment starts (empty: one experiment). Made
        by :meth:`merge`; :func:`casadi_oed.identify` never computes a
        prediction error across a boundary.

    Several channels (MATLAB's ``iddata`` with ``m`` inputs and ``p`` outputs)
    are given as u of shape (N, m) and y of shape (N, p); r then has u's shape
    and the noise y's. A single channel is stored as a one-dimensional array
    (an (N, 1) column becomes (N,)), so single-input single-output data look
    the same whichever way they were given; :attr:`input_data` and
    :attr:`output_data` are always two-dimensional. The identification
    controller C_id is stored only for single-input single-output data.
    """

    u: np.ndarray
    y: np.ndarray
    r: np.ndarray | None = None
    noise: np.ndarray | None = None
    controller: tuple[np.ndarray, np.ndarray] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    sampling_time: float | None = None
    names: tuple[Any, Any] = ("u", "y")
    units: tuple[Any, Any] = ("", "")
    boundaries: tuple[int, ...] = ()
    noise_variance: float | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        u, y = _channels(self.u, "u"), _channels(self.y, "y")
        if u.shape[0] != y.shape[0]:
            raise DimensionError(
                f"u has {u.shape[0]} samples but y has {y.shape[0]}; they must match"
            )
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "y", y)
        for name, like, what in (("r", u, "u"), ("noise", y, "y")):
            value = getattr(self, name)
            if value is not None:
                value = _channels(value, name)
                if value.shape != like.shape:
                    raise DimensionError(
                        f"{name} has shape {value.shape} but {what} has {like.shape}; "
                        "they must match"
                    )
                object.__setattr__(self, name, value)
        if self.controller is not None:
            if self.n_inputs != 1 or self.n_outputs != 1:
                raise InputError(
                    f"controller (C_id) is stored only for single-input single-output data; "
                    f"these data have {self.n_inputs} inputs and {self.n_outputs} outputs "
                    "(pass controller=None)"
                )
            object.__setattr__(self, "controller", tf_to_polynomials(self.controller, "controller"))
        if self.sampling_time is not None:
            ts = as_number(self.sampling_time, "sampling_time", lower=0.0, lower_open=True)
            object.__setattr__(self, "sampling_time", ts)
        if self.noise_variance is not None:
            variance = as_number(self.noise_variance, "noise_variance", lower=0.0)
            object.__setattr__(self, "noise_variance", variance)
        counts = (self.n_inputs, self.n_outputs)
        for name, default in (("names", ("u", "y")), ("units", ("", ""))):
            value = _labels(getattr(self, name), name, counts, default)
            object.__setattr__(self, name, value)
        if not isinstance(self.metadata, dict):
            raise InputTypeError(
                f"metadata must be a dict, got {type(self.metadata).__name__} {self.metadata!r}"
            )
        if isinstance(self.boundaries, str | bytes) or any(
            isinstance(b, bool | np.bool_ | str | bytes) for b in np.ravel(self.boundaries)
        ):
            raise InputTypeError(f"boundaries must be sample indices, got {self.boundaries!r}")
        try:
            starts = tuple(int(b) for b in self.boundaries)
        except (TypeError, ValueError):
            raise InputTypeError(
                f"boundaries must be sample indices, got {self.boundaries!r}"
            ) from None
        edges = (0, *starts, u.shape[0])
        integral = all(b == float(v) for b, v in zip(starts, self.boundaries, strict=True))
        if not integral or not all(a < b for a, b in itertools.pairwise(edges)):
            raise InputError(
                f"boundaries must be increasing integer sample indices in (0, N = {u.shape[0]}), "
                f"got {self.boundaries!r}"
            )
        object.__setattr__(self, "boundaries", starts)

    @classmethod
    def merge(cls, *datasets: Dataset) -> Dataset:
        """Several experiments as one multi-experiment data set (MATLAB's ``merge``).

        The records are put end to end and their seams kept in
        :attr:`boundaries`. They must share the sampling time, names and units;
        the controller and the noise variance are kept when they are the same
        for all (else None); the metadata become ``{"experiments": [each one's metadata]}``.
        """
        if len(datasets) == 1 and isinstance(datasets[0], list | tuple):
            datasets = tuple(datasets[0])
        if not datasets or not all(isinstance(d, Dataset) for d in datasets):
            raise InputTypeError(
                f"merge needs one or more Dataset objects (datasets), got "
                f"{[type(d).__name__ for d in datasets]}"
            )
        parts = [part for d in datasets for part in d.experiments()]
        first = parts[0]
        shapes = {(part.n_inputs, part.n_outputs) for part in parts}
        if len(shapes) > 1:
            raise DimensionError(
                f"the data sets to merge have different channel counts (inputs, outputs): "
                f"{sorted(shapes)}; they must agree"
            )
        for name in ("sampling_time", "names", "units"):
            values = {getattr(part, name) for part in parts}
            if len(values) > 1:
                raise InputError(
                    f"the data sets to merge have different {name}: {sorted(map(str, values))}"
                )
        arrays = {}
        for name in ("r", "noise"):
            present = [getattr(part, name) is not None for part in parts]
            arrays[name] = (
                np.concatenate([getattr(part, name) for part in parts]) if all(present) else None
            )
        controllers = [part.controller for part in parts]
        same = all(
            c is not None
            and controllers[0] is not None
            and all(np.array_equal(a, b) for a, b in zip(c, controllers[0], strict=True))
            for c in controllers
        )
        variances = {part.noise_variance for part in parts}
        sizes = np.cumsum([part.n_samples for part in parts])
        return cls(
            np.concatenate([part.u for part in parts]),
            np.concatenate([part.y for part in parts]),
            controller=controllers[0] if same else None,
            metadata={"experiments": [dict(part.metadata) for part in parts]},
            sampling_time=first.sampling_time,
            names=first.names,
            units=first.units,
            boundaries=tuple(int(b) for b in sizes[:-1]),
            noise_variance=variances.pop() if len(variances) == 1 else None,
            **arrays,
        )

    @property
    def n_experiments(self) -> int:
        """Number of experiments (1 unless :meth:`merge` made the data set)."""
        return len(self.boundaries) + 1

    def experiments(self) -> list[Dataset]:
        """The single experiments of a merged data set (``[self]`` for one)."""
        if not self.boundaries:
            return [self]
        edges = (0, *self.boundaries, self.n_samples)
        metadata = self.metadata.get("experiments", [])
        out = []
        for index, (start, stop) in enumerate(itertools.pairwise(edges)):
            arrays = {name: getattr(self, name) for name in ("u", "y", "r", "noise")}
            sliced = {n: None if v is None else v[start:stop] for n, v in arrays.items()}
            own = metadata[index] if index < len(metadata) else {}
            out.append(replace(self, boundaries=(), metadata=dict(own), **sliced))
        return out

    @property
    def time(self) -> np.ndarray:
        """Sample times t·Ts in s (t, the sample index, when Ts is unknown)."""
        return np.arange(self.n_samples) * (self.sampling_time or 1.0)

    def detrend(self, kind: str = "constant") -> Dataset:
        """u and y with their mean (``"constant"``) or best line (``"linear"``) removed.

        Each channel (and each experiment of a merged data set) separately.

        Identification assumes signals about an operating point; r, the noise
        record and everything else are kept as they are.
        """
        if kind not in ("constant", "linear"):
            raise InputError(f"kind must be 'constant' or 'linear', got {kind!r}")
        if self.boundaries:  # each experiment about its own operating point
            edges = (0, *self.boundaries, self.n_samples)
            u, y = self.u.copy(), self.y.copy()
            for start, stop in itertools.pairwise(edges):
                u[start:stop] = remove_trend(u[start:stop], axis=0, type=kind)
                y[start:stop] = remove_trend(y[start:stop], axis=0, type=kind)
            return replace(self, u=u, y=y)
        return replace(
            self,
            u=remove_trend(self.u, axis=0, type=kind),
            y=remove_trend(self.y, axis=0, type=kind),
        )

    def split(self, at: float | int = 0.5) -> tuple[Dataset, Dataset]:
        """(estimation, validation) parts: the first ``at`` samples (an int) or fraction.

        Both parts keep the controller, the sampling time, names and metadata.
        """
        if isinstance(at, bool) or not isinstance(at, int | float | np.integer | np.floating):
            raise InputTypeError(f"at must be a sample index or a fraction, got {at!r}")
        if self.boundaries:
            raise InputError(
                f"this data set merges {self.n_experiments} experiments; split one of "
                "data.experiments() (or keep whole experiments for validation)"
            )
        index = round(at * self.n_samples) if isinstance(at, float | np.floating) else int(at)
        if not 1 <= index < self.n_samples:
            raise InputError(
                f"at must leave samples on both sides (1 <= index < N = {self.n_samples}), "
                f"got {at!r} (index {index})"
            )

        def part(sl: slice) -> Dataset:
            arrays = {name: getattr(self, name) for name in ("u", "y", "r", "noise")}
            return replace(
                self,
                **{name: None if value is None else value[sl] for name, value in arrays.items()},
            )

        return part(slice(0, index)), part(slice(index, None))

    @property
    def n_inputs(self) -> int:
        """Number of input channels m."""
        return 1 if self.u.ndim == 1 else int(self.u.shape[1])

    @property
    def n_outputs(self) -> int:
        """Number of output channels p."""
        return 1 if self.y.ndim == 1 else int(self.y.shape[1])

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.u.shape[0])

    @property
    def input_data(self) -> np.ndarray:
        """The inputs as an (N, m) array (MATLAB's ``InputData``)."""
        return self.u.reshape(self.n_samples, self.n_inputs)

    @property
    def output_data(self) -> np.ndarray:
        """The outputs as an (N, p) array (MATLAB's ``OutputData``)."""
        return self.y.reshape(self.n_samples, self.n_outputs)

    @property
    def input_names(self) -> tuple[str, ...]:
        """One name per input channel."""
        return _per_channel(self.names[0])

    @property
    def output_names(self) -> tuple[str, ...]:
        """One name per output channel."""
        return _per_channel(self.names[1])

    @property
    def input_units(self) -> tuple[str, ...]:
        """One unit per input channel."""
        return _per_channel(self.units[0])

    @property
    def output_units(self) -> tuple[str, ...]:
        """One unit per output channel."""
        return _per_channel(self.units[1])

    def require_single_channel(self, what: str) -> None:
        """Refuse data with several channels for a single-input single-output method.

        Raises
        ------
        DimensionError
            Naming ``what``, the channel counts and how to pick channels.
        """
        if self.n_inputs != 1 or self.n_outputs != 1:
            raise DimensionError(
                f"{what} works on single-input single-output data, but data has "
                f"{self.n_inputs} input(s) {list(self.input_names)} and {self.n_outputs} "
                f"output(s) {list(self.output_names)}; pick one of each with "
                "data.channels(inputs=..., outputs=...)"
            )

    def channels(self, inputs: Any = None, outputs: Any = None) -> Dataset:
        """The data of some channels only (MATLAB's ``data(:, outputs, inputs)``).

        Parameters
        ----------
        inputs, outputs : sequence of int or str, or int or str, optional
            Channels to keep, by index or by name, in the order given; ``None``
            keeps all of them.

        Returns
        -------
        Dataset
            With r sliced like u and the noise like y; names and units follow
            the channels. The controller is kept only if the data stay
            single-input single-output.
        """
        keep_u = _select(inputs, self.input_names, "inputs")
        keep_y = _select(outputs, self.output_names, "outputs")

        def pick(array: np.ndarray | None, columns: list[int], width: int) -> Any:
            if array is None:
                return None
            return array.reshape(self.n_samples, width)[:, columns]

        def label(values: tuple[str, ...], columns: list[int]) -> Any:
            return tuple(values[i] for i in columns)

        return replace(
            self,
            u=pick(self.u, keep_u, self.n_inputs),
            y=pick(self.y, keep_y, self.n_outputs),
            r=pick(self.r, keep_u, self.n_inputs),
            noise=pick(self.noise, keep_y, self.n_outputs),
            names=(label(self.input_names, keep_u), label(self.output_names, keep_y)),
            units=(label(self.input_units, keep_u), label(self.output_units, keep_y)),
            controller=self.controller if len(keep_u) == len(keep_y) == 1 else None,
        )

    def __len__(self) -> int:
        return self.n_samples

    def _arrays(self) -> dict[str, np.ndarray]:
        arrays = {"u": self.u, "y": self.y}
        for name in ("r", "noise"):
            if getattr(self, name) is not None:
                arrays[name] = getattr(self, name)
        if self.controller is not None:
            arrays["controller_numerator"], arrays["controller_denominator"] = self.controller
        return arrays

    def save(self, path: str | Path) -> Path:
        """Write the data set losslessly: ``.npz`` (binary) or ``.json`` (text).

        JSON stores floats with Python's shortest round-trip representation, so
        both formats reload bit for bit. An existing file is replaced only after
        the new one is written completely (no half-written data on a crash).
        """
        header = {
            "kind": "casadi_oed.Dataset",
            "version": _FORMAT_VERSION,
            "metadata": self.metadata,
            "sampling_time": self.sampling_time,
            "names": list(self.names),
            "units": list(self.units),
            "boundaries": list(self.boundaries),
            "noise_variance": self.noise_variance,
        }
        return save_arrays(path, header, self._arrays())

    @classmethod
    def load(cls, path: str | Path) -> Dataset:
        """Read a file written by :meth:`save` (no pickle is ever used).

        Files without a sampling time or a noise variance load with ``None``.
        """
        kind = "casadi_oed.Dataset"
        header, arrays = load_arrays(path, kind, versions=(_FORMAT_VERSION,))
        source = f"path {str(path)!r}"
        for name in ("u", "y"):
            required(arrays, name, path, kind)
        unknown = set(arrays) - {"u", "y", "r", "noise", *_CONTROLLER_ARRAYS}
        if unknown:
            raise InputError(f"{source} holds arrays {sorted(unknown)} that a {kind} does not have")
        controller = None
        if any(name in arrays for name in _CONTROLLER_ARRAYS):
            controller = tuple(required(arrays, name, path, kind) for name in _CONTROLLER_ARRAYS)
            for name in _CONTROLLER_ARRAYS:
                arrays.pop(name)
        with file_fields(source, kind):
            return cls(
                controller=controller,
                metadata=header.get("metadata", {}),
                sampling_time=header.get("sampling_time"),
                names=_from_json(header.get("names", ("u", "y"))),
                units=_from_json(header.get("units", ("", ""))),
                boundaries=tuple(header.get("boundaries", ())),
                noise_variance=header.get("noise_variance"),
                **arrays,
            )


def _channels(value: Any, name: str) -> np.ndarray:
    """A signal as (N,) for one channel or (N, channels) for several."""
    array = as_float_array(value, name, ndim=None)
    if array.ndim == 2 and array.shape[1] == 1:
        array = array[:, 0]
    if array.ndim not in (1, 2) or array.shape[0] == 0 or array.size == 0:
        raise DimensionError(
            f"{name} must be an array of shape (N,) or (N, channels) with N >= 1 samples, "
            f"got shape {array.shape}"
        )
    return array


def _labels(value: Any, name: str, counts: tuple[int, int], default: tuple[str, str]) -> Any:
    """(input, output) labels: a string for one channel, a tuple of strings otherwise."""
    if not (isinstance(value, tuple | list) and len(value) == 2):
        raise InputError(
            f"{name} must be (input, output): for each a string, or one string per channel; "
            f"got {value!r}"
        )
    out = []
    for side, entry, count, fallback in zip(
        ("input", "output"), value, counts, default, strict=True
    ):
        if isinstance(entry, str):
            if count == 1:
                out.append(entry)
                continue
            if entry != fallback:
                raise InputError(
                    f"{name} gives one {side} label {entry!r} for {count} {side} channels; "
                    f"give {count} strings"
                )
            entry = tuple(f"{fallback}{i + 1}" if fallback else "" for i in range(count))
        if not (isinstance(entry, tuple | list) and all(isinstance(v, str) for v in entry)):
            raise InputTypeError(
                f"{name} must be (input, output) strings, one per channel; got {value!r}"
            )
        if len(entry) != count:
            raise DimensionError(
                f"{name} gives {len(entry)} {side} label(s) for {count} {side} channel(s)"
            )
        out.append(entry[0] if count == 1 else tuple(entry))
    return tuple(out)


def _per_channel(entry: str | tuple[str, ...]) -> tuple[str, ...]:
    return (entry,) if isinstance(entry, str) else tuple(entry)


def _select(wanted: Any, names: tuple[str, ...], argument: str) -> list[int]:
    """Channel indices from indices or names, refusing unknown ones by name."""
    if wanted is None:
        return list(range(len(names)))
    items = [wanted] if isinstance(wanted, str | int | np.integer) else list(wanted)
    if not items:
        raise InputError(f"{argument} must select at least one channel, got {wanted!r}")
    out = []
    for item in items:
        if isinstance(item, str):
            if item not in names:
                raise InputError(f"{argument}: no channel named {item!r}; channels: {list(names)}")
            out.append(names.index(item))
        elif isinstance(item, int | np.integer) and not isinstance(item, bool | np.bool_):
            if not 0 <= int(item) < len(names):
                raise InputError(
                    f"{argument}: channel index {item} out of range 0..{len(names) - 1}"
                )
            out.append(int(item))
        else:
            raise InputTypeError(
                f"{argument} must hold channel indices or names, got {type(item).__name__}"
            )
    return out


def _from_json(labels: Any) -> Any:
    """Labels read from JSON: lists back to tuples."""
    if not isinstance(labels, list | tuple):
        return labels
    return tuple(tuple(v) if isinstance(v, list) else v for v in labels)
