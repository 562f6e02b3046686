"""Data with several channels as the multivariable estimators read them.

A :class:`~casadi_oed.Dataset` may merge several experiments (``boundaries``);
every experiment starts at rest and no prediction error is computed across a
boundary, so the estimators work on the list of (u, y) segments.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..dataset import Dataset
from ..errors import DimensionError, InputTypeError
from .structure import MultivariableStructure

__all__ = ["channel_names", "data_segments", "markov_parameters"]


def _matrix(values: Any) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    return array[:, None] if array.ndim == 1 else array


def data_segments(
    structure: MultivariableStructure, data: Any, name: str = "data"
) -> tuple[list[tuple[np.ndarray, np.ndarray]], dict[str, Any]]:
    """The experiments of ``data`` as (u (N_s, m), y (N_s, p)) pairs, and its channel names.

    Raises
    ------
    InputTypeError
        If ``data`` is not a Dataset.
    DimensionError
        If its channel counts differ from the structure's; the message names both.
    """
    if not isinstance(data, Dataset):
        raise InputTypeError(f"{name} must be a Dataset, got {type(data).__name__}")
    u, y = _matrix(data.u), _matrix(data.y)
    if (u.shape[1], y.shape[1]) != (structure.n_inputs, structure.n_outputs):
        raise DimensionError(
            f"{name} has {u.shape[1]} input channel(s) and {y.shape[1]} output channel(s) but "
            f"{structure!r} has {structure.n_inputs} input(s) and {structure.n_outputs} "
            "output(s); they must agree"
        )
    cuts = list(getattr(data, "boundaries", ()) or ())
    segments = list(zip(np.split(u, cuts), np.split(y, cuts), strict=True))
    names = {
        "inputs": channel_names(data, "input", u.shape[1]),
        "outputs": channel_names(data, "output", y.shape[1]),
        "sampling_time": getattr(data, "sampling_time", None),
    }
    return segments, names


def channel_names(data: Any, kind: str, count: int) -> list[str]:
    """The names of the ``kind`` ("input" or "output") channels of ``data``.

    ``data.input_names`` / ``data.output_names`` when the data set names its
    channels, the SISO ``data.names`` pair for one channel, else u1, u2, … / y1, ….
    """
    names = getattr(data, f"{kind}_names", None)
    if names is not None and len(names) == count:
        return [str(item) for item in names]
    pair = getattr(data, "names", None)
    if count == 1 and pair is not None and len(pair) == 2:
        return [str(pair[0 if kind == "input" else 1])]
    letter = "u" if kind == "input" else "y"
    return [f"{letter}{index + 1}" for index in range(count)]


def markov_parameters(structure: MultivariableStructure, theta: Any, count: int) -> np.ndarray:
    """The first ``count`` impulse-response matrices h_0 = I, h_1, … of H(q, θ), (count, p, p).

    H⁻¹'s are read off the prediction error of unit impulses in y (u = 0):
    ε = H⁻¹ y; the power series of H then follows from h_0 = I,
    h_l = −Σ_{i=1..l} g_i h_{l−i} (g_l those of H⁻¹, g_0 = I as H is monic).
    """
    p, m = structure.n_outputs, structure.n_inputs
    inverse = np.empty((count, p, p))
    for j in range(p):
        impulse = np.zeros((count, p))
        impulse[0, j] = 1.0
        inverse[:, :, j] = structure.prediction_error(theta, np.zeros((count, m)), impulse)
    h = np.zeros((count, p, p))
    h[0] = np.eye(p)
    for lag in range(1, count):
        h[lag] = -sum(inverse[i] @ h[lag - i] for i in range(1, lag + 1))
    return h
