"""The dimensions (n_inputs, n_outputs) that every loop object states, and their check.

The controllers, the simulator and the models of :mod:`mpc` are single-input
single-output today (1 × 1); an object that does not state its dimensions (a
plain callable controller) is taken as 1 × 1.
"""

from __future__ import annotations

from typing import Any

from casadi_oed.errors import DimensionError

__all__ = ["check_shapes", "shape_of"]


def shape_of(item: Any) -> tuple[int, int]:
    """(n_inputs, n_outputs) of ``item``; 1 × 1 when it does not say."""
    return int(getattr(item, "n_inputs", 1)), int(getattr(item, "n_outputs", 1))


def check_shapes(first: Any, first_name: str, second: Any, second_name: str) -> None:
    """Refuse two loop objects whose (n_inputs, n_outputs) differ, naming both shapes.

    Raises
    ------
    DimensionError
        If the inputs or the outputs do not agree.
    """
    shapes = shape_of(first), shape_of(second)
    if shapes[0] != shapes[1]:
        raise DimensionError(
            f"{first_name} has {shapes[0][0]} input(s) and {shapes[0][1]} output(s) but "
            f"{second_name} has {shapes[1][0]} input(s) and {shapes[1][1]} output(s); "
            "they must agree"
        )
