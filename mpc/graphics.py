"""Figures of a closed-loop run: the loop's signals, the information margin, the solver."""

from __future__ import annotations

from typing import Any

import numpy as np

from .log import ClosedLoopLog

__all__ = ["plot_closed_loop", "plot_information", "plot_solver"]


def _axes(ax: Any, rows: int, **options: Any) -> Any:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    _, axes = plt.subplots(rows, 1, sharex=True, **options)
    return axes


def plot_closed_loop(
    log: ClosedLoopLog,
    *,
    input_bounds: tuple[float, float] | None = None,
    output_bounds: tuple[float, float] | None = None,
    sampling_time: float = 1.0,
    window: tuple[float, float] | None = None,
    ax: Any = None,
) -> Any:
    """y with the reference, u with its bounds, r with the controller's own output.

    Parameters
    ----------
    log : ClosedLoopLog
    input_bounds, output_bounds : (float, float), optional
        Drawn as dotted lines.
    sampling_time : float
        Ts in s for the time axis (1: samples).
    window : (float, float), optional
        Time span to show (in the units of the axis); long runs are unreadable
        whole. The title of the top axis says which part is shown.
    ax : sequence of three Axes, optional

    Returns
    -------
    numpy.ndarray of three Axes
    """
    axes = _axes(ax, 3, figsize=(8, 6))
    time_axis = np.arange(log.n_steps) * sampling_time
    unit = "samples" if sampling_time == 1.0 else "s"
    axes[0].plot(time_axis, log.y, lw=0.7, label="y (measured)")
    axes[0].plot(time_axis, log.reference, "k--", lw=0.8, label="reference")
    axes[1].plot(time_axis, log.u, lw=0.7, label="u (applied)")
    axes[2].plot(time_axis, log.r, lw=0.7, label="r (excitation)")
    axes[2].plot(time_axis, log.controller_output, lw=0.7, label="controller's own output")
    for axis, bounds in ((axes[0], output_bounds), (axes[1], input_bounds)):
        if bounds is not None:
            for i, value in enumerate(bounds):
                if np.isfinite(value):
                    label = "bound" if i == 0 else None
                    axis.axhline(value, color="r", lw=0.8, ls=":", label=label)
    axes[0].set_ylabel("output y")
    axes[1].set_ylabel("input u")
    axes[2].set_ylabel("r, controller")
    for axis in axes:
        axis.grid(True, alpha=0.3)
        # Above the axes, not over the traces.
        axis.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, fontsize=7,
                    frameon=False, borderaxespad=0.1)  # fmt: skip
        if window is not None:
            axis.set_xlim(*window)
    axes[-1].set_xlabel(f"time [{unit}]")
    return axes


def plot_information(log: ClosedLoopLog, ax: Any = None) -> Any:
    """λ_min(T (P⁻¹(t) − R) Tᵀ) over the run: ≥ 0 when the collected information
    P⁻¹(t) dominates the requirement R; T = (R + ε λ_max(R) I)^{-1/2} whitens R."""
    axis = _axes(ax, 1, figsize=(7, 3.5))
    margin = log.information_margin()
    axis.plot(margin, lw=0.9, label="λ_min(T (P⁻¹(t) − R) Tᵀ)")
    axis.axhline(0.0, color="k", lw=0.8, ls="--", label="requirement met above 0")
    axis.set_xlabel("step t")
    axis.set_ylabel("information margin")
    verdict = "met" if margin[-1] >= 0 else "NOT met"
    axis.set_title(
        f"collected vs required information, T = R^(-1/2): final {margin[-1]:.3g} ({verdict})",
        fontsize=9,
    )
    axis.legend(fontsize=8, loc="lower right")
    axis.grid(True, alpha=0.3)
    return axis


def plot_solver(log: ClosedLoopLog, ax: Any = None) -> Any:
    """Solve time per step, failed steps marked; returns the axes."""
    axis = _axes(ax, 1, figsize=(7, 3.5))
    milliseconds = 1e3 * log.solve_time
    axis.semilogy(milliseconds, lw=0.6, label="solve time")
    failed = np.flatnonzero(~log.success)
    if failed.size:
        axis.semilogy(failed, milliseconds[failed], "rx", label="failed (fallback applied)")
    axis.set_xlabel("step")
    axis.set_ylabel("ms")
    axis.set_title(
        f"median {np.median(milliseconds):.2f} ms, p95 {np.percentile(milliseconds, 95):.2f} ms"
    )
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize=8)
    return axis
