"""How one interval of the iterative scheme is run: the pluggable loop of Bombois (2013) §9.1.

:func:`~casadi_oed.iterative.run_iterative` owns the interval loop: the plan of (9.12)
in force (:class:`~casadi_oed.iterative.IntervalPlanner`), the validation of C(M_i)
over D_i, the record of the true and designed costs, and the hand-over of θ̂_{i+1}
to the fixed rule. What differs between a linear controller and a receding-horizon
controller in the loop is only how interval i is simulated, how its costs are
measured (9.4)–(9.6) and how θ̂_{i+1} is identified (9.1)–(9.2): an
:class:`IntervalLoop` does that part. :class:`LinearLoop` runs the loop [C(M_i) G0]
with :func:`~casadi_oed.simulate` and re-identifies with
:func:`~casadi_oed.identify`; the MPC loop lives in :mod:`mpc.iterative`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DimensionError, InputTypeError
from ..experiment import Plant, simulate
from ..identification import Estimate, identify
from .problem import IterativeSettings
from .rules import ControllerRule

__all__ = ["Interval", "IntervalLoop", "IntervalOutcome", "LinearLoop", "measured_costs"]


@dataclass(frozen=True)
class Interval:
    """What interval i of a run hands to its :class:`IntervalLoop`.

    Attributes
    ----------
    index : int
        i − 1 (0-based).
    plant : Plant
        The true system.
    estimate : Estimate
        M_i, the model C(M_i) is designed from (the prior of the re-identification).
    controller : control.TransferFunction
        C(M_i) (for an MPC: its linear equivalent).
    ideal : control.TransferFunction
        C(θ0), the rule on the true system (the ideal loop of the measured V̂_i).
    excitation : numpy.ndarray
        r_i, ``settings.n_samples`` samples (zeros when the plan does not excite).
    reidentify : bool
        Whether θ̂_{i+1} is identified from this interval's data.
    settings : IterativeSettings
    rng : numpy.random.Generator
        The run's generator (the interval's noise is drawn from it).
    """

    index: int
    plant: Plant
    estimate: Estimate
    controller: Any
    ideal: Any
    excitation: np.ndarray
    reidentify: bool
    settings: IterativeSettings
    rng: np.random.Generator


@dataclass(frozen=True)
class IntervalOutcome:
    """What an :class:`IntervalLoop` returns for one interval.

    Attributes
    ----------
    measured : tuple of float
        (V̂_i, Ĵ_ri) measured on the simulated interval (:func:`measured_costs`).
    estimate : Estimate or None
        θ̂_{i+1} with P_{i+1} when the interval re-identified, None otherwise.
    """

    measured: tuple[float, float]
    estimate: Estimate | None = None


class IntervalLoop(ABC):
    """The controller loop of the iterative scheme: one interval's simulation and data.

    Subclasses implement :meth:`begin` (their state before interval 1) and :meth:`run`;
    :meth:`metadata` (what the run records beyond its intervals) defaults to nothing.
    """

    @abstractmethod
    def begin(self, plant: Plant, initial: Estimate, rule: ControllerRule) -> None:
        """Before interval 1 of a run (a loop object may be reused: reset its state here).

        Parameters
        ----------
        plant : Plant
            The true system.
        initial : Estimate
            M_1.
        rule : ControllerRule
            The fixed design rule C(·).
        """

    @abstractmethod
    def run(self, interval: Interval) -> IntervalOutcome:
        """Simulate ``interval``, measure its costs, re-identify when it asks to.

        Parameters
        ----------
        interval : Interval

        Returns
        -------
        IntervalOutcome
        """

    def metadata(self) -> dict[str, Any]:
        """Entries added to :attr:`IterativeRun.metadata` after the last interval."""
        return {}


class LinearLoop(IntervalLoop):
    """The loop [C(M_i) G0] of a linear controller (Bombois (2013) §9.1, Fig. 6.1).

    Interval i is :func:`~casadi_oed.simulate` with C(M_i) and r_i; V̂_i and Ĵ_ri come
    from the same noise in the ideal loop [C(θ0) G0] and in [C(M_i) G0] without r;
    θ̂_{i+1} is :func:`~casadi_oed.identify` with θ̂_i as prior and start, (9.1)–(9.2),
    with the σ_e² of M_1.
    """

    def begin(self, plant: Plant, initial: Estimate, rule: ControllerRule) -> None:
        """Keep M_1's structure and σ_e² (the re-identifications use them)."""
        self._structure, self._variance = initial.structure, initial.noise_variance

    def run(self, interval: Interval) -> IntervalOutcome:
        """Simulate, measure (V̂_i, Ĵ_ri) and re-identify (class docstring)."""
        plant, controller = interval.plant, interval.controller
        data = simulate(plant, interval.excitation, controller=controller, rng=interval.rng)
        zeros = np.zeros(data.y.size)
        reference = simulate(plant, zeros, controller=interval.ideal, noise=data.noise)
        unexcited = simulate(plant, zeros, controller=controller, noise=data.noise)
        measured = measured_costs(data, unexcited, reference, interval.settings)
        if not interval.reidentify:
            return IntervalOutcome(measured)
        estimate = identify(
            self._structure,
            data,
            prior=interval.estimate,
            noise_variance=self._variance,
            theta_init=interval.estimate.theta,
        )
        return IntervalOutcome(measured, estimate)


