"""The modelling-error cost of interval i and its Hessian, Bombois (2013) (9.6)–(9.9).

    V(θ, θ̂) = σ_e² ‖ H(θ)/(1 + C(G(θ)) G(θ)) − H(θ)/(1 + C(G(θ̂)) G(θ)) ‖²₂      (9.7)

is the output power lost because the loop runs C(M_i) = C(G(θ̂)) instead of the
ideal C(G(θ)) of the fixed design rule C(·) (:mod:`~casadi_oed.iterative.rules`).
V(θ̂, θ̂) = 0 and ∇V(θ̂, θ̂) = 0, so the second-order Taylor expansion of (9.8)
needs the Hessian V''(θ̂) = ∂²V/∂θ² at θ = θ̂ only, and the bound V < γ on U is
the LMI (9.9): P⁻¹ ⪰ χ²_α(k)/(2γ) · V'' (the convention of Bombois (2013) (9.8)–(9.9)).

The design rule (a Nelder–Mead minimax) cannot be differentiated by CasADi. At θ̂
the residual Δ(ω, θ̂) = 0, so V''(θ̂) = 2σ_e² (1/2π)∫ Re(∂Δᴴ ∂Δ) dω depends on the
*first* derivatives of the rule's gains c(θ) only (the Gauss–Newton form is
exact there). :class:`ModellingErrorCost` therefore builds, in CasADi, V with the
rule replaced by its linearisation c(θ̂) + ∂c/∂θ (θ − θ̂) (∂c/∂θ by central
differences, :meth:`ControllerRule.gain_jacobian`); this V agrees with (9.7) to
second order at θ̂ and CasADi's Hessian of it is V''(θ̂). The H₂ norm is the
mean over a uniform grid of the circle (exponentially accurate for the stable
rational integrand). :meth:`ModellingErrorCost.exact` evaluates (9.7) with the
rule itself, re-run at θ (what the tests difference).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..checks import as_float_array
from ..errors import InputTypeError
from ..experiment import Plant
from ..information import periodic_mean
from ..polynomials import controller_response, polynomial_on_circle, tf_to_polynomials
from ..structures import PolynomialStructure
from .rules import (
    ControllerRule,
    check_integer,
    check_open_unit,
    check_positive,
    check_structure,
)

__all__ = ["ModellingErrorCost", "modelling_error"]

_LETTERS = ("a", "b", "c", "d", "f")


def _symbolic_polynomials(structure: PolynomialStructure, theta: Any) -> dict[str, list[Any]]:
    """a, b (with its nk zeros), c, d, f of θ as lists of (symbolic) coefficients."""
    polys: dict[str, list[Any]] = {}
    start = 0
    for letter in _LETTERS:
        count = getattr(structure, f"n{letter}")
        free = [theta[start + i] for i in range(count)]
        start += count
        polys[letter] = [0.0] * structure.nk + free if letter == "b" else [1.0, *free]
    return polys


def _convolve(x: list[Any], y: list[Any]) -> list[Any]:
    out: list[Any] = [0.0] * (len(x) + len(y) - 1)
    for i, xi in enumerate(x):
        for j, yj in enumerate(y):
            out[i + j] = out[i + j] + xi * yj
    return out


class _Circle:
    """z⁻¹ polynomials with symbolic coefficients evaluated on a uniform grid of the circle."""

    def __init__(self, n_grid: int) -> None:
        self.omega = 2.0 * np.pi * np.arange(n_grid) / n_grid

    def __call__(self, coefficients: list[Any]) -> tuple[Any, Any]:
        lags = np.arange(len(coefficients))
        cos = ca.DM(np.cos(np.outer(self.omega, lags)))
        sin = ca.DM(np.sin(np.outer(self.omega, lags)))
        vector = ca.vertcat(*coefficients)
        return ca.mtimes(cos, vector), -ca.mtimes(sin, vector)


def _mul(x: tuple[Any, Any], y: tuple[Any, Any]) -> tuple[Any, Any]:
    return x[0] * y[0] - x[1] * y[1], x[0] * y[1] + x[1] * y[0]


def _div(x: tuple[Any, Any], y: tuple[Any, Any]) -> tuple[Any, Any]:
    scale = y[0] ** 2 + y[1] ** 2
    return (x[0] * y[0] + x[1] * y[1]) / scale, (x[1] * y[0] - x[0] * y[1]) / scale


def _sensitivity_difference(
    structure: PolynomialStructure,
    theta: np.ndarray,
    ideal: tuple[np.ndarray, np.ndarray],
    actual: tuple[np.ndarray, np.ndarray],
    omega: np.ndarray,
) -> np.ndarray:
    """H(θ)[S(C_ideal, G(θ)) − S(C_actual, G(θ))] on ``omega`` (controller responses given)."""
    p = structure.polynomials(theta)
    plant_den = polynomial_on_circle(np.convolve(p["a"], p["f"]), omega)
    plant_num = polynomial_on_circle(p["b"], omega)
    noise = polynomial_on_circle(p["c"], omega) / polynomial_on_circle(
        np.convolve(p["a"], p["d"]), omega
    )

    def sensitivity(pair: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        num, den = pair
        return den * plant_den / (den * plant_den + num * plant_num)

    return noise * (sensitivity(ideal) - sensitivity(actual))


def modelling_error(plant: Plant, ideal_controller: Any, controller: Any) -> float:
    """σ_e² ‖H0 (S(C_ideal, G0) − S(C, G0))‖²₂: the V_i of (9.6) on the true system.

    Parameters
    ----------
    plant : Plant
        The true system (θ0, σ_e²).
    ideal_controller : control.TransferFunction or (num, den)
        C(G0), the rule applied to the true plant.
    controller : control.TransferFunction or (num, den)
        C(M_i), the controller the loop runs.

    Returns
    -------
    float
        The power (two-sided, (1/2π)∫ dω) by adaptive quadrature.
    """
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant must be a casadi_oed.Plant, got {type(plant).__name__}")
    tf_to_polynomials(ideal_controller, "ideal_controller")
    tf_to_polynomials(controller, "controller")

    def integrand(omega: np.ndarray) -> np.ndarray:
        delta = _sensitivity_difference(
            plant.structure,
            plant.theta,
            controller_response(ideal_controller, omega),
            controller_response(controller, omega),
            omega,
        )
        return np.abs(delta) ** 2

    return plant.noise_variance * float(periodic_mean(integrand, what="the cost (9.6)"))


class ModellingErrorCost:
    """V(θ, θ̂) of (9.7) around the model θ̂, its CasADi Hessian V''(θ̂) for (9.8)–(9.9).

    Parameters
    ----------
    structure : PolynomialStructure
    theta_hat : array_like
        θ̂_i, the current model.
    noise_variance : float
        σ_e² (an estimate).
    rule : ControllerRule
        The fixed design rule C(·).
    n_grid : int
        Points of the uniform grid of the circle for the H₂ norm.
    step : float
        Relative step of the central differences of the gains.

    Attributes
    ----------
    n_grid, step : int, float
        As given (a redesign of the iterative scheme builds its V'' with the same).
    gains, gain_jacobian : numpy.ndarray
        c(θ̂) and ∂c/∂θ(θ̂).
    function : casadi.Function
        θ ↦ V with the linearised rule (equal to (9.7) to second order at θ̂).
    """

    def __init__(
        self,
        structure: PolynomialStructure,
        theta_hat: Any,
        noise_variance: float,
        rule: ControllerRule,
        *,
        n_grid: int = 1024,
        step: float = 1e-3,
    ) -> None:
        self.structure = check_structure(structure)
        self.theta_hat = structure.check_theta(theta_hat, "theta_hat")
        self.noise_variance = check_positive(noise_variance, "noise_variance")
        if not isinstance(rule, ControllerRule):
            raise InputTypeError(f"rule must be a ControllerRule, got {type(rule).__name__}")
        self.rule = rule
        self.n_grid = check_integer(n_grid, "n_grid", 16)
        self.step = check_open_unit(step, "step")
        self.gains, self.gain_jacobian = rule.gain_jacobian(structure, self.theta_hat, step)
        self.function = self._build()

    def _build(self) -> ca.Function:
        structure, k = self.structure, self.structure.n_params
        theta = ca.SX.sym("theta", k)
        circle = _Circle(self.n_grid)
        p = _symbolic_polynomials(structure, theta)
        plant_den = circle(_convolve(p["a"], p["f"]))
        plant_num = circle(p["b"])
        noise = _div(circle(p["c"]), circle(_convolve(p["a"], p["d"])))
        linear = ca.DM(self.gains) + ca.mtimes(
            ca.DM(self.gain_jacobian), theta - ca.DM(self.theta_hat)
        )
        controller_den = circle(list(self.rule.denominator))
        loop_den = _mul(controller_den, plant_den)

        def sensitivity(numerator: list[Any]) -> tuple[Any, Any]:
            characteristic = _mul(circle(numerator), plant_num)
            total = (loop_den[0] + characteristic[0], loop_den[1] + characteristic[1])
            return _div(loop_den, total)

        ideal = sensitivity([linear[i] for i in range(self.gains.size)])
        actual = sensitivity([float(g) for g in self.gains])
        delta = _mul(noise, (ideal[0] - actual[0], ideal[1] - actual[1]))
        value = self.noise_variance * ca.sum1(delta[0] ** 2 + delta[1] ** 2) / self.n_grid
        hessian, gradient = ca.hessian(value, theta)
        return ca.Function(
            "modelling_error_cost",
            [theta],
            [value, gradient, hessian],
            ["theta"],
            ["V", "gradient", "hessian"],
        )

    def __call__(self, theta: Any) -> float:
        """V(θ, θ̂) with the linearised rule (the CasADi function)."""
        theta = self.structure.check_theta(theta)
        return float(self.function(theta)[0])

    @property
    def hessian(self) -> np.ndarray:
        """V''(θ̂) (k × k, symmetric PSD; zero rows for parameters C(·) ignores, e.g. H's)."""
        value = np.array(self.function(self.theta_hat)[2])
        return 0.5 * (value + value.T)

    def exact(self, theta: Any) -> float:
        """(9.7) with the rule itself re-run at θ (started from c(θ̂))."""
        theta = self.structure.check_theta(as_float_array(theta, "theta"))
        ideal = self.rule.gains(self.structure, theta, start=self.gains)
        omega = 2.0 * np.pi * np.arange(self.n_grid) / self.n_grid
        den = np.asarray(self.rule.denominator, dtype=float)

        def pair(gains: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return polynomial_on_circle(gains, omega), polynomial_on_circle(den, omega)

        delta = _sensitivity_difference(self.structure, theta, pair(ideal), pair(self.gains), omega)
        return self.noise_variance * float(np.mean(np.abs(delta) ** 2))
