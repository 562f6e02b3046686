"""Steps ``validation`` and ``design`` of ``casadi-oed demo``: controller validation
and least costly design on the identified Landau model.

Both start from the identified model of the ``identification`` step (θ_init = θ̂,
as in seed 7.2) and the controller C(θ̂) of the fixed design rule
:func:`casadi_oed.control_design.pid_for_model`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import lfilter

from ..cases.landau import (
    LANDAU_CONTROLLER_DENOMINATOR,
    LANDAU_CONTROLLER_NUMERATOR,
    LANDAU_SAMPLING_TIME,
    landau_controller,
)
from ..control_design import pid_for_model
from ..design import Design, least_costly_design
from ..design.constraints import ExcitationCost, RobustPerformanceConstraint
from ..design.duration import cost_versus_duration, duration_to_match
from ..experiment import Plant, closed_loop_polynomials
from ..identification import Estimate
from ..measures import ComplementarySensitivity
from ..plotting import plot_signals, plot_spectra, save_figure
from ..polynomials import tf_to_polynomials
from ..robustness import validate_controller
from ..spectra import MASpectrum, WhiteSpectrum
from .run import DemoRun, DemoStep

__all__ = [
    "DESIGN",
    "DESIGN_LENGTH",
    "PERFORMANCE_MARGIN",
    "VALIDATION",
    "design_step",
    "landau_requirement",
    "validation_step",
]

DESIGN_LENGTH = 500
# γ = 1.1 max_ω |T(θ_init)|: the designed loop may lose 10 % of its nominal peak.
PERFORMANCE_MARGIN = 1.1
SHAPED_LAGS = 20


def designed_controller(estimate: Estimate) -> Any:
    """C(θ̂): the fixed design rule on the identified model, started from C_id.

    The search is local and the identified model is close to the plant the
    identification controller was tuned on.
    """
    return pid_for_model(estimate.structure, estimate.theta, start=LANDAU_CONTROLLER_NUMERATOR)


def landau_requirement(estimate: Estimate, controller: Any) -> tuple[np.ndarray, float]:
    """The demo's requirement: ω (100 points) and γ = 1.1 max_ω |T(θ̂, C)|."""
    omega = np.linspace(1e-3, np.pi, 100)
    plant, _ = estimate.structure.freqresp(estimate.theta, omega)
    response = controller(np.exp(1j * omega))
    nominal = np.abs(plant * response / (1 + plant * response))
    return omega, PERFORMANCE_MARGIN * float(nominal.max())


def validation_step(run: DemoRun) -> dict[str, Any]:
    """Design C(θ̂) on the identified model and validate it over the identified D."""
    import matplotlib.pyplot as plt

    output = run.output
    estimate: Estimate = run.require("estimate", "identification")
    controller = designed_controller(estimate)
    omega, gamma = landau_requirement(estimate, controller)
    report = validate_controller(
        estimate.ellipsoid(0.95),
        estimate.structure,
        controller,
        omega,
        gamma,
        measure=ComplementarySensitivity(),
    )
    figure, axis = plt.subplots(figsize=(7, 4))
    report.plot(ax=axis)
    axis.set_title("Validation of C(θ̂) over D: |T| nominal and worst case vs γ")
    run.controller = controller
    return {
        "summary": (
            f"C(θ̂) robustly stable: {report.stable}; worst-case |T| / γ = "
            f"{report.worst_ratio:.3f} at ω = {report.worst_frequency:.3f} rad/sample"
        ),
        "controller": {
            "numerator_z_inverse": tf_to_polynomials(controller)[0].tolist(),
            "denominator_z_inverse": list(LANDAU_CONTROLLER_DENOMINATOR),
        },
        "gamma": gamma,
        "report": report.to_dict(),
        "files": [save_figure(figure, output / "validation.png")],
    }


def _output_perturbation(plant: Plant, controller_id: Any, r: np.ndarray) -> np.ndarray:
    """y_r = G S_id r (6.2), the part of y caused by the excitation."""
    return lfilter(*closed_loop_polynomials(plant, controller_id)["y_r"], r)


