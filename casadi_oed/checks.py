"""Argument checks shared by every module: finite float arrays with named errors."""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .errors import DimensionError, InputError, InputTypeError

__all__ = [
    "as_count",
    "as_flag",
    "as_float_array",
    "as_frequencies",
    "as_number",
    "as_sequence",
    "check_fields",
    "check_keys",
    "check_positive_definite",
    "check_positive_semidefinite",
    "count",
    "flag",
    "inverse_of_positive_definite",
    "known_fields",
    "number",
    "optional",
]


def as_float_array(value: Any, name: str, ndim: int | None = 1) -> np.ndarray:
    """Convert ``value`` to a finite float array or raise naming ``name``.

    Text is refused even when it spells a number (``"1.5"``): a string where an
    array belongs is almost always a mistake.
    """
    if isinstance(value, str | bytes) or (isinstance(value, list | tuple) and _holds_text(value)):
        raise InputTypeError(f"{name} must be numeric, got text {value!r}")
    if isinstance(value, np.ndarray) and value.dtype.kind in "USO" and _holds_text(value):
        raise InputTypeError(f"{name} must be numeric, got an array of text (dtype {value.dtype})")
    if np.iscomplexobj(value):
        if np.any(np.imag(value) != 0):
            # Casting would keep the real part only (NumPy's ComplexWarning): a silently
            # different number. Callers that mean a modulus take np.abs themselves.
            raise InputTypeError(f"{name} must be real, got complex values")
        value = np.real(value)  # exactly real: nothing is lost
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InputTypeError(f"{name} must be numeric, got {type(value).__name__}") from error
    if ndim is not None and array.ndim != ndim:
        raise DimensionError(f"{name} must be {ndim}-dimensional, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        bad = np.flatnonzero(~np.isfinite(array.ravel()))
        raise InputError(
            f"{name} contains {bad.size} NaN or infinite value(s) (first at flat index "
            f"{bad[0]}); only finite values are allowed"
        )
    return array


def _holds_text(value: list | tuple | np.ndarray) -> bool:
    try:
        items = np.ravel(np.asarray(value, dtype=object))
    except ValueError:  # ragged beyond what numpy can hold: the float conversion says so
        return False
    return any(isinstance(item, str | bytes) for item in items)


def as_frequencies(omega: Any, name: str = "omega") -> np.ndarray:
    """A non-empty vector of finite frequencies (rad/sample) or an error naming ``name``."""
    omega = as_float_array(np.atleast_1d(omega), name)
    if omega.size == 0:
        raise InputError(f"{name} must contain at least one frequency, got an empty array")
    return omega


def _range_text(
    lower: float | None, upper: float | None, lower_open: bool, upper_open: bool
) -> str:
    parts = []
    if lower is not None:
        parts.append(f"{'>' if lower_open else '>='} {lower:g}")
    if upper is not None:
        parts.append(f"{'<' if upper_open else '<='} {upper:g}")
    return " and ".join(parts)


def as_number(
    value: Any,
    name: str,
    *,
    lower: float | None = None,
    upper: float | None = None,
    lower_open: bool = False,
    upper_open: bool = False,
) -> float:
    """A finite real number within the given bounds, or an error naming ``name``.

    Strings, booleans, ``None``, complex numbers and arrays with more than one
    element are an :class:`InputTypeError` (``float("1")`` would silently accept a
    string); NaN, inf and values out of range an :class:`InputError`, whose
    message states the range allowed.
    """
    if type(value) is float and lower is None and upper is None and math.isfinite(value):
        return value  # the per-sample case of the closed loops, checked cheaply
    allowed = _range_text(lower, upper, lower_open, upper_open)
    wanted = f"finite{' and ' + allowed if allowed else ''} (a real number)"
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating | np.ndarray
    ):
        raise InputTypeError(f"{name} must be {wanted}, got {type(value).__name__} {value!r}")
    if isinstance(value, np.ndarray):
        if value.size != 1 or not np.issubdtype(value.dtype, np.number):
            raise InputTypeError(f"{name} must be {wanted}, got an array of shape {value.shape}")
        if np.iscomplexobj(value):
            raise InputTypeError(f"{name} must be {wanted}, got a complex value {value!r}")
        value = value.reshape(())[()]
    number = float(value)
    outside = (
        not np.isfinite(number)
        or (lower is not None and (number < lower or (lower_open and number == lower)))
        or (upper is not None and (number > upper or (upper_open and number == upper)))
    )
    if outside:
        raise InputError(f"{name} must be {wanted}, got {value!r}")
    return number


