"""The innovations-form state-space model delivered by subspace identification.

x(t+1) = A x(t) + B u(t) + K e(t),   y(t) = C x(t) + D u(t) + e(t),   cov e = Λ.

Its one-step-ahead predictor is the state-space form of the prediction error of
Bombois (2013) §6.1, (6.4), ε(t) = H⁻¹(y − G u) with G = C(zI − A)⁻¹B + D and
H = I + C(zI − A)⁻¹K:

x̂(t+1) = (A − KC) x̂(t) + (B − KD) u(t) + K y(t),   ŷ(t) = C x̂(t) + D u(t).

Frequencies are in rad/sample, as everywhere in the toolbox.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from .checks import as_count, as_float_array, as_frequencies, as_number, known_fields
from .errors import DimensionError

__all__ = ["SubspaceEstimate", "as_signal_matrix", "run_state_space"]


def as_signal_matrix(value: Any, name: str) -> np.ndarray:
    """Samples along rows: an (N,) vector becomes (N, 1); text, NaN and 3-D arrays are refused."""
    array = as_float_array(value, name, ndim=None)
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2:
        raise DimensionError(
            f"{name} must be an (N,) vector or an (N, channels) array, got shape {array.shape}"
        )
    if array.shape[1] == 0 or array.shape[0] == 0:
        raise DimensionError(
            f"{name} must have at least one sample and one channel, got shape {array.shape}"
        )
    return array


def run_state_space(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: np.ndarray,
    inputs: np.ndarray,
    x0: np.ndarray | None = None,
) -> np.ndarray:
    """Outputs (N, p) of x(t+1) = a x + b w, y = c x + d w driven by ``inputs`` (N, q)."""
    n = a.shape[0]
    driven = inputs @ b.T
    states = np.empty((inputs.shape[0], n))
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).copy()
    for t in range(inputs.shape[0]):
        states[t] = x
        x = a @ x + driven[t]
    return states @ c.T + inputs @ d.T


@known_fields
@dataclass(frozen=True)
class SubspaceEstimate:
    """A state-space model in innovations form identified from input-output data.

    Attributes
    ----------
    A, B, C, D, K : numpy.ndarray
        (n, n), (n, m), (p, n), (p, m), (n, p) matrices of the model above.
    noise_covariance : numpy.ndarray, shape (p, p)
        Λ̂, the sample covariance of the one-step prediction errors.
    singular_values : numpy.ndarray
        Singular values of the projected future outputs, largest first (plot them
        on a log scale to choose an order).
    order : int
        n, the state dimension.
    sampling_time : float or None
        Ts (s); the python-control model then carries ``dt = Ts``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    K: np.ndarray
    noise_covariance: np.ndarray
    singular_values: np.ndarray
    order: int
    sampling_time: float | None = None

    def __post_init__(self) -> None:
        n = as_count(self.order, "order", 1)
        m = as_float_array(self.B, "B", ndim=2).shape[1]
        p = as_float_array(self.C, "C", ndim=2).shape[0]
        expected = {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m), "K": (n, p)}
        expected["noise_covariance"] = (p, p)
        for name, shape in expected.items():
            value = as_float_array(getattr(self, name), name, ndim=2)
            if value.shape != shape:
                raise DimensionError(
                    f"{name} must have shape {shape} for order {n}, {m} input(s) and {p} "
                    f"output(s) (from A, B and C), got shape {value.shape}"
                )
            object.__setattr__(self, name, value)
        values = as_float_array(self.singular_values, "singular_values", ndim=1)
        object.__setattr__(self, "singular_values", values)
        object.__setattr__(self, "order", n)
        if self.sampling_time is not None:
            ts = as_number(self.sampling_time, "sampling_time", lower=0.0, lower_open=True)
            object.__setattr__(self, "sampling_time", ts)

    @property
    def n_inputs(self) -> int:
        """m, the number of input channels."""
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        """p, the number of output channels."""
        return self.C.shape[0]

    def to_statespace(self, *, noise: bool = False) -> control.StateSpace:
        """The model as a python-control ``StateSpace`` with ``dt`` = Ts (``True`` if unknown).

        With ``noise=True`` the inputs are [u; e] (matrices [B K] and [D I]), so the
        noise model H is the lower block; otherwise only G (u → y).
        """
        dt = True if self.sampling_time is None else self.sampling_time
        if noise:
            b = np.hstack([self.B, self.K])
            d = np.hstack([self.D, np.eye(self.n_outputs)])
            return control.ss(self.A, b, self.C, d, dt)
        return control.ss(self.A, self.B, self.C, self.D, dt)

    def frequency_response(self, omega: Any) -> np.ndarray:
        """G(e^{jω}) = C(e^{jω}I − A)⁻¹B + D at ω (rad/sample), shape (len(ω), p, m)."""
        omega = as_frequencies(omega)
        z = np.exp(1j * omega)[:, None, None]
        resolvent = np.linalg.solve(z * np.eye(self.order) - self.A, self.B.astype(complex))
        return self.C @ resolvent + self.D

    def _signals(self, u: Any, y: Any = None) -> tuple[np.ndarray, np.ndarray | None]:
        u = as_signal_matrix(u, "u")
        if u.shape[1] != self.n_inputs:
            raise DimensionError(
                f"u must have {self.n_inputs} column(s) (the model's inputs), got shape {u.shape}"
            )
        if y is None:
            return u, None
        y = as_signal_matrix(y, "y")
        if y.shape != (u.shape[0], self.n_outputs):
            raise DimensionError(
                f"y must have shape ({u.shape[0]}, {self.n_outputs}) to match u of shape "
                f"{u.shape} and the model's {self.n_outputs} output(s), got shape {y.shape}"
            )
        return u, y

    def simulate(self, u: Any) -> np.ndarray:
        """Noise-free output G u (N, p) from a zero initial state."""
        u, _ = self._signals(u)
        return run_state_space(self.A, self.B, self.C, self.D, u)

    def predict(self, u: Any, y: Any, x0: Any = None) -> np.ndarray:
        """One-step-ahead prediction ŷ(t | t−1) (N, p) of the innovations predictor.

        The predictor (module docstring) starts from ``x0`` (zero by default); y − ŷ
        are the prediction errors ε(t) of Bombois (2013) (6.4).
        """
        u, y = self._signals(u, y)
        a = self.A - self.K @ self.C
        b = np.hstack([self.B - self.K @ self.D, self.K])
        d = np.hstack([self.D, np.zeros((self.n_outputs, self.n_outputs))])
        return run_state_space(a, b, self.C, d, np.hstack([u, y]), x0)
