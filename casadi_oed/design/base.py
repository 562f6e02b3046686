"""What every design constraint shares: its interface and the outcome of its check.

A constraint (Bombois (2013) §7.4) is built into the cvxpy problem by ``build`` and verified
a posteriori by ``check``; see :mod:`~casadi_oed.design.constraints`.
"""

from __future__ import annotations

import hashlib
import pickle
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

__all__ = ["SEED_RADIUS_FACTOR", "ConstraintCheck", "DesignConstraint", "fingerprint"]

#: ``radius_factor`` of Bombois (2013)'s (7.5): U centred at θ_init with radius √χ_α.
SEED_RADIUS_FACTOR = 1.0


@dataclass(frozen=True)
class ConstraintCheck:
    """Outcome of an a-posteriori check of one constraint.

    Attributes
    ----------
    name : str
    ratio : float
        Value over bound, ≤ 1 means satisfied (e.g. max_ω J_WC(ω)/γ(ω), or 1/s
        with P⁻¹ ⪰ s R). Not a *margin*: the toolbox's margins (stability radius
        factor, information margin) pass above their threshold.
    passed : bool
    failing_omega : numpy.ndarray
        The worst frequency of each interval of the dense check grid where the
        constraint fails (empty when it holds).
    details : dict
    memory : object, optional
        What a refinement of the constraint may reuse (the robust-performance
        check's :class:`~casadi_oed.design.robust_performance.CheckMemory`: its
        worst-case plants on its dense grid, which start the refined check's
        iterations, and the failing points it adds beside the peaks); not
        reported by :meth:`to_dict`.
    """

    name: str
    ratio: float
    passed: bool
    failing_omega: np.ndarray = field(default_factory=lambda: np.zeros(0))
    details: dict[str, Any] = field(default_factory=dict)
    memory: Any = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "name": self.name,
            "ratio": self.ratio,
            "passed": self.passed,
            "failing_omega": self.failing_omega.tolist(),
            **self.details,
        }


class DesignConstraint(ABC):
    """Interface of design constraints (see the module docstring).

    ``context`` is the :class:`~casadi_oed.design.problem.SolverState` of the
    problem: the frozen facts (``context.structure``, ``context.theta``,
    ``context.n_samples``, ...) and what the solver built (``context.transform``
    T, ``context.information`` X̃, ``context.coefficients``, ``context.data``,
    and after a solve ``context.solution``).

    A gridded constraint may support compile-once refinement: ``build``
    allocates ``context.spare_frequencies`` extra frequency slots and sets
    ``self.slots`` (:class:`~casadi_oed.design.compiled.FrequencySlots`), and
    ``load_grid(context, constraint)`` writes the numbers of ``constraint`` (the
    same constraint on a refined grid) into them. :meth:`family` says which
    constraints a built one can take that way.
    """

    name = "constraint"

    @abstractmethod
    def build(self, context: Any) -> list[cp.Constraint]:
        """cvxpy constraints on ``context.information`` / ``context.coefficients``."""

    def update(self, context: Any) -> None:  # noqa: B027 - optional hook, default no-op
        """Refresh Parameter values for a new θ_init (no-op when nothing depends on it)."""

    @abstractmethod
    def check(self, context: Any, information: np.ndarray) -> ConstraintCheck:
        """Independent a-posteriori check of a designed P⁻¹."""

    def add_frequencies(self, omega: np.ndarray) -> DesignConstraint:
        """The same constraint on a grid extended by ``omega`` (gridded constraints only)."""
        return self

    def refined(self, omega: np.ndarray, check: ConstraintCheck) -> DesignConstraint:
        """:meth:`add_frequencies` for a refinement round after ``check`` (this
        constraint's check of the round), which the refined constraint may reuse."""
        del check  # nothing to reuse by default
        return self.add_frequencies(omega)

    def family(self) -> Any:
        """What a compiled problem built with this constraint needs another one to share
        before it re-solves with it: the numbers ``build`` writes as constants rather than
        Parameters. By default every public attribute, exactly."""
        return fingerprint(self)


def fingerprint(value: Any) -> Any:
    """An exact digest of ``value``'s public attributes (or of ``value``), or a
    fresh object equal to nothing when it cannot be pickled (a lambda)."""
    public = value
    if hasattr(value, "__dict__"):
        public = (type(value).__qualname__, {
            key: item for key, item in vars(value).items()
            if not key.startswith("_") and key != "slots"
        })  # fmt: skip
    try:  # pickle as an exact in-memory byte image to hash; nothing is ever written to a file
        return hashlib.sha256(pickle.dumps(public)).hexdigest()
    except (pickle.PicklingError, TypeError, AttributeError):
        return object()
