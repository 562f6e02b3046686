"""Excitation signals (what MATLAB's ``idinput`` gives) and their crest factor.

- :func:`prbs` — a maximum-length pseudo-random binary sequence (linear feedback
  shift register), each bit held ``1/band`` samples so its power sits below
  ``band`` · Nyquist;
- :func:`random_binary` and :func:`random_gaussian` — band-limited random
  signals (white Gaussian noise with the DFT bins outside the band removed; the
  binary one is its sign);
- :func:`multisine` — Σ A_i cos(ω_i t + φ_i) with Schroeder, random or
  low-crest-factor phases (Schroeder's start improved by alternating clipping
  and least-squares re-projection on the prescribed amplitudes, a Van der
  Ouderaa-type iteration). :class:`~casadi_oed.MultisineSpectrum` realises a
  designed multisine with it.

Bands are fractions of the Nyquist frequency, as in ``idinput``: ``band=(0, 1)``
is white, ``(0, 0.2)`` keeps ω ≤ 0.2 π rad/sample. Levels and RMS are the
amplitude controls. Everything random takes ``rng``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .checks import as_count, as_float_array, as_number
from .errors import DimensionError, InputError, InputTypeError

__all__ = ["crest_factor", "multisine", "prbs", "random_binary", "random_gaussian"]

# Feedback taps (1-indexed register positions) of maximum-length LFSRs, n = 2..32
# (Xilinx application note XAPP052, Table 3); the period 2ⁿ − 1 is tested.
_TAPS = {
    2: (2, 1), 3: (3, 2), 4: (4, 3), 5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4),
    9: (9, 5), 10: (10, 7), 11: (11, 9), 12: (12, 6, 4, 1), 13: (13, 4, 3, 1),
    14: (14, 5, 3, 1), 15: (15, 14), 16: (16, 15, 13, 4), 17: (17, 14), 18: (18, 11),
    19: (19, 6, 2, 1), 20: (20, 17), 21: (21, 19), 22: (22, 21), 23: (23, 18),
    24: (24, 23, 22, 17), 25: (25, 22), 26: (26, 6, 2, 1), 27: (27, 5, 2, 1), 28: (28, 25),
    29: (29, 27), 30: (30, 6, 4, 1), 31: (31, 28), 32: (32, 22, 2, 1),
}  # fmt: skip


def _length(N: Any) -> int:
    if isinstance(N, bool | np.bool_) or not isinstance(N, int | np.integer):
        raise InputTypeError(
            f"N must be a positive integer (n_samples), got {type(N).__name__} {N!r}"
        )
    if N < 1:
        raise InputError(f"N must be a positive integer (n_samples), got {N!r}")
    return int(N)


def _band(band: Any) -> tuple[float, float]:
    wanted = f"band must be (low, high), fractions of the Nyquist frequency; got {band!r}"
    if isinstance(band, str | bytes) or not hasattr(band, "__len__") or len(band) != 2:
        raise InputTypeError(wanted)
    if any(
        isinstance(v, bool | np.bool_) or not isinstance(v, int | float | np.number) for v in band
    ):
        raise InputTypeError(wanted)
    low, high = (float(v) for v in band)
    if not 0.0 <= low < high <= 1.0:
        raise InputError(f"band must satisfy 0 <= low < high <= 1, got {band!r}")
    return low, high


def _levels(levels: Any) -> tuple[float, float]:
    values = as_float_array(levels, "levels")
    if values.shape != (2,):
        raise DimensionError(f"levels must be (low, high), two numbers; got {levels!r}")
    low, high = values
    if not low < high:
        raise InputError(f"levels must be (low, high) with low < high, got {levels!r}")
    return float(low), float(high)


def _generator(rng: np.random.Generator | int | None) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def crest_factor(signal: Any) -> float:
    """max |x| / rms(x) (√2 for a sine, 1 for a binary signal)."""
    x = as_float_array(signal, "signal")
    if x.size == 0:
        raise InputError("signal is empty: its crest factor is undefined")
    rms = float(np.sqrt(np.mean(x**2)))
    if rms == 0.0:
        raise InputError("signal is identically zero: its crest factor is undefined")
    return float(np.max(np.abs(x)) / rms)


def _register_sequence(order: int, length: int) -> np.ndarray:
    taps = np.array(_TAPS[order]) - 1
    state = np.ones(order, dtype=np.uint8)
    bits = np.empty(length, dtype=np.uint8)
    for i in range(length):
        bits[i] = state[-1]
        feedback = np.bitwise_xor.reduce(state[taps])
        state[1:] = state[:-1]
        state[0] = feedback
    return bits


def _prbs_layout(n: int, band: Any, order: Any) -> tuple[int, int]:
    """(hold, register order) of an n-sample PRBS with power below ``band`` × Nyquist;
    the shortest register whose period covers the held bits when ``order`` is None."""
    if isinstance(band, bool | np.bool_) or not isinstance(band, int | float | np.number):
        raise InputTypeError(
            f"band must be in (0, 1] (fraction of Nyquist), got {type(band).__name__} {band!r}"
        )
    if not 0.0 < band <= 1.0:
        raise InputError(f"band must be in (0, 1] (fraction of Nyquist), got {band!r}")
    hold = max(1, round(1.0 / band))
    if order is None:
        order = max(2, int(np.ceil(np.log2(-(-n // hold) + 1))))
    if isinstance(order, bool | np.bool_) or not isinstance(order, int | np.integer):
        raise InputTypeError(f"order must be an integer in [2, 32], got {order!r}")
    if order not in _TAPS:
        raise InputError(f"order must be an integer in [2, 32], got {order!r}")
    return hold, int(order)


def prbs(
    n_samples: int,
    *,
    band: float = 1.0,
    levels: tuple[float, float] = (-1.0, 1.0),
    order: int | None = None,
) -> np.ndarray:
    """A maximum-length PRBS of N samples.

    Parameters
    ----------
    n_samples : int
        Number of samples.
    band : float, optional
        Upper band edge as a fraction of Nyquist: each bit is held
        ``round(1/band)`` samples (``idinput``'s ``[0 band]``).
    levels : (float, float), optional
        The two values.
    order : int, optional
        Register length n (period 2ⁿ − 1 bits, 2 ≤ n ≤ 32); default the smallest
        whose period covers the N samples, so the sequence does not repeat.

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    n = _length(n_samples)
    hold, order = _prbs_layout(n, band, order)
    bits_needed = -(-n // hold)
    low, high = _levels(levels)
    period = 2**order - 1
    bits = _register_sequence(order, min(bits_needed, period))
    bits = np.resize(bits, bits_needed)
    return np.where(np.repeat(bits, hold)[:n] == 1, high, low)


def _band_limited_noise(n: int, band: tuple[float, float], rng: np.random.Generator) -> np.ndarray:
    frequency = np.arange(n // 2 + 1) / (n / 2)  # fraction of Nyquist of each DFT bin
    outside = (frequency < band[0]) | (frequency > band[1])
    if np.all(outside):
        spacing = 2.0 / n
        raise InputError(
            f"band {band} contains no frequency of the DFT grid of N = {n} samples (spacing "
            f"{spacing:.3g} of Nyquist): widen the band or use more samples"
        )
    spectrum = np.fft.rfft(rng.standard_normal(n))
    spectrum[outside] = 0.0
    return np.fft.irfft(spectrum, n)


def random_gaussian(
    n_samples: int,
    *,
    band: tuple[float, float] = (0.0, 1.0),
    rms: float = 1.0,
    rng: np.random.Generator | int | None = None,
) -> np.ndarray:
    """Gaussian noise with its power in ``band`` (fractions of Nyquist), RMS ``rms``."""
    n = _length(n_samples)
    rms = as_number(rms, "rms", lower=0.0, lower_open=True)
    x = _band_limited_noise(n, _band(band), _generator(rng))
    return rms * x / np.sqrt(np.mean(x**2))


def random_binary(
    n_samples: int,
    *,
    band: tuple[float, float] = (0.0, 1.0),
    levels: tuple[float, float] = (-1.0, 1.0),
    rng: np.random.Generator | int | None = None,
) -> np.ndarray:
    """A random binary signal: the sign of band-limited Gaussian noise (``idinput`` 'rbs')."""
    n = _length(n_samples)
    low, high = _levels(levels)
    x = _band_limited_noise(n, _band(band), _generator(rng))
    return np.where(x >= 0.0, high, low)


def _schroeder(amplitudes: np.ndarray) -> np.ndarray:
    """Schroeder's phases, weighted by the line powers (flat lines: −π i(i−1)/K)."""
    weights = amplitudes**2 / max(np.sum(amplitudes**2), 1e-300)
    index = np.arange(amplitudes.size)
    return -2.0 * np.pi * np.array([np.sum((i - index[:i]) * weights[:i]) for i in index])


def multisine(
    n_samples: int,
    frequencies: Any,
    amplitudes: Any = None,
    *,
    phases: str = "low_crest",
    iterations: int = 300,
    rms: float | None = None,
    rng: np.random.Generator | int | None = None,
) -> np.ndarray:
    """Σ_i A_i cos(ω_i t + φ_i), t = 0..N−1.

    Parameters
    ----------
    n_samples : int
    frequencies : array_like
        ω_i in rad/sample, in [0, π]. For a periodic signal take ω_i = 2π k_i/N.
    amplitudes : array_like, optional
        A_i (default 1 each).
    phases : {"low_crest", "schroeder", "random"}
        ``"low_crest"`` (default) starts from Schroeder's phases and keeps the
        best of ``iterations`` clipping/re-projection steps; the line amplitudes
        are kept exactly. Lines on the DFT grid of N (ω_i = 2π k_i/N) are
        projected with the FFT, others by least squares.
    iterations : int
        Steps of the low-crest iteration.
    rms : float, optional
        Scale the signal to this RMS (all amplitudes by the same factor).
    rng : numpy.random.Generator or int, optional
        For ``phases="random"`` only.

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    n = _length(n_samples)
    omega = np.atleast_1d(as_float_array(frequencies, "frequencies", ndim=None)).ravel()
    if omega.size == 0 or np.any((omega < 0) | (omega > np.pi)):
        raise InputError(f"frequencies must be a non-empty set in [0, π] rad/sample, got {omega}")
    amplitude = (
        np.ones(omega.size)
        if amplitudes is None
        else np.atleast_1d(as_float_array(amplitudes, "amplitudes", ndim=None)).ravel()
    )
    if amplitude.shape != omega.shape or np.any(amplitude < 0):
        raise InputError(f"amplitudes must be {omega.size} values >= 0, got {amplitude}")
    if phases not in ("low_crest", "schroeder", "random"):
        raise InputError(f"phases must be 'low_crest', 'schroeder' or 'random', got {phases!r}")
    iterations = as_count(iterations, "iterations", 0)
    if rms is not None:
        rms = as_number(rms, "rms", lower=0.0, lower_open=True)
    harmonic = np.round(omega * n / (2 * np.pi))
    on_grid = bool(np.allclose(harmonic * 2 * np.pi / n, omega, rtol=0, atol=1e-12 / n))
    if on_grid and n > 1:
        bins = harmonic.astype(int)
        scale = np.where((bins == 0) | (2 * bins == n), n, n / 2)

        def signal(phi: np.ndarray) -> np.ndarray:
            spectrum = np.zeros(n // 2 + 1, dtype=complex)
            spectrum[bins] = amplitude * np.exp(1j * phi) * scale
            return np.fft.irfft(spectrum, n)

        def project(x: np.ndarray) -> np.ndarray:
            return np.angle(np.fft.rfft(x)[bins])

    else:
        t = np.arange(n)[:, None]
        cosines, sines = np.cos(omega * t), np.sin(omega * t)
        # Least-squares projection on the lines: the pseudo-inverse once, then products.
        projector = np.linalg.pinv(np.hstack([cosines, -sines]))

        def signal(phi: np.ndarray) -> np.ndarray:
            return cosines @ (amplitude * np.cos(phi)) - sines @ (amplitude * np.sin(phi))

        def project(x: np.ndarray) -> np.ndarray:
            fit = projector @ x
            return np.arctan2(fit[amplitude.size :], fit[: amplitude.size])

    if phases == "random":
        best = _generator(rng).uniform(0.0, 2.0 * np.pi, omega.size)
    else:
        best = _schroeder(amplitude)
    if phases == "low_crest":
        phi, best_crest = best, _crest(signal(best))
        for step in range(iterations):
            x = signal(phi)
            # Clip at a level swept from 98 % to 78 % of the peak: a fixed level
            # stalls in a local minimum of the crest factor.
            level = (0.98 - 0.2 * (step % 30) / 30) * np.max(np.abs(x))
            phi = project(np.clip(x, -level, level))
            crest = _crest(signal(phi))
            if crest < best_crest:
                best, best_crest = phi, crest
    x = signal(best)
    if rms is not None:
        x = rms * x / np.sqrt(np.mean(x**2))
    return x


def _crest(x: np.ndarray) -> float:
    rms = np.sqrt(np.mean(x**2))
    return float(np.max(np.abs(x)) / rms) if rms > 0 else np.inf
