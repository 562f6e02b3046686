"""Linear controllers and filters for the closed loops of :mod:`mpc`, and the
controller protocol every loop element follows.

Controller protocol
-------------------
``controller.step(y, reference) -> u`` (or ``controller(y, reference)``), with
``reference`` the future references r(t+1), ... (an array); an optional
``preview`` attribute says how many are used, ``last_solution`` holds solver
details (:class:`mpc.MPCSolution`), and ``set_applied_input(u)`` is called by
:func:`mpc.simulate_closed_loop` when an excitation is added outside the
controller. :func:`as_controller` gives a plain callable that protocol.

Conventions: polynomials in z⁻¹ ascending, the loop u = r − C y.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from casadi_oed.checks import as_number
from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.polynomials import tf_to_polynomials

from .validation import as_bounds, as_signal

__all__ = [
    "DiscreteFilter",
    "LinearController",
    "as_controller",
    "excitation_in_slack",
    "input_bounds_of",
]


class DiscreteFilter:
    """y = (num/den)(q⁻¹) x, one sample at a time (transposed direct form II).

    Parameters
    ----------
    system : control.TransferFunction (dt=True), (num, den) in z⁻¹, or a number
        Gives exactly ``scipy.signal.lfilter(num, den, x)`` from rest.
    name : str
        What error messages call ``system``.
    """

    def __init__(self, system: Any, *, name: str = "system") -> None:
        numerator, denominator = tf_to_polynomials(system, name)
        size = max(numerator.size, denominator.size)
        self.numerator = np.pad(numerator, (0, size - numerator.size))
        self.denominator = np.pad(denominator, (0, size - denominator.size))
        self.reset()

    def reset(self) -> None:
        """Back to rest."""
        self._state = np.zeros(self.numerator.size - 1)

    @property
    def strictly_proper(self) -> bool:
        """No direct feedthrough (the output at t depends on inputs before t only)."""
        return self.numerator[0] == 0.0

    def pending_output(self) -> float:
        """y(t) of a strictly proper filter before x(t) is known (it does not depend on it)."""
        if not self.strictly_proper:
            raise InputError("pending_output needs a strictly proper filter (no feedthrough)")
        return float(self._state[0]) if self._state.size else 0.0

    def step(self, x: float) -> float:
        """Feed x(t), return y(t)."""
        b, a, state = self.numerator, self.denominator, self._state
        y = b[0] * x + (state[0] if state.size else 0.0)
        if state.size:
            state[:-1] = state[1:] + b[1:-1] * x - a[1:-1] * y
            state[-1] = b[-1] * x - a[-1] * y
        return float(y)


class LinearController:
    """A discrete linear controller with a saturated output: u = sat(C (r − y)).

    With reference 0 this is the loop u = −C y of the project's convention (u = r − C_id y
    there, r the excitation). The saturation makes it a nonlinear controller;
    the controller state is driven by the error (no anti-windup).

    Parameters
    ----------
    controller : control.TransferFunction (dt=True), (num, den) in z⁻¹ or a gain
    input_bounds : (float, float)
        Saturation limits (±inf: none).
    """

    preview = 1
    #: One input, one output.
    n_inputs = n_outputs = 1

    def __init__(self, controller: Any, input_bounds: tuple[float, float] = (-np.inf, np.inf)):
        self.filter = DiscreteFilter(controller, name="controller")
        self.input_bounds = as_bounds(input_bounds, "input_bounds")
        self.last_solution = None

    def reset(self) -> None:
        """Back to rest."""
        self.filter.reset()

    def step(self, y: float, reference: Any = 0.0) -> float:
        """u(t) = sat(C (r(t+1) − y(t))) — the first reference value is the set point."""
        target = float(as_signal(reference, "reference")[0])
        error = target - as_number(y, "y")
        low, high = self.input_bounds
        return min(max(self.filter.step(error), low), high)

    __call__ = step


class _Callable:
    """Adapter giving a plain callable ``f(y, reference)`` the controller protocol."""

    n_inputs = n_outputs = 1

    def __init__(self, function: Any) -> None:
        self.function = function
        self.preview = int(getattr(function, "preview", 1))
        self.last_solution = None

    def step(self, y: float, reference: Any = 0.0) -> float:
        u = self.function(y, reference)
        if isinstance(u, str | bytes | bool | np.bool_):
            raise InputTypeError(
                f"the controller must return a number, got {type(u).__name__} {u!r}"
            )
        return float(u)


def as_controller(controller: Any) -> Any:
    """An object with ``step(y, reference)`` (controllers pass through, callables wrap)."""
    if callable(getattr(controller, "step", None)):
        return controller
    if callable(controller):
        return _Callable(controller)
    raise InputTypeError(
        f"controller must have a step(y, reference) method or be callable (y, reference) -> u, "
        f"got {type(controller).__name__}"
    )


def input_bounds_of(controller: Any, input_bounds: Any = None) -> tuple[float, float]:
    """The physical input bounds (lower, upper) of a loop around ``controller``.

    ``input_bounds`` if given, else the controller's ``settings.input_bounds``
    (:class:`mpc.MPC`) or ``input_bounds`` (:class:`LinearController`), else
    unbounded.
    """
    if input_bounds is None:
        settings = getattr(controller, "settings", None)
        input_bounds = getattr(settings, "input_bounds", None)
        if input_bounds is None:
            input_bounds = getattr(controller, "input_bounds", (-np.inf, np.inf))
    return as_bounds(input_bounds, "input_bounds")


def excitation_in_slack(
    excitation: float, output: float, input_bounds: tuple[float, float]
) -> float:
    """The part of an excitation r that fits between the controller output and the bounds.

    clip(r, min(0, u_min − u_c), max(0, u_max − u_c)): u_c + r stays inside
    [u_min, u_max] when u_c is, and an excitation never pushes u further outside
    when u_c is not.
    """
    low, high = input_bounds
    return min(max(float(excitation), min(0.0, low - output)), max(0.0, high - output))
