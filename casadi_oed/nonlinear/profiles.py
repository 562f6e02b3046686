"""Input profiles u(t) of continuous-time experiments: piecewise constant or linear.

A profile is given by its time knots and one value per knot (linear) or per
interval (constant). Integration works on a *grid* — the profile's knots merged
with the sampling times — and needs, on every grid step [a, b], the input at
both ends, u(a⁺) and u(b⁻); inside the step the input is the straight line
between them (for a constant profile both ends coincide). These end values are
*linear* in the profile's values, u(a⁺) = W_start · values, u(b⁻) = W_end ·
values, which is what lets :mod:`casadi_oed.nonlinear.design` optimise the values
symbolically with the same grid.

Times are continuous (seconds, minutes: the model's unit), inputs one column
each.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_float_array
from ..errors import DimensionError, InputError

__all__ = ["InputProfile", "PiecewiseConstant", "PiecewiseLinear", "merged_grid"]


def _values_matrix(values: Any, rows: int, what: str) -> np.ndarray:
    array = as_float_array(values, "values", ndim=None)
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2 or array.shape[0] != rows:
        raise DimensionError(
            f"values must have {rows} rows ({what}), one column per input; got shape "
            f"{np.shape(values)}"
        )
    return array


def _increasing_times(times: Any, name: str, minimum: int) -> np.ndarray:
    times = as_float_array(times, name)
    if times.size < minimum:
        raise DimensionError(f"{name} needs at least {minimum} entries, got {times.size}")
    if np.any(np.diff(times) <= 0):
        raise InputError(f"{name} must be strictly increasing, got {times.tolist()}")
    return times


@dataclass(frozen=True)
class InputProfile(ABC):
    """Base of the input profiles: knots ``times`` and ``values`` (rows) per input (columns).

    Use :class:`PiecewiseConstant` or :class:`PiecewiseLinear`.
    """

    times: np.ndarray
    values: np.ndarray

    @property
    def start(self) -> float:
        """First time of the profile (the experiment starts here)."""
        return float(self.times[0])

    @property
    def end(self) -> float:
        """Last time of the profile (the experiment ends here)."""
        return float(self.times[-1])

    @property
    def n_inputs(self) -> int:
        """Number of inputs (columns of ``values``)."""
        return int(self.values.shape[1])

    @property
    def n_values(self) -> int:
        """Number of free values per input (rows of ``values``)."""
        return int(self.values.shape[0])

    def with_values(self, values: Any) -> InputProfile:
        """The same knots with new values (same shape)."""
        return type(self)(self.times, values)

    @abstractmethod
    def piece(self, first: int, last: int) -> InputProfile:
        """The profile restricted to the knots ``times[first..last]`` (same kind)."""

    @abstractmethod
    def weights_at(self, t: np.ndarray) -> np.ndarray:
        """Matrix W (len(t) × n_values) with u(t⁺) = W · values (right-continuous)."""

    @abstractmethod
    def end_weights(self, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Matrices W_start, W_end (steps × n_values): u(a⁺) = W_start·values, u(b⁻) = W_end·values.

        ``grid`` must contain every knot of the profile (see :func:`merged_grid`).
        """

    @abstractmethod
    def rates(self) -> np.ndarray:
        """Rate of change du/dt inside each interval between knots, (n_knots − 1, n_inputs)."""

    def __call__(self, t: Any) -> np.ndarray:
        """u(t) at the times ``t`` (right-continuous at the knots), shape (len(t), n_inputs)."""
        t = np.atleast_1d(as_float_array(t, "t", ndim=None)).ravel()
        if np.any(t < self.start) or np.any(t > self.end):
            raise InputError(f"t must lie in the profile's span [{self.start}, {self.end}]")
        return self.weights_at(t) @ self.values


