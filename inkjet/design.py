"""Robust pulse design, problem (10.4), by IPOPT in epigraph form (Bombois (2013) §10.3).

min over ζ, t_a of max over G_d in a grid of D_DoD of J_siso + λ J_wc, with

    J_siso = Σ_t (y_ref(t) − G_d u(t, ζ))²,
    J_wc   = Σ_t (y_ref(t) − G_d u(t, ζ) − 2 G_c u(t − t_a, ζ))²     (10.2)–(10.4),

K = 100 µs (1000 samples at 10 MHz), written as min s subject to
J_i(ζ, t_a) ≤ s for every grid model i, the box, slew-rate and length bounds of
:class:`inkjet.pulse.PulseBounds`. Costs are divided by ‖y_ref‖². The NLP
(:mod:`inkjet.design_problem`, with its exact derivatives written by structure)
is built once per process and number of grid models: the models (b, f of each
G_d, G_c), y_ref and λ are parameters, so new grids and weights re-solve the
same NLP.

y_ref (Fig. 10.8) is the standard pulse's response on the nominal model, kept
up to the jetting instant (part A) and zero after it (part B): Bombois (2013)'s hard
split. The jetting instant is the one of the head designed for: ``inkjet.main``
measures it on the simulator (12.6 µs, the peak nozzle velocity that fixes the
drop speed in :func:`inkjet.simulator.drops`) instead of using Bombois (2013)'s ≈ 15 µs
of the real head, which would keep 2.4 µs of residual oscillation in y_ref.

IPOPT started from the standard pulse on the hard split can stop in a poor
local minimum (worst case ≈ 1.0 against 0.38, drops missing; seen on the demo
step's 3 × 3 grid), so :meth:`PulseDesign.solve_sequence` reaches it by
continuation: first a y_ref with a 1 µs cosine taper (:data:`CONTINUATION_TAPERS_US`),
then the hard split from that optimum; see docs/decisions.rst.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from casadi_oed.checks import as_count, as_float_array, as_number
from casadi_oed.errors import DimensionError, InputError, SolverError
from casadi_oed.nonlinear.arguments import as_optional

from .design_problem import HORIZON_US, ORDER, _build
from .identification import simulate_model
from .pulse import STANDARD_PULSE, PulseBounds, check_zeta, pulse_signal
from .simulator import SAMPLING_TIME_US

__all__ = [
    "CONTINUATION_TAPERS_US",
    "REFERENCE_TAPER_US",
    "SEED_JETTING_INSTANT_US",
    "DesignResult",
    "PulseDesign",
    "reference_output",
]


SEED_JETTING_INSTANT_US = 15.0
"""The jetting instant of Bombois (2013)'s real head, ≈ 15 µs after the pulse starts (Sec. 10.3)."""
REFERENCE_TAPER_US = 0.0
"""Length [µs] of the taper of y_ref from part A to zero in part B (0: Bombois (2013)'s step)."""
CONTINUATION_TAPERS_US = (1.0, REFERENCE_TAPER_US)
"""Tapers [µs] of the y_ref sequence solved in turn, each from the previous optimum."""


