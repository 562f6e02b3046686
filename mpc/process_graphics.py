"""Figure of a process closed loop: every state and input against time, with the bounds."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from casadi_oed.errors import InputError, InputTypeError

from .process_log import ProcessLog

__all__ = ["plot_information_loops", "plot_process_loop"]


def _pick(names: list[str], wanted: Sequence[str] | None, what: str) -> list[int]:
    if wanted is None:
        return list(range(len(names)))
    if isinstance(wanted, str):
        raise InputTypeError(f"{what} must be a sequence of names, got text {wanted!r}")
    unknown = [name for name in wanted if name not in names]
    if unknown:
        raise InputError(f"{what} names unknown channels {unknown}; known: {names}")
    return [names.index(name) for name in wanted]


def _bound_lines(axis: Any, bounds: Any, index: int, values: np.ndarray) -> None:
    """Dotted bounds; the axis spans the trace and the bounds within one trace span of it
    (a far bound would flatten the trace), a far bound is named in the label instead."""
    low, high = (float(np.min(values)), float(np.max(values))) if values.size else (0.0, 1.0)
    span = max(high - low, 1e-3 * max(1.0, abs(high)))
    shown, far = [low - 0.1 * span, high + 0.1 * span], []
    if bounds is not None:
        for value in (bounds[0][index], bounds[1][index]):
            if not np.isfinite(value):
                continue
            if low - span <= value <= high + span:
                label = "bound" if len(shown) == 2 else None
                axis.axhline(value, color="r", lw=0.8, ls=":", label=label)
                shown.append(value)
            else:
                far.append(f"{value:g}")
    axis.set_ylim(min(shown) - 0.05 * span, max(shown) + 0.05 * span)
    if far:
        axis.text(
            0.99,
            0.04,
            "bounds off scale: " + ", ".join(far),
            transform=axis.transAxes,
            ha="right",
            va="bottom",
            fontsize=7,
            color="r",
        )


def plot_process_loop(
    log: ProcessLog,
    *,
    states: Sequence[str] | None = None,
    inputs: Sequence[str] | None = None,
    extra_bounds: dict[str, float] | None = None,
    time_unit: str = "h",
) -> Any:
    """One axis per chosen state (true and, when it differs, the estimate) and per input.

    Parameters
    ----------
    log : ProcessLog
    states, inputs : sequence of str, optional
        Channels to draw (default all).
    extra_bounds : dict, optional
        ``{"T_R": 140.0}``: further lines (e.g. a soft bound) on the state of that name.
    time_unit : str
        Label of the time axis.

    Returns
    -------
    matplotlib.figure.Figure
        Inputs are drawn as steps held over each interval; steps whose solve failed are
        marked with a red cross on the input axes.
    """
    import matplotlib.pyplot as plt

    if not isinstance(log, ProcessLog):
        raise InputTypeError(f"log must be a ProcessLog, got {type(log).__name__}")
    state_names = log.names.get("x", [f"x{i}" for i in range(log.x.shape[1])])
    input_names = log.names.get("u", [f"u{i}" for i in range(log.u.shape[1])])
    chosen_x = _pick(state_names, states, "states")
    chosen_u = _pick(input_names, inputs, "inputs")
    rows = len(chosen_x) + len(chosen_u)
    figure, axes = plt.subplots(rows, 1, sharex=True, figsize=(8, 1.5 * rows + 1), squeeze=False)
    axes = axes[:, 0]
    units = log.units
    for axis, index in zip(axes, chosen_x, strict=False):
        axis.plot(log.time, log.x[:, index], lw=1.2, label="plant")
        if not np.allclose(log.x_estimate[:, index], log.x[:, index]):
            axis.plot(log.time, log.x_estimate[:, index], "--", lw=0.8, label="estimate")
        for name, value in (extra_bounds or {}).items():
            if name == state_names[index]:
                axis.axhline(value, color="m", lw=0.8, ls="--", label="soft bound")
        extra = [v for k, v in (extra_bounds or {}).items() if k == state_names[index]]
        _bound_lines(axis, log.bounds.get("x"), index, np.append(log.x[:, index], extra))
        unit = units.get("x", [""] * len(state_names))[index]
        axis.set_ylabel(f"{state_names[index]}" + (f" [{unit}]" if unit else ""))
    failed = log.failures
    for axis, index in zip(axes[len(chosen_x) :], chosen_u, strict=False):
        axis.step(log.time, log.u[:, index], where="post", lw=1.2, color="C2", label="applied")
        _bound_lines(axis, log.bounds.get("u"), index, log.u[:, index])
        if failed.size:
            axis.plot(log.time[failed], log.u[failed, index], "rx", label="failed solve")
        unit = units.get("u", [""] * len(input_names))[index]
        axis.set_ylabel(f"{input_names[index]}" + (f" [{unit}]" if unit else ""))
    for axis in axes:
        axis.grid(True, alpha=0.3)
        _, labels = axis.get_legend_handles_labels()
        if len(labels) > 1:
            axis.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    axes[-1].set_xlabel(f"time [{time_unit}]")
    figure.align_ylabels()
    figure.tight_layout()
    return figure


def plot_information_loops(
    logs: dict[str, ProcessLog],
    margins: dict[str, Any],
    *,
    states: Sequence[str] = (),
    time_unit: str = "h",
) -> Any:
    """Closed loops side by side: the information margin, chosen states and every input.

    Parameters
    ----------
    logs : dict of str to ProcessLog
        The loops by label (same channels).
    margins : dict of str to array_like
        λ_min(T (I_c(t) − R) Tᵀ) per step of each loop (e.g.
        :func:`mpc.process_information.margin_history` or ``log.information_margin``);
        0 is the requirement P⁻¹ ⪰ R of Bombois (2013) (7.7).
    states : sequence of str
        States to draw below the margin.
    time_unit : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if not isinstance(logs, dict) or not logs:
        raise InputTypeError(f"logs must be a non-empty dict of ProcessLog, got {logs!r}")
    if set(margins) != set(logs):
        raise InputError(
            f"margins must have the keys of logs {sorted(logs)}, got {sorted(margins)}"
        )
    first = next(iter(logs.values()))
    state_names = first.names.get("x", [f"x{i}" for i in range(first.x.shape[1])])
    input_names = first.names.get("u", [f"u{i}" for i in range(first.u.shape[1])])
    chosen = _pick(state_names, list(states), "states")
    rows = 1 + len(chosen) + len(input_names)
    figure, axes = plt.subplots(rows, 1, sharex=True, figsize=(8, 1.6 * rows + 1), squeeze=False)
    axes = axes[:, 0]
    for number, (label, log) in enumerate(logs.items()):
        color = f"C{number}"
        margin = np.asarray(margins[label], dtype=float)
        axes[0].plot(log.time[: margin.size], margin, color=color, lw=1.2, label=label)
        for axis, index in zip(axes[1:], chosen, strict=False):
            axis.plot(log.time, log.x[:, index], color=color, lw=1.0)
        for offset, index in enumerate(range(len(input_names))):
            axis = axes[1 + len(chosen) + offset]
            axis.step(log.time, log.u[:, index], where="post", color=color, lw=1.0)
    axes[0].axhline(0.0, color="k", lw=0.8, ls="--", label="P⁻¹ ⪰ R met")
    axes[0].set_ylabel("λ_min(T(P⁻¹−R)Tᵀ)")
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7, frameon=False)
    units = first.units
    for axis, index in zip(axes[1:], chosen, strict=False):
        unit = units.get("x", [""] * len(state_names))[index]
        axis.set_ylabel(f"{state_names[index]}" + (f" [{unit}]" if unit else ""))
    for offset, name in enumerate(input_names):
        unit = units.get("u", [""] * len(input_names))[offset]
        axes[1 + len(chosen) + offset].set_ylabel(name + (f" [{unit}]" if unit else ""))
    for axis in axes:
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel(f"time [{time_unit}]")
    figure.align_ylabels()
    figure.tight_layout()
    return figure
