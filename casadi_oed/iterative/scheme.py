"""The iterative identification and control scheme of Bombois (2013) §9.1–9.2, run on a true system.

Interval i (i = 1..n) runs the loop with C(M_i) for N samples and the excitation
r_i of the current plan (9.12); then the data re-identify the model with the
previous one as prior, (9.1)–(9.2): θ̂_{i+1} = arg min (1/N)(Σ ε² + ‖θ − θ̂_i‖²_{P_i⁻¹}),
P_{i+1}⁻¹ = I + P_i⁻¹, and the fixed rule gives C(M_{i+1}). With
``redesign=True`` (the receding-horizon mechanism of §9.1) the remaining spectra
are re-solved from (9.12) around θ̂_{i+1}, with V''(θ̂_{i+1}) and C(M_{i+1});
otherwise the spectra planned before interval 1 are applied. ``updates="once"``
is the baseline "identify once, then control": the plan of the baseline problem
(one excited interval), one re-identification after interval 1, then the
controller C(M_2) kept to the end.

:func:`run_iterative` is the one interval loop; how an interval is simulated, its
costs measured and θ̂_{i+1} identified is its ``loop`` (:mod:`~casadi_oed.iterative.loop`):
the linear loop [C(M_i) G0] by default, an MPC in :mod:`mpc.iterative`.

Every interval records its *true* cost T_i = V_i + J_ri on the true system
(:func:`~casadi_oed.iterative.cost.modelling_error` with the ideal C(G0), and
J_ri = (1/2π)∫ |G0 S_i|² Φ_ri dω), next to the designed γ_i and J_ri, and the
same cost *measured* on the simulated plant (9.4)–(9.6)
(:func:`~casadi_oed.iterative.loop.measured_costs`); their expectations agree.

With ``measure`` given, C(M_i) is validated before interval i over
D_i = {G(θ) : θ ∈ U_i}, U_i the α-ellipsoid of θ̂_i (9.3) (Bombois (2013) §9.2:
"validate the updated controller for stability and for performance over the plants
in D_{i+1}"): :func:`~casadi_oed.robustness.validate_controller` with J < 1 on ``omega``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import as_flag, as_frequencies
from ..design.problem import DesignContext
from ..errors import InputError, InputTypeError
from ..experiment import Plant
from ..identification import Estimate
from ..measures import Measure
from ..robustness import validate_controller
from ..spectra import DesignedSpectrum
from ..uncertainty import UncertaintyRegion
from .cost import ModellingErrorCost, modelling_error
from .loop import Interval, IntervalLoop, LinearLoop
from .planner import IntervalPlanner
from .problem import IterativePlan, IterativeSettings
from .rules import ControllerRule

__all__ = [
    "IntervalRecord",
    "IterativeRun",
    "excitation_cost",
    "run_inputs",
    "run_iterative",
    "validate_interval",
]


@dataclass(frozen=True)
class IntervalRecord:
    """One interval of a run.

    Attributes
    ----------
    index : int
        i (1-based).
    theta : numpy.ndarray
        θ̂_i, the model C(M_i) was designed from.
    gains : numpy.ndarray
        Numerator of C(M_i).
    power : float
        Power of r_i as designed.
    designed_gamma, designed_excitation : float
        γ_i and J_ri of the plan applied.
    modelling_error, excitation_cost : float
        True V_i (9.6) and J_ri on the true system.
    measured_modelling_error, measured_excitation_cost : float
        V̂_i and Ĵ_ri measured on the simulated interval (module docstring).
    validation : dict or None
        C(M_i) over D_i: ``worst_ratio`` (max_ω J_WC/1), ``stable``, ``passed``
        (None without a validation measure).
    """

    index: int
    theta: np.ndarray
    gains: np.ndarray
    power: float
    designed_gamma: float
    designed_excitation: float
    modelling_error: float
    excitation_cost: float
    measured_modelling_error: float = float("nan")
    measured_excitation_cost: float = float("nan")
    validation: dict[str, Any] | None = None

    @property
    def cost(self) -> float:
        """True T_i = V_i + J_ri."""
        return self.modelling_error + self.excitation_cost

    @property
    def measured_cost(self) -> float:
        """T̂_i = V̂_i + Ĵ_ri measured on the simulated plant."""
        return self.measured_modelling_error + self.measured_excitation_cost

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "index": self.index,
            "theta": self.theta.tolist(),
            "gains": self.gains.tolist(),
            "power": self.power,
            "designed_gamma": self.designed_gamma,
            "designed_excitation": self.designed_excitation,
            "modelling_error": self.modelling_error,
            "excitation_cost": self.excitation_cost,
            "cost": self.cost,
            "measured_modelling_error": self.measured_modelling_error,
            "measured_excitation_cost": self.measured_excitation_cost,
            "measured_cost": self.measured_cost,
            "validation": self.validation,
        }


@dataclass(frozen=True)
class IterativeRun:
    """A run of the scheme: its intervals, the plans it solved and the final model.

    Attributes
    ----------
    intervals : tuple of IntervalRecord
    plans : tuple of IterativePlan
        The first plan, then one per redesign.
    final : Estimate
        θ̂_{n+1}.
    updates : str
    redesign : bool
    """

    intervals: tuple[IntervalRecord, ...]
    plans: tuple[IterativePlan, ...]
    final: Estimate
    updates: str
    redesign: bool
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def total_cost(self) -> float:
        """Σ T_i on the true system."""
        return float(sum(record.cost for record in self.intervals))

    @property
    def measured_cost(self) -> float:
        """Σ T̂_i measured on the simulated plant."""
        return float(sum(record.measured_cost for record in self.intervals))

    @property
    def predicted_cost(self) -> float:
        """Σ T_i of the plan solved before interval 1 (the (9.12) objective)."""
        return self.plans[0].total_cost

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "updates": self.updates,
            "redesign": self.redesign,
            "total_cost": self.total_cost,
            "measured_cost": self.measured_cost,
            "predicted_cost": self.predicted_cost,
            "intervals": [record.to_dict() for record in self.intervals],
            "plans": [plan.to_dict() for plan in self.plans],
            "final_theta": self.final.theta.tolist(),
            **self.metadata,
        }


def excitation_cost(
    plant: Plant, controller: Any, spectrum: DesignedSpectrum, settings: IterativeSettings
) -> float:
    """J_ri of (9.6)/(7.3) on the true loop [C(M_i) G0] with the weights of ``settings.cost``.

    Parameters
    ----------
    plant : Plant
        The true system.
    controller : control.TransferFunction or (num, den)
        C(M_i).
    spectrum : DesignedSpectrum
        Φ_ri.
    settings : IterativeSettings

    Returns
    -------
    float
    """
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant must be a casadi_oed.Plant, got {type(plant).__name__}")
    if not isinstance(spectrum, DesignedSpectrum):
        raise InputTypeError(f"spectrum must be a DesignedSpectrum, got {type(spectrum).__name__}")
    if not isinstance(settings, IterativeSettings):
        raise InputTypeError(f"settings must be IterativeSettings, got {type(settings).__name__}")
    context = DesignContext(
        plant.structure,
        plant.theta,
        plant.noise_variance,
        settings.n_samples,
        controller,
        "closed",
        spectrum.parametrization,
    )
    linear = settings.cost.linear(context)
    return float(linear @ spectrum.coefficients)


def validate_interval(
    estimate: Estimate, controller: Any, measure: Measure, omega: Any, alpha: float
) -> dict[str, Any]:
    """Validate C(M_i) over D_i = {G(θ) : θ ∈ U_i}, U_i the α-ellipsoid of θ̂_i (9.3).

    Performance J(G, C, ω) < 1 for ``measure`` on ``omega`` and robust stability,
    :func:`~casadi_oed.robustness.validate_controller` (Bombois (2013) §9.2, chapter 6).

    Parameters
    ----------
    estimate : Estimate
        θ̂_i with P_i.
    controller : control.TransferFunction or (num, den)
        C(M_i).
    measure : Measure
    omega : array_like
    alpha : float

    Returns
    -------
    dict
        ``worst_ratio`` (max_ω J_WC), ``stable``, ``passed``.
    """
    if not isinstance(estimate, Estimate):
        raise InputTypeError(f"estimate must be an Estimate, got {type(estimate).__name__}")
    report = validate_controller(
        UncertaintyRegion(estimate.ellipsoid(alpha), estimate.structure),
        controller,
        omega,
        1.0,
        measure,
    )
    return {
        "worst_ratio": float(report.worst_ratio),
        "stable": bool(report.stable),
        "passed": bool(report.passed),
    }


def run_inputs(
    plant: Plant,
    initial: Estimate,
    rule: ControllerRule,
    *,
    updates: str,
    rng: Any,
    initial_cost: ModellingErrorCost | None = None,
    n_grid: int = 1024,
    step: float = 1e-3,
) -> tuple[np.random.Generator, ModellingErrorCost]:
    """The checks of a run and its set-up: the generator and V''(θ̂_1) of M_1.

    Parameters
    ----------
    plant : Plant
    initial : Estimate
    rule : ControllerRule
    updates : {"every", "once"}
    rng : numpy.random.Generator or int
    initial_cost : ModellingErrorCost, optional
        Checked against ``initial`` and ``rule``; built with ``n_grid`` and ``step``
        when not given.
    n_grid, step : int, float
        Of the :class:`ModellingErrorCost` built here.

    Returns
    -------
    (numpy.random.Generator, ModellingErrorCost)

    Raises
    ------
    InputTypeError, InputError
        ``plant``, ``initial``, ``rule``, ``updates``, ``rng`` or ``initial_cost`` not
        what the scheme takes (``initial_cost`` must be the :class:`ModellingErrorCost`
        of ``initial.theta`` and ``rule``).
    """
    if not isinstance(rule, ControllerRule):
        raise InputTypeError(f"rule must be a ControllerRule, got {type(rule).__name__}")
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant must be a casadi_oed.Plant, got {type(plant).__name__}")
    if not isinstance(initial, Estimate):
        raise InputTypeError(f"initial must be an Estimate, got {type(initial).__name__}")
    if updates not in ("every", "once"):
        raise InputError(f"updates must be 'every' or 'once', got {updates!r}")
    if rng is None:
        raise InputError("rng is required (a numpy Generator or a seed)")
    seeds = int | np.integer | np.random.SeedSequence | np.random.Generator
    if isinstance(rng, bool) or not isinstance(rng, seeds):
        raise InputTypeError(
            f"rng must be a numpy Generator or an integer seed, got {type(rng).__name__} {rng!r}"
        )
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    if initial_cost is None:
        cost = ModellingErrorCost(
            initial.structure,
            initial.theta,
            initial.noise_variance,
            rule,
            n_grid=n_grid,
            step=step,
        )
    elif not isinstance(initial_cost, ModellingErrorCost):
        raise InputTypeError(
            f"initial_cost must be a ModellingErrorCost, got {type(initial_cost).__name__}"
        )
    elif initial_cost.rule != rule or not np.array_equal(initial_cost.theta_hat, initial.theta):
        raise InputError("initial_cost must be the ModellingErrorCost of initial.theta and rule")
    else:
        cost = initial_cost
    return generator, cost


def _check_options(settings: Any, loop: Any, measure: Any, initial_plan: Any, updates: str) -> None:
    """The type checks of :func:`run_iterative`'s settings and options."""
    if not isinstance(settings, IterativeSettings):
        raise InputTypeError(f"settings must be IterativeSettings, got {type(settings).__name__}")
    if not isinstance(loop, IntervalLoop):
        raise InputTypeError(f"loop must be an IntervalLoop, got {type(loop).__name__}")
    if measure is not None and not isinstance(measure, Measure):
        raise InputTypeError(f"measure must be a Measure, got {type(measure).__name__}")
    if updates not in ("every", "once"):
        raise InputError(f"updates must be 'every' or 'once', got {updates!r}")
    n = settings.n_intervals
    if initial_plan is not None and (
        not isinstance(initial_plan, IterativePlan)
        or initial_plan.updates != updates
        or len(initial_plan.spectra) != n
    ):
        raise InputError(
            f"initial_plan must be the first IterativePlan of a run with updates={updates!r} "
            f"and n={n} intervals"
        )


