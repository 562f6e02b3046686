"""The information matrix P_θ⁻¹ of an experiment, (6.6), and its data-based twin.

    P_θ⁻¹ = N/σ_e² · (1/2π)∫ F_r F_rᴴ Φ_r dω + N · (1/2π)∫ F_v F_vᴴ dω,
    F_r = S_id Λ_G / H0,   F_v = Λ_H / H0 − C_id S_id Λ_G,

integrals over [−π, π], Φ_r two-sided (white noise of variance σ² has Φ = σ²).
Open loop is C_id = 0 (then F_r = Λ_G/H0, F_v = Λ_H/H0). The result is the
information of all N samples, not per sample.

The integrands are smooth and 2π-periodic, so the trapezoidal rule on a uniform
grid converges geometrically (error ~ ρ^n for the pole radius ρ closest to the
unit circle); the grid is doubled until two successive values agree to
``rtol``. :func:`information_from_data` is the time-domain counterpart
Σ ψψᵀ/σ_e² used to verify (6.6) and inside :func:`casadi_oed.identify`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .checks import as_float_array
from .errors import InputError, InputTypeError, SolverError
from .experiment import Dataset, Experiment
from .models import check_dimensions
from .polynomials import polynomial_on_circle, tf_to_polynomials
from .structures import PolynomialStructure

__all__ = [
    "check_experiment",
    "evaluate_spectrum",
    "excitation_responses",
    "information_from_data",
    "information_matrix",
    "loop_responses",
    "periodic_mean",
]

_MIN_GRID = 512
_MAX_GRID = 2**20


def loop_responses(
    plant_response: np.ndarray, controller_id: Any, omega: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """S = 1/(1 + C G) and C S on a grid, finite even where C has a pole (integrators).

    Evaluated as Dc/(Dc + G Nc) and Nc/(Dc + G Nc) with C = Nc/Dc.
    """
    if controller_id is None:
        return np.ones_like(plant_response), np.zeros_like(plant_response)
    numerator, denominator = tf_to_polynomials(controller_id, "controller_id")
    nc, dc = polynomial_on_circle(numerator, omega), polynomial_on_circle(denominator, omega)
    characteristic = dc + plant_response * nc
    return dc / characteristic, nc / characteristic


def evaluate_spectrum(spectrum: Any, omega: np.ndarray) -> np.ndarray:
    """Φ_r(ω) on a grid from a number (white noise) or a callable; checked ≥ 0."""
    if isinstance(spectrum, int | float | np.integer | np.floating):
        values = np.full(omega.shape, float(spectrum))
    elif callable(spectrum):
        values = np.broadcast_to(np.asarray(spectrum(omega), dtype=float), omega.shape)
    else:
        raise InputTypeError(
            f"spectrum must be a number (white-noise variance) or a callable Phi_r(omega), "
            f"got {type(spectrum).__name__}"
        )
    if not np.all(np.isfinite(values)):
        raise InputError("spectrum returned NaN or infinite values")
    if values.min() < -1e-12 * max(1.0, np.abs(values).max()):
        raise InputError(f"spectrum must be >= 0 at every frequency, minimum {values.min():.3g}")
    return np.clip(values, 0.0, None)


def excitation_responses(
    structure: PolynomialStructure,
    theta: np.ndarray,
    controller_id: Any,
    omega: np.ndarray,
    setting: str = "closed",
) -> dict[str, np.ndarray]:
    """Frequency responses behind (6.6) and the cost (7.3), on a grid.

    Returns a dict with ``excitation`` F_r (n, k), ``noise`` F_v (n, k) and the
    responses from r to the excitation-induced signals ``u_r``, ``y_r`` (n,):

    * ``"closed"``: F_r = S Λ_G/H, F_v = Λ_H/H − C S Λ_G, u_r = S r, y_r = G S r;
    * ``"open"``: C = 0;
    * ``"stealth"`` (Bombois (2013) §7.4): r reaches the plant in open loop, F̄_r = Λ_G/H,
      u_r = r, y_r = G r, while the noise part M_e is that of the loop without
      excitation (zero if no LTI controller is given: M_e ⪰ 0 may be neglected).
    """
    plant, noise = structure.freqresp(theta, omega)
    plant_gradient, noise_gradient = structure.gradients(theta, omega)
    sensitivity, controller_sensitivity = loop_responses(plant, controller_id, omega)
    disturbance = noise_gradient / noise[:, None] - controller_sensitivity[:, None] * plant_gradient
    if setting == "stealth":
        sensitivity = np.ones_like(plant)
        if controller_id is None:
            disturbance = np.zeros_like(disturbance)
    return {
        "excitation": (sensitivity / noise)[:, None] * plant_gradient,
        "noise": disturbance,
        "u_r": sensitivity,
        "y_r": plant * sensitivity,
    }


def periodic_mean(
    integrand: Callable[[np.ndarray], np.ndarray], rtol: float = 1e-11, what: str = "(6.6)"
) -> np.ndarray:
    """(1/2π)∫_{−π}^{π} f(ω) dω for a smooth 2π-periodic ``integrand``.

    ``integrand(omega)`` returns the values at every grid point, shape (n, ...).

    Trapezoidal rule on a uniform grid, doubled from 512 points until two
    successive results agree to ``rtol`` (geometric convergence for functions
    analytic in an annulus around the unit circle).
    """
    n_grid, previous = _MIN_GRID, None
    while n_grid <= _MAX_GRID:
        omega = -np.pi + 2.0 * np.pi * np.arange(n_grid) / n_grid
        value = np.asarray(integrand(omega)).real.mean(axis=0)
        if previous is not None:
            change = np.linalg.norm(value - previous)
            if change <= rtol * max(np.linalg.norm(value), 1e-300):
                return value
        previous, n_grid = value, 2 * n_grid
    raise SolverError(
        f"quadrature of {what} did not reach rtol={rtol} on {_MAX_GRID} points "
        "(a pole on or extremely close to the unit circle?)",
        solver="trapezoidal-quadrature",
        status="not_converged",
    )


def information_matrix(
    experiment: Experiment,
    spectrum: float | Callable[[np.ndarray], np.ndarray],
    *,
    rtol: float = 1e-11,
) -> np.ndarray:
    """P_θ⁻¹ of an N-sample experiment with excitation spectrum Φ_r, (6.6).

    Parameters
    ----------
    experiment : Experiment
        Structure, θ (θ0, or θ_init in design), σ_e² > 0, N, C_id and the
        setting: ``"closed"`` with a C_id, ``"open"`` without, ``"stealth"`` the
        stealth excitation of Bombois (2013) §7.4 (P⁻¹ = N/σ² ∫ F̄_r F̄_rᴴ Φ_r + M_e).
    spectrum : float or callable
        Φ_r(ω) (two-sided, ω in rad/sample, evaluated on [−π, π)); a number is
        white noise of that variance.
    rtol : float
        Relative accuracy of the quadrature (grid doubled until met).

    Returns
    -------
    numpy.ndarray, shape (k, k)
        The information matrix (symmetric).

    Raises
    ------
    InputTypeError
        If ``experiment`` is not an Experiment of a polynomial structure.
    InputError
        If the experiment has no N.
    SolverError
        If the quadrature does not reach ``rtol`` on 2²⁰ points.
    """
    experiment = check_experiment(experiment)
    n_samples = experiment.require_samples("information_matrix")
    if spectrum is None:
        raise InputError("spectrum is required: Φ_r as a number (white) or a callable of ω")
    structure, variance = experiment.structure, experiment.noise_variance

    def integrand(omega: np.ndarray) -> np.ndarray:
        responses = excitation_responses(
            structure, experiment.theta, experiment.controller_id, omega, experiment.setting
        )
        excitation, disturbance = responses["excitation"], responses["noise"]
        weights = evaluate_spectrum(spectrum, omega) / variance
        return np.einsum("w,wi,wj->wij", weights, excitation, excitation.conj()) + np.einsum(
            "wi,wj->wij", disturbance, disturbance.conj()
        )

    per_sample = periodic_mean(integrand, rtol)
    return n_samples * 0.5 * (per_sample + per_sample.T)


def check_experiment(experiment: Any, name: str = "experiment") -> Experiment:
    """``experiment`` as an :class:`Experiment` of a polynomial structure, or an error."""
    if not isinstance(experiment, Experiment):
        raise InputTypeError(
            f"{name} must be a casadi_oed.Experiment (Experiment(structure, theta, "
            f"noise_variance, n_samples, controller_id=...) or Experiment.from_estimate), "
            f"got {type(experiment).__name__}"
        )
    experiment.structure  # noqa: B018 -- raises for a model without G and H
    return experiment


def information_from_data(
    structure: PolynomialStructure, theta: Any, data: Dataset, noise_variance: float
) -> np.ndarray:
    """Σ_t ψ(t, θ) ψ(t, θ)ᵀ / σ_e², the sample information of a data set (cf. (6.7))."""
    theta = structure.check_theta(theta)
    check_dimensions(structure, "structure", data, "data")
    noise_variance = float(as_float_array(noise_variance, "noise_variance", ndim=0))
    if noise_variance <= 0:
        raise InputError(f"noise_variance must be > 0, got {noise_variance}")
    _, psi = structure.prediction_error_and_gradient(theta, data.u, data.y)
    return psi.T @ psi / noise_variance
