"""Figures in the spirit of seed Figs. 10.3, 10.5, 10.9, 10.10 and 10.12–10.13."""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from scipy.signal import freqz

from .evaluation import DoDCurve
from .model import SAMPLING_TIME_US
from .pulse import pulse_signal

__all__ = ["plot_bode", "plot_dod_curves", "plot_placement", "plot_pulses"]


def plot_dod_curves(curves: dict[str, DoDCurve]) -> Any:
    """Drop speed of ten drops against DoD frequency, one panel per pulse (10.3, 10.10)."""
    figure, axes = plt.subplots(1, len(curves), figsize=(4 * len(curves), 3.4), sharey=True)
    for axis, (name, curve) in zip(np.atleast_1d(axes), curves.items(), strict=True):
        for drop in range(curve.speeds.shape[1]):
            axis.plot(curve.frequencies, curve.speeds[:, drop], ".", color="C0", ms=4)
        axis.set_title(f"{name}: spread {curve.spread:.2f} m/s")
        axis.set_xlabel("DoD frequency [kHz]")
        axis.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("drop speed [m/s]")
    return figure


def plot_pulses(pulses: dict[str, np.ndarray]) -> Any:
    """u(t, ζ) of each pulse (Fig. 10.9)."""
    time = SAMPLING_TIME_US * np.arange(200)
    figure, axis = plt.subplots(figsize=(6, 3.4))
    for name, zeta in pulses.items():
        axis.plot(time, pulse_signal(zeta, time), label=name)
    axis.set_xlabel("time [µs]")
    axis.set_ylabel("voltage [V]")
    axis.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axis.grid(alpha=0.3)
    return figure


def plot_bode(models: list[tuple[str, np.ndarray, np.ndarray]]) -> Any:
    """|G| of identified G_d (per DoD) and G_c (Figs. 10.5, 10.6), Ts = 0.1 µs."""
    frequency = np.logspace(0.5, 2.7, 400)
    omega = 2 * np.pi * frequency * 1e3 * SAMPLING_TIME_US * 1e-6
    figure, axis = plt.subplots(figsize=(6.5, 3.6))
    for label, b, f in models:
        axis.loglog(frequency, np.abs(freqz(b, f, omega)[1]), label=label)
    axis.set_xlabel("frequency [kHz]")
    axis.set_ylabel("|G| [bar/(µs V)]")
    axis.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axis.grid(alpha=0.3, which="both")
    return figure


def plot_placement(results: dict[str, dict[str, np.ndarray]]) -> Any:
    """Landing error of every printed drop per channel (Figs. 10.12, 10.13)."""
    figure, axes = plt.subplots(1, len(results), figsize=(4 * len(results), 3.4), sharey=True)
    for axis, (name, result) in zip(np.atleast_1d(axes), results.items(), strict=True):
        image = axis.imshow(result["errors_um"], aspect="auto", cmap="coolwarm", vmin=-60, vmax=60)
        axis.set_title(name, fontsize=9)
        axis.set_xlabel("pixel line")
    np.atleast_1d(axes)[0].set_ylabel("channel")
    figure.colorbar(image, ax=axes, label="landing error [µm]")
    return figure
