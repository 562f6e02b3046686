"""Excitation signals for several inputs at once (Bombois (2013) §6.3, multivariable case).

A multivariable identification experiment needs every input excited and the
inputs not (or not fully) correlated with each other, otherwise the channels
cannot be told apart. This module gives three ways of doing that:

* :func:`prbs_channels` — circularly shifted copies of one maximum-length PRBS,
  mutually uncorrelated at every lag shorter than the shift (MATLAB's
  ``idinput`` with several channels does the same);
* :func:`multisine_channels` — zippered multisines (each line of the grid goes
  to one channel only, so the channels are exactly orthogonal over a period) or
  multisines sharing the lines with independent random phases;
* :class:`MatrixMASpectrum` — a matrix MA spectrum Φ_r(ω) = Σ_τ R_τ e^{−jωτ}
  (R_{−τ} = R_τᵀ, cross-spectra allowed), its minimum-phase spectral factor and
  a realisation r = L(q) w from unit white noise w.

All signals are arrays of shape (N, m), one column per input, ready for
:class:`casadi_oed.Dataset`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import lfilter

from .checks import as_count, as_float_array
from .errors import DimensionError, InputError, InputTypeError, SolverError
from .signals import _generator, _length, _levels, _prbs_layout, _register_sequence, multisine

__all__ = ["MatrixMASpectrum", "MultisineLayout", "multisine_channels", "prbs_channels"]


def _channel_count(n_inputs: Any) -> int:
    return as_count(n_inputs, "n_inputs", 1)


def prbs_channels(
    n_samples: int,
    n_inputs: int,
    *,
    band: float = 1.0,
    levels: tuple[float, float] = (-1.0, 1.0),
    order: int | None = None,
) -> np.ndarray:
    """m maximum-length PRBS, one per input, as shifted copies of one sequence.

    Channel i is the sequence of period P = 2ⁿ − 1 bits circularly shifted by
    i·⌊P/m⌋ bits. Over a whole period the circular cross-correlation of two
    channels (levels ±1) is exactly −1/P at every lag of fewer than ⌊P/m⌋ bits:
    the channels are uncorrelated up to that lag (and each channel is white up
    to the period, as one PRBS is).

    Parameters
    ----------
    n_samples : int
        Number of samples N.
    n_inputs : int
        Number of channels m ≥ 1.
    band : float, optional
        Upper band edge as a fraction of Nyquist: each bit is held ``round(1/band)``
        samples.
    levels : (float, float), optional
        The two values.
    order : int, optional
        Register length n (2 ≤ n ≤ 32); by default the smallest whose period
        covers the N samples.

    Returns
    -------
    numpy.ndarray, shape (N, m)
    """
    n, m = _length(n_samples), _channel_count(n_inputs)
    hold, order = _prbs_layout(n, band, order)
    bits_needed = -(-n // hold)
    period = 2**order - 1
    if period < m:
        raise InputError(
            f"order {order} gives a period of {period} bits, too short to shift for "
            f"n_inputs = {m} channels; use order >= {int(np.ceil(np.log2(m + 1)))}"
        )
    low, high = _levels(levels)
    bits = _register_sequence(order, period)
    shift = period // m
    columns = [np.resize(np.roll(bits, -i * shift), bits_needed) for i in range(m)]
    held = np.repeat(np.column_stack(columns), hold, axis=0)[:n]
    return np.where(held == 1, high, low)


class MultisineLayout(enum.Enum):
    """How the lines of a multisine are shared among the input channels."""

    ZIPPERED = "zippered"
    """Line j goes to channel j mod m only: the channels are exactly orthogonal."""

    RANDOM_PHASES = "random_phases"
    """Every channel has every line, with independent uniform random phases."""


def multisine_channels(
    n_samples: int,
    frequencies: Any,
    n_inputs: int,
    *,
    amplitudes: Any = None,
    layout: MultisineLayout = MultisineLayout.ZIPPERED,
    rng: np.random.Generator | int | None = None,
) -> np.ndarray:
    """One multisine per input channel, (N, m).

    Parameters
    ----------
    n_samples : int
        Number of samples N.
    frequencies : array_like
        The lines ω_j in rad/sample, in [0, π]; for exact orthogonality of a
        zippered multisine take them on the DFT grid, ω_j = 2π k_j / N.
    n_inputs : int
        Number of channels m.
    amplitudes : array_like, optional
        A_j of each line (default 1).
    layout : MultisineLayout
        ``ZIPPERED`` (default): each channel gets every m-th line (the lines
        sorted by frequency, line j to channel j mod m) with low-crest phases,
        so no two channels share a frequency and every sample
        cross-correlation over a period vanishes. ``RANDOM_PHASES``: every
        channel gets every line with independent random phases; the channels are
        then uncorrelated only on average over the phases.
    rng : numpy.random.Generator or int, optional
        For ``RANDOM_PHASES``.

    Returns
    -------
    numpy.ndarray, shape (N, m)
    """
    n, m = _length(n_samples), _channel_count(n_inputs)
    if not isinstance(layout, MultisineLayout):
        raise InputTypeError(
            f"layout must be a MultisineLayout ({', '.join(x.name for x in MultisineLayout)}), "
            f"got {layout!r}"
        )
    omega = np.atleast_1d(as_float_array(frequencies, "frequencies", ndim=None)).ravel()
    amplitude = (
        np.ones(omega.size)
        if amplitudes is None
        else np.atleast_1d(as_float_array(amplitudes, "amplitudes", ndim=None)).ravel()
    )
    if amplitude.shape != omega.shape:
        raise DimensionError(
            f"amplitudes has {amplitude.size} values but frequencies has {omega.size} lines"
        )
    if layout is MultisineLayout.RANDOM_PHASES:
        generator = _generator(rng)
        return np.column_stack(
            [multisine(n, omega, amplitude, phases="random", rng=generator) for _ in range(m)]
        )
    if omega.size < m:
        raise InputError(
            f"a zippered multisine needs at least one line per channel: frequencies has "
            f"{omega.size} line(s) for n_inputs = {m}"
        )
    order = np.argsort(omega, kind="stable")
    columns = []
    for channel in range(m):
        lines = order[channel::m]
        columns.append(multisine(n, omega[lines], amplitude[lines]))
    return np.column_stack(columns)


@dataclass(frozen=True)
class MatrixMASpectrum:
    """Φ_r(ω) = R_0 + Σ_{τ=1}^{M−1} (R_τ e^{−jωτ} + R_τᵀ e^{jωτ}): the spectrum of an
    m-channel MA(M−1) filter of white noise, R_τ = E[r(t) r(t−τ)ᵀ].

    The matrix generalisation of :class:`casadi_oed.MASpectrum` (for m = 1,
    R_τ = c_τ). The spectral factor is L(z) = Σ_{i=0}^{M−1} L_i z^{−i}, minimum
    phase, with Φ_r(ω) = L(e^{jω}) L(e^{jω})ᴴ; it is computed from the
    stochastic realisation of the covariance sequence (the Riccati recursion of
    the innovations form, which for an MA sequence is the limit of the block
    Cholesky factorisation of the block-Toeplitz covariance matrix).

    Parameters
    ----------
    covariances : array_like, shape (M, m, m)
        R_0, ..., R_{M−1}; R_0 symmetric. A 1-D array is the scalar case.
    """

    covariances: np.ndarray

    def __post_init__(self) -> None:
        values = as_float_array(self.covariances, "covariances", ndim=None)
        if values.ndim == 1:
            values = values[:, None, None]
        if values.ndim != 3 or values.shape[1] != values.shape[2] or values.shape[0] < 1:
            raise DimensionError(
                f"covariances must have shape (M, m, m) (R_0, ..., R_(M-1)), got {values.shape}"
            )
        if not np.allclose(values[0], values[0].T, rtol=0, atol=1e-12 * np.abs(values[0]).max()):
            raise InputError("covariances[0] (R_0, the covariance at lag 0) must be symmetric")
        object.__setattr__(self, "covariances", values)

    @property
    def n_inputs(self) -> int:
        """Number of channels m."""
        return int(self.covariances.shape[1])

    @property
    def n_lags(self) -> int:
        """M: the covariance is zero beyond lag M − 1."""
        return int(self.covariances.shape[0])

    def values(self, omega: Any) -> np.ndarray:
        """Φ_r(ω), shape (F, m, m), Hermitian at every ω."""
        omega = np.atleast_1d(as_float_array(omega, "omega", ndim=None)).ravel()
        phase = np.exp(-1j * np.outer(omega, np.arange(1, self.n_lags)))
        upper = np.einsum("ft,tij->fij", phase, self.covariances[1:])
        return self.covariances[0] + upper + np.conj(np.swapaxes(upper, 1, 2))

    def spectral_factor(
        self, *, tolerance: float = 1e-13, max_iterations: int = 100_000
    ) -> np.ndarray:
        """The minimum-phase factor's taps L_0, ..., L_{M−1}, shape (M, m, m).

        Raises
        ------
        InputError
            If Φ_r is not positive definite on the circle (the recursion meets a
            covariance that is not positive definite).
        SolverError
            If the recursion has not converged in ``max_iterations`` (zeros of
            the factor on or near the unit circle).
        """
        m, lags = self.n_inputs, self.n_lags
        r0 = self.covariances[0]
        if lags == 1:
            return _cholesky(r0)[None]
        size = m * (lags - 1)
        shift = np.eye(size, k=m)  # (A x)_i = x_(i+1): nilpotent, so C A^(τ−1) G = R_τ
        pick = np.eye(m, size)
        gain = np.concatenate(self.covariances[1:], axis=0)  # G = [R_1; ...; R_(M−1)]
        state = np.zeros((size, size))
        for _ in range(max_iterations):
            innovation = r0 - pick @ state @ pick.T
            cross = gain - shift @ state @ pick.T
            update = shift @ state @ shift.T + cross @ np.linalg.solve(
                _checked_positive(innovation), cross.T
            )
            change = np.max(np.abs(update - state))
            state = update
            if change <= tolerance * max(1.0, np.max(np.abs(state))):
                break
        else:
            raise SolverError(
                f"the matrix spectral factorisation did not converge in {max_iterations} "
                "iterations: the spectrum is (nearly) singular somewhere on the circle",
                solver="spectral-factor",
                status="max_iterations",
            )
        innovation = r0 - pick @ state @ pick.T
        kalman = (gain - shift @ state @ pick.T) @ np.linalg.inv(innovation)
        root = _cholesky(innovation)
        taps = [root, *(kalman[i * m : (i + 1) * m] @ root for i in range(lags - 1))]
        return np.array(taps)

    def realize(self, n_samples: int, rng: np.random.Generator | int | None = None) -> np.ndarray:
        """r(t) = Σ_i L_i w(t − i), w unit white Gaussian noise: shape (N, m), stationary
        from the first sample (the filter starts on M − 1 earlier noise samples)."""
        n = _length(n_samples)
        taps = self.spectral_factor()
        white = _generator(rng).standard_normal((n + self.n_lags - 1, self.n_inputs))
        out = np.zeros((white.shape[0], self.n_inputs))
        for i in range(self.n_inputs):
            for j in range(self.n_inputs):
                out[:, i] += lfilter(taps[:, i, j], [1.0], white[:, j])
        return out[self.n_lags - 1 :]


def _checked_positive(matrix: np.ndarray) -> np.ndarray:
    if np.linalg.eigvalsh(0.5 * (matrix + matrix.T))[0] <= 0:
        raise InputError(
            "covariances do not define a positive definite spectrum Φ_r(ω) on the unit "
            "circle (the realisation meets a non-positive innovation covariance)"
        )
    return matrix


def _cholesky(matrix: np.ndarray) -> np.ndarray:
    return np.linalg.cholesky(_checked_positive(0.5 * (matrix + matrix.T)))
