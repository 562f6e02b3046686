"""The scenario set of a multi-stage (scenario-tree) :class:`mpc.ProcessMPC`.

A multi-stage MPC predicts the process once per parameter scenario p_s (a
branch of the tree), minimises the weighted cost Σ_s w_s J_s subject to every
branch's constraints, and lets the branches share the first R inputs
(non-anticipativity: the controller cannot know which scenario is the plant
before it has seen it react). With the scenarios taken from the ellipsoid U of
the identification (Bombois (2013) (6.8); :func:`mpc.scenarios_from_ellipsoid`)
the constraints hold for every plant of U that the scenarios span.

:class:`ScenarioSet` holds the full parameter vectors p_s (S × n_p) and the
weights; it is built from do-mpc-style value lists per parameter
(:meth:`ScenarioSet.grid`, every combination, the first the nominal one), from
the ellipsoid's scenarios (:meth:`ScenarioSet.from_ellipsoid`) or by hand.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from casadi_oed.checks import as_float_array, check_keys
from casadi_oed.errors import DimensionError, InputError, InputTypeError

from .process_model import ProcessModel
from .scenarios import ParameterScenarios

__all__ = ["ScenarioSet", "as_scenario_set"]

#: |Σ w_s − 1| allowed (weights are probabilities of the scenarios).
WEIGHT_SUM_TOLERANCE = 1e-9


@dataclass(frozen=True)
class ScenarioSet:
    """Parameter scenarios p_s of a multi-stage MPC with their weights w_s.

    Parameters
    ----------
    points : array_like, shape (S, n_p)
        The full model parameter vector of every scenario (the first is the one the
        plan of :class:`mpc.ProcessStep` reports).
    weights : array_like, shape (S,), optional
        w_s ≥ 0 with Σ w_s = 1 (default equal weights 1/S).

    Raises
    ------
    DimensionError
        When ``points`` is not a matrix or ``weights`` has not S entries (both shapes named).
    InputError
        For NaN or infinite values, negative weights or weights not summing to one.
    """

    points: Any
    weights: Any = None

    def __post_init__(self) -> None:
        points = np.array(as_float_array(self.points, "points", ndim=None), dtype=float)
        if points.ndim == 1:
            points = points.reshape(-1, 1)
        if points.ndim != 2 or points.shape[0] < 1:
            raise DimensionError(
                f"points must have shape (S, n_p) with S >= 1, got shape {points.shape}"
            )
        if not np.all(np.isfinite(points)):
            raise InputError("points must be finite, got NaN or inf")
        n_s = points.shape[0]
        if self.weights is None:
            weights = np.full(n_s, 1.0 / n_s)
        else:
            weights = np.array(as_float_array(self.weights, "weights", ndim=None), dtype=float)
            weights = weights.ravel() if weights.ndim <= 1 else weights
            if weights.shape != (n_s,):
                raise DimensionError(
                    f"weights has shape {np.shape(self.weights)} but points has shape "
                    f"{points.shape}: expected ({n_s},), one weight per scenario"
                )
        _check_weights(weights)
        points.setflags(write=False)
        weights.setflags(write=False)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "weights", weights)

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_parameters(self) -> int:
        """n_p, the size of each parameter vector."""
        return int(self.points.shape[1])

    @property
    def mean(self) -> np.ndarray:
        """Σ w_s p_s, the weighted centre of the set."""
        return self.weights @ self.points

    def moved_to(self, center: Any) -> ScenarioSet:
        """The set translated so that its weighted centre is ``center`` (same weights)."""
        center = as_float_array(center, "center")
        if center.shape != (self.n_parameters,):
            raise DimensionError(
                f"center has shape {center.shape} but the scenarios have shape "
                f"{self.points.shape}: expected ({self.n_parameters},)"
            )
        return ScenarioSet(self.points + (center - self.mean), self.weights)

    @classmethod
    def grid(cls, model: ProcessModel, values: Mapping[str, Any]) -> ScenarioSet:
        """Every combination of the listed values per parameter (do-mpc's uncertainty values).

        Parameters
        ----------
        model : ProcessModel
            Gives the parameter names and the nominal values of those not listed.
        values : dict
            ``{name: values}``, e.g. ``{"alpha": [1, 1.05, 0.95], "beta": [1, 1.1, 0.9]}``;
            the first combination takes every first value (put the nominal one first).

        Returns
        -------
        ScenarioSet
            ∏ len(values) scenarios with equal weights, the last-named parameter varying
            fastest (do-mpc's order).
        """
        if not isinstance(model, ProcessModel):
            raise InputTypeError(f"model must be a ProcessModel, got {type(model).__name__}")
        if not isinstance(values, Mapping) or not values:
            raise InputTypeError(f"values must be a non-empty dict of name: values, got {values!r}")
        names = list(model.names["p"])
        check_keys(values, "values", names)
        columns = [names.index(name) for name in values]
        lists = [as_float_array(item, f"values[{name!r}]") for name, item in values.items()]
        for name, item in zip(values, lists, strict=True):
            if item.size == 0:
                raise InputError(f"values[{name!r}] must list at least one value, got none")
        points = np.tile(model.nominal, (int(np.prod([item.size for item in lists])), 1))
        for row, combination in enumerate(itertools.product(*lists)):
            points[row, columns] = combination
        return cls(points)

    @classmethod
    def from_ellipsoid(
        cls, scenarios: ParameterScenarios, model: ProcessModel, indices: Any = None
    ) -> ScenarioSet:
        """The scenarios of the ellipsoid U as full parameter vectors of ``model``.

        ``indices`` name the model parameters that U is about (default all, in order);
        the others keep their nominal values.
        """
        if not isinstance(scenarios, ParameterScenarios):
            raise InputTypeError(
                f"scenarios must be a ParameterScenarios, got {type(scenarios).__name__}"
            )
        if not isinstance(model, ProcessModel):
            raise InputTypeError(f"model must be a ProcessModel, got {type(model).__name__}")
        n_p = model.n_parameters
        if indices is None:
            if scenarios.points.shape[1] != n_p:
                raise DimensionError(
                    f"scenarios have shape {scenarios.points.shape} but the model has "
                    f"{n_p} parameters: give indices of the {scenarios.points.shape[1]} "
                    "parameters the ellipsoid is about"
                )
            indices = np.arange(n_p)
        return cls(scenarios.full_parameters(model.nominal, indices), scenarios.weights)


def _check_weights(weights: np.ndarray) -> None:
    if not np.all(np.isfinite(weights)):
        raise InputError(f"weights must be finite, got {weights}")
    if np.any(weights < 0):
        raise InputError(f"weights must be >= 0, got {weights}")
    if abs(weights.sum() - 1.0) > WEIGHT_SUM_TOLERANCE:
        raise InputError(f"weights must sum to 1, got sum {weights.sum():.12g}")


def as_scenario_set(value: Any, n_parameters: int, name: str = "scenarios") -> ScenarioSet:
    """``value`` (a ScenarioSet, a ParameterScenarios of all parameters or an (S, n_p) array)
    as a ScenarioSet of ``n_parameters``, or a named error naming both shapes."""
    if isinstance(value, ParameterScenarios):
        value = ScenarioSet(value.points, value.weights)
    elif not isinstance(value, ScenarioSet):
        if isinstance(value, str | bytes | bool | Mapping) or value is None:
            raise InputTypeError(
                f"{name} must be a ScenarioSet, a ParameterScenarios or an (S, n_p) array, "
                f"got {type(value).__name__}"
            )
        value = ScenarioSet(value)
    if value.n_parameters != n_parameters:
        raise DimensionError(
            f"{name} has shape {value.points.shape} but the model has {n_parameters} "
            f"parameters: expected (S, {n_parameters})"
        )
    return value
