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

__all__ = ["data_segments", "markov_parameters"]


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
    u, y = data.input_data, data.output_data
    if (u.shape[1], y.shape[1]) != (structure.n_inputs, structure.n_outputs):
        raise DimensionError(
            f"{name} has {u.shape[1]} input channel(s) {list(data.input_names)} and "
            f"{y.shape[1]} output channel(s) {list(data.output_names)} but {structure!r} has "
            f"{structure.n_inputs} input(s) and {structure.n_outputs} output(s); they must agree"
        )
    cuts = list(data.boundaries)
    segments = list(zip(np.split(u, cuts), np.split(y, cuts), strict=True))
    names = {
        "inputs": list(data.input_names),
        "outputs": list(data.output_names),
        "sampling_time": data.sampling_time,
    }
    return segments, names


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
        h[lag] = -np.einsum("ijk,ikl->jl", inverse[1 : lag + 1], h[lag - 1 :: -1])
    return h
