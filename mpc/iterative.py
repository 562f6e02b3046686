"""The iterative model/controller improvement of Bombois (2013) chapter 9 with an MPC in the loop.

The fixed design rule C(·) of Bombois (2013) §9.2 is here "the MPC of :class:`mpc.MPC`
built on the model θ" (:class:`MPCRule`). The scheme is
:func:`casadi_oed.iterative.run_iterative` (the plan of (9.12) with V''(θ̂_i) of the MPC
rule, re-solved after every interval with ``redesign=True``, the validation over
D_i, the records) with the interval loop :class:`MPCLoop`: interval i runs
:func:`mpc.simulate_closed_loop` with the MPC on M_i, the excitation r_i of the
current plan added to the MPC's output (the MPC is told the applied input), and the
re-identification hook (:class:`mpc.Reidentification`, every N samples, prior θ̂_i,
(9.1)–(9.2)) that identifies θ̂_{i+1} and hands it to the MPC with
``MPC.update_parameters``; ``updates="once"`` is "identify once, then control" (the
hook in interval 1 only). :func:`run_iterative_mpc` is that call.

Linear equivalent. With a linear prediction model and bounds that never bind (the
default :class:`mpc.MPCSettings` has none), the MPC's feedback from y to u is a
linear time-invariant filter; :meth:`MPCRule.gains` returns its impulse response
(``length`` samples, y = δ, reference 0, IPOPT at tolerance 10⁻¹²) as the FIR
controller C(θ) = −Σ h_j z⁻ʲ in the convention u = r − C y. (9.12), V'' (9.8) and
the true costs V_i, J_ri (9.6) use that FIR; the *measured* costs come from MPC
simulations with the interval's noise (the ideal loop: MPC on θ0; the actual loop
without r), as in :class:`casadi_oed.iterative.LinearLoop`, so the two agree only when the
linear equivalent is right (the tests check it).

The true system is a :class:`casadi_oed.Plant`; nothing here depends on a case.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from casadi_oed.checks import check_fields, count, known_fields
from casadi_oed.errors import InputTypeError
from casadi_oed.experiment import Plant
from casadi_oed.identification import Estimate
from casadi_oed.iterative import (
    ControllerRule,
    Interval,
    IntervalLoop,
    IntervalOutcome,
    IterativeRun,
    IterativeSettings,
    ModellingErrorCost,
    measured_costs,
    run_inputs,
    run_iterative,
)
from casadi_oed.measures import Measure
from casadi_oed.nonlinear import PolynomialModel
from casadi_oed.structures import PolynomialStructure

from .controller import MPC
from .settings import MPCSettings
from .simulation import Reidentification, simulate_closed_loop

__all__ = ["MPCLoop", "MPCRule", "run_iterative_mpc"]


@known_fields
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
        check_fields(self, {"length": count(2)})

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


class MPCLoop(IntervalLoop):
    """The interval loop of :func:`casadi_oed.iterative.run_iterative` with an MPC.

    Interval i is :func:`mpc.simulate_closed_loop` with the MPC of the rule (one
    :class:`mpc.MPC` for the whole run, reset before every interval), r_i added to
    its output and, when the interval re-identifies, the
    :class:`mpc.Reidentification` hook (every N samples, prior θ̂_i), whose estimate
    is θ̂_{i+1} and which hands it to the MPC. V̂_i, Ĵ_ri come from MPC runs with the
    interval's noise: the MPC on θ0, and the MPC on θ̂_i without r (the interval
    itself when r = 0: the hook changes the MPC after the last sample only).

    ``metadata()`` is ``{"controller": "mpc.MPC", "reidentifications": [...]}``, the
    hook's estimates with the interval they came from.
    """

    def begin(self, plant: Plant, initial: Estimate, rule: ControllerRule) -> None:
        """The run's MPC on M_1 (``rule`` must be an :class:`MPCRule`)."""
        if not isinstance(rule, MPCRule):
            raise InputTypeError(f"rule must be an MPCRule, got {type(rule).__name__}")
        self._rule, self._structure = rule, initial.structure
        self._variance = initial.noise_variance
        self._controller = rule.mpc(initial.structure, initial.theta)
        self._found: list[dict[str, Any]] = []

    def run(self, interval: Interval) -> IntervalOutcome:
        """Run the MPC loop, measure (V̂_i, Ĵ_ri), take θ̂_{i+1} from the hook."""
        n, estimate = interval.settings.n_samples, interval.estimate
        hook = None
        if interval.reidentify:
            hook = Reidentification(
                self._structure, every=n, prior=estimate, noise_variance=self._variance
            )
        self._controller.reset()
        log = simulate_closed_loop(
            interval.plant,
            self._controller,
            n,
            excitation=interval.excitation,
            rng=interval.rng,
            reidentify=hook,
        )
        measured = self._measured(interval, log)
        if hook is None:
            return IntervalOutcome(measured)
        entry = log.metadata["reidentifications"][-1]
        self._found.append({"interval": interval.index + 1, **entry})
        covariance = np.asarray(entry["covariance"])
        found = Estimate(
            self._structure,
            np.asarray(entry["theta"]),
            covariance,
            self._variance,
            n_samples=n,
            information=np.linalg.inv(covariance),
        )
        return IntervalOutcome(measured, found)

    def _measured(self, interval: Interval, log: Any) -> tuple[float, float]:
        """(V̂_i, Ĵ_ri) from MPC runs with the interval's noise (class docstring)."""
        plant, structure, n = interval.plant, self._structure, log.n_steps
        rule = self._rule
        ideal = simulate_closed_loop(plant, rule.mpc(structure, plant.theta), n, noise=log.noise)
        # With nothing applied the loop without r is the interval itself (the hook changes
        # the MPC after the last sample only): one MPC run saved, the numbers identical.
        unexcited = (
            log
            if not np.any(log.r)
            else simulate_closed_loop(
                plant, rule.mpc(structure, interval.estimate.theta), n, noise=log.noise
            )
        )
        return measured_costs(log, unexcited, ideal, interval.settings)

    def metadata(self) -> dict[str, Any]:
        """The controller and the hook's estimates (class docstring)."""
        return {"controller": "mpc.MPC", "reidentifications": list(self._found)}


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

    :func:`casadi_oed.iterative.run_iterative` with :class:`MPCLoop`.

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
        V''(θ̂_1) of ``initial`` with ``rule`` (built with ``n_grid`` if not given).
    n_grid : int
        Grid of the H₂ norms of the :class:`casadi_oed.iterative.ModellingErrorCost`
        built here (the redesigns use the grid of ``initial_cost``).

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
    _, cost = run_inputs(
        plant, initial, rule, updates=updates, rng=rng, initial_cost=initial_cost, n_grid=n_grid
    )
    return run_iterative(
        plant,
        initial,
        rule,
        settings,
        loop=MPCLoop(),
        redesign=redesign,
        updates=updates,
        rng=rng,
        measure=measure,
        omega=omega,
        initial_cost=cost,
    )