def design_step(run: DemoRun) -> dict[str, Any]:
    """Shaped versus white least costly excitation on the Landau closed loop."""
    import matplotlib.pyplot as plt

    output, rng = run.output, run.rng
    estimate: Estimate = run.require("estimate", "identification")
    controller = run.require("controller", "validation")
    structure, theta = estimate.structure, estimate.theta
    controller_id = landau_controller()
    omega, gamma = landau_requirement(estimate, controller)
    constraints = [
        RobustPerformanceConstraint(ComplementarySensitivity(), controller, gamma, omega)
    ]
    arguments = (structure, theta, estimate.noise_variance)
    cost = ExcitationCost(beta_y=1.0)
    shaped = least_costly_design(
        *arguments, DESIGN_LENGTH, constraints, MASpectrum(SHAPED_LAGS), cost, controller_id
    )
    white = least_costly_design(
        *arguments, DESIGN_LENGTH, constraints, WhiteSpectrum(), cost, controller_id
    )
    matching_N, white_matching = duration_to_match(
        shaped.cost,
        *arguments,
        constraints,
        WhiteSpectrum(),
        cost,
        controller_id,
        N_start=DESIGN_LENGTH,
    )
    study = cost_versus_duration(
        *arguments,
        [125, 250, 500, 1000, 2000, 4000],
        constraints,
        MASpectrum(SHAPED_LAGS),
        cost,
        controller_id,
    )
    shaped.save(output / "design_shaped.json")
    plant = Plant(structure, theta, estimate.noise_variance)
    traces = {
        "shaped, N = 500": _output_perturbation(plant, controller_id, shaped.realize(rng=rng)),
        "white, N = 500": _output_perturbation(plant, controller_id, white.realize(rng=rng)),
        f"white, N = {matching_N}": _output_perturbation(
            plant, controller_id, white_matching.realize(rng=rng)
        ),
    }
    files = ["design_shaped.json", _plot_spectra(output, shaped, white)]
    names = list(traces)
    files.append(_plot_traces(output, traces, "design_yr_n500.png", names[:2], "7.1"))
    files.append(
        _plot_traces(output, traces, "design_yr_matching.png", [names[0], names[2]], "7.2")
    )
    figure, axis = plt.subplots(figsize=(6, 4))
    study.plot(ax=axis)
    files.append(save_figure(figure, output / "design_cost_vs_N.png"))
    ratio = white.cost / shaped.cost
    return {
        "summary": (
            f"N=500: white noise perturbs y {ratio:.2f}x more than the shaped spectrum; "
            f"white noise needs N={matching_N} ({matching_N / DESIGN_LENGTH:.2f}x) to be as cheap"
        ),
        "gamma": gamma,
        "shaped": _summary(shaped),
        "white": _summary(white),
        "output_perturbation_ratio_white_over_shaped": ratio,
        "white_noise_length_to_match": matching_N,
        "length_ratio": matching_N / DESIGN_LENGTH,
        "realised_output_power": {name: float(np.mean(y**2)) for name, y in traces.items()},
        "cost_versus_N": study.to_dict(),
        "files": files,
    }


def _summary(design: Design) -> dict[str, Any]:
    return {
        "cost": design.cost,
        "power_of_r": design.power,
        "margins": design.margins,
        "passed": design.passed,
        "solver": design.solver,
    }


def _plot_spectra(output: Path, shaped: Design, white: Design) -> str:
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7, 4))
    plot_spectra(
        {"shaped (MA, 20 lags)": shaped, "white": white},
        sampling_time=LANDAU_SAMPLING_TIME,
        ax=axis,
    )
    axis.set_title("Least costly excitation spectra, N = 500 (same robust-performance guarantee)")
    return save_figure(figure, output / "design_spectra.png")


def _plot_traces(
    output: Path, traces: dict[str, np.ndarray], name: str, keys: list[str], figure_number: str
) -> str:
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(2, 1, sharey=True, figsize=(8, 5))
    plot_signals({key: traces[key] for key in keys}, sampling_time=LANDAU_SAMPLING_TIME, ax=axes)
    figure.suptitle(
        f"Output perturbation induced by the excitation (cf. seed Figure {figure_number})"
    )
    return save_figure(figure, output / name)


VALIDATION = DemoStep(
    "validation",
    validation_step,
    "C(θ̂) from the identified model, validated over D (robust stability, worst-case |T|)",
    requires=("identification",),
    order=30,
)
DESIGN = DemoStep(
    "design",
    design_step,
    "least costly shaped vs white excitation, duration trade-off (seed Figures 7.1/7.2)",
    requires=("validation",),
    order=40,
)
