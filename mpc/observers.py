"""What :func:`mpc.simulate_closed_loop` does besides running the loop, one call per step.

An observer has one method, ``observe(step, log)``, called after step t's y(t),
u(t) and solver record are in the log (``log.y[: t + 1]`` etc. are filled; the
rest of the arrays are not yet). The loop knows nothing else about it:

* :class:`InformationRecorder` stores the information Σ ψψᵀ/σ² collected up to t
  in ``log.information`` (from a tracker of its own, or the MPC's);
* :class:`Reidentifier` re-identifies every K samples and gives the controller
  the new θ̂ (Bombois (2013) §9.2, (9.1)–(9.2)), configured by
  :class:`Reidentification`;
* anything with ``observe(step, log)`` passed as ``observers=``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from casadi_oed.checks import as_count, as_flag, check_fields, known_fields, number, optional
from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.experiment import Dataset
from casadi_oed.identification import Estimate, identify
from casadi_oed.structures import PolynomialStructure

from .information import InformationTracker

if TYPE_CHECKING:
    from .log import ClosedLoopLog

__all__ = ["InformationRecorder", "Observer", "Reidentification", "Reidentifier"]


@runtime_checkable
class Observer(Protocol):
    """Called once per step of a closed-loop simulation."""

    def observe(self, step: int, log: ClosedLoopLog) -> None:
        """Look at (and possibly act on) step ``step``, recorded in ``log``."""


class InformationRecorder:
    """Store the information collected up to each step in ``log.information``.

    Parameters
    ----------
    tracker : InformationTracker
    advance : bool
        Feed the tracker each step's (y, u) (a tracker of the simulation's own);
        ``False`` for the tracker of an MPC's information constraint, which the
        MPC feeds itself (then the information includes ψ(t) of the current step).
    """

    def __init__(self, tracker: InformationTracker, *, advance: bool) -> None:
        if not isinstance(tracker, InformationTracker):
            raise InputTypeError(
                f"information must be an mpc.InformationTracker, got {type(tracker).__name__}"
            )
        self.tracker, self.advance = tracker, as_flag(advance, "advance")

    def observe(self, step: int, log: ClosedLoopLog) -> None:
        """Record I(t) of step ``step``."""
        if log.information is None:
            k = self.tracker.model.n_params
            log.information = np.zeros((log.n_steps, k, k))
        if self.advance:
            self.tracker.advance(log.y[step], log.u[step])
            log.information[step] = self.tracker.information
        else:
            log.information[step] = self.tracker.current_information()


@known_fields
@dataclass(frozen=True)
class Reidentification:
    """Re-identify the model every K samples of :func:`simulate_closed_loop` (Bombois (2013) §9.2).

    After samples K, 2K, ... the last K samples (u, y) are identified with the
    previous estimate as prior, (9.1)–(9.2) (the first with ``prior``, if given),
    and the controller is told the new θ̂ with ``update_parameters`` (an
    :class:`mpc.MPC`, also inside :class:`mpc.Stealth`). The estimates are
    returned in ``log.metadata["reidentifications"]`` (sample, θ̂, P_θ).

    Parameters
    ----------
    structure : casadi_oed.PolynomialStructure
        The model structure of the controller's model.
    every : int
        K ≥ 1 (each re-identification uses the last K samples: K must be enough
        for the structure, or the error it raises stops the run with the log).
    prior : casadi_oed.Estimate, optional
        Prior of the first re-identification (e.g. the model the MPC starts with).
    noise_variance : float, optional
        σ_e² weighing data against the prior (default: re-estimated).
    """

    structure: PolynomialStructure
    every: int
    prior: Estimate | None = None
    noise_variance: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.structure, PolynomialStructure):
            raise InputTypeError(
                f"structure must be a PolynomialStructure, got {type(self.structure).__name__}"
            )
        check_fields(
            self,
            {"every": _samples, "noise_variance": optional(number(lower=0.0, lower_open=True))},
        )
        if self.prior is not None and not isinstance(self.prior, Estimate):
            raise InputTypeError(f"prior must be an Estimate, got {type(self.prior).__name__}")


def _samples(value: Any, name: str) -> int:
    """K: an integer >= 1, the message saying what it counts."""
    try:
        return as_count(value, name, 1)
    except (InputError, InputTypeError) as error:
        raise type(error)(f"{name} must be a positive integer (K samples), got {value!r}") from None


class Reidentifier:
    """The observer of a :class:`Reidentification` acting on ``controller``.

    Raises
    ------
    InputTypeError, InputError
        ``plan`` is not a Reidentification, or the controller cannot take a new θ.
    """

    def __init__(self, plan: Reidentification, controller: Any) -> None:
        if not isinstance(plan, Reidentification):
            raise InputTypeError(
                f"reidentify must be an mpc.Reidentification, got {type(plan).__name__}"
            )
        if not callable(getattr(controller, "update_parameters", None)):
            raise InputError(
                f"reidentify needs a controller with update_parameters (an mpc.MPC), "
                f"got {type(controller).__name__}"
            )
        self.plan, self.controller = plan, controller
        self.current = plan.prior

    def observe(self, step: int, log: ClosedLoopLog) -> None:
        """After every K-th sample: identify the last K, update the controller, record."""
        plan = self.plan
        if (step + 1) % plan.every != 0:
            return
        window = slice(step + 1 - plan.every, step + 1)
        self.current = identify(
            plan.structure,
            Dataset(log.u[window].copy(), log.y[window].copy()),
            prior=self.current,
            noise_variance=plan.noise_variance,
            theta_init=None if self.current is None else self.current.theta,
        )
        self.controller.update_parameters(self.current.theta)
        log.metadata.setdefault("reidentifications", []).append(
            {
                "sample": step + 1,
                "theta": self.current.theta.tolist(),
                "covariance": self.current.covariance.tolist(),
            }
        )
