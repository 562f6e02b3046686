"""The iterative identification and control scheme of seed 9.1–9.2, run on a true system.

Interval i (i = 1..n) runs the loop [C(M_i) G0] for N samples with the excitation
r_i of the current plan (9.12); then the data re-identify the model with the
previous one as prior, (9.1)–(9.2): θ̂_{i+1} = arg min (1/N)(Σ ε² + ‖θ − θ̂_i‖²_{P_i⁻¹}),
P_{i+1}⁻¹ = I + P_i⁻¹, and the fixed rule gives C(M_{i+1}). With
``redesign=True`` (the receding-horizon mechanism of 9.1) the remaining spectra
are re-solved from (9.12) around θ̂_{i+1}, with V''(θ̂_{i+1}) and C(M_{i+1});
otherwise the spectra planned before interval 1 are applied. ``updates="once"``
is the baseline "identify once, then control": the plan of the baseline problem
(one excited interval), one re-identification after interval 1, then the
controller C(M_2) kept to the end.

Every interval records its *true* cost T_i = V_i + J_ri on the true system
(:func:`~casadi_oed.iterative.cost.modelling_error` with the ideal C(G0), and
J_ri = (1/2π)∫ |G0 S_i|² Φ_ri dω), next to the designed γ_i and J_ri.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..design.problem import DesignContext
from ..errors import InputError, InputTypeError, SolverError
from ..experiment import Plant, simulate
from ..identification import Estimate, identify
from ..polynomials import transfer_function
from ..spectra import DesignedSpectrum
from .cost import ModellingErrorCost, modelling_error
from .problem import IterativePlan, IterativeSettings, iterative_design
from .rules import ControllerRule

__all__ = ["IntervalRecord", "IterativeRun", "run_iterative"]

#: Spectra whose power is below this fraction of σ_e² are solver zeros: r = 0.
_SILENT = 1e-6


def _realize(spectrum: DesignedSpectrum, n: int, rng: np.random.Generator) -> np.ndarray:
    """r with the spectrum; when the optimum touches zero on the circle so closely that
    the spectral factor's check fails, c_0 is raised by 10⁻⁶, 10⁻⁴, then 10⁻² of itself
    (a white floor: Φ_r > 0 everywhere, the power changes by at most 1 %)."""
    error: SolverError | None = None
    for lift in (0.0, 1e-6, 1e-4, 1e-2):
        lifted = spectrum.coefficients.copy()
        lifted[0] *= 1.0 + lift
        try:
            return DesignedSpectrum(spectrum.parametrization, lifted).realize(n, rng)
        except SolverError as failure:
            error = failure
    raise SolverError(
        f"no realisation of the designed spectrum (power {spectrum.power:.3g}): {error}",
        solver="spectral-factor",
        status="inaccurate",
    )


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
    """

    index: int
    theta: np.ndarray
    gains: np.ndarray
    power: float
    designed_gamma: float
    designed_excitation: float
    modelling_error: float
    excitation_cost: float

    @property
    def cost(self) -> float:
        """True T_i = V_i + J_ri."""
        return self.modelling_error + self.excitation_cost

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
    def predicted_cost(self) -> float:
        """Σ T_i of the plan solved before interval 1 (the (9.12) objective)."""
        return self.plans[0].total_cost

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "updates": self.updates,
            "redesign": self.redesign,
            "total_cost": self.total_cost,
            "predicted_cost": self.predicted_cost,
            "intervals": [record.to_dict() for record in self.intervals],
            "plans": [plan.to_dict() for plan in self.plans],
            "final_theta": self.final.theta.tolist(),
            **self.metadata,
        }


def _excitation_cost(
    plant: Plant, controller: Any, plan: IterativePlan, index: int, settings: IterativeSettings
) -> float:
    """J_ri of (9.6)/(7.3) on the true loop [C(M_i) G0] (the plan's cost weights)."""
    spectrum = plan.spectra[index]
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


def run_iterative(
    plant: Plant,
    initial: Estimate,
    rule: ControllerRule,
    settings: IterativeSettings,
    *,
    redesign: bool = True,
    updates: str = "every",
    rng: np.random.Generator | int | None = None,
    n_grid: int = 1024,
    step: float = 1e-3,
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
    redesign : bool
        Receding-horizon redesign after every interval.
    updates : {"every", "once"}
        The iterative scheme, or the baseline "identify once, then control".
    rng : numpy.random.Generator or int
        Source of the excitations and of the noise.
    n_grid, step : int, float
        Passed to :class:`ModellingErrorCost`.

    Returns
    -------
    IterativeRun

    Raises
    ------
    InfeasibleDesignError
        If T_max is infeasible at the first design or at a redesign.
    """
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant must be a casadi_oed.Plant, got {type(plant).__name__}")
    if not isinstance(initial, Estimate):
        raise InputTypeError(f"initial must be an Estimate, got {type(initial).__name__}")
    if not isinstance(rule, ControllerRule):
        raise InputTypeError(f"rule must be a ControllerRule, got {type(rule).__name__}")
    if updates not in ("every", "once"):
        raise InputError(f"updates must be 'every' or 'once', got {updates!r}")
    if rng is None:
        raise InputError("rng is required (a numpy Generator or a seed)")
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    structure, n = initial.structure, settings.n_intervals
    variance = initial.noise_variance
    ideal = rule.controller(structure, plant.theta)
    estimate, plans = initial, []
    cost = ModellingErrorCost(structure, estimate.theta, variance, rule, n_grid=n_grid, step=step)
    gains, plan, offset = cost.gains, None, 0
    records = []
    for i in range(n):
        controller = transfer_function(gains, rule.denominator)
        if plan is None or (redesign and updates == "every"):
            if plan is not None:
                cost = ModellingErrorCost(
                    structure, estimate.theta, variance, rule, n_grid=n_grid, step=step
                )
                gains = cost.gains
                controller = transfer_function(gains, rule.denominator)
            plan = iterative_design(
                structure,
                estimate.theta,
                estimate.information,
                variance,
                controller,
                cost.hessian,
                settings.tail(i),
                updates=updates,
            )
            plans.append(plan)
            offset = i
        index = i - offset
        spectrum = plan.spectra[index]
        silent = spectrum.power <= _SILENT * variance
        r = (
            np.zeros(settings.n_samples)
            if silent
            else _realize(spectrum, settings.n_samples, generator)
        )
        data = simulate(plant, r, controller=controller, rng=generator)
        records.append(
            IntervalRecord(
                index=i + 1,
                theta=estimate.theta.copy(),
                gains=np.asarray(gains, float).copy(),
                power=0.0 if silent else spectrum.power,
                designed_gamma=float(plan.gamma[index]),
                designed_excitation=float(plan.excitation_cost[index]),
                modelling_error=modelling_error(plant, ideal, controller),
                excitation_cost=0.0
                if silent
                else _excitation_cost(plant, controller, plan, index, settings),
            )
        )
        if updates == "every" or i == 0:
            estimate = identify(
                structure,
                data,
                prior=estimate,
                noise_variance=variance,
                theta_init=estimate.theta,
            )
            gains = rule.gains(structure, estimate.theta, start=gains)
    return IterativeRun(tuple(records), tuple(plans), estimate, updates, bool(redesign))
