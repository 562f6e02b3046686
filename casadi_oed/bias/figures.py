"""Figures of the bias-aware design: where the spectra put their energy, and why."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError, InputTypeError
from .design import BiasAwareDesign

__all__ = ["plot_bias_design"]


def plot_bias_design(designs: dict[str, BiasAwareDesign], *, figure: Any = None) -> Any:
    """Spectra, plant responses and bias + spread of designs judged on the same system.

    Parameters
    ----------
    designs : dict of str to BiasAwareDesign
        Label ↦ design, each judged on the true system (``design.on_plant(plant)``).
    figure : matplotlib Figure, optional
        Drawn into (three stacked axes); a new figure by default.

    Returns
    -------
    matplotlib.figure.Figure
        Top: Φ_r of each design (dB) with the requirement band shaded; middle: |G0|
        and each design's asymptotic model |G(θ*)|; bottom: bias J(θ*) and
        bias + spread against γ on the band.
    """
    import matplotlib.pyplot as plt

    if not isinstance(designs, dict) or not designs:
        raise InputTypeError("designs must be a non-empty dict of label -> BiasAwareDesign")
    for label, design in designs.items():
        if not isinstance(design, BiasAwareDesign):
            raise InputTypeError(f"designs[{label!r}] must be a BiasAwareDesign")
    first = next(iter(designs.values()))
    plant = first.model.plant
    if any(d.model.plant is not plant for d in designs.values()):
        raise InputError("designs must be judged on the same system (design.on_plant(plant))")
    if figure is None:
        figure = plt.figure(figsize=(7.5, 8.5), layout="constrained")
    axes = figure.subplots(3, 1, sharex=True)
    omega = np.linspace(1e-3, np.pi, 800)
    band = first.requirement.omega
    g0 = np.abs(plant.structure.freqresp(plant.theta, omega)[0])
    axes[1].semilogy(omega, g0, color="k", lw=2, label="|G0| (true)")
    for index, (label, design) in enumerate(designs.items()):
        color = f"C{index}"
        values = np.clip(design.spectrum(omega), 1e-300, None)
        axes[0].plot(
            omega,
            10 * np.log10(values),
            color=color,
            label=f"{label}: power {design.spectrum.power:.3g}",
        )
        axes[1].semilogy(
            omega,
            np.abs(design.model.plant_response(omega)),
            color=color,
            ls="--",
            label=f"|G(θ*)|, {label}",
        )
        axes[2].plot(design.omega, design.bias, color=color, ls="--", label=f"bias, {label}")
        axes[2].plot(
            design.omega, design.bias + design.spread, color=color, label=f"bias + spread, {label}"
        )
    axes[2].plot(design.omega, first.requirement.bound(design.omega), color="k", lw=1, label="γ")
    for axis in axes:
        axis.axvspan(band.min(), band.max(), color="0.9", zorder=0)
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize="small", loc="best")
    axes[0].set_ylabel("Φ_r [dB]")
    axes[0].set_title("excitation spectra (shaded: band of the requirement)")
    axes[1].set_ylabel("|G|")
    axes[2].set_ylabel(first.requirement.measure.label)
    axes[2].set_xlabel("ω [rad/sample]")
    axes[2].set_xlim(0.0, np.pi)
    return figure
