"""The model base class that estimates, ellipsoids and designs carry.

Every parametrised model of the toolbox — the polynomial structures of Bombois (2013) §6.1
(:mod:`casadi_oed.structures`), the CasADi predictor and ODE models of
:mod:`casadi_oed.nonlinear` — derives from :class:`ParametricModel`, so that one
:class:`~casadi_oed.Estimate` and one :class:`~casadi_oed.Ellipsoid` serve them all
(Bombois (2013), (6.7)–(6.8) for the linear models, (9.2) for the nonlinear ones). A model
says how many parameters it has, what they are called and which θ it accepts;
that is all the result types need.

Saving: a model that can describe itself as JSON implements ``to_dict`` (a dict
with a ``"model"`` or ``"structure"`` key) and registers its loader with
:func:`register_model_kind`; :func:`model_from_dict` inverts it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np

from .checks import as_float_array
from .errors import DimensionError, InputError

__all__ = ["ParametricModel", "check_dimensions", "model_from_dict", "register_model_kind"]


def check_dimensions(first: Any, first_name: str, second: Any, second_name: str) -> None:
    """Refuse two objects whose (n_inputs, n_outputs) differ, naming both shapes.

    ``first`` and ``second`` are anything stating ``n_inputs`` and ``n_outputs``
    (a model, a :class:`~casadi_oed.Dataset`, a :class:`~casadi_oed.Plant`, an
    :class:`~casadi_oed.Experiment`, an :class:`~casadi_oed.Estimate`).

    Raises
    ------
    DimensionError
        If the inputs or the outputs do not agree.
    """
    shapes = [(item.n_inputs, item.n_outputs) for item in (first, second)]
    if shapes[0] != shapes[1]:
        raise DimensionError(
            f"{first_name} has {shapes[0][0]} input(s) and {shapes[0][1]} output(s) but "
            f"{second_name} has {shapes[1][0]} input(s) and {shapes[1][1]} output(s); "
            "they must agree"
        )


class ParametricModel(ABC):
    """A model with a parameter vector θ of fixed length.

    Subclasses define :attr:`n_params`; :attr:`parameter_names`,
    :meth:`check_theta`, the dimensions and :attr:`nominal_theta` have generic
    implementations they may refine.

    Dimensions: :attr:`n_inputs` and :attr:`n_outputs` are 1 unless a subclass
    says otherwise — the polynomial structures and the discrete-time predictors
    are single-input single-output; a :class:`~casadi_oed.nonlinear.ODEModel`
    has as many as it names.
    """

    @property
    @abstractmethod
    def n_params(self) -> int:
        """Number k of parameters θ."""

    @property
    def parameter_names(self) -> list[str]:
        """Names of the parameters in θ order (``theta1, theta2, ...`` by default)."""
        return [f"theta{i + 1}" for i in range(self.n_params)]

    @property
    def n_inputs(self) -> int:
        """Number of inputs u (1: the polynomial structures and the CasADi predictors
        take one input u(t))."""
        return 1

    @property
    def n_outputs(self) -> int:
        """Number of outputs y (1: y = G u + H e, one predicted ŷ(t | t−1))."""
        return 1

    @property
    def nominal_theta(self) -> np.ndarray | None:
        """The θ the model carries itself, or None when θ must be given (a structure)."""
        return None

    def check_theta(self, theta: Any, name: str = "theta") -> np.ndarray:
        """Return θ as a finite float vector of length :attr:`n_params` or raise."""
        theta = as_float_array(np.atleast_1d(theta), name)
        if theta.size != self.n_params:
            raise DimensionError(
                f"{name} must have {self.n_params} entries for {self!r} "
                f"({', '.join(self.parameter_names)}), got {theta.size}"
            )
        return theta


_LOADERS: dict[str, Callable[[dict[str, Any]], ParametricModel]] = {}


def register_model_kind(kind: str, loader: Callable[[dict[str, Any]], ParametricModel]) -> None:
    """Let :func:`model_from_dict` rebuild models whose ``to_dict()["model"] == kind``."""
    if not isinstance(kind, str) or not kind:
        raise InputError(f"kind must be a non-empty string, got {kind!r}")
    _LOADERS[kind] = loader


def model_from_dict(description: dict[str, Any]) -> ParametricModel:
    """Rebuild a model from its ``to_dict()`` description.

    The kind is ``description["model"]``, or ``description["structure"]`` for the
    polynomial structures (``"ARX"``, ``"OE"``, ...), which register themselves.
    """
    kind = description.get("model", description.get("structure"))
    if kind not in _LOADERS:
        raise InputError(
            f"model description of kind {kind!r} cannot be loaded; known kinds: "
            f"{sorted(_LOADERS)} and the polynomial structures"
        )
    return _LOADERS[kind](description)