@dataclass(frozen=True)
class PiecewiseConstant(InputProfile):
    """u(t) = values[i] on [times[i], times[i+1]) (a zero-order hold).

    Parameters
    ----------
    times : array_like, shape (n + 1,)
        Interval edges, strictly increasing.
    values : array_like, shape (n,) or (n, n_inputs)
        One value per interval (and per input).
    """

    def __post_init__(self) -> None:
        times = _increasing_times(self.times, "times", 2)
        values = _values_matrix(self.values, times.size - 1, "one per interval")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)

    def piece(self, first: int, last: int) -> PiecewiseConstant:
        """See :meth:`InputProfile.piece`."""
        return PiecewiseConstant(self.times[first : last + 1], self.values[first:last])

    def weights_at(self, t: np.ndarray) -> np.ndarray:
        """See :meth:`InputProfile.weights_at`: the value of the interval holding t."""
        interval = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.n_values - 1)
        weights = np.zeros((t.size, self.n_values))
        weights[np.arange(t.size), interval] = 1.0
        return weights

    def end_weights(self, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`InputProfile.end_weights`: both ends take the interval's value."""
        weights = self.weights_at(0.5 * (grid[:-1] + grid[1:]))
        return weights, weights

    def rates(self) -> np.ndarray:
        """Zero inside the intervals; use :meth:`jumps` for the steps between them."""
        return np.zeros((self.n_values, self.n_inputs))

    def jumps(self) -> np.ndarray:
        """Steps u(times[i]⁺) − u(times[i]⁻) between consecutive intervals."""
        return np.diff(self.values, axis=0)


@dataclass(frozen=True)
class PiecewiseLinear(InputProfile):
    """u(t) linear between the knots: values[i] at times[i] (a first-order hold).

    Parameters
    ----------
    times : array_like, shape (n,)
        Knots, strictly increasing (n ≥ 2).
    values : array_like, shape (n,) or (n, n_inputs)
        Value at each knot (and per input).
    """

    def __post_init__(self) -> None:
        times = _increasing_times(self.times, "times", 2)
        values = _values_matrix(self.values, times.size, "one per knot")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)

    def piece(self, first: int, last: int) -> PiecewiseLinear:
        """See :meth:`InputProfile.piece`."""
        return PiecewiseLinear(self.times[first : last + 1], self.values[first : last + 1])

    def weights_at(self, t: np.ndarray) -> np.ndarray:
        """See :meth:`InputProfile.weights_at`: linear interpolation of the knot values."""
        interval = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.n_values - 2)
        fraction = (t - self.times[interval]) / (self.times[interval + 1] - self.times[interval])
        weights = np.zeros((t.size, self.n_values))
        rows = np.arange(t.size)
        weights[rows, interval] = 1.0 - fraction
        weights[rows, interval + 1] = fraction
        return weights

    def end_weights(self, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`InputProfile.end_weights`: linear interpolation of the knot values."""
        return self.weights_at(grid[:-1]), self.weights_at(grid[1:])

    def rates(self) -> np.ndarray:
        """du/dt on each interval between knots."""
        return np.diff(self.values, axis=0) / np.diff(self.times)[:, None]


def merged_grid(profile: InputProfile, sampling_times: Any) -> tuple[np.ndarray, np.ndarray]:
    """The integration grid (knots ∪ sampling times) and the sample positions in it.

    Parameters
    ----------
    profile : InputProfile
    sampling_times : array_like
        Strictly increasing times inside the profile's span.

    Returns
    -------
    grid : numpy.ndarray
        Sorted union of the knots and the sampling times (starts at ``profile.start``).
    positions : numpy.ndarray of int
        ``grid[positions] == sampling_times``.
    """
    times = _increasing_times(sampling_times, "sampling_times", 1)
    outside = (times < profile.start) | (times > profile.end)
    if np.any(outside):
        raise InputError(
            f"sampling_times must lie in the profile's span [{profile.start}, {profile.end}]; "
            f"{times[outside].tolist()} do not"
        )
    grid = np.union1d(profile.times, times)
    return grid, np.searchsorted(grid, times)
