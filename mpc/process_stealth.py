"""Stealth excitation per input channel around the process MPC (Bombois (2013) §7.4, Figure 7.3).

The SISO wrapper of :mod:`mpc.stealth` feeds the controller y − G_init r, so that
it never sees the excitation r. For a nonlinear state-space process the effect of
r is not additive; the wrapper therefore runs the controller's model twice beside
the loop, from the same initial state: x_a driven by the applied inputs
u = u_c + r_a, and x_c driven by the controller's own outputs u_c alone, and feeds
the controller

    x̂_c(t) = x̂(t) − (x_a(t) − x_c(t)),

the state estimate with the modelled effect of the excitation removed. When the
model is the plant (and x̂ is the state, or the state plus noise), x̂_c is the
state of the unexcited loop (with the same noise), by induction over t: the
controller then computes exactly the inputs u_c of the unexcited loop, whatever
its constraints, and the excitation reaches the plant in open loop. With a model
that differs from the plant, the part (plant − model) of r's effect leaks into the
loop, as in the SISO case.

r(t) ∈ ℝᵐ has one column per input channel; each channel is clipped to the slack
the controller's output leaves within its bounds,

    r_a,i(t) = clip(r_i(t), min(0, u_min,i − u_c,i(t)), max(0, u_max,i − u_c,i(t))),

so u stays within the bounds whenever u_c does (an excitation never pushes an
input outside, nor further outside, its bounds); the clipped steps and energy are
counted per channel.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from casadi_oed.checks import as_float_array
from casadi_oed.errors import DimensionError, InputError, InputTypeError

from .process_controller import ProcessMPC
from .process_settings import ProcessStep

__all__ = ["ProcessStealth"]


class ProcessStealth:
    """Stealth excitation ``excitation`` around the process MPC ``controller``.

    Parameters
    ----------
    controller : ProcessMPC
        The controller C_id (it receives x̂ with r's modelled effect removed).
    excitation : array_like, shape (T, m)
        r(0), ..., r(T−1), one column per input channel; r = 0 afterwards.
    x0 : array_like, shape (n,)
        The initial state of the two model copies (the loop's x(0)).
    p : array_like, optional
        The parameters of the model copies (default: the model's nominal values).
    input_bounds : (array_like, array_like), optional
        Per channel (lower, upper) of the applied input (default: the controller's
        ``constraints.inputs``, else unbounded).

    Attributes
    ----------
    last_excitation, last_controller_output : numpy.ndarray, shape (m,)
        r_a and u_c at the last step.
    clipped_steps : numpy.ndarray of int, shape (m,)
        Steps at which r_a,i ≠ r_i, per channel.
    clipped_energy : numpy.ndarray, shape (m,)
        Σ (r_i − r_a,i)², per channel.
    """

    def __init__(
        self,
        controller: ProcessMPC,
        excitation: Any,
        *,
        x0: Any,
        p: Any = None,
        input_bounds: tuple[Any, Any] | None = None,
    ) -> None:
        if not isinstance(controller, ProcessMPC):
            raise InputTypeError(
                f"controller must be a ProcessMPC, got {type(controller).__name__}"
            )
        if controller.informed is not None:
            raise InputError(
                "controller must be a ProcessMPC without information=: its tracker counts the "
                "controller's own inputs, not the excited ones"
            )
        self.controller = controller
        model = controller.model
        r = as_float_array(excitation, "excitation", ndim=None)
        if r.ndim == 1 and model.n_inputs == 1:
            r = r[:, None]
        if r.ndim != 2 or r.shape[1] != model.n_inputs:
            raise DimensionError(
                f"excitation has shape {r.shape} but the controller has {model.n_inputs} "
                f"inputs: expected (T, {model.n_inputs})"
            )
        self.excitation = r
        self.x0 = model.check(x0, "x", "x0")
        self.p = model.parameters_or_nominal(p)
        self.bounds = self._bounds(input_bounds)
        self._step = model.step_function(controller.settings.t_step, tolerance=1e-10)
        self.reset(controller_too=False)

    def _bounds(self, input_bounds: tuple[Any, Any] | None) -> tuple[np.ndarray, np.ndarray]:
        m = self.controller.n_inputs
        if input_bounds is None:
            given = self.controller.constraints.inputs
            if given is None:
                return np.full(m, -np.inf), np.full(m, np.inf)
            return given.vectors(m, "constraints.inputs")
        if not isinstance(input_bounds, tuple | list) or len(input_bounds) != 2:
            raise InputTypeError(
                f"input_bounds must be a pair (lower, upper), got {input_bounds!r}"
            )
        lower, upper = (
            np.broadcast_to(as_float_array(side, name, ndim=None), (m,)).astype(float)
            for side, name in zip(input_bounds, ("input_bounds[0]", "input_bounds[1]"), strict=True)
        )
        if np.any(lower > upper):
            raise DimensionError(f"input_bounds must have lower <= upper, got {lower} and {upper}")
        return lower, upper

    # -- the interface of run_process_loop ----------------------------------------------
    @property
    def model(self) -> Any:
        """The controller's model."""
        return self.controller.model

    @property
    def settings(self) -> Any:
        """The controller's settings."""
        return self.controller.settings

    @property
    def constraints(self) -> Any:
        """The controller's constraints."""
        return self.controller.constraints

    @property
    def n_states(self) -> int:
        """Number n of states."""
        return self.controller.n_states

    @property
    def n_inputs(self) -> int:
        """Number m of inputs."""
        return self.controller.n_inputs

    @property
    def u_previous(self) -> np.ndarray:
        """The input applied last, u_c + r_a (what an estimator must be told)."""
        return self._applied.copy()

    def reset(self, controller_too: bool = True) -> None:
        """Restart the excitation and the two model copies at x0 (and the controller)."""
        if controller_too:
            self.controller.reset()
        m = self.controller.n_inputs
        self._t = 0
        self._excited, self._unexcited = self.x0.copy(), self.x0.copy()
        self._applied = self.controller.u_previous
        self.last_excitation = self.last_controller_output = np.zeros(m)
        self.clipped_steps = np.zeros(m, dtype=int)
        self.clipped_energy = np.zeros(m)

    def step(self, x_hat: Any, *, p: Any = None) -> ProcessStep:
        """u = u_c + r_a with u_c = the controller's input for x̂ − (x_a − x_c)."""
        x_hat = self.model.check(x_hat, "x", "x_hat")
        seen = x_hat - (self._excited - self._unexcited)
        result = self.controller.step(seen, p=p)
        u_c = result.u
        r = self.excitation[self._t] if self._t < len(self.excitation) else np.zeros(u_c.size)
        lower, upper = self.bounds
        applied = np.clip(r, np.minimum(0.0, lower - u_c), np.maximum(0.0, upper - u_c))
        lost = applied != r
        self.clipped_steps += lost
        self.clipped_energy += (r - applied) ** 2
        u = u_c + applied
        self._excited = np.asarray(self._step(self._excited, u, self.p)).ravel()
        self._unexcited = np.asarray(self._step(self._unexcited, u_c, self.p)).ravel()
        self._t += 1
        self._applied = u
        self.last_excitation, self.last_controller_output = applied, u_c
        return dataclasses.replace(result, u=u)

    def __repr__(self) -> str:
        return f"ProcessStealth({self.controller!r}, {len(self.excitation)} samples)"
