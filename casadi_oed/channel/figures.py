"""Figures of the equalisation study: error spectra over D, and the training spectrum."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputTypeError
from ..robustness.h2 import H2WorstCase
from .training import TrainingDesign

__all__ = ["plot_equalisation", "plot_training_spectrum"]


def plot_equalisation(results: dict[str, H2WorstCase], ax: Any = None) -> Any:
    """Worst-case and nominal error spectra of filters over D, against ω.

    Parameters
    ----------
    results : dict of str to H2WorstCase
        Label ↦ :func:`~casadi_oed.h2_worst_case` of that filter (same grid).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (a new figure otherwise).

    Returns
    -------
    matplotlib.axes.Axes
        Solid: sup_{θ∈U} Φ_ε(ω, θ) (its mean is the squared bound (∗)); dashed:
        Φ_ε(ω, θ̂). The legend gives the bound and the nominal J.
    """
    import matplotlib.pyplot as plt

    if not isinstance(results, dict) or not results:
        raise InputTypeError("results must be a non-empty dict of label -> H2WorstCase")
    for label, result in results.items():
        if not isinstance(result, H2WorstCase):
            raise InputTypeError(
                f"results[{label!r}] must be an H2WorstCase, got {type(result).__name__}"
            )
    if ax is None:
        _, ax = plt.subplots(figsize=(7.0, 4.0), layout="constrained")
    for index, (label, result) in enumerate(results.items()):
        color = f"C{index}"
        ax.semilogy(
            result.omega,
            result.frequency_bound,
            color=color,
            label=f"{label}: worst case over U (bound J_WC ≤ {result.bound:.4g})",
        )
        ax.semilogy(
            result.omega,
            result.nominal_spectrum,
            "--",
            color=color,
            label=f"{label}: nominal model (J = {result.nominal:.4g})",
        )
    ax.set_xlabel("ω [rad/sample]")
    ax.set_ylabel(r"reconstruction-error spectrum $\Phi_\varepsilon(\omega)$")
    ax.legend(fontsize="small")
    return ax


def plot_training_spectrum(design: TrainingDesign, ax: Any = None) -> Any:
    """The designed training spectrum against white noise of the same power.

    Parameters
    ----------
    design : TrainingDesign
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
        Φ_u of the design and of white noise, with |G(θ)|² of the channel (right
        axis) to show where the channel fades.
    """
    import matplotlib.pyplot as plt

    if not isinstance(design, TrainingDesign):
        raise InputTypeError(f"design must be a TrainingDesign, got {type(design).__name__}")
    if ax is None:
        _, ax = plt.subplots(figsize=(7.0, 4.0), layout="constrained")
    omega = np.linspace(0.0, np.pi, 400)
    ax.plot(
        omega,
        design.spectrum_values(omega),
        label=f"designed training, ½tr(V''P) = {design.expected_degradation:.3g}",
    )
    ax.plot(
        omega,
        np.full(omega.shape, design.training.power),
        label=f"white, same power, ½tr(V''P) = {design.white_expected_degradation:.3g}",
    )
    ax.set_xlabel("ω [rad/sample]")
    ax.set_ylabel(r"training spectrum $\Phi_u(\omega)$")
    ax.set_ylim(bottom=0.0)
    channel = ax.twinx()
    gain, _ = design.structure.freqresp(design.theta, omega)
    channel.plot(omega, np.abs(gain) ** 2, "k:", label="|G(θ)|² (right axis)")
    channel.set_ylabel(r"$|G(e^{j\omega}, \theta)|^2$")
    lines = ax.get_legend_handles_labels()
    more = channel.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize="small", loc="upper center")
    return ax