def as_count(value: Any, name: str, minimum: int = 0) -> int:
    """An integer >= ``minimum`` (Python or numpy integer, not bool or float)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InputTypeError(
            f"{name} must be an integer >= {minimum}, got {type(value).__name__} {value!r}"
        )
    if value < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def as_sequence(value: Any, name: str, item_type: type | tuple[type, ...]) -> list[Any]:
    """A list of ``item_type`` objects; a single object is accepted as a list of one."""
    if isinstance(value, item_type):
        return [value]
    if isinstance(value, str | bytes) or not hasattr(value, "__iter__"):
        raise InputTypeError(
            f"{name} must be a {_type_names(item_type)} or a list of them, "
            f"got {type(value).__name__}"
        )
    items = list(value)
    for index, item in enumerate(items):
        if not isinstance(item, item_type):
            raise InputTypeError(
                f"{name}[{index}] must be a {_type_names(item_type)}, got {type(item).__name__}"
            )
    return items


def _type_names(item_type: type | tuple[type, ...]) -> str:
    types = item_type if isinstance(item_type, tuple) else (item_type,)
    return " or ".join(t.__name__ for t in types)


def check_positive_definite(
    matrix: np.ndarray, name: str, relative_floor: float = 1e-15
) -> np.ndarray:
    """The symmetric part of a finite square ``matrix``, which must be positive definite.

    The test is invariant to the units of the parameters: the diagonal must be
    positive and the matrix scaled to unit diagonal must have its smallest
    eigenvalue above ``relative_floor`` times its largest. The default 1e-15 is
    what inverting needs (below it, "positive" is rounding and the inverse is
    noise); a computed covariance that is merely numerically singular is
    accepted with a small negative floor (e.g. −1e-8: only clearly indefinite
    matrices are refused).
    """
    matrix = as_float_array(matrix, name, ndim=2)
    if matrix.shape[0] != matrix.shape[1]:
        raise DimensionError(f"{name} must be square, got shape {matrix.shape}")
    matrix = 0.5 * (matrix + matrix.T)
    if matrix.size == 0:
        return matrix
    diagonal = np.diag(matrix)
    if np.any(diagonal <= 0):
        index = int(np.argmin(diagonal))
        raise InputError(
            f"{name} must be symmetric positive definite, got diagonal entry "
            f"[{index}, {index}] = {diagonal[index]:.6g} <= 0"
        )
    scale = np.sqrt(diagonal)
    values = np.linalg.eigvalsh(matrix / np.outer(scale, scale))
    if values[0] <= relative_floor * values[-1]:
        raise InputError(
            f"{name} must be symmetric positive definite, got (scaled to unit diagonal) "
            f"eigenvalues from {values[0]:.3g} to {values[-1]:.3g}"
        )
    return matrix


def check_positive_semidefinite(matrix: Any, name: str) -> np.ndarray:
    """The symmetric part of a finite square ``matrix``, which must be positive semidefinite.

    Eigenvalues down to −1e-9 times the largest entry (at least −1e-9) count as
    zero: a Hessian computed by differentiation is semidefinite only to rounding.
    """
    matrix = as_float_array(matrix, name, ndim=2)
    if matrix.shape[0] != matrix.shape[1]:
        raise DimensionError(f"{name} must be square, got shape {matrix.shape}")
    matrix = 0.5 * (matrix + matrix.T)
    if matrix.size and np.linalg.eigvalsh(matrix).min() < -1e-9 * max(1.0, np.abs(matrix).max()):
        raise InputError(f"{name} must be positive semidefinite")
    return matrix


def inverse_of_positive_definite(matrix: Any, name: str) -> np.ndarray:
    """The (symmetrised) inverse of a positive definite ``matrix``, or an error naming it."""
    matrix = check_positive_definite(matrix, name)
    inverse = np.linalg.inv(matrix)
    return 0.5 * (inverse + inverse.T)


def as_flag(value: Any, name: str) -> bool:
    """A boolean (Python or numpy ``bool``), or an error naming ``name``.

    Text is refused even when it reads like a flag: ``"no"`` is truthy in Python,
    so accepting strings would turn a switched-off option on.
    """
    if not isinstance(value, bool | np.bool_):
        raise InputTypeError(f"{name} must be True or False, got {type(value).__name__} {value!r}")
    return bool(value)


def check_keys(mapping: Any, name: str, allowed: Any) -> dict[str, Any]:
    """A dict whose keys are all in ``allowed``, or an error naming the unknown ones.

    A misspelt key would otherwise be ignored and the default silently used; the
    message suggests the closest allowed key.
    """
    if not isinstance(mapping, Mapping):
        raise InputTypeError(f"{name} must be a dict, got {type(mapping).__name__} {mapping!r}")
    allowed = list(allowed)
    for key in mapping:
        if not isinstance(key, str):
            raise InputTypeError(f"{name} keys must be text, got {type(key).__name__} {key!r}")
    unknown = [key for key in mapping if key not in allowed]
    if unknown:
        hints = []
        for key in unknown:
            close = difflib.get_close_matches(key, allowed, n=1)
            hints.append(f"{key!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise InputError(
            f"{name} has unknown key(s) {', '.join(hints)}; "
            f"allowed: {', '.join(map(repr, allowed))}"
        )
    return dict(mapping)


Rule = Callable[[Any, str], Any]


def number(
    *,
    lower: float | None = None,
    upper: float | None = None,
    lower_open: bool = False,
    upper_open: bool = False,
) -> Rule:
    """A field rule for :func:`check_fields`: a finite real number in the given range."""
    return functools.partial(
        as_number, lower=lower, upper=upper, lower_open=lower_open, upper_open=upper_open
    )


def count(minimum: int = 0) -> Rule:
    """A field rule for :func:`check_fields`: an integer >= ``minimum``."""
    return lambda value, name: as_count(value, name, minimum)


def flag() -> Rule:
    """A field rule for :func:`check_fields`: ``True`` or ``False``."""
    return as_flag


def optional(rule: Rule) -> Rule:
    """A field rule that also accepts ``None`` (kept as ``None``)."""
    return lambda value, name: None if value is None else rule(value, name)


def check_fields(instance: Any, rules: Mapping[str, Rule]) -> None:
    """Check (and normalise) fields of a (frozen) dataclass in ``__post_init__``.

    Each rule is called as ``rule(value, field_name)`` and its result stored back,
    so ``np.float64(2)`` becomes ``2.0`` and ``np.int64(3)`` becomes ``3``.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Settings:
    ...     tolerance: float = 1e-8
    ...     max_iterations: int = 100
    ...     def __post_init__(self):
    ...         check_fields(self, {"tolerance": number(lower=0, lower_open=True),
    ...                             "max_iterations": count(1)})
    >>> Settings(max_iterations=0)
    Traceback (most recent call last):
    ...
    casadi_oed.errors.InputError: max_iterations must be an integer >= 1, got 0
    """
    for name, rule in rules.items():
        object.__setattr__(instance, name, rule(getattr(instance, name), name))


def known_fields(cls: type) -> type:
    """Class decorator (above ``@dataclass``): a misspelt keyword names the field it missed.

    Python's own message for an unexpected keyword is a bare ``TypeError``; this
    raises :class:`InputTypeError` listing the fields and the closest one.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @known_fields
    ... @dataclass(frozen=True)
    ... class Options:
    ...     horizon: int = 10
    >>> Options(horizn=5)
    Traceback (most recent call last):
    ...
    casadi_oed.errors.InputTypeError: Options got unknown keyword 'horizn' (did you mean ...
    """
    names = [field.name for field in dataclasses.fields(cls) if field.init]
    original = cls.__init__

    @functools.wraps(original)
    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        for key in kwargs:
            if key not in names:
                close = difflib.get_close_matches(key, names, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise InputTypeError(
                    f"{cls.__name__} got unknown keyword {key!r}{hint}; "
                    f"fields: {', '.join(map(repr, names))}"
                )
        if len(args) > len(names):
            raise InputTypeError(
                f"{cls.__name__} takes at most {len(names)} positional arguments, got {len(args)}"
            )
        original(self, *args, **kwargs)

    cls.__init__ = __init__  # type: ignore[method-assign]
    return cls
