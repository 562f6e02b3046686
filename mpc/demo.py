"""Step ``mpc`` of ``casadi-oed demo``: the Landau benchmark under MPC (Bombois (2013) §7.4).

Starting from the identified Landau model θ̂ (step 2) and the controller C(θ̂)
of the fixed design rule (:func:`casadi_oed.control_design.pid_for_model`, as in step 3),
the plant is regulated by an MPC (:class:`mpc.MPC`) on the identified ARX
model, and re-identified with two excitations that a nonlinear controller
allows:

* **stealth** (Figure 7.3): Φ_r is the least costly spectrum of the stealth
  setting (an ``Experiment`` with ``setting="stealth"``, cost
  P_{y_r} + P_{u_r}) for the robust-performance requirement
  |S(θ, C(θ̂))| ≤ γ on U (γ = 1.1 max_ω |S(θ̂)|, as in step 3), realised and
  added to the MPC output while the MPC is fed y − G(θ̂) r;
* **MPC-produced** (C.58): the MPC itself must collect, over the same N
  samples, at least the information P⁻¹_design that this design guarantees
  (:class:`mpc.InformationConstraint` with R = P⁻¹_design: the robust-performance
  constraint is monotone in P⁻¹, so P⁻¹ ⪰ R is sufficient for it).

Each re-identified ARX model is validated with the validation tool
(:func:`casadi_oed.validate_controller`: C(θ̂) against γ over the new ellipsoid
U), and the cost of each excitation is the increase of the regulation cost
Σ y² over the unexcited MPC loop run with the same noise. The stealth run also
reports the leakage (G0 − G(θ̂)) r into the loop (:func:`mpc.leakage`). The
input bound |u| ≤ u_max is physical for both: the MPC-produced excitation
respects it by construction; the stealth r is clipped to the MPC's slack
(:class:`mpc.Stealth`) after being scaled so that the clipped signal still
carries R, rehearsed on a record of routine operation
(:func:`mpc.fit_excitation_to_slack`).

The design uses the radius that carries the guarantee (radius factor 2 of
:class:`~casadi_oed.design.constraints.RobustPerformanceConstraint`): the
re-identified model validates on its own U with probability ≥ α = 0.95. It asks
4× the information of the (7.5) radius, so N = 4000 samples (200 s) carry it
under |u| ≤ 1.5 at the excitation power that 1000 samples need for (7.5). What
each criterion of the summary promises: validation, probability ≥ α for each
run; information ⪰ R and |u| ≤ 1.5, by construction (the MPC's information and
input constraints; the stealth r's rehearsed margin and its clipping to the slack).

``casadi-oed demo --quick`` (:attr:`casadi_oed.demo.DemoRun.quick`) runs the step
over N = :data:`QUICK_MPC_LENGTH` = 3000 samples, a quarter less of every
closed-loop run: the design then asks 4/3 of the excitation power, which
|u| ≤ 1.5 still lets through (at seed 3 the stealth r is scaled 1.54× and clipped
on 39 % of the steps to carry R; the MPC-produced excitation meets R with |u| at
the bound), and every criterion still holds. At N = 2000 it no longer does for
every seed: at seed 3 even 4× the stealth r misses R.

The step registers itself with ``casadi-oed demo`` through the entry-point
group ``casadi_oed.demo_steps`` (``pyproject.toml``): ``mpc`` imports
``casadi_oed``, never the reverse.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from casadi_oed.cases.landau import LANDAU_SAMPLING_TIME, landau_plant
from casadi_oed.criteria import Criterion, format_summary
from casadi_oed.demo import DemoRun, DemoStep
from casadi_oed.demo.validation_design import (
    designed_controller,
    landau_requirement,
    requirement_measure,
)
from casadi_oed.design import Design, least_costly_design
from casadi_oed.design.constraints import ExcitationCost, RobustPerformanceConstraint
from casadi_oed.experiment import Experiment
from casadi_oed.identification import Estimate, identify
from casadi_oed.information import information_from_data
from casadi_oed.nonlinear import PolynomialModel
from casadi_oed.plotting import save_figure
from casadi_oed.robustness import validate_controller
from casadi_oed.spectra import MASpectrum
from casadi_oed.uncertainty import UncertaintyRegion, information_margin

from .controller import MPC
from .graphics import plot_closed_loop, plot_solver
from .information import InformationConstraint, InformationTracker
from .log import ClosedLoopLog
from .settings import MPCSettings
from .simulation import ClosedLoopSettings, leakage, simulate_closed_loop
from .stealth import SlackFit, Stealth, fit_excitation_to_slack

__all__ = [
    "MPC_LENGTH",
    "MPC_STEP",
    "QUICK_MPC_LENGTH",
    "MPCRuns",
    "StealthDesign",
    "design_stealth",
    "evaluate_run",
    "mpc_step",
    "run_criteria",
    "run_loops",
    "stealth_details",
]

#: Identification window N of both excitations. The design's radius (radius factor 2,
#: which validates on the identified U with probability α) asks 4× the information of the
#: (7.5) radius; 4× the samples carry it at the same excitation power under |u| ≤ 1.5.
MPC_LENGTH = 4000
#: N of ``casadi-oed demo --quick``: a shorter window on which the criteria still hold
#: with room (at 2000 samples |u| ≤ 1.5 leaves too little slack for the stealth r at seed 3).
QUICK_MPC_LENGTH = 3000
#: MPC: prediction 20 samples (1 s), 10 free moves, Δu weight 0.1, |u| ≤ 1.5.
PREDICTION_HORIZON, CONTROL_HORIZON, RATE_WEIGHT, INPUT_BOUND = 20, 10, 0.1, 1.5
STEALTH_LAGS = 20
#: Rehearsed information margin asked of the scaled stealth excitation: covers the
#: spread of the achieved margin between noise realisations (measured in
#: the stealth-bound benchmark of ``benchmarks``).
STEALTH_TARGET_MARGIN = 0.1


@dataclass(frozen=True)
class StealthDesign:
    """The least costly stealth design of the step and what it is designed for.

    Attributes
    ----------
    experiment : casadi_oed.Experiment
        θ_init = θ̂, σ̂_e², N (:data:`MPC_LENGTH` unless quick), ``setting="stealth"``.
    design : casadi_oed.Design
    controller : control.TransferFunction
        C(θ̂) of the fixed design rule.
    omega : numpy.ndarray
    gamma : float
        The robust-performance requirement |S(θ, C(θ̂))| ≤ γ on U.
    """

    experiment: Experiment
    design: Design
    controller: Any
    omega: np.ndarray
    gamma: float


@dataclass(frozen=True)
class MPCRuns:
    """The closed-loop logs of the step and the fitted stealth excitation."""

    plain: ClosedLoopLog
    stealth: ClosedLoopLog
    mpc_excitation: ClosedLoopLog
    fit: SlackFit

    @property
    def excited(self) -> dict[str, ClosedLoopLog]:
        """The two re-identification runs, by their report name."""
        return {"stealth": self.stealth, "mpc_excitation": self.mpc_excitation}


def design_stealth(estimate: Estimate, n_samples: int = MPC_LENGTH) -> StealthDesign:
    """Φ_r of least cost P_{y_r} + P_{u_r} meeting |S(θ, C(θ̂))| ≤ γ on U (stealth setting).

    The radius is the one that carries the guarantee (radius factor 2 of
    :class:`~casadi_oed.design.constraints.RobustPerformanceConstraint`): the
    re-identified model then validates on its own U with probability ≥ α.
    ``n_samples`` is the window N of the experiment (default :data:`MPC_LENGTH`).
    """
    controller = designed_controller(estimate)
    omega, gamma = landau_requirement(estimate, controller)
    constraint = RobustPerformanceConstraint(requirement_measure(), controller, gamma, omega)
    experiment = Experiment.from_estimate(estimate, n_samples, setting="stealth")
    design = least_costly_design(
        constraints=[constraint],
        spectrum=MASpectrum(STEALTH_LAGS),
        cost=ExcitationCost(beta_y=1.0, beta_u=1.0),
        experiment=experiment,
    )
    return StealthDesign(experiment, design, controller, omega, gamma)


def run_loops(estimate: Estimate, designed: StealthDesign, rng: np.random.Generator) -> MPCRuns:
    """The unexcited MPC loop, the stealth-excited one and the MPC-produced excitation.

    All three share one noise realisation. The stealth r is the designed spectrum
    realised as one period of a random-phase multisine (its periodogram equals Φ_r
    at the N DFT frequencies), scaled so that what |u| ≤ u_max lets through still
    carries R (:func:`mpc.fit_excitation_to_slack`, rehearsed on a record of routine
    operation with independent noise: the stealth loop of Bombois (2013) §7.4 is
    untouched by r, so no controller run is needed), then clipped to the MPC's
    slack by :class:`mpc.Stealth`. The runs are N = ``designed.experiment.n_samples`` long.
    """
    plant, experiment = landau_plant(), designed.experiment
    length = experiment.n_samples
    requirement = designed.design.information
    model = PolynomialModel.from_estimate(estimate)
    settings = MPCSettings(
        prediction_horizon=PREDICTION_HORIZON,
        control_horizon=CONTROL_HORIZON,
        rate_weight=RATE_WEIGHT,
        input_bounds=(-INPUT_BOUND, INPUT_BOUND),
    )
    noise = np.sqrt(plant.noise_variance) * rng.standard_normal(length)
    # Progress bars for a person, not for CI logs.
    options = ClosedLoopSettings(sampling_time=LANDAU_SAMPLING_TIME, progress=sys.stderr.isatty())
    common = {"noise": noise, "noise_variance": plant.noise_variance, "settings": options}

    def run(controller: Any, **extra: Any) -> ClosedLoopLog:
        return simulate_closed_loop(plant, controller, length, **common, **extra)

    plain = run(MPC(model, settings), information=InformationTracker(experiment))
    designed_r = designed.design.realize(length, rng, periodic=True)
    routine = simulate_closed_loop(plant, MPC(model, settings), length, rng=rng, settings=options)
    fit = fit_excitation_to_slack(
        designed_r,
        routine,
        experiment,
        requirement,
        settings.input_bounds,
        target_margin=STEALTH_TARGET_MARGIN,
    )
    g_init = estimate.structure.transfer_functions(estimate.theta)[0]
    stealth = run(
        Stealth(MPC(model, settings), g_init, fit.excitation),
        information=InformationTracker(experiment),
    )
    constraint = InformationConstraint(requirement, experiment)
    produced = run(MPC(model, settings, constraint))
    stealth.requirement = plain.requirement = requirement
    return MPCRuns(plain, stealth, produced, fit)


def evaluate_run(
    log: ClosedLoopLog, plain: ClosedLoopLog, estimate: Estimate, designed: StealthDesign
) -> tuple[dict[str, Any], Any, Estimate]:
    """Re-identify one run, validate C(θ̂) on the new U, and measure what it cost.

    Returns
    -------
    (dict, casadi_oed.robustness.ValidationReport, casadi_oed.Estimate)
        The run's report entry, the validation report and the new estimate.
    """
    structure, theta = estimate.structure, estimate.theta
    requirement = designed.design.information
    new = identify(structure, log.dataset())
    report = validate_controller(
        UncertaintyRegion(new.ellipsoid(0.95), structure),
        designed.controller,
        designed.omega,
        designed.gamma,
        measure=requirement_measure(),
    )
    achieved = information_from_data(structure, theta, log.dataset(), estimate.noise_variance)
    result = {
        "validated": report.passed,
        "robustly_stable": report.stable,
        "worst_case_over_gamma": report.worst_ratio,
        "information_margin_at_theta_init": information_margin(achieved, requirement),
        "identified_information_margin": information_margin(new.information, requirement),
        "excitation_cost": log.tracking_cost() - plain.tracking_cost(),
        "input_power": float(np.mean(log.u**2)),
        "max_abs_input": float(np.abs(log.u).max()),
        "steps_above_input_bound": int(np.sum(np.abs(log.u) > INPUT_BOUND + 1e-9)),
        "theta": new.theta.tolist(),
        "solver": log.summary(),
    }
    return result, report, new


def stealth_details(runs: MPCRuns) -> dict[str, Any]:
    """The stealth run's leakage, excitation power and slack fit."""
    stealth, fit = runs.stealth, runs.fit
    return {
        "leakage": leakage(stealth, runs.plain, landau_plant().transfer_functions()[0]),
        "excitation_power": float(np.mean(stealth.r**2)),
        "slack_fit": {
            "scale": fit.scale,
            "rehearsed_margin": fit.margin,
            "unscaled_rehearsed_margin": fit.unscaled_margin,
            "rehearsed_clipped_fraction": fit.clipped_fraction,
            "clipped_steps": stealth.metadata["stealth"]["clipped_steps"],
            "clipped_fraction": stealth.metadata["stealth"]["clipped_energy"]
            / max(float(np.sum(fit.excitation**2)), 1e-300),
        },
    }


