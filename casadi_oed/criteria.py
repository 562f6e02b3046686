"""What a study checks, and the one-line summary that states it.

A case study, a demo step or a user's script judges its results against
criteria: each :class:`Criterion` has a name, a verdict and the measured
numbers behind it. A number reported without a target (a price paid, a
documented limitation) is a :class:`Criterion` with ``passed=None``: it is
printed as a measurement, never as a failure. :func:`format_summary` writes
them all on one line, the form every summary of the project uses::

    name: pass (numbers); other: FAIL (numbers); reported (no target): price: numbers
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError, InputTypeError

__all__ = ["Criterion", "all_passed", "format_summary"]


@dataclass(frozen=True)
class Criterion:
    """One checked (or only measured) property of a result.

    Parameters
    ----------
    name : str
        What is checked, as a reader would say it.
    passed : bool or None
        The verdict; ``None`` for a measurement that has no target.
    detail : str
        The numbers behind the verdict.
    """

    name: str
    passed: bool | None
    detail: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InputError(f"name must be a non-empty string, got {self.name!r}")
        if self.passed is not None and not isinstance(self.passed, bool):
            # numpy's bool is accepted as what it means; text ("no") is not.
            if not isinstance(self.passed, np.bool_):
                raise InputTypeError(
                    f"passed must be True, False or None, got {type(self.passed).__name__} "
                    f"{self.passed!r}"
                )
            object.__setattr__(self, "passed", bool(self.passed))
        if not isinstance(self.detail, str):
            raise InputTypeError(f"detail must be a string, got {type(self.detail).__name__}")

    @property
    def verdict(self) -> str:
        """``"pass"``, ``"FAIL"`` or ``"measured"``."""
        if self.passed is None:
            return "measured"
        return "pass" if self.passed else "FAIL"

    def describe(self) -> str:
        """``name: pass (detail)``; a measurement is ``name: detail``."""
        if self.passed is None:
            return f"{self.name}: {self.detail}"
        return f"{self.name}: {self.verdict} ({self.detail})"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: name, passed (or null) and detail."""
        return {"name": self.name, "passed": self.passed, "detail": self.detail}


def _criteria(criteria: Iterable[Criterion]) -> list[Criterion]:
    items = list(criteria)
    for i, item in enumerate(items):
        if not isinstance(item, Criterion):
            raise InputTypeError(f"criteria[{i}] must be a Criterion, got {type(item).__name__}")
    return items


def format_summary(criteria: Sequence[Criterion], separator: str = "; ") -> str:
    """Every checked criterion, then the measurements under "reported (no target)".

    Parameters
    ----------
    criteria : sequence of Criterion
    separator : str
        Between two criteria.

    Returns
    -------
    str
        ``"a: pass (…); b: FAIL (…); reported (no target): c: …"``.
    """
    items = _criteria(criteria)
    checked = [c.describe() for c in items if c.passed is not None]
    measured = [c.describe() for c in items if c.passed is None]
    text = separator.join(checked)
    if measured:
        prefix = separator if text else ""
        text += prefix + "reported (no target): " + separator.join(measured)
    return text


def all_passed(criteria: Sequence[Criterion]) -> bool:
    """Whether every criterion with a target passed (measurements do not count)."""
    return all(c.passed for c in _criteria(criteria) if c.passed is not None)
