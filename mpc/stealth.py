"""Stealth excitation (seed 7.4, Figure 7.3) around any controller.

The controller C_id (an MPC, a saturated linear controller, any callable) is fed
y(t) − G_init(z) r(t) instead of y(t), and r(t) is added to its output:

    u(t) = C_id[y − G_init r](t) + r(t).

With G_init = G0 the controller never sees r: u = u_e + r and y = y_e + G0 r,
where u_e, y_e are the signals of the unexcited loop (same noise), whatever the
controller (this is exact — the tests check it to 1e-9 with a constrained MPC).
The excitation then reaches the plant in open loop and P_θ⁻¹ is affine in Φ_r,

    P_θ⁻¹ = N/σ_e² (1/2π)∫ F̄_r F̄_rᴴ Φ_r dω + M_e,   F̄_r = Λ_G(θ0)/H0,

(:func:`casadi_oed.information_matrix` with ``setting="stealth"``), so Φ_r can
be designed with :func:`casadi_oed.least_costly_design` (``setting="stealth"``)
and realised (:meth:`Stealth.from_design`). In practice G_init = G(θ_init): the
part (G0 − G_init) r leaks into the loop (:func:`mpc.simulation.leakage`).

The controller follows the protocol of :mod:`mpc.linear`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from casadi_oed.checks import as_float_array
from casadi_oed.design import Design
from casadi_oed.errors import InputError, InputTypeError

from .linear import DiscreteFilter, as_controller

__all__ = ["Stealth"]


class Stealth:
    """Stealth excitation around ``controller`` (Figure 7.3).

    Parameters
    ----------
    controller : MPC, LinearController, or any controller / callable
        C_id; it receives y − G_init r and its output gets r added.
    g_init : control.TransferFunction, (num, den) in z⁻¹, or number
        G_init = G(θ_init), the model used to remove r's effect from y.
    excitation : array_like, shape (N,)
        r(0), ..., r(N−1); r = 0 afterwards.

    Attributes
    ----------
    last_feedback, last_excitation, last_controller_output : float
        y − G_init r, r and C_id's output at the last step.
    """

    def __init__(self, controller: Any, g_init: Any, excitation: Any) -> None:
        self.controller = as_controller(controller)
        self.model_filter = DiscreteFilter(g_init)
        self.excitation = as_float_array(excitation, "excitation")
        self.reset(controller_too=False)

    @classmethod
    def from_design(
        cls,
        controller: Any,
        design: Design,
        *,
        rng: np.random.Generator | int | None = None,
        g_init: Any = None,
        n_samples: int | None = None,
        periodic: bool = False,
    ) -> Stealth:
        """Realise the spectrum of a ``setting="stealth"`` least costly design.

        Parameters
        ----------
        controller : controller
        design : casadi_oed.Design
            From ``least_costly_design(..., setting="stealth")``.
        rng : numpy.random.Generator or int
            Source of the realisation.
        g_init : transfer function, optional
            Default G(θ_init) of the design.
        n_samples : int, optional
            Length of r (default the design's N).
        periodic : bool
            Realise as a random-phase multisine (MA spectra) instead of filtered noise.
        """
        if not isinstance(design, Design):
            raise InputTypeError(f"design must be a casadi_oed Design, got {type(design).__name__}")
        if design.setting != "stealth":
            raise InputError(
                f"design.setting must be 'stealth' (P⁻¹ affine in Φ_r through the open-loop "
                f"F̄_r of seed 7.4), got {design.setting!r}"
            )
        if g_init is None:
            g_init = design.structure.transfer_functions(design.theta_init)[0]
        options = {"periodic": True} if periodic else {}
        excitation = design.realize(n_samples, rng, **options)
        return cls(controller, g_init, excitation)

    @property
    def preview(self) -> int:
        """The wrapped controller's preview."""
        return int(getattr(self.controller, "preview", 1))

    @property
    def last_solution(self) -> Any:
        """The wrapped controller's last solver record (None if it has none)."""
        return getattr(self.controller, "last_solution", None)

    def reset(self, controller_too: bool = True) -> None:
        """Restart the excitation and G_init's filter (and the controller, if it can)."""
        self.model_filter.reset()
        self._t = 0
        self.last_feedback = self.last_excitation = self.last_controller_output = 0.0
        if controller_too and callable(getattr(self.controller, "reset", None)):
            self.controller.reset()

    def step(self, y: float, reference: Any = 0.0) -> float:
        """u(t) = C_id[y − G_init r](t) + r(t)."""
        r = float(self.excitation[self._t]) if self._t < self.excitation.size else 0.0
        feedback = float(y) - self.model_filter.step(r)
        output = float(self.controller.step(feedback, reference))
        self._t += 1
        self.last_feedback, self.last_excitation = feedback, r
        self.last_controller_output = output
        return output + r

    __call__ = step
