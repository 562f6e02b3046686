"""The iterative model/controller improvement of seed chapter 9 with an MPC in the loop.

The fixed design rule C(·) of seed 9.2 is here "the MPC of :class:`mpc.MPC` built on
the model θ" (:class:`MPCRule`). Interval i runs :func:`mpc.simulate_closed_loop`
with the MPC on M_i, the excitation r_i of the current (9.12) plan added to the
MPC's output (the MPC is told the applied input), and the re-identification hook
(:class:`mpc.Reidentification`, every N samples, prior θ̂_i, (9.1)–(9.2)) that
identifies θ̂_{i+1} and hands it to the MPC with ``MPC.update_parameters``. The
plan comes from :func:`casadi_oed.iterative.iterative_design` with V''(θ̂_i) of the
MPC rule, re-solved after every interval with ``redesign=True`` (receding horizon),
through :class:`casadi_oed.iterative.IntervalPlanner` as in the linear scheme;
``updates="once"`` is "identify once, then control" (the hook in interval 1 only).

Linear equivalent. With a linear prediction model and bounds that never bind (the
default :class:`mpc.MPCSettings` has none), the MPC's feedback from y to u is a
linear time-invariant filter; :meth:`MPCRule.gains` returns its impulse response
(``length`` samples, y = δ, reference 0, IPOPT at tolerance 10⁻¹²) as the FIR
controller C(θ) = −Σ h_j z⁻ʲ in the convention u = r − C y. (9.12), V'' (9.8) and
the true costs V_i, J_ri (9.6) use that FIR; the *measured* costs come from MPC
simulations with the interval's noise (the ideal loop: MPC on θ0; the actual loop
without r), as in :mod:`casadi_oed.iterative.scheme`, so the two agree only when the
linear equivalent is right (the tests check it).

The true system is a :class:`casadi_oed.Plant`; nothing here depends on a case.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.experiment import Plant
from casadi_oed.identification import Estimate
from casadi_oed.iterative import (
    ControllerRule,
    IntervalPlanner,
    IterativeRun,
    IterativeSettings,
    ModellingErrorCost,
    interval_record,
    measured_costs,
    run_inputs,
    validate_interval,
)
from casadi_oed.measures import Measure
from casadi_oed.nonlinear import PolynomialModel
from casadi_oed.polynomials import transfer_function
from casadi_oed.structures import PolynomialStructure

from .controller import MPC
from .settings import MPCSettings
from .simulation import Reidentification, simulate_closed_loop

__all__ = ["MPCRule", "run_iterative_mpc"]


@dataclass(frozen=True)
class MPCRule(ControllerRule):
    """C(θ) = the linear equivalent of :class:`mpc.MPC` on the model θ (module docstring).

    Parameters
    ----------
    settings : MPCSettings
        The MPC (its bounds must not bind in the runs; the solver tolerance is
        tightened to 10⁻¹² for the impulse responses).
    length : int
        Samples of the impulse response (the FIR order + 1).
    """

    settings: MPCSettings
    length: int = 40
    denominator: ClassVar[tuple[float, ...]] = (1.0,)

    def __post_init__(self) -> None:
        if not isinstance(self.settings, MPCSettings):
            raise InputTypeError(
                f"settings must be MPCSettings, got {type(self.settings).__name__}"
            )
        length = self.length
        if isinstance(length, bool) or not isinstance(length, int | np.integer) or length < 2:
            raise InputError(f"length must be an integer >= 2, got {length!r}")

    def mpc(self, structure: PolynomialStructure, theta: Any) -> MPC:
        """The MPC on the model θ (the loop's controller, the rule's settings)."""
        return MPC(PolynomialModel(structure, theta), self.settings)

    def gains(self, structure: PolynomialStructure, theta: Any, start: Any = None) -> np.ndarray:
        """−h_0, ..., −h_{L−1}: the MPC's input for y = δ (reference 0), ``start`` unused."""
        solver = replace(self.settings.solver, tolerance=1e-12, acceptable_tolerance=1e-10)
        controller = MPC(PolynomialModel(structure, theta), replace(self.settings, solver=solver))
        impulse = np.zeros(self.length)
        impulse[0] = 1.0
        return -np.array([controller.step(float(y), 0.0) for y in impulse])


def _measured(
    plant: Plant,
    rule: MPCRule,
    estimate: Estimate,
    log: Any,
    settings: IterativeSettings,
) -> tuple[float, float]:
    """(V̂_i, Ĵ_ri) from MPC runs with the interval's noise (module docstring)."""
    n, structure = log.n_steps, estimate.structure
    ideal = simulate_closed_loop(plant, rule.mpc(structure, plant.theta), n, noise=log.noise)
    # With nothing applied the loop without r is the interval itself (the hook changes
    # the MPC after the last sample only): one MPC run saved, the numbers identical.
    unexcited = (
        log
        if not np.any(log.r)
        else simulate_closed_loop(plant, rule.mpc(structure, estimate.theta), n, noise=log.noise)
    )
    return measured_costs(log, unexcited, ideal, settings)


