"""Figures in the spirit of Bombois (2013), Figs. 10.3–10.6, 10.8–10.10 and 10.12–10.13."""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from scipy.signal import freqz

from .evaluation import DoDCurve
from .pulse import pulse_signal
from .simulator import SAMPLING_TIME_US

__all__ = [
    "plot_bode",
    "plot_dod_curves",
    "plot_paint",
    "plot_placement",
    "plot_pulses",
    "plot_reference",
]


def plot_dod_curves(curves: dict[str, DoDCurve]) -> Any:
    """Drop speed of ten drops against DoD frequency, one panel per pulse (10.3, 10.10)."""
    figure, axes = plt.subplots(1, len(curves), figsize=(4 * len(curves), 3.4), sharey=True)
    for axis, (name, curve) in zip(np.atleast_1d(axes), curves.items(), strict=True):
        for drop in range(curve.speeds.shape[1]):
            axis.plot(curve.frequencies, curve.speeds[:, drop], ".", color="C0", ms=4)
        axis.set_title(
            f"{name}: spread {curve.spread:.2f} m/s, lone drop {curve.lone_speed:.2f} m/s",
            fontsize=9,
        )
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
    # The colour bar spans every panel: a constrained layout places it, tight_layout cannot.
    figure, axes = plt.subplots(
        1, len(results), figsize=(4 * len(results), 3.4), sharey=True, layout="constrained"
    )
    for axis, (name, result) in zip(np.atleast_1d(axes), results.items(), strict=True):
        image = axis.imshow(result["errors_um"], aspect="auto", cmap="coolwarm", vmin=-60, vmax=60)
        axis.set_title(name, fontsize=9)
        axis.set_xlabel("pixel line")
    np.atleast_1d(axes)[0].set_ylabel("channel")
    figure.colorbar(image, ax=axes, label="landing error [µm]")
    return figure


def plot_paint(time: np.ndarray, paint: np.ndarray, jetting: float, residual: float = 45.0) -> Any:
    """PAINT signal of the standard pulse from rest, on the simulator (Fig. 10.4).

    Parameters
    ----------
    time, paint : numpy.ndarray
        [µs] and the corrected PAINT signal y [bar/µs].
    jetting : float
        Jetting instant [µs], marked.
    residual : float
        Length [µs] of the shaded "still significant" residual after it (Bombois (2013): ≈ 45 µs).
    """
    figure, axis = plt.subplots(figsize=(6.5, 3.4))
    axis.plot(time, paint, color="C3")
    axis.axvline(jetting, color="k", ls=":", lw=1)
    axis.axvspan(jetting, jetting + residual, color="C0", alpha=0.08)
    axis.text(jetting, axis.get_ylim()[1] * 0.9, f" drop jetted at {jetting:.1f} µs", fontsize=8)
    axis.text(
        jetting + 2,
        axis.get_ylim()[0] * 0.9,
        f"residual oscillation, next {residual:g} µs",
        fontsize=8,
    )
    axis.set_xlabel("time after the pulse start [µs]")
    axis.set_ylabel("PAINT y [bar/µs]")
    axis.grid(alpha=0.3)
    return figure


def plot_reference(
    time: np.ndarray,
    response: np.ndarray,
    reference: np.ndarray,
    part_a_end: float,
    designed: dict[str, np.ndarray] | None = None,
) -> Any:
    """y of the standard pulse and the desired y_ref, parts A and B (Fig. 10.8).

    Parameters
    ----------
    time : numpy.ndarray
        [µs].
    response, reference : numpy.ndarray
        Standard pulse's response on the nominal G_d (red dashed) and y_ref (blue).
    part_a_end : float
        End of part A, the jetting instant [µs].
    designed : dict, optional
        Responses of designed pulses on the same model, drawn thin.
    """
    figure, axis = plt.subplots(figsize=(6.5, 3.4))
    axis.plot(time, response, "--", color="C3", label="y, standard pulse")
    axis.plot(time, reference, color="C0", lw=2, label="y_ref")
    for index, (name, values) in enumerate((designed or {}).items()):
        axis.plot(time, values, color=f"C{index + 2}", lw=0.8, label=f"y, {name} pulse")
    axis.axvline(part_a_end, color="k", ls=":", lw=1)
    top = axis.get_ylim()[1]
    axis.text(part_a_end / 2, 0.9 * top, "A", ha="center")
    axis.text(part_a_end + 0.5 * (time[-1] - part_a_end), 0.9 * top, "B (zeroed)", ha="center")
    axis.set_xlabel("time [µs]")
    axis.set_ylabel("PAINT y [bar/µs]")
    axis.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    axis.grid(alpha=0.3)
    return figure
