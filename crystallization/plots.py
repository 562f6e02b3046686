"""Figures of the crystallisation study (:mod:`crystallization.main`).

Each function draws one figure and returns it; matplotlib is imported inside
them so that importing :mod:`crystallization` needs no display.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from casadi_oed.uncertainty import chi2_quantile

from .batches import LearningResult
from .closed_loop import METASTABLE_SUPERSATURATION, ClosedLoopBatch
from .ilc import ILCResult
from .plant import TruePlant
from .recipe import PATH_INTERVAL

__all__ = [
    "plot_closed_loop_batch",
    "plot_ellipsoids",
    "plot_excitation",
    "plot_ilc",
    "plot_multilevel",
    "plot_objective",
    "plot_trajectories",
]

TIMES = np.arange(0.0, 1800.0 + 1e-9, PATH_INTERVAL)


def plot_trajectories(learning: LearningResult, plant: TruePlant) -> Any:
    """T, S and L10 of every learning batch on the plant, and the true-plant optimum."""
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    model = plant.model
    names = list(model.output_names)
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(learning.records)))
    runs = [
        (f"batch {r.number}", r.recipe.profile, c)
        for r, c in zip(learning.records, colours, strict=True)
    ]
    runs.append(("true-plant optimum", learning.optimum.profile, "k"))
    for label, profile, colour in runs:
        style = "--" if label.startswith("true") else "-"
        outputs = model.simulate(profile, TIMES).outputs
        axes[0].plot(TIMES / 60, profile(TIMES)[:, 0] - 273.15, style, color=colour, label=label)
        axes[1].plot(TIMES / 60, outputs[:, names.index("S")], style, color=colour)
        axes[2].plot(TIMES / 60, outputs[:, names.index("L10")], style, color=colour)
    for record, colour in zip(learning.records, colours, strict=True):
        measured = record.batch.measurements[:, 1]
        axes[2].plot(record.batch.experiment.sampling_times / 60, measured, ".", color=colour, ms=3)
    for axis, title in zip(
        axes, ["T (°C)", "supersaturation S", "seed L10 (µm), dots measured"], strict=True
    ):
        axis.set_xlabel("time (min)")
        axis.set_title(title)
    axes[0].legend(fontsize=7)
    figure.suptitle("batch-to-batch learning on the true plant (C.54)")
    figure.tight_layout()
    return figure


def plot_objective(learning: LearningResult, ilc: ILCResult) -> Any:
    """J on the plant per batch, learning vs ILC, with J* and the 2 % band."""
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    best = learning.optimum_quality
    axes[0].plot(
        [r.number for r in learning.records], learning.qualities, "o-", label="model learning"
    )
    axes[0].plot(
        [r.number for r in ilc.records],
        [r.achieved["quality"] for r in ilc.records],
        "s-",
        label="ILC of S",
    )
    axes[0].axhline(best, color="k", ls="--", label="true-plant optimum J*")
    axes[0].axhspan(0.98 * best, best, color="0.85", label="within 2 %")
    axes[0].set_ylabel("J = L10 − w φ_n on the plant (µm)")
    axes[1].semilogy(
        [r.number for r in learning.records], 100 * np.maximum(learning.gaps, 1e-4), "o-"
    )
    axes[1].semilogy([r.number for r in ilc.records], 100 * np.maximum(ilc.gaps, 1e-4), "s-")
    axes[1].axhline(2.0, color="k", ls=":")
    axes[1].set_ylabel("gap to J* (%)")
    for axis in axes:
        axis.set_xlabel("batch")
    axes[0].legend(fontsize=8)
    figure.suptitle("objective over batches: model learning vs ILC")
    figure.tight_layout()
    return figure


def _ellipse(center: np.ndarray, covariance: np.ndarray, level: float) -> np.ndarray:
    values, vectors = np.linalg.eigh(covariance)
    angle = np.linspace(0, 2 * np.pi, 200)
    circle = np.vstack([np.cos(angle), np.sin(angle)])
    return center[:, None] + vectors @ (np.sqrt(level * np.clip(values, 0, None))[:, None] * circle)


def plot_ellipsoids(learning: LearningResult) -> Any:
    """95 % ellipses of (log kb, log b) and (log kg, log g) before each batch and at the end."""
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(10, 4))
    level = chi2_quantile(0.95, 2)
    states = [(r.theta, r.covariance, f"before batch {r.number}") for r in learning.records]
    states.append((learning.final.theta, learning.final.covariance, "after the last batch"))
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(states)))
    names = learning.final.metadata.get("parameter_names", ["θ1", "θ2", "θ3", "θ4"])
    for axis, pair in zip(axes, [(0, 1), (2, 3)], strict=True):
        index = list(pair)
        for (theta, covariance, label), colour in zip(states, colours, strict=True):
            points = _ellipse(theta[index], covariance[np.ix_(index, index)], level)
            axis.plot(points[0], points[1], color=colour, label=label)
        axis.plot(*learning.theta_true[index], "r*", ms=12, label="true plant")
        axis.set_xlabel(names[pair[0]])
        axis.set_ylabel(names[pair[1]])
    axes[1].legend(fontsize=7)
    figure.suptitle("95 % ellipsoids (projections) shrinking batch by batch, (9.2)")
    figure.tight_layout()
    return figure


def plot_ilc(ilc: ILCResult, plant: TruePlant) -> Any:
    """The plant's S under ILC batch by batch against S_ref, and the tracking error."""
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    model = plant.model
    row = list(model.output_names).index("S")
    times = TIMES[1:]
    colours = plt.cm.plasma(np.linspace(0, 0.85, len(ilc.records)))
    for record, colour in zip(ilc.records, colours, strict=True):
        supersaturation = model.simulate(record.profile, times).outputs[:, row]
        axes[0].plot(times / 60, supersaturation, color=colour, label=f"batch {record.number}")
    axes[0].plot(times / 60, ilc.reference, "k--", label="S_ref (nominal recipe)")
    axes[0].set_xlabel("time (min)")
    axes[0].set_ylabel("S on the plant")
    axes[0].legend(fontsize=7)
    axes[1].plot([r.number for r in ilc.records], ilc.tracking_errors, "s-")
    axes[1].set_xlabel("batch")
    axes[1].set_ylabel("RMS(S − S_ref)")
    figure.suptitle("supersaturation ILC (C.48) on the true plant")
    figure.tight_layout()
    return figure


