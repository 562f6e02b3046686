"""Stealth excitation (Bombois (2013) §7.4, Figure 7.3) around any controller.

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

Input bounds are physical. The wrapper therefore applies the part of r that
fits in the controller's slack,

    r_a(t) = clip(r(t), min(0, u_min − u_c(t)), max(0, u_max − u_c(t))),

u_c the controller's output, and removes G_init r_a (not G_init r) from y, so
that the controller still never sees the excitation: with G_init = G0,
u = u_e + r_a and y = y_e + G0 r_a exactly, and u_min ≤ u ≤ u_max whenever the
controller's own output is inside its bounds (an excitation never pushes u
outside them, nor further outside). The price is information: the clipped part
of r is lost, and r_a depends on u_e (hence on past noise), so the open-loop
formula above becomes an approximation that :func:`mpc.simulate_closed_loop`'s
information tracker re-measures on the data. The bounds are the controller's
(``MPCSettings.input_bounds``, ``LinearController.input_bounds``) unless
given; ``input_bounds=(-inf, inf)`` gives the unclipped form of Bombois (2013) §7.4. Why clip
the excitation rather than tighten the MPC's bounds by r: a tightened MPC
reacts to r whenever the tightened bound is active, which breaks the exactness
on every such step and feeds r back into the loop; clipping keeps the loop
untouched and only loses power (counted in :attr:`Stealth.clipped_steps` and
:attr:`Stealth.clipped_energy`).

The controller follows the protocol of :mod:`mpc.linear`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import lfilter

from casadi_oed.checks import as_float_array, as_number
from casadi_oed.design import Design
from casadi_oed.errors import DimensionError, InfeasibleDesignError, InputError, InputTypeError
from casadi_oed.experiment import Dataset, Experiment
from casadi_oed.information import information_from_data
from casadi_oed.polynomials import tf_to_polynomials
from casadi_oed.uncertainty import information_margin

from .dimensions import shape_of
from .linear import DiscreteFilter, as_controller, excitation_in_slack, input_bounds_of
from .validation import as_bounds

__all__ = ["SlackFit", "Stealth", "fit_excitation_to_slack"]


class Stealth:
    """Stealth excitation around ``controller`` (Figure 7.3).

    Parameters
    ----------
    controller : MPC, LinearController, or any controller / callable
        C_id; it receives y − G_init r and its output gets r added.
    g_init : control.TransferFunction, (num, den) in z⁻¹, or number
        G_init = G(θ_init), the model used to remove r's effect from y.
    excitation : array_like, shape (N,)
        The designed r(0), ..., r(N−1); r = 0 afterwards.
    input_bounds : (float, float), optional
        Physical limits of the applied input u = u_c + r_a. Default: the
        controller's ``settings.input_bounds`` (MPC) or ``input_bounds``
        (LinearController), else unbounded.

    Attributes
    ----------
    last_feedback, last_excitation, last_controller_output : float
        y − G_init r_a, the applied r_a and C_id's output at the last step.
    clipped_steps : int
        Steps since :meth:`reset` at which r_a ≠ r.
    clipped_energy : float
        Σ (r − r_a)² since :meth:`reset`.
    """

    def __init__(
        self,
        controller: Any,
        g_init: Any,
        excitation: Any,
        *,
        input_bounds: tuple[float, float] | None = None,
    ) -> None:
        self.controller = as_controller(controller)
        self.model_filter = DiscreteFilter(g_init, name="g_init")
        self.excitation = as_float_array(excitation, "excitation")
        self.input_bounds = input_bounds_of(self.controller, input_bounds)
        if np.any(np.isfinite(self.input_bounds)) and not self.model_filter.strictly_proper:
            raise InputError(
                "g_init has a direct feedthrough, so the excitation cannot be clipped to the "
                f"input bounds {self.input_bounds} without the controller seeing it; give a "
                "strictly proper G_init or input_bounds=(-inf, inf)"
            )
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
        input_bounds: tuple[float, float] | None = None,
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
        input_bounds : (float, float), optional
            As in :class:`Stealth` (default: the controller's).
        """
        if not isinstance(design, Design):
            raise InputTypeError(f"design must be a casadi_oed Design, got {type(design).__name__}")
        if design.setting != "stealth":
            raise InputError(
                f"design.setting must be 'stealth' (P⁻¹ affine in Φ_r through the open-loop "
                f"F̄_r of Bombois (2013) §7.4), got {design.setting!r}"
            )
        if g_init is None:
            g_init = design.structure.transfer_functions(design.theta_init)[0]
        options = {"periodic": True} if periodic else {}
        excitation = design.realize(n_samples, rng, **options)
        return cls(controller, g_init, excitation, input_bounds=input_bounds)

    @property
    def n_inputs(self) -> int:
        """The wrapped controller's inputs."""
        return shape_of(self.controller)[0]

    @property
    def n_outputs(self) -> int:
        """The wrapped controller's outputs."""
        return shape_of(self.controller)[1]

    def metadata(self) -> dict[str, Any]:
        """What a closed-loop log records of the wrapper: bounds and clipping."""
        return {
            "stealth": {
                "input_bounds": list(self.input_bounds),
                "clipped_steps": self.clipped_steps,
                "clipped_energy": self.clipped_energy,
            }
        }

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
        self.clipped_steps, self.clipped_energy = 0, 0.0
        if controller_too and callable(getattr(self.controller, "reset", None)):
            self.controller.reset()

    def step(self, y: float, reference: Any = 0.0) -> float:
        """u(t) = u_c(t) + r_a(t), u_c = C_id[y − G_init r_a](t) (r_a: r clipped to the slack)."""
        y = as_number(y, "y")
        r = float(self.excitation[self._t]) if self._t < self.excitation.size else 0.0
        if self.model_filter.strictly_proper:
            # G_init r_a at t uses r_a up to t − 1 only: r_a(t) can wait for u_c(t).
            feedback = float(y) - self.model_filter.pending_output()
            output = float(self.controller.step(feedback, reference))
            applied = excitation_in_slack(r, output, self.input_bounds)
            self.model_filter.step(applied)
        else:  # unbounded (checked in __init__)
            feedback = float(y) - self.model_filter.step(r)
            output = float(self.controller.step(feedback, reference))
            applied = r
        if applied != r:
            self.clipped_steps += 1
            self.clipped_energy += (r - applied) ** 2
        self._t += 1
        self.last_feedback, self.last_excitation = feedback, applied
        self.last_controller_output = output
        return output + applied

    __call__ = step


