"""Non-parametric frequency-response estimates (what MATLAB's ``spa``/``etfe`` give).

:func:`spectral_analysis` is the Blackman–Tukey estimate: sample covariances
R̂_yu(τ), R̂_uu(τ) for |τ| ≤ M, a Hann lag window W_M(τ) = ½(1 + cos(πτ/M)), and

    Ĝ(e^{jω}) = Φ̂_yx(ω)/Φ̂_ux(ω),  Φ̂_ab(ω) = Σ_{|τ|≤M} W_M(τ) R̂_ab(τ) e^{−jωτ},

with x = u in open loop and x = r (the excitation, uncorrelated with the
noise) in closed loop, where Φ_yu/Φ_uu would be biased towards −1/C_id. Its
variance is ≈ (Σ W_M²/N) Φ_v/Φ_x (Ljung, *System Identification*, (6.72)); M
trades that variance for the resolution ≈ π/M. :func:`empirical_transfer_function`
is the raw ratio Y(ω)/X(ω) of DFTs (``etfe`` without smoothing).
Frequencies in rad/sample; plots in Hz when the data carry Ts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .checks import as_frequencies
from .errors import InputError, InputTypeError, NotInformativeError
from .experiment import Dataset

__all__ = ["FrequencyResponseEstimate", "empirical_transfer_function", "spectral_analysis"]


@dataclass(frozen=True)
class FrequencyResponseEstimate:
    """A non-parametric estimate of G(e^{jω}).

    Attributes
    ----------
    omega : numpy.ndarray
        Frequencies, rad/sample.
    response : numpy.ndarray, complex
        Ĝ(e^{jω}).
    standard_deviation : numpy.ndarray or None
        ≈ sd of |Ĝ| ((6.72); spectral analysis only).
    method : str
        ``"spa"`` or ``"etfe"``.
    lag_window : int or None
        M of the Hann window (spectral analysis).
    instrument : str
        ``"u"`` (open loop) or ``"r"`` (closed loop, the excitation).
    sampling_time : float or None
    """

    omega: np.ndarray
    response: np.ndarray
    standard_deviation: np.ndarray | None
    method: str
    lag_window: int | None
    instrument: str
    sampling_time: float | None = None

    def plot(self, ax: Any = None, *, label: str | None = None) -> Any:
        """Overlay |Ĝ| and its phase on Bode axes (magnitude, phase), e.g. those of
        :func:`casadi_oed.plot_bode_uncertainty` with the same ``sampling_time``."""
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(2, 1, sharex=True, figsize=(7, 6), layout="constrained")
        magnitude, phase = ax
        ts = self.sampling_time
        x = self.omega / (2 * np.pi * ts) if ts else self.omega
        label = label or f"{self.method} (non-parametric, x = {self.instrument})"
        magnitude.semilogx(x, 20 * np.log10(np.abs(self.response)), ".", ms=3, color="C2",
                           label=label)  # fmt: skip
        phase.semilogx(x, np.degrees(np.unwrap(np.angle(self.response))), ".", ms=3, color="C2")
        magnitude.set_ylabel("|G| [dB]")
        phase.set_ylabel("phase [deg]")
        phase.set_xlabel("frequency [Hz]" if ts else "ω [rad/sample]")
        magnitude.legend(loc="best", fontsize="small")
        return ax


def _instrument(data: Dataset, instrument: str | None) -> tuple[np.ndarray, str]:
    if not isinstance(data, Dataset):
        raise InputTypeError(f"data must be a Dataset, got {type(data).__name__}")
    data.require_single_channel("the nonparametric estimate")
    if instrument is None:
        instrument = "r" if (data.controller is not None and data.r is not None) else "u"
    if instrument not in ("u", "r"):
        raise InputError(f"instrument must be 'u' or 'r', got {instrument!r}")
    if instrument == "r" and data.r is None:
        raise InputError("instrument='r' needs the excitation r in the data (data.r is None)")
    for name in dict.fromkeys(("u", instrument)):
        if not np.any(getattr(data, name)):
            raise NotInformativeError(
                f"data.{name} is identically zero: the data hold no frequency response "
                "(Φ_u = 0 everywhere); excite the input",
                directions=np.zeros((0, 0)),
                parameter_names=[],
            )
    return (data.u if instrument == "u" else data.r), instrument


def _covariance(a: np.ndarray, b: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """R̂_ab(τ) = (1/N) Σ_t a(t + τ) b(t), for τ in ``lags`` (negative too)."""
    n = a.size
    out = np.empty(lags.size)
    for i, lag in enumerate(lags):
        out[i] = a[lag:] @ b[: n - lag] / n if lag >= 0 else a[: n + lag] @ b[-lag:] / n
    return out


def spectral_analysis(
    data: Dataset,
    omega: Any = None,
    *,
    lag_window: int | None = None,
    instrument: str | None = None,
) -> FrequencyResponseEstimate:
    """Blackman–Tukey estimate Ĝ = Φ̂_yx/Φ̂_ux with a Hann lag window (``spa``).

    Parameters
    ----------
    data : Dataset
        Detrended data (:meth:`Dataset.detrend`).
    omega : array_like, optional
        Frequencies (rad/sample); default 128 log-spaced points in [π/M/4, π].
    lag_window : int, optional
        M; default min(N/10, 30), as ``spa``.
    instrument : {"u", "r"}, optional
        x of the ratio; default ``"r"`` for closed-loop data carrying r, else ``"u"``.

    Returns
    -------
    FrequencyResponseEstimate
    """
    x, name = _instrument(data, instrument)
    n = data.n_samples
    m = min(n // 10, 30) if lag_window is None else lag_window
    if isinstance(m, bool) or not isinstance(m, int | np.integer):
        raise InputTypeError(f"lag_window must be an integer in [1, N), got {lag_window!r}")
    if not 1 <= m < n:
        raise InputError(f"lag_window must be an integer in [1, N), got {lag_window!r}")
    omega = np.geomspace(np.pi / m / 4, np.pi, 128) if omega is None else as_frequencies(omega)
    lags = np.arange(-m, m + 1)
    window = 0.5 * (1 + np.cos(np.pi * lags / m))
    kernel = np.exp(-1j * np.outer(omega, lags)) * window
    cross = kernel @ _covariance(data.y, x, lags)
    auto = kernel @ _covariance(data.u, x, lags)
    if np.any(np.abs(auto) == 0.0):
        raise InputError(f"the instrument {name!r} has no power at some of the frequencies")
    response = cross / auto
    # Noise spectrum Φ_v = Φ_yy − |Φ_yx|²/Φ_xx (of the part of y not explained by x).
    phi_xx = np.real(kernel @ _covariance(x, x, lags))
    phi_yy = np.real(kernel @ _covariance(data.y, data.y, lags))
    phi_v = np.clip(phi_yy - np.abs(cross) ** 2 / np.maximum(phi_xx, 1e-300), 0.0, None)
    gain = np.abs(auto) ** 2 / np.maximum(phi_xx, 1e-300)  # Φ_u as seen through x
    variance = np.sum(window**2) / n * phi_v / np.maximum(gain, 1e-300)
    return FrequencyResponseEstimate(
        omega, response, np.sqrt(variance), "spa", int(m), name, data.sampling_time
    )


def empirical_transfer_function(
    data: Dataset, *, instrument: str | None = None
) -> FrequencyResponseEstimate:
    """Y(ω_k)/X(ω_k) at the DFT frequencies ω_k = 2πk/N, 0 < ω_k ≤ π (``etfe``).

    Unbiased but with a variance that does not decrease with N; for periodic
    excitations, evaluated at the excited lines, it is exact up to the noise.
    """
    x, name = _instrument(data, instrument)
    n = data.n_samples
    y_f, x_f, u_f = np.fft.rfft(data.y), np.fft.rfft(x), np.fft.rfft(data.u)
    k = np.arange(1, y_f.size)
    k = k[np.abs(x_f[k]) > 1e-9 * np.abs(x_f).max()]  # the frequencies x excites
    omega = 2 * np.pi * k / n
    response = y_f[k] / u_f[k]  # = (Y/X)/(U/X): the same ratio in either loop
    return FrequencyResponseEstimate(omega, response, None, "etfe", None, name, data.sampling_time)