def plot_closed_loop_batch(runs: dict[str, ClosedLoopBatch]) -> Any:
    """S and T of closed-loop batches (NMPC) against the reference."""
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for label, run in runs.items():
        axes[0].plot(
            run.times / 60, run.supersaturation, label=f"{label} (RMS {run.tracking_error:.1e})"
        )
        axes[1].step(run.times / 60, run.temperatures - 273.15, where="pre", label=label)
    first = next(iter(runs.values()))
    axes[0].plot(first.times / 60, first.reference, "k--", label="S_ref")
    axes[0].axhline(METASTABLE_SUPERSATURATION, color="r", ls=":", label="S_max (metastable)")
    axes[0].set_ylabel("S on the plant")
    axes[1].set_ylabel("T (°C)")
    for axis in axes:
        axis.set_xlabel("time (min)")
        axis.legend(fontsize=7)
    figure.suptitle("the crystalliser under mpc.MPC (nonlinear model, state feedback)")
    figure.tight_layout()
    return figure


def plot_excitation(study: Any, recipe: Any) -> Any:
    """The C6b excitations: least costly, D-optimal and binary, around the recipe."""
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7, 3.6))
    edges = recipe.times
    binary = study.binary_profile
    for label, values, colour, style in (
        ("recipe", recipe.values[:, 0], "k", "--"),
        (
            f"least costly (J = {study.least_costly.cost:.0f})",
            study.least_costly.profile.values[:, 0],
            "C0",
            "-",
        ),
        (
            f"D-optimal (J = {study.d_optimal.cost:.0f})",
            study.d_optimal.profile.values[:, 0],
            "C1",
            "-",
        ),
        (f"binary (J = {study.binary_cost:.0f})", binary.values[:, 0], "C2", "-"),
    ):
        axis.stairs(values, edges, baseline=None, label=label, color=colour, linestyle=style)
    axis.set_xlabel("time (min)")
    axis.set_ylabel("T (°C)")
    axis.legend(fontsize=7)
    axis.set_title("designed vs random excitation of the C6b kinetics (k2, a, b)")
    figure.tight_layout()
    return figure


def plot_multilevel(excitation: Any, comparison: Any, parameter_names: Any) -> Any:
    """The finite-batch multilevel design vs the random sequence on C6b.

    Left: the admissible sequences (grey), the designed support (width ∝ p)
    and the recipe; middle: p per candidate; right: the Monte Carlo estimates
    of the two parameters with the largest random-sequence variance, with the
    95 % ellipses of their sample covariances and of the predictions Σ p I⁻¹.
    """
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(15, 4))
    recipe, design = excitation.recipe, excitation.design
    edges = recipe.times
    for index in range(excitation.offsets.shape[0]):
        values = excitation.profile(index).values[:, 0]
        axes[0].stairs(values, edges, baseline=None, color="0.8", lw=0.8)
    for index in np.flatnonzero(design.probabilities > 1e-3):
        axes[0].stairs(
            excitation.profile(index).values[:, 0],
            edges,
            baseline=None,
            color="C0",
            lw=1 + 3 * design.probabilities[index],
            label=f"designed, p = {design.probabilities[index]:.2f}",
        )
    axes[0].stairs(recipe.values[:, 0], edges, baseline=None, color="k", ls="--", label="recipe")
    axes[0].plot([], [], color="0.8", label="admissible (the random sequence's set)")
    axes[0].set_xlabel("time (min)")
    axes[0].set_ylabel("T (°C)")
    axes[0].legend(fontsize=7)
    axes[1].bar(np.arange(design.probabilities.size), design.probabilities, color="C0")
    axes[1].axhline(1 / design.probabilities.size, color="C1", ls="--", label="random (uniform)")
    axes[1].set_xlabel("admissible sequence")
    axes[1].set_ylabel("p")
    axes[1].legend(fontsize=7)
    pair = list(np.argsort(np.diag(comparison.random_covariance))[-2:][::-1])
    level = chi2_quantile(0.95, 2)
    zero = np.zeros(2)
    for label, estimates, sample, predicted, colour in (
        (
            "designed",
            comparison.designed_estimates,
            comparison.designed_covariance,
            comparison.designed_prediction,
            "C0",
        ),
        (
            "random",
            comparison.random_estimates,
            comparison.random_covariance,
            comparison.random_prediction,
            "C1",
        ),
    ):
        axes[2].plot(*estimates[:, pair].T, ".", color=colour, ms=3, alpha=0.5)
        axes[2].plot(*_ellipse(zero, sample[np.ix_(pair, pair)], level), color=colour, label=label)
        axes[2].plot(
            *_ellipse(zero, predicted[np.ix_(pair, pair)], level),
            color=colour,
            ls=":",
            label=f"{label}, predicted Σ p I⁻¹",
        )
    axes[2].set_xlabel(f"{parameter_names[pair[0]]} − true")
    axes[2].set_ylabel(f"{parameter_names[pair[1]]} − true")
    axes[2].legend(fontsize=7)
    figure.suptitle("finite-batch multilevel design vs random sequence (Monte Carlo refits)")
    figure.tight_layout()
    return figure