def reference_output(
    b: np.ndarray,
    f: np.ndarray,
    part_a_end: float = SEED_JETTING_INSTANT_US,
    taper: float = REFERENCE_TAPER_US,
) -> np.ndarray:
    """y_ref of Fig. 10.8: the standard pulse's response on B/F, part B zeroed.

    Part A, the response up to the jetting instant, "allows the drop to be jetted
    at the desired drop velocity" and is kept; part B, everything after it, is
    the residual oscillation and is brought to zero (Bombois (2013) §10.3): at once
    after ``part_a_end`` for ``taper = 0`` (Bombois (2013)'s split), else by a cosine
    taper over ``taper`` µs that starts there (used for continuation).

    Parameters
    ----------
    b, f : numpy.ndarray
        The model G_d = B/F (polynomials in z⁻¹, Ts = 0.1 µs).
    part_a_end : float
        The jetting instant [µs]. The default is Bombois (2013)'s real head (≈ 15 µs);
        for a simulated head pass the instant measured on it,
        :func:`inkjet.evaluation.jetting_instant` (12.6 µs for the default
        :class:`~inkjet.simulator.HeadParameters`): y_ref must not keep residual
        oscillation that comes after the drop of *this* head.
    taper : float
        Length [µs] of the transition to zero (>= 0; 0 keeps the samples at
        t <= ``part_a_end`` and zeroes the rest).

    Returns
    -------
    numpy.ndarray, shape (1000,)
        y_ref on the K = 100 µs horizon of (10.4).
    """
    b, f = as_float_array(b, "b"), as_float_array(f, "f")
    part_a_end = as_number(part_a_end, "part_a_end")
    if not 0.0 < part_a_end < HORIZON_US:
        raise InputError(f"part_a_end must be in (0, {HORIZON_US:g}) µs, got {part_a_end}")
    taper = as_number(taper, "taper")
    if taper < 0.0:
        raise InputError(f"taper must be finite and >= 0 µs, got {taper}")
    time = SAMPLING_TIME_US * np.arange(round(HORIZON_US / SAMPLING_TIME_US))
    response = simulate_model(b, f, pulse_signal(STANDARD_PULSE, time))
    if taper == 0.0:
        window = (time > part_a_end).astype(float)
    else:
        window = np.clip((time - part_a_end) / taper, 0.0, 1.0)
    return response * 0.5 * (1 + np.cos(np.pi * window))


@dataclass(frozen=True)
class DesignResult:
    """A designed pulse.

    Attributes
    ----------
    zeta : numpy.ndarray, shape (9,)
    delay : float
        t_a [µs].
    worst_case : float
        max_i J_i (normalised by ‖y_ref‖²).
    costs : numpy.ndarray
        J_i per grid model.
    status : str
        IPOPT's return status.
    """

    zeta: np.ndarray
    delay: float
    worst_case: float
    costs: np.ndarray
    status: str