@dataclass(frozen=True)
class SlackFit:
    """The excitation scaled so that its clipped part still carries the required information.

    Attributes
    ----------
    scale : float
        κ: the experiment applies κ r (then clipped to the slack).
    excitation : numpy.ndarray
        κ r.
    margin : float
        The rehearsed λ_min(T (P⁻¹ − R) Tᵀ) with κ r clipped
        (:func:`casadi_oed.uncertainty.information_margin`).
    unscaled_margin : float
        The same for κ = 1 (the design as realised).
    clipped_fraction : float
        Share of the energy of κ r lost to the bounds in the rehearsal.
    """

    scale: float
    excitation: np.ndarray
    margin: float
    unscaled_margin: float
    clipped_fraction: float


def fit_excitation_to_slack(
    excitation: Any,
    routine: Any,
    experiment: Experiment,
    requirement: Any,
    input_bounds: tuple[float, float],
    *,
    target_margin: float = 0.0,
    max_scale: float = 4.0,
) -> SlackFit:
    """Scale a stealth excitation so that what the input bounds let through is enough.

    Clipping r to the slack (:class:`Stealth`) loses information. Because a
    stealth excitation does not change the loop, the experiment can be
    rehearsed on routine data of the unexcited loop (u_e, y_e) by
    superposition, without running the controller:

        r_a = clip(κ r, min(0, u_min − u_e), max(0, u_max − u_e)),
        u = u_e + r_a,  y = y_e + G(θ_init) r_a,

    and P⁻¹ = Σ ψψᵀ/σ² of (u, y) at θ_init (cf. (6.7)). With G_init = G0 and
    the routine record's noise equal to the experiment's this *is* the
    experiment's information (tests check it against the closed loop); with
    another noise record it is a prediction. The smallest κ ∈ (0, max_scale]
    with margin ≥ ``target_margin`` is found by bisection (the margin grows
    with κ until clipping dominates).

    Parameters
    ----------
    excitation : array_like, shape (N,)
        The designed r (e.g. ``Design.realize``).
    routine : casadi_oed.Dataset or mpc.ClosedLoopLog
        ≥ N samples of the unexcited loop (its u and y).
    experiment : casadi_oed.Experiment
        The design's experiment: its model structure, θ_init and σ_e².
    requirement : array_like, (k, k)
        The required information R (``Design.information``).
    input_bounds : (float, float)
        The physical bounds (:func:`mpc.input_bounds_of`).
    target_margin : float
        Margin to reach in the rehearsal (> 0 covers the spread of the
        information between noise realisations).
    max_scale : float
        Largest κ tried.

    Returns
    -------
    SlackFit

    Raises
    ------
    InfeasibleDesignError
        When even κ = ``max_scale`` misses the target (the bounds leave too
        little slack: lengthen the experiment or widen the bounds).
    """
    if not isinstance(experiment, Experiment):
        raise InputTypeError(
            f"experiment must be a casadi_oed.Experiment, got {type(experiment).__name__}"
        )
    structure, theta_init = experiment.structure, experiment.theta
    noise_variance = experiment.noise_variance
    r = as_float_array(excitation, "excitation")
    u_e = as_float_array(np.asarray(routine.u), "routine.u")
    y_e = as_float_array(np.asarray(routine.y), "routine.y")
    if u_e.size < r.size or y_e.size != u_e.size:
        raise DimensionError(
            f"routine must hold at least len(excitation) = {r.size} samples of u and y, "
            f"got {u_e.size} and {y_e.size}"
        )
    u_e, y_e = u_e[: r.size], y_e[: r.size]
    low, high = as_bounds(input_bounds, "input_bounds")
    target = as_number(target_margin, "target_margin")
    largest = as_number(max_scale, "max_scale", lower=0.0, lower_open=True)
    numerator, denominator = tf_to_polynomials(structure.transfer_functions(theta_init)[0], "G")
    required = np.asarray(requirement, dtype=float)
    lower, upper = np.minimum(0.0, low - u_e), np.maximum(0.0, high - u_e)

    def rehearse(scale: float) -> tuple[float, float]:
        scaled = scale * r
        applied = np.clip(scaled, lower, upper)
        data = Dataset(u_e + applied, y_e + lfilter(numerator, denominator, applied))
        information = information_from_data(structure, theta_init, data, noise_variance)
        lost = float(np.sum((scaled - applied) ** 2) / max(np.sum(scaled**2), 1e-300))
        return float(information_margin(information, required)), lost

    unscaled, lost = rehearse(1.0)
    if unscaled >= target:
        low_scale, high_scale = 0.0, 1.0
    else:
        best, _ = rehearse(largest)
        if best < target:
            raise InfeasibleDesignError(
                f"the input bounds {input_bounds} leave too little slack: even {largest:g} × r "
                f"reaches an information margin of {best:.3g} < target_margin {target:g}; "
                "lengthen the experiment, widen the bounds or raise max_scale",
                "input_bounds",
            )
        low_scale, high_scale = 1.0, largest
    for _ in range(30):  # relative precision 2⁻³⁰ of the bracket
        middle = 0.5 * (low_scale + high_scale)
        if rehearse(middle)[0] >= target:
            high_scale = middle
        else:
            low_scale = middle
    margin, lost = rehearse(high_scale)
    return SlackFit(high_scale, high_scale * r, margin, unscaled, lost)