def measured_costs(
    excited: Any, unexcited: Any, ideal: Any, settings: IterativeSettings
) -> tuple[float, float]:
    """(V̂_i, Ĵ_ri) of one interval from three runs with the same noise, (9.4)–(9.6).

    With the noise e of the interval, the ideal loop [C(G0) G0] gives y_0, the actual
    loop without r gives y_e,i, and V̂_i = mean (y_e,i − y_0)², Ĵ_ri = β_y mean y_r,i² +
    β_u mean u_r,i² + β_r mean r_i² (y_r,i = y_i − y_e,i); their expectations are V_i
    and J_ri.

    Parameters
    ----------
    excited, unexcited, ideal : objects with ``y``, ``u`` (and ``r`` for ``excited``)
        The interval's run, the same loop without r, and the loop of the ideal
        controller C(θ0) without r (Datasets or :class:`mpc.ClosedLoopLog`).
    settings : IterativeSettings
        Its ``cost`` weighs the excitation's parts.

    Returns
    -------
    (float, float)
        mean (y_unexcited − y_ideal)², and β_y mean Δy² + β_u mean Δu² + β_r mean r².
    """
    if not isinstance(settings, IterativeSettings):
        raise InputTypeError(f"settings must be IterativeSettings, got {type(settings).__name__}")
    runs = {"excited": excited, "unexcited": unexcited, "ideal": ideal}
    for name, run in runs.items():
        parts = ("u", "y", "r") if name == "excited" else ("u", "y")
        if not all(getattr(run, part, None) is not None for part in parts):
            raise InputTypeError(
                f"{name} must be a run with u and y (and r for excited): a Dataset or an "
                f"mpc.ClosedLoopLog, got {type(run).__name__}"
            )
        length = np.size(run.y)
        if np.size(run.u) != length or length != np.size(excited.y):
            raise DimensionError(
                f"{name} has {np.size(run.u)} inputs and {length} outputs, excited has "
                f"{np.size(excited.y)} samples: the three runs of one interval must match"
            )
    weights = settings.cost
    excitation = (
        weights.beta_y * np.mean((excited.y - unexcited.y) ** 2)
        + weights.beta_u * np.mean((excited.u - unexcited.u) ** 2)
        + weights.beta_r * np.mean(excited.r**2)
    )
    return float(np.mean((unexcited.y - ideal.y) ** 2)), float(excitation)
