"""Argument checks of the nonlinear models and of the case studies built on them.

The generic checks live in :mod:`casadi_oed.checks`; these are the ones the
continuous-time models add: dicts of named physical values (a misspelt name
is an error with a did-you-mean, never silently the nominal value), lists of
names (a bare string is refused: ``fixed="kb"`` would otherwise read as the
letters ``k`` and ``b``), objects of one type and positive vectors that must
not be booleans or text.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..checks import as_float_array, as_number, check_keys
from ..errors import InputError, InputTypeError

__all__ = [
    "as_instance",
    "as_names",
    "as_optional",
    "as_output_folder",
    "as_positive_vector",
    "as_values",
]


def as_values(
    mapping: Any,
    name: str,
    allowed: Iterable[str],
    rule: Callable[[Any, str], float] | None = None,
) -> dict[str, float]:
    """A dict of named numbers: keys in ``allowed`` (did-you-mean otherwise), values by ``rule``.

    ``rule(value, label)`` defaults to :func:`~casadi_oed.checks.as_number` (a
    finite real number; text and booleans refused); ``label`` is
    ``name['key']`` so that the message points at the entry.
    """
    values = check_keys(mapping, name, allowed)
    rule = rule or as_number
    return {key: rule(value, f"{name}[{key!r}]") for key, value in values.items()}


def as_names(value: Any, name: str) -> tuple[str, ...]:
    """A tuple of names from a list of strings; a bare string is refused (not split in letters)."""
    if isinstance(value, str | bytes) or not isinstance(value, Iterable):
        raise InputTypeError(
            f"{name} must be a list of names, got {type(value).__name__} {value!r}"
            + (f" (write [{value!r}] for one name)" if isinstance(value, str) else "")
        )
    names = tuple(value)
    for item in names:
        if not isinstance(item, str):
            raise InputTypeError(f"{name} must hold names (text), got {type(item).__name__}")
    return names


def as_instance(value: Any, name: str, kind: type | tuple[type, ...]) -> Any:
    """``value`` if it is an instance of ``kind``, else an error naming ``name``."""
    if not isinstance(value, kind):
        kinds = kind if isinstance(kind, tuple) else (kind,)
        wanted = " or ".join(k.__name__ for k in kinds)
        raise InputTypeError(f"{name} must be a {wanted}, got {type(value).__name__}")
    return value


def as_optional(value: Any, name: str, kind: type, default: Callable[[], Any]) -> Any:
    """``default()`` for ``None``, else ``value`` checked to be a ``kind``."""
    return default() if value is None else as_instance(value, name, kind)


def as_positive_vector(value: Any, name: str, *, allow_zero: bool = False) -> np.ndarray:
    """A 1-d vector (a scalar becomes one entry) of finite numbers > 0 (or >= 0).

    Booleans are refused like text: ``True`` where a variance belongs is a
    mistake, not 1.
    """
    if isinstance(value, bool | np.bool_) or (
        isinstance(value, list | tuple | np.ndarray)
        and any(isinstance(v, bool | np.bool_) for v in np.ravel(np.asarray(value, dtype=object)))
    ):
        raise InputTypeError(f"{name} must be numeric, got a boolean {value!r}")
    vector = np.atleast_1d(as_float_array(value, name, ndim=None))
    if vector.ndim != 1:
        raise InputError(f"{name} must be a number or a vector, got shape {vector.shape}")
    if np.any(vector < 0) or (not allow_zero and np.any(vector == 0)):
        raise InputError(
            f"{name} must be {'>= 0' if allow_zero else 'positive (> 0)'}, got {vector.tolist()}"
        )
    return vector


def as_output_folder(path: Any, name: str = "output") -> Path:
    """A folder that exists or can be made: not a file, not under a file.

    Checked before a study runs, so that minutes of computation are not lost
    to a path that cannot hold their results.
    """
    if not isinstance(path, str | Path):
        raise InputTypeError(f"{name} must be a path, got {type(path).__name__}")
    path = Path(path)
    for folder in (path, *path.parents):
        if folder.exists():
            if not folder.is_dir():
                where = "is" if folder == path else f"lies under {str(folder)!r}, which is"
                raise InputError(f"{name} {str(path)!r} {where} a file, not a folder")
            break
    return path
