"""Figures of a network excitation design: where it excites, with which spectra, to what end.

Three panels: the graph with the excited nodes ringed and their excitation
power written by them (candidates left unexcited crossed out), the spectra Φ_k
of the excited nodes, and the module's predicted Var Ĝ(e^{jω}) against its
bound (with a reference design, e.g. white noise on every node, for comparison).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputTypeError
from ..plotting import save_figure
from ..spectra import MultisineSpectrum
from .bounds import ModuleVarianceBound
from .design import NetworkDesign
from .drawing import NODE_RADIUS, _positions, plot_network

__all__ = ["plot_network_design", "save_network_design_figure"]

EXCITED = "#dd6b20"
COLOURS = ("#dd6b20", "#2f855a", "#6b46c1", "#b7791f", "#2c7a7b", "#97266d")


def _check(design: Any, name: str = "design") -> NetworkDesign:
    if not isinstance(design, NetworkDesign):
        raise InputTypeError(f"{name} must be a NetworkDesign, got {type(design).__name__}")
    return design


def _graph(ax: Any, design: NetworkDesign) -> None:
    from matplotlib.patches import Circle

    experiment = design.experiment
    network = experiment.network
    measured = (*experiment.predictor_inputs, experiment.target)
    plot_network(network, measured=measured, target=(experiment.source, experiment.target), ax=ax)
    where = _positions(network)
    for node in design.candidates:
        centre = where[node]
        # Beyond the r_k label of plot_network (drawn 0.53 out along angle + 0.5), away
        # from its arrow: above it on the upper half, below it on the lower half.
        angle = np.arctan2(centre[1], centre[0]) + 0.5
        outward = np.array([np.cos(angle), np.sin(angle)])
        at = centre + 0.53 * outward + np.array([0.0, 0.13 if outward[1] > 0.3 else -0.13])
        if node in design.excited:
            ax.add_patch(Circle(centre, NODE_RADIUS * 1.45, fc="none", ec=EXCITED, lw=3, zorder=4))
            label, colour, weight = f"P = {design.powers[node]:.3g}", EXCITED, "bold"
        else:
            label, colour, weight = "not excited", "0.45", "normal"
        ax.text(*at, label, ha="center", va="center", fontsize=8, color=colour,
                fontweight=weight, zorder=5)  # fmt: skip
    ax.set_title(f"excited: {', '.join(design.excited)} (cost {design.cost:.3g})", fontsize=10)


def _spectra(ax: Any, design: NetworkDesign) -> None:
    omega = np.linspace(0.0, np.pi, 400)
    for colour, node in zip(COLOURS, design.excited, strict=False):
        spectrum = design.spectra[node]
        if isinstance(spectrum.parametrization, MultisineSpectrum):
            lines = spectrum.parametrization.frequencies
            ax.stem(lines, spectrum(), linefmt=colour, markerfmt="o", basefmt=" ", label=node)
        else:
            ax.plot(omega, np.clip(spectrum(omega), 0.0, None), color=colour, lw=1.8, label=node)
    ax.set_xlabel("ω (rad/sample)")
    ax.set_ylabel(r"$\Phi_k(\omega)$")
    ax.set_xlim(0.0, np.pi)
    ax.set_title("designed spectra of the excited nodes", fontsize=10)
    ax.legend(fontsize=8, frameon=False)


def _variance(ax: Any, design: NetworkDesign, bound: Any, reference: NetworkDesign | None) -> None:
    omega = np.linspace(1e-3, np.pi, 400)
    ax.semilogy(omega, design.module_variance(omega), color=EXCITED, lw=2, label="design")
    if reference is not None:
        ax.semilogy(omega, reference.module_variance(omega), color="0.4", ls="--",
                    label=f"white on every node (cost {reference.cost:.3g})")  # fmt: skip
    if isinstance(bound, ModuleVarianceBound):
        ax.semilogy(omega, bound.bound(omega), color="black", lw=1, label="bound σ²(ω)")
        ax.plot(bound.omega, bound.bound(bound.omega), "k.", ms=5)
    ax.set_xlabel("ω (rad/sample)")
    experiment = design.experiment
    ax.set_ylabel(f"Var Ĝ(e^jω) of the module {experiment.source} → {experiment.target}")
    ax.set_xlim(0.0, np.pi)
    ax.set_title("module variance", fontsize=10)
    ax.legend(fontsize=8, frameon=False)


def plot_network_design(
    design: NetworkDesign, *, bound: Any = None, reference: NetworkDesign | None = None
) -> Any:
    """The three panels of the module docstring; return the figure.

    Parameters
    ----------
    design : NetworkDesign
    bound : ModuleVarianceBound, optional
        Drawn over the variance (its grid points marked).
    reference : NetworkDesign, optional
        A second design whose module variance is drawn dashed.
    """
    import matplotlib.pyplot as plt

    design = _check(design)
    if reference is not None:
        _check(reference, "reference")
    figure, axes = plt.subplots(1, 3, figsize=(15.5, 5.0), width_ratios=(1.15, 1, 1))
    _graph(axes[0], design)
    _spectra(axes[1], design)
    _variance(axes[2], design, bound, reference)
    return figure


def save_network_design_figure(
    design: NetworkDesign,
    path: str | Path,
    *,
    bound: Any = None,
    reference: NetworkDesign | None = None,
) -> str:
    """:func:`plot_network_design` written to ``path`` (:func:`casadi_oed.plotting.save_figure`)."""
    return save_figure(plot_network_design(design, bound=bound, reference=reference), path)
