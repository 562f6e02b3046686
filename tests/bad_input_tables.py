"""The runner shared by the bad-input tables of every package.

A table is a list ``CASES`` of ``(id, call, error class, words)``: ``call(world)``
must raise ``error`` — a :class:`casadi_oed.errors.OEDError` subclass, never a
bare builtin — and the message must contain every word (the argument's name and
what is allowed).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import pytest

from casadi_oed.errors import OEDError

Case = tuple[str, Callable[[Any], Any], type, tuple[str, ...]]


def table(cases: Sequence[Case]) -> pytest.MarkDecorator:
    """Parametrise a test over ``(call, error, words)`` of each case, with its id."""
    return pytest.mark.parametrize(
        ("call", "error", "words"), [case[1:] for case in cases], ids=[case[0] for case in cases]
    )


def raises_named(world: Any, call: Callable[[Any], Any], error: type, words: Sequence[str]) -> str:
    """Assert ``call(world)`` raises ``error`` (an OEDError) naming ``words``; the message."""
    assert issubclass(error, OEDError), f"{error.__name__} is not a casadi_oed error"
    with pytest.raises(error) as caught:
        call(world)
    assert isinstance(caught.value, OEDError)
    message = str(caught.value)
    for word in words:
        assert word in message, f"{word!r} not in {message!r}"
    return message