def _record(
    interval: Interval,
    column: int,
    planner: IntervalPlanner,
    spectrum: DesignedSpectrum | None,
    measured: tuple[float, float],
    validation: dict[str, Any] | None,
) -> IntervalRecord:
    """The :class:`IntervalRecord` of ``interval``, ``column`` its index in the current plan."""
    plan, plant, controller = planner.plan, interval.plant, interval.controller
    return IntervalRecord(
        index=interval.index + 1,
        theta=interval.estimate.theta.copy(),
        gains=np.asarray(planner.gains, float).copy(),
        power=0.0 if spectrum is None else spectrum.power,
        designed_gamma=float(plan.gamma[column]),
        designed_excitation=float(plan.excitation_cost[column]),
        modelling_error=modelling_error(plant, interval.ideal, controller),
        excitation_cost=0.0
        if spectrum is None
        else excitation_cost(plant, controller, spectrum, planner.settings),
        measured_modelling_error=measured[0],
        measured_excitation_cost=measured[1],
        validation=validation,
    )


def run_iterative(
    plant: Plant,
    initial: Estimate,
    rule: ControllerRule,
    settings: IterativeSettings,
    *,
    loop: IntervalLoop | None = None,
    redesign: bool = True,
    updates: str = "every",
    rng: np.random.Generator | int | None = None,
    measure: Measure | None = None,
    omega: Any = None,
    initial_cost: ModellingErrorCost | None = None,
    initial_plan: IterativePlan | None = None,
) -> IterativeRun:
    """Run the n-interval scheme on the true system ``plant`` from the model ``initial``.

    Parameters
    ----------
    plant : Plant
        The true system G0, H0, σ_e² (the simulation; its θ0 only enters the
        recorded true costs).
    initial : Estimate
        M_1 with P_1 (from an earlier experiment).
    rule : ControllerRule
        The fixed design rule C(·).
    settings : IterativeSettings
    loop : IntervalLoop, optional
        How an interval is simulated, measured and re-identified: the linear loop
        :class:`LinearLoop` by default (:func:`mpc.run_iterative_mpc` passes
        :class:`mpc.MPCLoop`).
    redesign : bool
        Receding-horizon redesign after every interval.
    updates : {"every", "once"}
        The iterative scheme, or the baseline "identify once, then control".
    rng : numpy.random.Generator or int
        Source of the excitations and of the noise.
    measure : Measure, optional
        Validate C(M_i) over D_i before every interval with J < 1 (module docstring);
        none by default.
    omega : array_like, optional
        Frequencies of the validation (default 200 points, logarithmic on
        [10⁻³, π]).
    initial_cost : ModellingErrorCost, optional
        V''(θ̂_1) of ``initial`` with ``rule`` (built with 1024 grid points if not
        given; pass it to share the build between runs from the same M_1). The V''
        of every redesign is built with its ``n_grid`` and ``step``.
    initial_plan : IterativePlan, optional
        The plan solved before interval 1 (``IterativeRun.plans[0]`` of an earlier run
        from the same M_1, rule, settings and ``updates``): not solved again.

    Returns
    -------
    IterativeRun
        Its ``metadata`` holds the loop's :meth:`IntervalLoop.metadata`.

    Raises
    ------
    InfeasibleDesignError
        If T_max is infeasible at the first design or at a redesign.
    """
    loop = LinearLoop() if loop is None else loop
    _check_options(settings, loop, measure, initial_plan, updates)
    generator, cost = run_inputs(
        plant, initial, rule, updates=updates, rng=rng, initial_cost=initial_cost
    )
    redesign = as_flag(redesign, "redesign")
    grid = np.logspace(-3, np.log10(np.pi), 200) if omega is None else as_frequencies(omega)
    structure = initial.structure
    planner = IntervalPlanner(
        structure,
        rule,
        settings,
        initial.noise_variance,
        cost,
        redesign=redesign,
        updates=updates,
        plan=initial_plan,
        n_grid=cost.n_grid,
        step=cost.step,
    )
    ideal = rule.controller(structure, plant.theta)
    loop.begin(plant, initial, rule)
    estimate, records = initial, []
    for i in range(settings.n_intervals):
        column, spectrum, r = planner.excitation(i, estimate, generator)
        interval = Interval(
            index=i,
            plant=plant,
            estimate=estimate,
            controller=planner.controller,
            ideal=ideal,
            excitation=np.zeros(settings.n_samples) if r is None else r,
            reidentify=updates == "every" or i == 0,
            settings=settings,
            rng=generator,
        )
        validation = (
            None
            if measure is None
            else validate_interval(estimate, interval.controller, measure, grid, settings.alpha)
        )
        outcome = loop.run(interval)
        applied = None if r is None else spectrum
        records.append(_record(interval, column, planner, applied, outcome.measured, validation))
        if outcome.estimate is not None:
            estimate = outcome.estimate
            planner.reidentified(estimate)
    return IterativeRun(
        tuple(records),
        tuple(planner.plans),
        estimate,
        updates,
        bool(redesign),
        metadata=loop.metadata(),
    )
