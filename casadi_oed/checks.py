"""Argument checks shared by every module: finite float arrays with named errors."""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import DimensionError, InputError, InputTypeError

__all__ = ["as_float_array", "as_frequencies"]


def as_float_array(value: Any, name: str, ndim: int | None = 1) -> np.ndarray:
    """Convert ``value`` to a finite float array or raise naming ``name``."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InputTypeError(f"{name} must be numeric, got {type(value).__name__}") from error
    if ndim is not None and array.ndim != ndim:
        raise DimensionError(f"{name} must be {ndim}-dimensional, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        bad = np.flatnonzero(~np.isfinite(array.ravel()))
        raise InputError(
            f"{name} contains {bad.size} NaN or infinite value(s) (first at flat index "
            f"{bad[0]}); only finite values are allowed"
        )
    return array


def as_frequencies(omega: Any, name: str = "omega") -> np.ndarray:
    """A non-empty vector of finite frequencies (rad/sample) or an error naming ``name``."""
    omega = as_float_array(np.atleast_1d(omega), name)
    if omega.size == 0:
        raise InputError(f"{name} must contain at least one frequency, got an empty array")
    return omega
