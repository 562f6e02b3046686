"""JSON description of :class:`~casadi_oed.nonlinear.ODEModel` and its argument helpers.

The model's three CasADi Functions (f, h, x0 in the physical parameters) are
stored as ``casadi.Function.serialize()`` strings, the rest as plain JSON, so
that an :class:`~casadi_oed.Estimate` of an ODE model saves and loads losslessly
without pickle (docs/conventions.rst, "Errors and files").
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from ..errors import InputError, InputTypeError

__all__ = ["FORMAT_VERSION", "column", "describe", "distinct_names", "rebuild_arguments"]


def column(value: Any) -> ca.SX:
    """A CasADi column from an expression, a list of expressions or numbers."""
    if isinstance(value, (list, tuple)):
        return ca.vertcat(*[ca.SX(item) if not isinstance(item, ca.SX) else item for item in value])
    if isinstance(value, (ca.SX, ca.DM)):
        return ca.vec(ca.SX(value))
    return ca.vec(ca.SX(ca.DM(np.asarray(value, dtype=float))))


def distinct_names(values: Sequence[str], what: str) -> tuple[str, ...]:
    """The names as a tuple, or an error if they are not distinct non-empty strings."""
    if isinstance(values, str) or not all(isinstance(v, str) and v for v in values):
        raise InputTypeError(f"{what} must be a sequence of non-empty strings, got {values!r}")
    names = tuple(values)
    if len(set(names)) != len(names):
        raise InputError(f"{what} must be distinct, got {list(names)}")
    return names


def describe(model: Any) -> dict[str, Any]:
    """The ``to_dict`` description of an ODE model."""
    lower, upper = model.input_bounds
    settings = model.settings
    return {
        "model": "ode",
        "version": FORMAT_VERSION,
        "name": model.name,
        "functions": {k: f.serialize() for k, f in model.base_functions.items()},
        "states": list(model.state_names),
        "inputs": list(model.input_names),
        "parameters": list(model.all_parameter_names),
        "outputs": list(model.output_names),
        "nominal": model.nominal.tolist(),
        "log_parameters": list(model.log_parameters),
        "fixed": list(model.fixed),
        "state_scale": model.state_scale.tolist(),
        "input_bounds": [
            [None if not np.isfinite(v) else float(v) for v in lower],
            [None if not np.isfinite(v) else float(v) for v in upper],
        ],
        "settings": {
            "method": settings.method,
            "abstol": settings.abstol,
            "reltol": settings.reltol,
            "max_steps": settings.max_steps,
        },
    }


#: Version of the :func:`describe` format this module writes and reads.
FORMAT_VERSION = 1
_FIELDS = (
    "name",
    "functions",
    "states",
    "inputs",
    "parameters",
    "outputs",
    "nominal",
    "log_parameters",
    "fixed",
    "state_scale",
    "input_bounds",
    "settings",
)


def _functions(description: dict[str, Any]) -> dict[str, ca.Function]:
    serialized = description["functions"]
    if not isinstance(serialized, dict) or set(serialized) != {"rhs", "output", "initial_state"}:
        raise InputError(
            "description['functions'] must hold 'rhs', 'output' and 'initial_state', got "
            f"{sorted(serialized) if isinstance(serialized, dict) else type(serialized).__name__}"
        )
    functions = {}
    for key, text in serialized.items():
        try:
            functions[key] = ca.Function.deserialize(text)
        except (RuntimeError, TypeError) as error:
            raise InputError(
                f"description['functions'][{key!r}] is not a serialized CasADi Function "
                "(truncated or edited?)"
            ) from error
    return functions


def _check_description(description: Any) -> None:
    if not isinstance(description, dict):
        raise InputTypeError(
            f"description must be a dict (ODEModel.to_dict), got {type(description).__name__}"
        )
    if description.get("model") != "ode":
        raise InputError("description is not an ODE model (model != 'ode')")
    version = description.get("version")
    if version != FORMAT_VERSION:
        raise InputError(
            f"description has format version {version!r}; this version of casadi-oed reads "
            f"version {FORMAT_VERSION} (saved by a newer or an older release?)"
        )
    missing = [key for key in _FIELDS if key not in description]
    if missing:
        raise InputError(f"description lacks the field(s) {', '.join(map(repr, missing))}")
    bounds = description["input_bounds"]
    if not isinstance(bounds, list | tuple) or len(bounds) != 2:
        raise InputError("description['input_bounds'] must be [lower, upper]")
    if not isinstance(description["settings"], dict):
        raise InputError("description['settings'] must be a dict")


def rebuild_arguments(description: dict[str, Any]) -> tuple[list[Any], dict[str, Any]]:
    """Positional and keyword arguments of ``ODEModel`` from a :func:`describe` dict.

    The settings and options come back as dicts (the caller builds them); the
    format version and every field are checked, so that an edited or
    truncated description is an :class:`~casadi_oed.errors.InputError`
    naming the field, never a bare ``KeyError``.
    """
    _check_description(description)
    functions = _functions(description)
    lower, upper = description["input_bounds"]
    keywords = {
        "states": description["states"],
        "inputs": description["inputs"],
        "parameters": description["parameters"],
        "outputs": description["outputs"],
        "nominal": description["nominal"],
        "log_parameters": description["log_parameters"],
        "fixed": description["fixed"],
        "settings": dict(description["settings"]),
        "options": {
            "state_scale": description["state_scale"],
            "input_bounds": (
                [-np.inf if v is None else v for v in lower],
                [np.inf if v is None else v for v in upper],
            ),
            "name": description["name"],
        },
    }
    return [functions["rhs"], functions["output"], functions["initial_state"]], keywords