def run_criteria(result: dict[str, Any], label: str) -> list[Criterion]:
    """What one re-identification run is judged on (and its price, measured)."""
    above = result["steps_above_input_bound"]
    margin = result["information_margin_at_theta_init"]
    return [
        Criterion(
            f"{label}: re-identified model validated (|S| ≤ γ over U)",
            result["validated"],
            f"J_WC/γ = {result['worst_case_over_gamma']:.3f}",
        ),
        Criterion(f"{label}: information ⪰ design's R", margin >= 0, f"margin {margin:.3g}"),
        Criterion(
            f"{label}: |u| ≤ {INPUT_BOUND:g}",
            above == 0,
            f"{above} of {result['solver']['n_steps']} steps above",
        ),
        Criterion(f"{label}: extra cost", None, f"{result['excitation_cost']:.0f}"),
    ]


def mpc_step(run: DemoRun) -> dict[str, Any]:
    """Landau under MPC, re-identified with stealth and with MPC-produced excitation.

    Parameters
    ----------
    run : casadi_oed.demo.DemoRun
        The demo run: its folder, its seed (``run.step_rng("mpc")`` draws the
        noise and the realisation of r), the identified Landau model
        (θ_init = θ̂) and ``run.quick`` (N = :data:`QUICK_MPC_LENGTH` instead of
        :data:`MPC_LENGTH`).

    Returns
    -------
    dict
        The step's report (``summary``, numbers, ``files``).
    """
    import matplotlib.pyplot as plt

    # A generator of its own: the step's numbers do not depend on which steps ran before it.
    output, rng = run.output, run.step_rng("mpc")
    estimate: Estimate = run.require("estimate", "identification")
    window = QUICK_MPC_LENGTH if run.quick else MPC_LENGTH
    designed = design_stealth(estimate, window)
    designed.design.save(output / "mpc_stealth_design.json")
    runs = run_loops(estimate, designed, rng)
    files = []
    for name, log in (("plain", runs.plain), *runs.excited.items()):
        log.metadata.update(case="C1 Landau under MPC", excitation=name)
        files.append(log.save(output / f"mpc_{name}.npz").name)
    results, reports = {}, {}
    for name, log in runs.excited.items():
        results[name], reports[name], new = evaluate_run(log, runs.plain, estimate, designed)
        new.save(output / f"mpc_estimate_{name}.json")
        files.append(f"mpc_estimate_{name}.json")
    results["stealth"].update(stealth_details(runs))
    files += _figures(output, runs.plain, runs.excited, reports, INPUT_BOUND)
    plt.close("all")
    criteria = [
        *run_criteria(results["stealth"], "Stealth r"),
        *run_criteria(results["mpc_excitation"], "MPC-produced excitation"),
    ]
    design = designed.design
    return {
        "summary": (
            f"N={window} under MPC, designed for the radius that validates the "
            f"re-identified model on its U with probability ≥ α = 0.95 (information and "
            f"|u| by construction). " + format_summary(criteria)
        ),
        "gamma": designed.gamma,
        "window": window,
        "mpc": {
            "prediction_horizon": PREDICTION_HORIZON,
            "control_horizon": CONTROL_HORIZON,
            "rate_weight": RATE_WEIGHT,
            "input_bound": INPUT_BOUND,
        },
        "stealth_design": {
            "cost": design.cost,
            "power_of_r": design.power,
            "passed": design.passed,
        },
        "unexcited_cost": runs.plain.tracking_cost(),
        **results,
        "files": ["mpc_stealth_design.json", *files],
    }


