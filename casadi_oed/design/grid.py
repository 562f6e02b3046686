"""Frequency grids of the design constraints: bounds and weights between grid points.

A constraint is imposed on the user's grid and checked on a grid
:data:`CHECK_DENSITY` times denser (the same dense grid for every refinement of
it); violated peaks are located between dense points and added to the grid
(refinement), for a robust-performance constraint with failing dense points
beside them. Wherever the check or the
refinement looks, a bound γ(ω) or a weight W(ω) must have a value
(:class:`FrequencyBound`):

* a number is constant;
* a ``control.TransferFunction`` (or ``StateSpace``, or a (num, den) pair in z⁻¹)
  is evaluated exactly, |Γ(e^{jω})|, and a callable ``f(omega) -> values`` too;
* complex values (a frequency response sampled on the grid, or returned by the
  callable) mean their modulus, as for a system: a weight or a bound enters
  every constraint through |W(e^{jω})| only;
* values given on the user's grid are interpolated piecewise linearly in
  (log ω, log value), constant beyond the grid's ends: between two grid points
  the value stays between its neighbours. A bound γ on the performance J is
  interpolated *relative to the nominal* J(θ_init, ω) instead: γ(ω) =
  ρ(ω) J(θ_init, ω) with ρ = γ/J(θ_init) interpolated as above, so a
  requirement written as a margin over the nominal (γ = 1.1 |T(θ_init)|) is
  reproduced exactly between grid points and never falls below the nominal
  where the user's values do not (linear interpolation of γ under a resonance
  peak put it up to 6 % below, and sometimes below the nominal itself).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import control
import numpy as np

from ..checks import as_float_array
from ..errors import DimensionError, InputError, InputTypeError
from ..measures import weight_response

__all__ = [
    "CHECK_DENSITY",
    "FAILING_TOLERANCE",
    "MAX_PEAKS",
    "FrequencyBound",
    "added_frequencies",
    "dense_grid",
    "failing_peaks",
    "local_peak",
    "representatives",
]

CHECK_DENSITY = 10
#: A check fails where its ratio exceeds 1 + FAILING_TOLERANCE.
FAILING_TOLERANCE = 1e-6


def _is_system(value: Any) -> bool:
    return isinstance(value, control.TransferFunction | control.StateSpace) or (
        isinstance(value, tuple) and len(value) == 2
    )


def _modulus(value: Any) -> Any:
    """|value| for complex numbers or arrays; anything else unchanged (checked later)."""
    if isinstance(value, str | bytes):
        return value
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        return value
    return np.abs(array) if np.iscomplexobj(array) else value


def _log_frequency(omega: np.ndarray, floor: float) -> np.ndarray:
    return np.log(np.maximum(omega, floor))


class FrequencyBound:
    """A positive function of ω given as a number, a system, a callable or grid values.

    Parameters
    ----------
    value : float, control.TransferFunction, (num, den), callable or array_like
        See the module docstring.
    omega : array_like
        The grid on which array values are given (ignored otherwise).
    name : str
        Argument name for error messages.
    allow_zero : bool
        Whether 0 is a valid value (a weight may vanish; a bound may not).
    """

    def __init__(self, value: Any, omega: Any, name: str, allow_zero: bool = False) -> None:
        self.name, self.allow_zero = name, allow_zero
        self.omega = as_float_array(np.atleast_1d(omega), "omega")
        self.kind = "values"
        if isinstance(value, bool):
            raise InputTypeError(
                f"{name} must be a number, a system, a callable or values, got bool"
            )
        if _is_system(value):
            self.kind, self.value = "system", value
            weight_response(value, self.omega, name)  # checks the system
        elif callable(value):
            self.kind, self.value = "callable", value
        else:
            values = np.atleast_1d(as_float_array(_modulus(value), name, ndim=None))
            if values.ndim != 1:
                raise DimensionError(f"{name} must be 1-dimensional, got shape {values.shape}")
            if values.size == 1:
                self.kind, self.value = "constant", float(values[0])
            elif values.size != self.omega.size:
                raise DimensionError(
                    f"{name} must be a scalar or have one value per frequency "
                    f"({self.omega.size}), got {values.size} values"
                )
            else:
                self.value = values
        self._check(self.on(self.omega), self.omega)

    @property
    def exact(self) -> bool:
        """True when the function is known everywhere (not interpolated)."""
        return self.kind != "values"

    def _check(self, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
        bad = ~np.isfinite(values) | ((values < 0) if self.allow_zero else (values <= 0))
        if np.any(bad):
            index = int(np.flatnonzero(bad)[0])
            allowed = ">= 0" if self.allow_zero else "> 0"
            raise InputError(
                f"{self.name} must be finite and {allowed} at every frequency, got "
                f"{values[index]!r} at omega = {grid[index]:.6g}"
            )
        return values

    def on(
        self, grid: Any, nominal: Callable[[np.ndarray], np.ndarray] | None = None
    ) -> np.ndarray:
        """The values on ``grid``; ``nominal(grid)`` (J(θ_init, ω)) makes grid values
        interpolate relative to it (see the module docstring)."""
        grid = np.asarray(grid, dtype=float)
        if self.kind == "constant":
            return np.full(grid.shape, self.value)
        if self.kind == "system":
            return np.abs(weight_response(self.value, grid, self.name))
        if self.kind == "callable":
            values = np.atleast_1d(_modulus(self.value(grid)))
            values = as_float_array(values, f"{self.name}(omega)")
            if values.shape != grid.shape:
                raise DimensionError(
                    f"{self.name}(omega) must return one value per frequency, got shape "
                    f"{values.shape} for {grid.size} frequencies"
                )
            return self._check(values, grid)
        values = self.value
        if nominal is not None:
            reference, target = nominal(self.omega), nominal(grid)
            return target * self._interpolate(values / reference, grid)
        return self._interpolate(values, grid)

    def _interpolate(self, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
        order = np.argsort(self.omega)
        omega, values = self.omega[order], values[order]
        positive = omega[omega > 0]
        floor = 1e-3 * positive.min() if positive.size else 1e-12
        x, at = _log_frequency(omega, floor), _log_frequency(grid, floor)
        if np.all(values > 0):
            return np.exp(np.interp(at, x, np.log(values)))
        return np.interp(at, x, values)  # a weight that vanishes somewhere

    def describe(self) -> Any:
        """What to hand to a constraint rebuilt on another grid: the original value."""
        return self.value


def failing_peaks(
    grid: np.ndarray, ratio: np.ndarray, tolerance: float = FAILING_TOLERANCE
) -> np.ndarray:
    """The worst frequency of every contiguous run of the grid where ratio > 1 + tol.

    Adding one frequency per violated interval (rather than all of them) keeps
    the refined problem free of nearly duplicate LMIs.
    """
    failing = ratio > 1.0 + tolerance
    if not failing.any():
        return np.zeros(0)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], failing.astype(int), [0]])))
    return np.array(
        [
            grid[start + np.argmax(ratio[start:stop])]
            for start, stop in zip(edges[::2], edges[1::2], strict=True)
        ]
    )


def local_peak(
    function: Any, omega: float, step: float, lower: float, upper: float, value: float | None = None
) -> float:
    """Maximiser of a scalar function of ω within one grid step of ``omega``
    (``value``: the function at ``omega`` when already known)."""
    from scipy.optimize import minimize_scalar

    if step <= 0:
        return omega
    bounds = (max(lower, omega - step), min(upper, omega + step))
    found = minimize_scalar(
        lambda w: -float(function(np.array([w]))[0]),
        bounds=bounds,
        method="bounded",
        options={"xatol": 1e-6 * step},
    )
    if value is None:
        value = float(function(np.array([omega]))[0])
    return float(found.x) if -found.fun >= value else omega


def dense_grid(omega: np.ndarray) -> np.ndarray:
    """A grid CHECK_DENSITY times denser spanning the same range."""
    if omega.size == 1:
        return omega.copy()
    return np.linspace(omega.min(), omega.max(), CHECK_DENSITY * omega.size)


#: At most this many failing frequencies join the grids in one refinement round.
MAX_PEAKS = 20


def representatives(omega: np.ndarray) -> np.ndarray:
    """Failing dense-grid frequencies, thinned to at most :data:`MAX_PEAKS` spread over
    their range: the frequencies one refinement round adds to every constraint."""
    omega = np.unique(omega)
    if omega.size <= MAX_PEAKS:
        return omega
    return omega[np.linspace(0, omega.size - 1, MAX_PEAKS).round().astype(int)]


def added_frequencies(before: list[Any], after: list[Any], peaks: np.ndarray) -> np.ndarray:
    """Every frequency a refinement round added: the peaks and what constraints added
    beside them (:func:`~casadi_oed.design.robust_performance.beside_peaks`)."""
    grids = [
        np.setdiff1d(getattr(new, "omega", ()), getattr(old, "omega", ()))
        for old, new in zip(before, after, strict=True)
    ]
    return np.unique(np.concatenate([peaks, *grids]))
