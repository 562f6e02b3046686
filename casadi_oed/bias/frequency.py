"""The prediction error of a model structure that may not contain the true system, as
CasADi expressions on a frequency grid.

With the true system y = G0 u + H0 e (var e = σ²), an excitation r and a controller
C_id (u = r − C_id y; C_id = 0 in open loop), S0 = 1/(1 + C_id G0), the prediction
error of the model (G(θ), H(θ)) is

    ε(t, θ) = A_r(q, θ) r(t) + A_e(q, θ) e(t),
    A_r = (G0 − G) S0 / H,      A_e = (1 + C_id G) S0 H0 / H,

(open loop: A_r = (G0 − G)/H, A_e = H0/H), and ψ = −∂ε/∂θ = C_r r + C_e e with
C_r = −∂A_r/∂θ, C_e = −∂A_e/∂θ. Every spectrum below follows from these four
responses; the integrals (1/2π)∫_{−π}^{π} · dω of Hermitian-symmetric integrands are
trapezoidal sums on the half grid ω_j = πj/m, j = 0..m (weights 1/(2m) at the ends,
1/m inside), exact for trigonometric polynomials of degree < 2m and geometrically
convergent for rational spectra (error ~ ρ^{2m}, ρ the pole radius nearest the circle).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..experiment import Plant
from ..information import loop_responses
from ..structures import PolynomialStructure

__all__ = ["ErrorTerms", "LoopGrid", "error_terms", "half_grid"]

Complex = tuple[Any, Any]


def half_grid(m: int) -> tuple[np.ndarray, np.ndarray]:
    """ω_j = πj/m (j = 0..m) and the weights w_j with Σ_j w_j Re f(ω_j) = (1/2π)∫ f dω."""
    omega = np.pi * np.arange(m + 1) / m
    weights = np.full(m + 1, 1.0 / m)
    weights[[0, -1]] = 0.5 / m
    return omega, weights


@dataclass(frozen=True, eq=False)
class LoopGrid:
    """The numeric responses of the true loop on a quadrature grid.

    Attributes
    ----------
    omega, weights : numpy.ndarray, shape (n,)
        The half grid and its quadrature weights (:func:`half_grid`).
    plant, noise : numpy.ndarray, complex
        G0 and H0 on the grid.
    sensitivity, controller_sensitivity : numpy.ndarray, complex
        S0 = 1/(1 + C_id G0) and C_id S0 (1 and 0 in open loop).
    noise_variance : float
        σ².
    """

    omega: np.ndarray
    weights: np.ndarray
    plant: np.ndarray
    noise: np.ndarray
    sensitivity: np.ndarray
    controller_sensitivity: np.ndarray
    noise_variance: float

    @classmethod
    def build(cls, plant: Plant, controller_id: Any, m: int) -> LoopGrid:
        """The true loop of ``plant`` with ``controller_id`` on :func:`half_grid` ``(m)``."""
        omega, weights = half_grid(m)
        g0, h0 = plant.structure.freqresp(plant.theta, omega)
        s0, cs0 = loop_responses(g0, controller_id, omega)
        return cls(omega, weights, g0, h0, s0, cs0, float(plant.noise_variance))

    def input_gain(self) -> np.ndarray:
        """|S0|², the power gain from r to the excitation part of u."""
        return np.abs(self.sensitivity) ** 2

    def output_gain(self) -> np.ndarray:
        """|G0 S0|², the power gain from r to the excitation part of y."""
        return np.abs(self.plant * self.sensitivity) ** 2


def _constant(values: np.ndarray) -> Complex:
    return ca.DM(values.real.reshape(1, -1)), ca.DM(values.imag.reshape(1, -1))


def _mul(x: Complex, y: Complex) -> Complex:
    return x[0] * y[0] - x[1] * y[1], x[0] * y[1] + x[1] * y[0]


def _div(x: Complex, y: Complex) -> Complex:
    norm = y[0] ** 2 + y[1] ** 2
    return (x[0] * y[0] + x[1] * y[1]) / norm, (x[1] * y[0] - x[0] * y[1]) / norm


def _abs2(x: Complex) -> Any:
    return x[0] ** 2 + x[1] ** 2


@dataclass(frozen=True, eq=False)
class ErrorTerms:
    """CasADi expressions of the asymptotic criterion and its second-order statistics.

    All in terms of the symbols θ (k × 1) and Φ_r (1 × n, the excitation spectrum on
    the grid) given to :func:`error_terms`.

    Attributes
    ----------
    criterion : casadi.MX
        V̄(θ) = ½ Ē ε² = ½ (1/2π)∫ (|A_r|² Φ_r + |A_e|² σ²) dω.
    gradient, hessian : casadi.MX
        ∂V̄/∂θ (k × 1) and Ψ = ∂²V̄/∂θ² (k × k).
    gram : casadi.MX
        Ē ψψᵀ = Re (1/2π)∫ (C_r C_rᴴ Φ_r + C_e C_eᴴ σ²) dω.
    score_covariance : casadi.MX
        Q = lim N cov(∂V_N/∂θ) at a stationary point (:mod:`~casadi_oed.bias.asymptotic`).
    residual_variance : casadi.MX
        λ̄ = Ē ε² = 2 V̄.
    plant_real, plant_imag : casadi.MX
        Re and Im of G(θ) on the grid (1 × n).
    """

    criterion: Any
    gradient: Any
    hessian: Any
    gram: Any
    score_covariance: Any
    residual_variance: Any
    plant_real: Any
    plant_imag: Any


def _model_responses(structure: PolynomialStructure, theta: Any, omega: np.ndarray) -> list[Any]:
    """Re G, Im G, Re H, Im H of the structure at symbolic θ on every grid point (1 × n)."""
    # The structure's frequency response, mapped over the grid (one call, n columns).
    mapped = structure._frequency_function.map(omega.size)
    values = mapped(ca.repmat(theta, 1, omega.size), ca.DM(omega.reshape(1, -1)))
    return list(values[:4])


def error_terms(
    structure: PolynomialStructure, loop: LoopGrid, theta: Any, spectrum: Any
) -> ErrorTerms:
    """The criterion, Ψ, Ē ψψᵀ and Q as expressions of θ and Φ_r on ``loop``'s grid.

    Parameters
    ----------
    structure : PolynomialStructure
        The (possibly too simple) model structure.
    loop : LoopGrid
        The true loop on the quadrature grid.
    theta : casadi.MX, shape (k, 1)
    spectrum : casadi.MX or casadi.DM, shape (1, n)
        Φ_r on the grid.
    """
    g_re, g_im, h_re, h_im = _model_responses(structure, theta, loop.omega)
    model, noise_model = (g_re, g_im), (h_re, h_im)
    g0, h0 = _constant(loop.plant), _constant(loop.noise)
    s0, cs0 = _constant(loop.sensitivity), _constant(loop.controller_sensitivity)
    mismatch = (g0[0] - g_re, g0[1] - g_im)
    a_r = _div(_mul(mismatch, s0), noise_model)
    closed = _mul(model, cs0)
    a_e = _div(_mul((s0[0] + closed[0], s0[1] + closed[1]), h0), noise_model)
    sigma2 = loop.noise_variance
    weights = ca.DM(loop.weights.reshape(1, -1))
    phi_eps = _abs2(a_r) * spectrum + _abs2(a_e) * sigma2
    residual_variance = ca.sum2(weights * phi_eps)
    criterion = 0.5 * residual_variance
    hessian, gradient = ca.hessian(criterion, theta)
    # ψ responses C = −∂A/∂θ, as n × k matrices (one row per frequency).
    c_r = [-ca.jacobian(part.T, theta) for part in a_r]
    c_e = [-ca.jacobian(part.T, theta) for part in a_e]
    d_r = (weights * spectrum).T
    d_e = weights.T * sigma2

    def weighted_gram(columns: list[Any], scale: Any) -> Any:
        return sum(ca.mtimes(part.T, part * ca.repmat(scale, 1, part.shape[1])) for part in columns)

    gram = weighted_gram(c_r, d_r) + weighted_gram(c_e, d_e)
    phi_eps_col = phi_eps.T
    term_a = weighted_gram(c_r, d_r * phi_eps_col) + weighted_gram(c_e, d_e * phi_eps_col)
    # Φ_ψε = C_r conj(A_r) Φ_r + C_e conj(A_e) σ², row by row.
    cross = _add(_scale_rows(c_r, a_r, spectrum.T), _scale_rows(c_e, a_e, sigma2))
    w_col = weights.T
    term_b = ca.mtimes(cross[0].T, cross[0] * ca.repmat(w_col, 1, cross[0].shape[1])) - ca.mtimes(
        cross[1].T, cross[1] * ca.repmat(w_col, 1, cross[1].shape[1])
    )
    return ErrorTerms(
        criterion=criterion,
        gradient=gradient,
        hessian=hessian,
        gram=gram,
        score_covariance=term_a + term_b,
        residual_variance=residual_variance,
        plant_real=g_re,
        plant_imag=g_im,
    )


def _scale_rows(columns: list[Any], response: Complex, scale: Any) -> Complex:
    """(C_re + j C_im) ∘ conj(A) · scale, each row of C by its frequency's value."""
    k = columns[0].shape[1]
    a_re = ca.repmat(response[0].T, 1, k)
    a_im = ca.repmat(response[1].T, 1, k)
    s = ca.repmat(scale, 1, k) if not isinstance(scale, float) else scale
    real = (columns[0] * a_re + columns[1] * a_im) * s
    imag = (columns[1] * a_re - columns[0] * a_im) * s
    return real, imag


def _add(x: Complex, y: Complex) -> Complex:
    return x[0] + y[0], x[1] + y[1]