#: The 10 s shown of the runs: whole, thousands of samples per trace are unreadable.
TRACE_WINDOW = (20.0, 30.0)


def _figures(output: Path, plain: Any, runs: dict, reports: dict, bound: float) -> list[str]:
    import matplotlib.pyplot as plt

    files = []
    figure, axes = plt.subplots(3, 2, sharex=True, figsize=(11, 7.5), layout="constrained")
    for column, log in enumerate(runs.values()):
        plot_closed_loop(
            log,
            input_bounds=(-bound, bound),
            sampling_time=LANDAU_SAMPLING_TIME,
            window=TRACE_WINDOW,
            ax=axes[:, column],
        )
        axes[0, column].plot(
            np.arange(plain.n_steps) * LANDAU_SAMPLING_TIME, plain.y, lw=0.6, alpha=0.7,
            label="y of the unexcited MPC loop (same noise)",
        )  # fmt: skip
        axes[0, column].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, fontsize=7,
                               frameon=False)  # fmt: skip
        share = bound
        outside = int(np.sum(np.abs(log.u) > share + 1e-9))
        axes[1, column].set_title(
            f"|u| > bound {share:g} at {outside} of {log.n_steps} steps", fontsize=8, loc="right"
        )
    figure.suptitle(
        f"Landau under MPC: stealth excitation (left), MPC-produced excitation (right); "
        f"{TRACE_WINDOW[0]:g}–{TRACE_WINDOW[1]:g} s of {plain.n_steps * LANDAU_SAMPLING_TIME:g} s"
    )
    files.append(save_figure(figure, output / "mpc_loops.png"))
    figure, axis = plt.subplots(figsize=(7.5, 4), layout="constrained")
    for name, log in runs.items():
        axis.plot(log.information_margin(), label=name.replace("_", " "))
    axis.axhline(0.0, color="k", lw=0.8, ls="--", label="requirement met above 0")
    axis.set_xlabel("sample t")
    axis.set_ylabel("λ_min(T (P⁻¹(t) − R) Tᵀ)")
    axis.set_title(
        "Information collected P⁻¹(t) vs the stealth design's R; T = R^(-1/2) whitens R",
        fontsize=9,
    )
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=8)
    files.append(save_figure(figure, output / "mpc_information.png"))
    figure, axes = plt.subplots(1, 2, figsize=(12, 4.2), layout="constrained")
    for axis, (name, report) in zip(axes, reports.items(), strict=True):
        report.plot(ax=axis, sampling_time=LANDAU_SAMPLING_TIME)
        axis.set_title(f"{name.replace('_', ' ')}: " + axis.get_title(), fontsize=7)
    files.append(save_figure(figure, output / "mpc_validation.png"))
    figure, axis = plt.subplots(figsize=(7, 3.5), layout="constrained")
    plot_solver(runs["mpc_excitation"], ax=axis)
    axis.set_title("MPC with the information constraint: " + axis.get_title())
    files.append(save_figure(figure, output / "mpc_solver.png"))
    return files


MPC_STEP = DemoStep(
    "mpc",
    mpc_step,
    "Landau under MPC, re-identified with stealth and with MPC-produced excitation",
    requires=("identification",),
    order=50,
)
