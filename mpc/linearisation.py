"""Planned sensitivities linearised in the inputs (:attr:`mpc.Sensitivities.LINEARISED`).

The information constraint of :mod:`mpc.information` needs ψ(t+k), k = 1..N_p,
along the planned inputs u. Propagated inside the NLP (EXACT) they make every
IPOPT iteration evaluate the Hessian of the whole sensitivity recursion — for a
nonlinear model sampled by Runge–Kutta steps by far the largest cost of the
step. Here they are linearised once per start plan u₀ (the shifted previous
plan, or it plus the dither),

    ψ(t+k) ≈ ψ_k(u₀) + ∂ψ_k/∂u(u₀) (u − u₀),

with ψ_k(u₀) and ∂ψ_k/∂u(u₀) NLP parameters evaluated outside IPOPT: the
information becomes a quadratic function of u whose value and gradient are
exact at u₀ (a Gauss–Newton model of Σ ψψᵀ; a plan the linearisation no
longer represents is corrected at the next step from the exact collected
information, as in a real-time iteration).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["PlannedSensitivities"]


class PlannedSensitivities:
    """ψ(t+1), ..., ψ(t+N_p) of an MPC's NLP, linearised in its planned inputs.

    Parameters
    ----------
    inputs : casadi.SX
        The NLP's planned moves (N_c).
    base : casadi.SX
        The NLP's parameters ψ depends on (state, measurement, θ, sensitivity state).
    psi : list of casadi.SX
        The exact ψ(t+k) as functions of ``inputs`` and ``base``.
    """

    def __init__(self, inputs: ca.SX, base: ca.SX, psi: list[ca.SX]) -> None:
        stacked = ca.vertcat(*psi)
        self.rows, self.k, self.moves = (
            int(stacked.numel()),
            int(psi[0].numel()),
            int(inputs.numel()),
        )
        self.n_base = int(base.numel())
        self.values = ca.Function("planned_psi", [inputs, base], [stacked])
        self.slope = ca.Function(
            "planned_psi_slope", [inputs, base], [ca.jacobian(stacked, inputs)]
        )
        origin = ca.SX.sym("psi_0", self.rows)
        slope = ca.SX.sym("dpsi_du", self.rows * self.moves)
        point = ca.SX.sym("u_0", self.moves)
        #: The NLP parameters [ψ(u₀), vec ∂ψ/∂u(u₀), u₀], appended after ``base``.
        self.symbols = ca.vertcat(origin, slope, point)
        linear = origin + ca.reshape(slope, self.rows, self.moves) @ (inputs - point)
        #: The linearised ψ(t+k), k = 1..N_p.
        self.psi = [linear[index : index + self.k] for index in range(0, self.rows, self.k)]

    def at(self, u0: np.ndarray, base: np.ndarray) -> np.ndarray:
        """``base``, then [ψ(u₀), 0, u₀]: exact at u₀ (the slope comes from :meth:`with_slope`)."""
        origin = np.asarray(self.values(u0, base)).ravel()
        return np.concatenate([base, origin, np.zeros(self.rows * self.moves), u0])

    def _point(self, parameters: np.ndarray) -> np.ndarray:
        start = self.n_base + self.rows * (1 + self.moves)
        return parameters[start : start + self.moves]

    def with_slope(self, parameters: np.ndarray) -> np.ndarray:
        """``parameters`` (from :meth:`at`, then anything) with ∂ψ/∂u at their u₀ filled in."""
        base, point = parameters[: self.n_base], self._point(parameters)
        slope = np.asarray(ca.densify(self.slope(point, base))).ravel(order="F")
        filled = parameters.copy()
        start = self.n_base + self.rows
        filled[start : start + slope.size] = slope
        return filled
