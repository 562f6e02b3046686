"""Costs and constraints of least costly experiment design (Bombois (2013) §7.2–7.4).

Each constraint is a small object with two faces:

* ``build(context)`` — cvxpy constraints affine in the spectrum coefficients,
  written with cvxpy ``Parameter`` objects for everything that depends on
  θ_init, plus an ``update(context)`` that refreshes those numbers, so a design
  problem is compiled once and re-solved for new θ_init (DPP);
* ``check(context, information)`` — an independent a-posteriori verification of
  the designed P⁻¹, e.g. with the exact worst-case tool of Bombois (2013) §6.3 on a grid
  ten times denser, returning the margin and the frequencies where it fails.

The interface lives in :mod:`~casadi_oed.design.base` and the robust-performance
constraint (7.5)–(7.6) in :mod:`~casadi_oed.design.robust_performance`; both are
re-exported here, so ``casadi_oed.design.constraints`` names every constraint.

The design works in whitened parameter coordinates θ = θ_init + T δ, in which
the reference information is the identity (docs/conventions.rst, "Numerics"), so every LMI is
well scaled even for the lightly damped Landau plant. ``context.transform`` is
T and ``context.information`` the whitened X̃ = Tᵀ P⁻¹ T (a cvxpy expression).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import (
    as_flag,
    as_float_array,
    as_number,
    check_fields,
    check_positive_semidefinite,
    known_fields,
    number,
)
from ..errors import InputError, InputTypeError
from ..information import excitation_responses, loop_responses, periodic_mean
from ..uncertainty import chi2_quantile
from .base import SEED_RADIUS_FACTOR, ConstraintCheck, DesignConstraint
from .compiled import FrequencySlots, assign
from .grid import FrequencyBound, dense_grid, failing_peaks, local_peak
from .robust_performance import RobustPerformanceConstraint

__all__ = [
    "SEED_RADIUS_FACTOR",
    "ApplicationConstraint",
    "ConstraintCheck",
    "DesignConstraint",
    "ExcitationCost",
    "PowerBound",
    "RobustPerformanceConstraint",
    "WeightedVarianceConstraint",
]


_SIGNALS = ("r", "u", "y")


@known_fields
@dataclass
class ApplicationConstraint(DesignConstraint):
    """Application (Taylor) constraint (7.7) in Bombois (2013)'s convention (9.8)–(9.9).

    V(θ) ≈ ½ (θ−θ̂)ᵀ V'' (θ−θ̂) ≤ γ on U  ⇔  P⁻¹ ⪰ χ²_α(k)/(2γ) · V''.

    MOOSE2 (and case C4) put γ in the numerator, N I_F ⪰ γ χ²_α/2 · V'': use
    :meth:`moose2` for that convention.

    Parameters
    ----------
    hessian : array_like, shape (k, k)
        V'' at θ_init (symmetric PSD); :meth:`from_cost` computes it with CasADi.
    gamma : float
        Allowed degradation of the application cost.
    alpha : float
        Probability level.
    """

    hessian: Any
    gamma: float
    alpha: float = 0.95
    name: str = "application"

    def __post_init__(self) -> None:
        hessian = check_positive_semidefinite(self.hessian, "hessian")
        self.gamma = as_number(self.gamma, "gamma", lower=0.0, lower_open=True)
        self.hessian = hessian
        chi2_quantile(self.alpha, 1)

    @classmethod
    def moose2(cls, hessian: Any, gamma: float, alpha: float = 0.95) -> ApplicationConstraint:
        """P⁻¹ ⪰ γ χ²_α(k)/2 · V'' (MOOSE2's convention, γ multiplying)."""
        return cls(hessian, 1.0 / gamma, alpha, name="application (MOOSE2 convention)")

    @classmethod
    def from_cost(
        cls, cost: Any, theta: Any, gamma: float, alpha: float = 0.95
    ) -> ApplicationConstraint:
        """Hessian V''(θ) of a CasADi cost ``cost`` (a ``casadi.Function`` of θ) by AD."""
        import casadi as ca

        if not isinstance(cost, ca.Function):
            raise InputTypeError(f"cost must be a casadi.Function of θ, got {type(cost).__name__}")
        theta = as_float_array(theta, "theta")
        symbol = ca.SX.sym("theta", theta.size)
        hessian, _ = ca.hessian(cost(symbol), symbol)
        return cls(np.array(ca.Function("hessian", [symbol], [hessian])(theta)), gamma, alpha)

    def requirement(self, k: int) -> np.ndarray:
        """R = χ²_α(k)/(2γ) V'': the constraint is P⁻¹ ⪰ R."""
        if self.hessian.shape != (k, k):
            raise InputError(
                f"hessian must be {k}x{k} for this structure, got {self.hessian.shape}"
            )
        return chi2_quantile(self.alpha, k) / (2.0 * self.gamma) * self.hessian

    def build(self, context: Any) -> list[cp.Constraint]:
        self._parameter = context.data(self._white_requirement(context), symmetric=True)
        return [context.information - self._parameter >> 0]

    def _white_requirement(self, context: Any) -> np.ndarray:
        transform = context.transform
        value = transform.T @ self.requirement(context.structure.n_params) @ transform
        return 0.5 * (value + value.T)

    def update(self, context: Any) -> None:
        self._parameter.value = self._white_requirement(context)

    def check(self, context: Any, information: np.ndarray) -> ConstraintCheck:
        requirement = self.requirement(len(information))
        root = np.linalg.cholesky(information)
        scaled = np.linalg.solve(root, np.linalg.solve(root, requirement).T)
        largest = float(np.linalg.eigvalsh(0.5 * (scaled + scaled.T)).max())
        return ConstraintCheck(self.name, largest, largest <= 1.0 + 1e-6)


@known_fields
@dataclass
class WeightedVarianceConstraint(DesignConstraint):
    """|W(ω)|² Λ_G(ω)ᴴ P_θ Λ_G(ω) ≤ γ², the frequency-wise variance of G (MOOSE2's
    "quality" constraint; Jansson & Hjalmarsson 2005).

    By a Schur complement on the real and imaginary parts V = [Re Λ_G, Im Λ_G]:
    [[Z, Vᵀ], [V, P⁻¹]] ⪰ 0 with tr Z ≤ γ²/|W|², per frequency.

    Parameters
    ----------
    weight : number, control.TransferFunction, (num, den), callable or array_like
        W; a system or a callable is evaluated exactly wherever the check and the
        refinement look; values on ``values_omega`` are interpolated in
        (log ω, log |W|) (:mod:`~casadi_oed.design.grid`).
    gamma : number, system, callable or array_like
        γ(ω), in the same forms.
    omega : array_like
        Frequencies (rad/sample) where the constraint is imposed.
    name : str
    values_omega : array_like, optional
        The grid of array values (default ``omega``).
    """

    weight: Any
    gamma: Any
    omega: Any
    name: str = "weighted variance"
    values_omega: Any = None

    def __post_init__(self) -> None:
        self.omega = as_float_array(np.atleast_1d(self.omega), "omega")
        gamma = self._functions()[1]  # (also validates the weight)
        if gamma.kind in ("constant", "values"):
            self.gamma = gamma.value

    def _functions(self) -> tuple[FrequencyBound, FrequencyBound]:
        grid = self.omega if self.values_omega is None else self.values_omega
        weight = FrequencyBound(self.weight, grid, "weight", allow_zero=True)
        return weight, FrequencyBound(self.gamma, grid, "gamma")

    def _bounds(self, omega: np.ndarray) -> np.ndarray:
        weight, gamma = self._functions()
        return gamma.on(omega) ** 2 / np.maximum(weight.on(omega) ** 2, 1e-300)

    def build(self, context: Any) -> list[cp.Constraint]:
        gradients = self._scaled_gradients(context)
        used = len(gradients)
        count = used + context.spare_frequencies
        # Spare slots hold a copy of the first block until refinement fills them.
        values = [gradients[i] if i < used else gradients[0] for i in range(count)]
        self._parameters = [context.data(value) for value in values]
        constraints, owned = [], []
        for parameter in self._parameters:
            slack = cp.Variable((2, 2), symmetric=True)
            owned.append([(slack, None)])
            block = cp.bmat([[slack, parameter.T], [parameter, context.information]])
            constraints += [block >> 0, cp.trace(slack) <= 1.0]
        self.slots = FrequencySlots(owned, used)
        return constraints

    def _scaled_gradients(self, context: Any) -> list[np.ndarray]:
        # Dividing V by the bound's square root puts every block on the scale of 1.
        gradient, _ = context.structure.gradients(context.theta, self.omega)
        roots = np.sqrt(self._bounds(self.omega))
        return [
            context.transform.T @ np.column_stack([gradient[i].real, gradient[i].imag]) / roots[i]
            for i in range(self.omega.size)
        ]

    def update(self, context: Any) -> None:
        self.load_grid(context, self)

    def family(self) -> Any:
        """Weight, bound and grid all enter as Parameter values (:meth:`load_grid`)."""
        return type(self).__qualname__

    def load_grid(self, context: Any, constraint: WeightedVarianceConstraint) -> None:
        """Write the blocks of ``constraint`` (this one on a refined grid) into the slots."""
        values = constraint._scaled_gradients(context)
        if len(values) > len(self._parameters):
            raise InputError(f"{len(values)} frequencies do not fit {len(self._parameters)} slots")
        for i, parameter in enumerate(self._parameters):
            assign(parameter, values[i] if i < len(values) else values[0])
        self.slots.active = len(values)

    def check(self, context: Any, information: np.ndarray) -> ConstraintCheck:
        dense = dense_grid(self.omega)
        covariance = np.linalg.inv(information)

        def ratio_at(grid: np.ndarray) -> np.ndarray:
            gradient, _ = context.structure.gradients(context.theta, grid)
            variance = np.einsum("wi,ij,wj->w", gradient.conj(), covariance, gradient).real
            return variance / self._bounds(grid)

        ratio = ratio_at(dense)
        # Peaks are narrow near resonances: locate the largest one (and every violated
        # one) between dense points, as the robust-performance check does.
        step = dense[1] - dense[0] if dense.size > 1 else 0.0
        candidates = np.unique(np.append(failing_peaks(dense, ratio), dense[np.argmax(ratio)]))
        located = np.array([local_peak(ratio_at, w, step, dense[0], dense[-1]) for w in candidates])
        peaks = ratio_at(located)
        failing = located[peaks > 1.0 + 1e-6]
        margin = float(np.sqrt(max(ratio.max(), peaks.max())))
        return ConstraintCheck(self.name, margin, failing.size == 0, failing)

    def add_frequencies(self, omega: np.ndarray) -> WeightedVarianceConstraint:
        grid = np.unique(np.concatenate([self.omega, omega]))
        # W and γ keep their original form (a transfer function stays exact).
        values_omega = self.omega if self.values_omega is None else self.values_omega
        return WeightedVarianceConstraint(self.weight, self.gamma, grid, self.name, values_omega)


def _signal_responses(context: Any, signal: str, omega: np.ndarray) -> tuple[np.ndarray, Any]:
    """|r → signal|² and σ²|e → signal|² on a grid, for the context's setting."""
    if signal == "r":
        return np.ones_like(omega), np.zeros_like(omega)
    responses = excitation_responses(
        context.structure, context.theta, context.controller_id, omega, context.setting
    )
    plant, noise = context.structure.freqresp(context.theta, omega)
    sensitivity, controller_sensitivity = loop_responses(plant, context.controller_id, omega)
    if signal == "u":
        excitation, disturbance = responses["u_r"], controller_sensitivity * noise
    else:
        excitation, disturbance = responses["y_r"], sensitivity * noise
    return np.abs(excitation) ** 2, context.noise_variance * np.abs(disturbance) ** 2


@known_fields
@dataclass
class PowerBound(DesignConstraint):
    """Power of r, u or y at most ``upper`` (two-sided power, (1/2π)∫Φ dω).

    The excitation-induced part is affine in Φ_r; with ``include_noise`` the
    power the noise causes in the same loop is added (what an actuator or a
    product-quality limit sees).
    """

    signal: str
    upper: float
    include_noise: bool = True
    name: str = "power bound"

    def __post_init__(self) -> None:
        if self.signal not in _SIGNALS:
            raise InputError(f"signal must be one of {_SIGNALS}, got {self.signal!r}")
        self.upper = as_number(self.upper, "upper", lower=0.0, lower_open=True)
        self.include_noise = as_flag(self.include_noise, "include_noise")
        self.name = f"power of {self.signal} <= {self.upper:g}"

    def _terms(self, context: Any) -> tuple[np.ndarray, float]:
        linear = context.spectrum.linear_map(
            lambda omega: _signal_responses(context, self.signal, omega)[0]
        )
        noise = 0.0
        if self.include_noise and self.signal != "r":
            noise = float(
                periodic_mean(lambda omega: _signal_responses(context, self.signal, omega)[1])
            )
        return linear, noise

    def build(self, context: Any) -> list[cp.Constraint]:
        linear, noise = self._terms(context)
        self._linear, self._offset = context.data(linear), context.data(np.array(noise))
        return [self._linear @ context.coefficients + self._offset <= self.upper]

    def update(self, context: Any) -> None:
        linear, noise = self._terms(context)
        self._linear.value, self._offset.value = linear, noise

    def power(self, context: Any, coefficients: np.ndarray) -> float:
        """The signal's power for given spectrum coefficients."""
        linear, noise = self._terms(context)
        return float(linear @ coefficients + noise)

    def check(self, context: Any, information: np.ndarray) -> ConstraintCheck:
        value = self.power(context, context.solution)
        return ConstraintCheck(
            self.name,
            value / self.upper,
            value <= self.upper * (1 + 1e-6),
            details={"power": value},
        )


@known_fields
@dataclass(frozen=True)
class ExcitationCost:
    """J_r = β_y P_{y_r} + β_u P_{u_r} + β_r P_r, (7.2)–(7.3).

    With the closed loop of Fig. 6.1, y_r = G0 S_id r and u_r = S_id r; in open
    loop and with stealth excitation y_r = G0 r, u_r = r.
    """

    beta_y: float = 1.0
    beta_u: float = 0.0
    beta_r: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, dict.fromkeys(("beta_y", "beta_u", "beta_r"), number(lower=0.0)))
        weights = (self.beta_y, self.beta_u, self.beta_r)
        if sum(weights) == 0:
            raise InputError(f"beta_y, beta_u, beta_r must be >= 0, not all 0, got {weights}")

    @classmethod
    def excitation_power(cls) -> ExcitationCost:
        """The power of r."""
        return cls(0.0, 0.0, 1.0)

    @classmethod
    def input_power(cls) -> ExcitationCost:
        """The power of u_r (= power of r in open loop)."""
        return cls(0.0, 1.0, 0.0)

    @classmethod
    def output_power(cls) -> ExcitationCost:
        """The power of y_r."""
        return cls(1.0, 0.0, 0.0)

    def weights(self, context: Any, omega: np.ndarray) -> np.ndarray:
        """β_y|y_r/r|² + β_u|u_r/r|² + β_r on a grid."""
        responses = excitation_responses(
            context.structure, context.theta, context.controller_id, omega, context.setting
        )
        return (
            self.beta_y * np.abs(responses["y_r"]) ** 2
            + self.beta_u * np.abs(responses["u_r"]) ** 2
            + self.beta_r
        )

    def linear(self, context: Any) -> np.ndarray:
        """The cost as a linear function of the spectrum coefficients."""
        return context.spectrum.linear_map(lambda omega: self.weights(context, omega))

    def to_dict(self) -> dict[str, float]:
        """JSON-ready dict."""
        return {"beta_y": self.beta_y, "beta_u": self.beta_u, "beta_r": self.beta_r}