class PulseDesign:
    """The NLP (10.4) for ``n_models`` grid models, built once per process.

    Parameters
    ----------
    n_models : int
        Number of G_d in the grid of D_DoD (1: nominal design).
    bounds : PulseBounds, optional
    max_iterations : int
        IPOPT's iteration limit.
    """

    def __init__(
        self, n_models: int, bounds: PulseBounds | None = None, max_iterations: int = 300
    ) -> None:
        self.n_models = as_count(n_models, "n_models", 1)
        self.bounds = as_optional(bounds, "bounds", PulseBounds, PulseBounds)
        max_iterations = as_count(max_iterations, "max_iterations", 1)
        self.n_steps = round(HORIZON_US / SAMPLING_TIME_US)
        problem = _build(self.n_models, self.bounds, int(max_iterations))
        self._solver, self._costs = problem.solver, problem.costs
        self._lbg, self._ubg = problem.lbg, problem.ubg
        self._lbx, self._ubx = problem.lbx, problem.ubx

    def _parameters(
        self, models: list, cross: tuple, reference: np.ndarray, weight: float
    ) -> np.ndarray:
        if len(models) != self.n_models:
            raise DimensionError(f"need {self.n_models} grid models, got {len(models)}")
        reference = as_float_array(reference, "reference", ndim=None)
        if reference.shape != (self.n_steps,):
            raise DimensionError(f"reference must have {self.n_steps} samples")
        weight = as_number(weight, "weight")
        if weight < 0:
            raise InputError(f"weight λ must be finite and >= 0, got {weight}")

        def coefficients(model: tuple) -> tuple[np.ndarray, np.ndarray]:
            if isinstance(model, str | bytes) or len(model) != 2:
                raise DimensionError(f"models must be (b, f) pairs of order {ORDER}")
            b, f = (as_float_array(item, "models", ndim=None) for item in model)
            if b.size != ORDER + 1 or f.size != ORDER + 1:
                raise DimensionError(f"models must be order {ORDER} (b, f with 7 entries)")
            return b[1:], f[1:]

        pairs = [coefficients(m) for m in models]
        b = np.column_stack([p[0] for p in pairs])
        f = np.column_stack([p[1] for p in pairs])
        b_cross, f_cross = coefficients(cross)
        return np.concatenate([b.ravel("F"), f.ravel("F"), b_cross, f_cross, reference, [weight]])

    def costs(
        self,
        zeta: Any,
        delay: float,
        models: list,
        cross: tuple,
        reference: np.ndarray,
        weight: float = 1.0,
    ) -> np.ndarray:
        """J_i(ζ, t_a) of (10.4) for every grid model (normalised)."""
        p = self._parameters(models, cross, reference, weight)
        zeta, delay = check_zeta(zeta), as_number(delay, "delay")
        return np.asarray(self._costs(zeta, delay, p)).ravel()

    def solve(
        self,
        models: list,
        cross: tuple,
        reference: np.ndarray,
        *,
        weight: float = 1.0,
        zeta_init: Any = STANDARD_PULSE,
        delay_init: float = 4.0,
    ) -> DesignResult:
        """Solve (10.4) for these grid models; raise SolverError if IPOPT fails.

        Parameters
        ----------
        models : list of (b, f)
            The grid of G_d (polynomials in z⁻¹, b[0] = 0, order 6, Ts = 0.1 µs).
        cross : (b, f)
            G_c.
        reference : numpy.ndarray, shape (1000,)
            y_ref.
        weight : float
            λ.
        zeta_init, delay_init
            Starting point (checked against the bounds).
        """
        zeta_init = self.bounds.check(zeta_init, delay_init)
        p = self._parameters(models, cross, reference, weight)
        start_costs = np.asarray(self._costs(zeta_init, delay_init, p)).ravel()
        x0 = np.concatenate([zeta_init, [delay_init, start_costs.max()]])
        try:
            solution = self._solver(
                x0=x0, p=p, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg
            )
        except RuntimeError as error:
            raise SolverError(
                f"IPOPT could not evaluate (10.4) over {self.n_models} grid model(s): {error}",
                solver="ipopt",
                status="evaluation_error",
            ) from error
        stats = self._solver.stats()
        status = str(stats.get("return_status", "unknown"))
        if not stats.get("success", False):
            raise SolverError(
                f"the worst case of (10.4) over {self.n_models} grid model(s) did not "
                f"converge: IPOPT returned {status}",
                solver="ipopt",
                status=status,
            )
        x = np.asarray(solution["x"]).ravel()
        zeta = np.clip(x[:9], self.bounds.lower, self.bounds.upper)
        delay = float(np.clip(x[9], 0.0, self.bounds.max_delay))
        costs = np.asarray(self._costs(zeta, delay, p)).ravel()
        return DesignResult(zeta, delay, float(costs.max()), costs, status)

    def solve_sequence(
        self,
        models: list,
        cross: tuple,
        references: Sequence[np.ndarray],
        *,
        weight: float = 1.0,
        zeta_init: Any = STANDARD_PULSE,
        delay_init: float = 4.0,
    ) -> list[DesignResult]:
        """Continuation: solve (10.4) for each y_ref in turn, each from the previous optimum.

        A smooth y_ref (a tapered part B) first and Bombois (2013)'s hard split last:
        from the standard pulse IPOPT can stop on the hard split in a local
        minimum that jets slow drops or none, from the tapered optimum it does not.

        Parameters
        ----------
        models, cross, weight
            As in :meth:`solve`.
        references : sequence of numpy.ndarray, shape (1000,) each
            The y_ref of each stage (e.g. :func:`reference_output` for the tapers
            :data:`CONTINUATION_TAPERS_US`); the last one is the problem solved.
        zeta_init, delay_init
            Starting point of the first stage.

        Returns
        -------
        list of DesignResult
            One per stage; the last is the design.
        """
        if len(references) == 0:
            raise InputError("references must hold at least one y_ref, got none")
        results: list[DesignResult] = []
        for reference in references:
            result = self.solve(
                models, cross, reference, weight=weight, zeta_init=zeta_init, delay_init=delay_init
            )
            results.append(result)
            zeta_init, delay_init = result.zeta, result.delay
        return results
