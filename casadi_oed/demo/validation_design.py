"""Steps ``validation`` and ``design`` of ``casadi-oed demo``: controller validation
and least costly design on the identified Landau model.

Both start from the identified model of the ``identification`` step (θ_init = θ̂,
as in Bombois (2013) §7.2) and the controller C(θ̂) of the fixed design rule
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
from ..criteria import Criterion, format_summary
from ..design import Design, least_costly_design
from ..design.constraints import ExcitationCost, RobustPerformanceConstraint
from ..design.duration import cost_versus_duration, duration_to_match
from ..experiment import Experiment, Plant, closed_loop_polynomials
from ..identification import Estimate
from ..measures import Sensitivity
from ..plotting import plot_signals, plot_spectra, save_figure
from ..polynomials import tf_to_polynomials
from ..robustness import validate_controller
from ..spectra import MASpectrum, WhiteSpectrum
from ..uncertainty import UncertaintyRegion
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
# γ = 1.1 max_ω |S(θ_init)|: the loop may lose 10 % of its nominal modulus margin.
# The sensitivity binds where the loop is fragile (below the first resonance); |T|
# would bind at ω → 0, where |T(1)| = 1 for any integrating controller.
PERFORMANCE_MARGIN = 1.1
SHAPED_LAGS = 20
#: The excitation cost (7.3) with the input counted: β_y = β_u = 1 (the power the
#: excitation adds to y and to u), so a design cannot buy a small y_r with a huge u.
DESIGN_COST = ExcitationCost(beta_y=1.0, beta_u=1.0)
#: Frequencies of the requirement: log-spaced, as the figures' axes.
REQUIREMENT_FREQUENCIES = np.geomspace(1e-3, np.pi, 100)


def requirement_measure() -> Sensitivity:
    """The performance measure of the demo's requirement: |S| (6.10), unweighted."""
    return Sensitivity()


def designed_controller(estimate: Estimate) -> Any:
    """C(θ̂): the fixed design rule on the identified model, started from C_id.

    The search is local and the identified model is close to the plant the
    identification controller was tuned on.
    """
    return pid_for_model(estimate.structure, estimate.theta, start=LANDAU_CONTROLLER_NUMERATOR)


def landau_requirement(estimate: Estimate, controller: Any) -> tuple[np.ndarray, float]:
    """The demo's requirement: ω (100 log-spaced points) and γ = 1.1 max_ω |S(θ̂, C)|."""
    omega = REQUIREMENT_FREQUENCIES
    nominal = requirement_measure().evaluate(estimate.freqresp(omega)[0], controller, omega)
    return omega, PERFORMANCE_MARGIN * float(np.max(nominal))


def validation_step(run: DemoRun) -> dict[str, Any]:
    """Design C(θ̂) on the identified model and validate it over the identified D."""
    import matplotlib.pyplot as plt

    output = run.output
    estimate: Estimate = run.require("estimate", "identification")
    controller = designed_controller(estimate)
    omega, gamma = landau_requirement(estimate, controller)
    # Validated on a grid four times denser than the requirement's, so the plot
    # shows the resonances without kinks; γ is the same scalar.
    report = validate_controller(
        UncertaintyRegion(estimate.ellipsoid(0.95), estimate.structure),
        controller,
        np.geomspace(omega[0], omega[-1], 4 * omega.size),
        gamma,
        measure=requirement_measure(),
    )
    figure, axis = plt.subplots(figsize=(7.5, 4.2), layout="constrained")
    report.plot(ax=axis, sampling_time=LANDAU_SAMPLING_TIME)
    axis.set_title(
        f"C($\\hat\\theta$) over D: worst-case |S| / γ = {report.worst_ratio:.3f} (≤ 1: "
        f"{'pass' if report.worst_ratio <= 1 else 'FAIL'}), robustly stable: "
        f"{'pass' if report.stable else 'FAIL'}",
        fontsize=9,
    )
    run.controller = controller
    hz = report.worst_frequency / (2 * np.pi * LANDAU_SAMPLING_TIME)
    return {
        "summary": format_summary(
            [
                Criterion(
                    "C(θ̂) robustly stable over D",
                    bool(report.stable),
                    "every θ of the identified 95 % region",
                ),
                Criterion(
                    "worst-case |S| ≤ γ = 1.1·max|S(θ̂)|",
                    bool(report.worst_ratio <= 1),
                    f"J_WC/γ = {report.worst_ratio:.3f} at {hz:.2f} Hz",
                ),
            ]
        ),
        "controller": {
            "numerator_z_inverse": tf_to_polynomials(controller)[0].tolist(),
            "denominator_z_inverse": list(LANDAU_CONTROLLER_DENOMINATOR),
        },
        "gamma": gamma,
        "report": report.to_dict(),
        "files": [save_figure(figure, output / "validation.png")],
    }


