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
    u, y : array_like, shape (N,)
        Measured input and output.
    r : array_like, shape (N,), optional
        The excitation, when known.
    noise : array_like, shape (N,), optional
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
    names, units : tuple of 2 str
        Name and unit of the input and of the output, for labels.
    boundaries : tuple of int
        Samples at which a new experiment starts (empty: one experiment). Made
        by :meth:`merge`; :func:`casadi_oed.identify` never computes a
        prediction error across a boundary.

    The data are single-input single-output (u and y one-dimensional):
    :attr:`n_inputs` = :attr:`n_outputs` = 1.
    """

    u: np.ndarray
    y: np.ndarray
    r: np.ndarray | None = None
    noise: np.ndarray | None = None
    controller: tuple[np.ndarray, np.ndarray] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    sampling_time: float | None = None
    names: tuple[str, str] = ("u", "y")
    units: tuple[str, str] = ("", "")
    boundaries: tuple[int, ...] = ()
    noise_variance: float | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        u = as_float_array(self.u, "u")
        y = as_float_array(self.y, "y")
        if u.size != y.size:
            raise DimensionError(f"u has {u.size} samples but y has {y.size}; they must match")
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "y", y)
        for name in ("r", "noise"):
            value = getattr(self, name)
            if value is not None:
                value = as_float_array(value, name)
                if value.size != u.size:
                    raise DimensionError(f"{name} has {value.size} samples, u and y have {u.size}")
                object.__setattr__(self, name, value)
        if self.controller is not None:
            object.__setattr__(self, "controller", tf_to_polynomials(self.controller, "controller"))
        if self.sampling_time is not None:
            ts = as_number(self.sampling_time, "sampling_time", lower=0.0, lower_open=True)
            object.__setattr__(self, "sampling_time", ts)
        if self.noise_variance is not None:
            variance = as_number(self.noise_variance, "noise_variance", lower=0.0)
            object.__setattr__(self, "noise_variance", variance)
        for name in ("names", "units"):
            value = getattr(self, name)
            if not (isinstance(value, tuple | list) and len(value) == 2):
                raise InputError(f"{name} must be (input, output), two strings; got {value!r}")
            if not all(isinstance(v, str) for v in value):
                raise InputTypeError(f"{name} must be (input, output), two strings; got {value!r}")
            object.__setattr__(self, name, tuple(str(v) for v in value))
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
        edges = (0, *starts, u.size)
        integral = all(b == float(v) for b, v in zip(starts, self.boundaries, strict=True))
        if not integral or not all(a < b for a, b in itertools.pairwise(edges)):
            raise InputError(
                f"boundaries must be increasing integer sample indices in (0, N = {u.size}), "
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

        Identification assumes signals about an operating point; r, the noise
        record and everything else are kept as they are.
        """
        if kind not in ("constant", "linear"):
            raise InputError(f"kind must be 'constant' or 'linear', got {kind!r}")
        if self.boundaries:  # each experiment about its own operating point
            edges = (0, *self.boundaries, self.n_samples)
            u, y = self.u.copy(), self.y.copy()
            for start, stop in itertools.pairwise(edges):
                u[start:stop] = remove_trend(u[start:stop], type=kind)
                y[start:stop] = remove_trend(y[start:stop], type=kind)
            return replace(self, u=u, y=y)
        return replace(self, u=remove_trend(self.u, type=kind), y=remove_trend(self.y, type=kind))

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
        """Number of inputs (1: u is one signal)."""
        return 1

    @property
    def n_outputs(self) -> int:
        """Number of outputs (1: y is one signal)."""
        return 1

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return int(self.u.size)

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
                names=tuple(header.get("names", ("u", "y"))),
                units=tuple(header.get("units", ("", ""))),
                boundaries=tuple(header.get("boundaries", ())),
                noise_variance=header.get("noise_variance"),
                **arrays,
            )
