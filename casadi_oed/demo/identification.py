"""Steps ``experiment`` and ``identification`` of ``casadi-oed demo`` (Landau, case C1).

The closed-loop experiment under the documented identification controller,
then the ARX(4, 2, 3) estimate with its covariance (6.7) against the asymptotic
(6.6), the ellipsoid U (6.8), residual tests and the uncertainty region D (6.9)
drawn on Bode and Nyquist plots.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..cases.landau import (
    LANDAU_SAMPLING_TIME,
    landau_controller,
    landau_controller_margins,
    landau_plant,
)
from ..criteria import Criterion, format_summary
from ..experiment import Dataset, Experiment, Plant, simulate
from ..identification import identify
from ..information import information_matrix
from ..nonparametric import spectral_analysis
from ..plotting import (
    plot_bode_uncertainty,
    plot_ellipsoid,
    plot_nyquist_uncertainty,
    plot_residual_tests,
    save_figure,
)
from ..residuals import residual_tests
from ..uncertainty import UncertaintyRegion
from .run import DemoRun, DemoStep

__all__ = ["EXPERIMENT", "IDENTIFICATION", "experiment_step", "identification_step"]


def experiment_step(run: DemoRun) -> dict[str, Any]:
    """The closed-loop Landau experiment (sets ``run.plant`` and ``run.data``)."""
    import matplotlib.pyplot as plt

    output, n_samples, rng = run.output, run.n_samples, run.rng
    plant = landau_plant()
    controller = landau_controller()
    data = simulate(plant, rng.standard_normal(n_samples), controller=controller, rng=rng)
    data = Dataset(
        data.u,
        data.y,
        data.r,
        data.noise,
        data.controller,
        {"case": "C1 Landau"},
        sampling_time=LANDAU_SAMPLING_TIME,
        names=("motor voltage u", "position y"),
    )
    data.save(output / "experiment.npz")
    figure, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 6))
    time = np.arange(n_samples) * LANDAU_SAMPLING_TIME
    for axis, name in zip(axes, ("r", "u", "y"), strict=True):
        axis.plot(time, getattr(data, name), lw=0.6)
        axis.set_ylabel(name)
        axis.grid(True, alpha=0.3)
    axes[0].set_title("Closed-loop identification experiment (u = r − C_id y)")
    axes[-1].set_xlabel("time [s]")
    margins = landau_controller_margins()
    run.plant, run.data = plant, data
    return {
        "summary": (
            f"N={n_samples} closed-loop samples, modulus margin {margins.modulus_margin:.3f}"
        ),
        "plant": {"structure": plant.structure.to_dict(), "theta0": plant.theta.tolist()},
        "noise_variance": plant.noise_variance,
        "controller": {
            "numerator": data.controller[0].tolist(),
            "denominator": data.controller[1].tolist(),
            "modulus_margin": margins.modulus_margin,
            "gain_margin": margins.gain_margin,
        },
        "power": {name: float(np.mean(getattr(data, name) ** 2)) for name in ("r", "u", "y")},
        "files": ["experiment.npz", save_figure(figure, output / "experiment.png")],
    }


def identification_step(run: DemoRun) -> dict[str, Any]:
    """ARX estimate, ellipsoid, residual tests and figures (sets ``run.estimate``)."""
    import matplotlib.pyplot as plt

    output = run.output
    plant: Plant = run.require("plant", "experiment")
    data: Dataset = run.require("data", "experiment")
    structure = plant.structure
    estimate = identify(structure, data)
    estimate.save(output / "estimate.json")
    ellipsoid = estimate.ellipsoid(alpha=0.95)
    region = UncertaintyRegion(ellipsoid, structure)
    residuals = residual_tests(estimate, data)
    asymptotic = information_matrix(
        Experiment.from_plant(plant, data.n_samples, controller_id=data.controller), 1.0
    )
    # 0.1–10 Hz: the decades below are flat (|G| = static gain) and say nothing.
    omega = np.geomspace(0.03, np.pi, 800)
    files = ["estimate.json"]
    figure, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 6), layout="constrained")
    plot_bode_uncertainty(
        region,
        omega,
        true_theta=plant.theta,
        samples=30,
        rng=np.random.default_rng(1),
        sampling_time=LANDAU_SAMPLING_TIME,
        ax=axes,
    )
    # The non-parametric estimate from the same data, r as the instrument (closed loop).
    nonparametric = spectral_analysis(data, np.geomspace(0.03, np.pi, 80), lag_window=60)
    nonparametric.plot(ax=axes, label="spectral analysis (non-parametric, M = 60)")
    files.append(save_figure(figure, output / "bode_uncertainty.png"))
    figure, axis = plt.subplots(figsize=(6, 6), layout="constrained")
    plot_nyquist_uncertainty(
        region,
        np.linspace(1e-3, np.pi, 4000),
        ellipse_omega=np.linspace(0.3, 0.5, 9),
        true_theta=plant.theta,
        sampling_time=LANDAU_SAMPLING_TIME,
        ax=axis,
    )
    axis.set_title("Nyquist plot near the first resonance, with uncertainty ellipses")
    files.append(save_figure(figure, output / "nyquist_uncertainty.png"))
    figure, axis = plt.subplots(figsize=(5, 5))
    plot_ellipsoid(
        ellipsoid, (4, 5), names=structure.parameter_names, true_theta=plant.theta, ax=axis
    )
    files.append(save_figure(figure, output / "ellipsoid_b.png"))
    figure, axes = plt.subplots(2, 1, figsize=(7, 5))
    plot_residual_tests(residuals, ax=axes)
    files.append(save_figure(figure, output / "residuals.png"))
    error = np.linalg.norm(estimate.covariance - np.linalg.inv(asymptotic))
    inside = bool(ellipsoid.contains(plant.theta))
    run.estimate = estimate
    return {
        "summary": format_summary(
            [
                Criterion("theta0 in U", inside, "probability 0.95, ellipsoid (6.8)"),
                Criterion(
                    "residuals white",
                    bool(residuals.white),
                    f"probability {residuals.alpha:g}, the test level",
                ),
                Criterion(
                    "residuals independent of u",
                    bool(residuals.independent),
                    f"probability {residuals.alpha:g}, the test level",
                ),
            ]
        ),
        "theta": estimate.theta.tolist(),
        "standard_deviation": np.sqrt(np.diag(estimate.covariance)).tolist(),
        "noise_variance": estimate.noise_variance,
        "iterations": estimate.iterations,
        "theta0_in_ellipsoid": inside,
        "ellipsoid_distance_of_theta0": float(ellipsoid.distance(plant.theta)[0]),
        "covariance_vs_asymptotic_relative_error": float(
            error / np.linalg.norm(np.linalg.inv(asymptotic))
        ),
        "residual_tests": residuals.to_dict(),
        "files": files,
    }


EXPERIMENT = DemoStep(
    "experiment",
    experiment_step,
    "closed-loop experiment on the Landau flexible transmission",
    order=10,
)
IDENTIFICATION = DemoStep(
    "identification",
    identification_step,
    "ARX identification, covariance, ellipsoid, residual tests, Bode/Nyquist with D",
    requires=("experiment",),
    order=20,
)