def _induced(plant: Plant, controller_id: Any, r: np.ndarray) -> dict[str, np.ndarray]:
    """y_r = G S_id r and u_r = S_id r (6.2): the parts of y and u caused by r."""
    loop = closed_loop_polynomials(plant, controller_id)
    return {"y": lfilter(*loop["y_r"], r), "u": lfilter(*loop["u_r"], r)}


def design_step(run: DemoRun) -> dict[str, Any]:
    """Shaped versus white least costly excitation on the Landau closed loop."""
    import matplotlib.pyplot as plt

    output, rng = run.output, run.rng
    estimate: Estimate = run.require("estimate", "identification")
    controller = run.require("controller", "validation")
    controller_id = landau_controller()
    omega, gamma = landau_requirement(estimate, controller)
    constraints = [RobustPerformanceConstraint(requirement_measure(), controller, gamma, omega)]
    experiment = Experiment.from_estimate(estimate, DESIGN_LENGTH, controller_id=controller_id)
    common = {"constraints": constraints, "cost": DESIGN_COST}
    shaped = least_costly_design(experiment=experiment, spectrum=MASpectrum(SHAPED_LAGS), **common)
    white = least_costly_design(experiment=experiment, spectrum=WhiteSpectrum(), **common)
    matching_n, white_matching = duration_to_match(
        shaped.cost, experiment=experiment, spectrum=WhiteSpectrum(),
        n_samples_start=DESIGN_LENGTH, **common,
    )  # fmt: skip
    study = cost_versus_duration(
        experiment=experiment,
        n_samples_values=[125, 250, 500, 1000, 2000, 4000],
        spectrum=MASpectrum(SHAPED_LAGS),
        **common,
    )
    shaped.save(output / "design_shaped.json")
    plant = experiment.plant
    realised = {
        "shaped, N = 500": shaped.realize(rng=rng),
        "white, N = 500": white.realize(rng=rng),
        f"white, N = {matching_n}": white_matching.realize(rng=rng),
    }
    induced = {name: _induced(plant, controller_id, r) for name, r in realised.items()}
    traces = {name: signals["y"] for name, signals in induced.items()}
    files = ["design_shaped.json", _plot_spectra(output, shaped, white)]
    names = list(traces)
    files.append(_plot_traces(output, traces, "design_yr_n500.png", names[:2], "7.1"))
    files.append(
        _plot_traces(output, traces, "design_yr_matching.png", [names[0], names[2]], "7.2")
    )
    figure, axis = plt.subplots(figsize=(6, 4), layout="constrained")
    study.plot(ax=axis)
    files.append(save_figure(figure, output / "design_cost_vs_N.png"))
    ratio = white.cost / shaped.cost
    both_hold = shaped.passed and white.passed
    length_ratio = matching_n / DESIGN_LENGTH
    return {
        "summary": "N=500, cost = power of y_r + u_r: "
        + format_summary(
            [
                Criterion(
                    "both designs hold |S| ≤ γ on the dense check",
                    bool(both_hold),
                    "every design is checked a posteriori",
                ),
                Criterion(
                    "white against shaped",
                    None,
                    f"white costs {ratio:.2f}x the shaped spectrum (r power {white.power:.2f} "
                    f"vs {shaped.power:.2f}); white needs N={matching_n} ({length_ratio:.2f}x) "
                    "to be as cheap (Bombois (2013), Fig. 7.2: about 2x)",
                ),
            ]
        ),
        "gamma": gamma,
        "measure": requirement_measure().to_dict(),
        "cost": {"beta_y": DESIGN_COST.beta_y, "beta_u": DESIGN_COST.beta_u},
        "shaped": _summary(shaped),
        "white": _summary(white),
        "cost_ratio_white_over_shaped": ratio,
        "white_noise_length_to_match": matching_n,
        "length_ratio": length_ratio,
        "powers": {
            name: {
                "r": float(design.power),
                "u_r": float(design.induced_power("u")),
                "y_r": float(design.induced_power("y")),
            }
            for name, design in (("shaped", shaped), ("white", white))
        },
        "realised_power": {
            name: {"r": float(np.mean(realised[name] ** 2))}
            | {f"{key}_r": float(np.mean(value**2)) for key, value in signals.items()}
            for name, signals in induced.items()
        },
        "cost_versus_N": study.to_dict(),
        "files": files,
    }


def _summary(design: Design) -> dict[str, Any]:
    return {
        "cost": design.cost,
        "power_of_r": design.power,
        "ratios": design.ratios,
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
        "Output perturbation induced by the excitation "
        f"(cf. Bombois (2013), Figure {figure_number})"
    )
    return save_figure(figure, output / name)


VALIDATION = DemoStep(
    "validation",
    validation_step,
    "C(θ̂) from the identified model, validated over D (robust stability, worst-case |S|)",
    requires=("identification",),
    order=30,
)
DESIGN = DemoStep(
    "design",
    design_step,
    "least costly shaped vs white excitation, duration trade-off (Bombois (2013), Figures 7.1/7.2)",
    requires=("validation",),
    order=40,
)