def run_iterative_mpc(
    plant: Plant,
    initial: Estimate,
    rule: MPCRule,
    settings: IterativeSettings,
    *,
    redesign: bool = True,
    updates: str = "every",
    rng: np.random.Generator | int | None = None,
    measure: Measure | None = None,
    omega: Any = None,
    initial_cost: ModellingErrorCost | None = None,
    n_grid: int = 512,
) -> IterativeRun:
    """The n-interval scheme (9.12) with :class:`mpc.MPC` running the loop (module docstring).

    Parameters
    ----------
    plant : casadi_oed.Plant
        The true system.
    initial : casadi_oed.Estimate
        M_1 with P_1.
    rule : MPCRule
    settings : casadi_oed.iterative.IterativeSettings
    redesign : bool
        Receding-horizon redesign of the remaining spectra after every interval.
    updates : {"every", "once"}
        The scheme, or "identify once, then control".
    rng : numpy.random.Generator or int
        Source of the excitations and of the noise.
    measure : casadi_oed.Measure, optional
        Validate C(M_i) over D_i before every interval (J < 1,
        :func:`casadi_oed.iterative.validate_interval`).
    omega : array_like, optional
        Validation frequencies (default 200, logarithmic on [10⁻³, π]).
    initial_cost : casadi_oed.iterative.ModellingErrorCost, optional
        V''(θ̂_1) of ``initial`` with ``rule`` (built if not given).
    n_grid : int
        Grid of the H₂ norms of :class:`casadi_oed.iterative.ModellingErrorCost`.

    Returns
    -------
    casadi_oed.iterative.IterativeRun
        As :func:`casadi_oed.iterative.run_iterative`; ``metadata["reidentifications"]``
        holds the hook's estimates (sample counted within each interval).

    Raises
    ------
    InfeasibleDesignError
        If T_max is infeasible at the first design or at a redesign (``t_max=`` named).
    """
    if not isinstance(rule, MPCRule):
        raise InputTypeError(f"rule must be an MPCRule, got {type(rule).__name__}")
    if not isinstance(settings, IterativeSettings):
        raise InputTypeError(f"settings must be IterativeSettings, got {type(settings).__name__}")
    generator, cost = run_inputs(plant, initial, rule, updates, rng, initial_cost, n_grid)
    grid = np.logspace(-3, np.log10(np.pi), 200) if omega is None else np.asarray(omega, float)
    structure, variance = initial.structure, initial.noise_variance
    ideal = transfer_function(rule.gains(structure, plant.theta), rule.denominator)
    estimate = initial
    planner = IntervalPlanner(
        structure,
        rule,
        settings,
        variance,
        cost,
        redesign=redesign,
        updates=updates,
        n_grid=n_grid,
    )
    controller = rule.mpc(structure, estimate.theta)
    records, found = [], []
    for i in range(settings.n_intervals):
        index, spectrum, r = planner.excitation(i, estimate, generator)
        linear = planner.controller
        silent = r is None
        n = settings.n_samples
        hook = None
        if updates == "every" or i == 0:
            hook = Reidentification(structure, every=n, prior=estimate, noise_variance=variance)
        validation = (
            None
            if measure is None
            else validate_interval(estimate, linear, measure, grid, settings.alpha)
        )
        controller.reset()
        log = simulate_closed_loop(
            plant,
            controller,
            n,
            excitation=np.zeros(n) if silent else r,
            rng=generator,
            reidentify=hook,
        )
        measured = _measured(plant, rule, estimate, log, settings)
        records.append(
            interval_record(
                i,
                index,
                planner,
                None if silent else spectrum,
                estimate,
                plant,
                ideal,
                linear,
                measured,
                validation,
            )
        )
        if hook is not None:
            entry = log.metadata["reidentifications"][-1]
            found.append({"interval": i + 1, **entry})
            covariance = np.asarray(entry["covariance"])
            estimate = Estimate(
                structure,
                np.asarray(entry["theta"]),
                covariance,
                variance,
                n_samples=n,
                information=np.linalg.inv(covariance),
            )
            planner.reidentified(estimate)
    return IterativeRun(
        tuple(records),
        tuple(planner.plans),
        estimate,
        updates,
        bool(redesign),
        metadata={"controller": "mpc.MPC", "reidentifications": found},
    )
