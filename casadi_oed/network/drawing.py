"""A drawing of the network graph: nodes on a circle, modules as arrows.

Excited nodes get an incoming arrow r_j from outside the circle; measured nodes
are filled, measurable but unmeasured ones drawn with a solid rim, nodes that
cannot be measured with a dashed rim; the measurement cost is written by each
measurable node and the target module is drawn thick.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..plotting import save_figure
from .immersion import measured_nodes
from .model import Network

__all__ = ["plot_network", "save_network_figure"]

NODE_RADIUS = 0.12
MEASURED = "#2b6cb0"
TARGET = "#c53030"


def _positions(network: Network) -> dict[str, np.ndarray]:
    count = len(network.nodes)
    angles = np.pi / 2 - 2 * np.pi * np.arange(count) / count
    return {
        node: np.array([np.cos(a), np.sin(a)])
        for node, a in zip(network.nodes, angles, strict=True)
    }


def _direction(angle: float) -> np.ndarray:
    return np.array([np.cos(angle), np.sin(angle)])


def _arrows(ax: Any, network: Network, where: dict, target: tuple[str, str] | None) -> None:
    from matplotlib.patches import FancyArrowPatch

    pairs = {(m.source, m.target) for m in network.modules}
    for module in network.modules:
        start, end = where[module.source], where[module.target]
        # Two opposite modules bend apart; a single arrow bends a little too so labels clear.
        bend = 0.25 if (module.target, module.source) in pairs else 0.1
        is_target = (module.source, module.target) == target
        ax.add_patch(
            FancyArrowPatch(
                start,
                end,
                connectionstyle=f"arc3,rad={bend}",
                arrowstyle="-|>",
                mutation_scale=16,
                shrinkA=22,
                shrinkB=22,
                lw=3.0 if is_target else 1.2,
                color=TARGET if is_target else "0.3",
                zorder=1,
            )
        )
        # The quadratic Bézier of arc3, two thirds along: crossing chords keep apart labels.
        control = (start + end) / 2 + bend * np.array([end[1] - start[1], start[0] - end[0]])
        label_at = (1 / 9) * start + (4 / 9) * control + (4 / 9) * end
        ax.text(
            *label_at,
            f"$G_{{{module.target}{module.source}}}$".replace("w", ""),
            ha="center",
            va="center",
            fontsize=9,
            color=TARGET if is_target else "0.15",
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
        )


def _nodes(ax: Any, network: Network, where: dict, measured: tuple[str, ...]) -> None:
    from matplotlib.patches import Circle, FancyArrowPatch

    for node in network.nodes:
        centre = where[node]
        filled = node in measured
        ax.add_patch(
            Circle(
                centre,
                NODE_RADIUS,
                fc=MEASURED if filled else "white",
                ec="black",
                lw=1.5,
                ls="-" if node in network.measurable else "--",
                zorder=2,
            )
        )
        ax.text(
            *centre,
            node,
            ha="center",
            va="center",
            zorder=3,
            fontsize=11,
            color="white" if filled else "black",
        )
        angle = np.arctan2(centre[1], centre[0])
        if node in network.measurable:
            ax.text(
                *(centre + 0.3 * _direction(angle - 0.6)),
                f"cost {network.costs[node]:g}",
                ha="center",
                va="center",
                fontsize=8,
                color="0.35",
            )
        if node in network.excited:
            outward = _direction(angle + 0.5)
            ax.add_patch(
                FancyArrowPatch(
                    centre + 0.45 * outward,
                    centre,
                    arrowstyle="-|>",
                    mutation_scale=14,
                    shrinkB=16,
                    color="#2f855a",
                    lw=1.5,
                )
            )
            ax.text(
                *(centre + 0.53 * outward),
                f"$r_{{{node.lstrip('w')}}}$",
                ha="center",
                va="center",
                color="#2f855a",
                fontsize=10,
            )


def plot_network(
    network: Network,
    *,
    measured: Iterable[str] = (),
    target: tuple[str, str] | None = None,
    ax: Any = None,
) -> Any:
    """Draw the graph of ``network``; return the axes.

    Parameters
    ----------
    network : Network
    measured : collection of str
        Nodes drawn filled (the chosen measurements).
    target : (source, target), optional
        The target module, drawn thick and red.
    ax : matplotlib Axes, optional
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    chosen = measured_nodes(network, measured)
    if target is not None:
        if not isinstance(target, tuple) or len(target) != 2:
            raise InputError(
                f"target must be a (source, target) pair of node names, got {target!r}"
            )
        network.module(*target)
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 6.0))
    where = _positions(network)
    _arrows(ax, network, where, target)
    _nodes(ax, network, where, chosen)
    ax.set_xlim(-1.75, 1.75)
    ax.set_ylim(-1.75, 1.75)
    ax.set_aspect("equal")
    ax.axis("off")
    handles = [
        Line2D([], [], marker="o", ls="", mfc=MEASURED, mec="black", ms=11, label="measured"),
        Line2D([], [], marker="o", ls="", mfc="white", mec="black", ms=11, label="measurable"),
        Line2D([], [], color="#2f855a", lw=1.5, label="excitation $r_j$"),
    ]
    if target is not None:
        handles.append(Line2D([], [], color=TARGET, lw=3, label="target module"))
    ax.legend(handles=handles, loc="lower left", fontsize=8, frameon=False)
    return ax


def save_network_figure(
    network: Network,
    path: str | Path,
    *,
    measured: Iterable[str] = (),
    target: tuple[str, str] | None = None,
) -> str:
    """:func:`plot_network` written to ``path`` through :func:`casadi_oed.plotting.save_figure`."""
    ax = plot_network(network, measured=measured, target=target)
    return save_figure(ax.figure, path)
