"""Monte Carlo validation of a design: how often does the identified model meet the requirement?

Each run realises the designed excitation (Gaussian: white noise through the
spectral factor of the MA spectrum), simulates the true system, identifies the
structure (:func:`~casadi_oed.bias.identify_batch`, all runs at once) and checks
J(G(θ̂_N), C, ω) ≤ γ(ω) on the dense grid of the requirement. The validation rate
p̂ over R runs has the standard error √(p̂(1 − p̂)/R).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import lfilter

from ..checks import as_count
from ..criteria import Criterion
from ..design.grid import dense_grid
from ..errors import InputError, InputTypeError
from ..experiment import Plant, closed_loop_polynomials
from ..spectra import DesignedSpectrum, MASpectrum
from ..structures import PolynomialStructure
from .asymptotic import asymptotic_model, measure_ratio
from .batch import BatchEstimates, identify_batch
from .requirement import Requirement

__all__ = ["ValidationRate", "simulate_records", "validation_rate"]


@dataclass(frozen=True, eq=False)
class ValidationRate:
    """The outcome of :func:`validation_rate`.

    Attributes
    ----------
    passed_runs, n_runs : int
    worst : numpy.ndarray, shape (R,)
        max_ω J(θ̂_N, ω)/γ(ω) of each run (≤ 1: validated).
    estimates : BatchEstimates
    alpha : float
        The probability the requirement asks for.
    """

    passed_runs: int
    n_runs: int
    worst: np.ndarray
    estimates: BatchEstimates
    alpha: float

    @property
    def rate(self) -> float:
        """p̂, the fraction of validated runs."""
        return self.passed_runs / self.n_runs

    @property
    def standard_error(self) -> float:
        """√(p̂(1 − p̂)/R)."""
        return float(np.sqrt(self.rate * (1.0 - self.rate) / self.n_runs))

    def criterion(self, name: str = "validation rate >= alpha") -> Criterion:
        """p̂ ≥ α within three standard errors."""
        return Criterion(
            name,
            self.rate + 3.0 * self.standard_error >= self.alpha,
            f"{self.passed_runs}/{self.n_runs} = {self.rate:.3f} ± {self.standard_error:.3f}, "
            f"alpha = {self.alpha:g}",
        )


def _check_spectrum(spectrum: Any) -> None:
    if not isinstance(spectrum, DesignedSpectrum) or not isinstance(
        spectrum.parametrization, MASpectrum
    ):
        raise InputTypeError(
            f"spectrum must be a DesignedSpectrum of an MASpectrum, got {type(spectrum).__name__}"
        )


def simulate_records(
    plant: Plant,
    spectrum: DesignedSpectrum,
    n_samples: int,
    n_runs: int,
    rng: np.random.Generator,
    controller_id: Any = None,
) -> tuple[np.ndarray, np.ndarray]:
    """u and y (shape (R, N)) of R experiments with Gaussian excitation of ``spectrum``."""
    _check_spectrum(spectrum)
    factor = spectrum.parametrization.spectral_factor(spectrum.coefficients)
    white = rng.standard_normal((n_runs, n_samples + factor.size - 1))
    r = lfilter(factor, [1.0], white, axis=1)[:, factor.size - 1 :]
    e = np.sqrt(plant.noise_variance) * rng.standard_normal((n_runs, n_samples))
    if controller_id is None:
        p = plant.structure.polynomials(plant.theta)
        u = r
        y = lfilter(p["b"], np.convolve(p["a"], p["f"]), u, axis=1) + lfilter(
            p["c"], np.convolve(p["a"], p["d"]), e, axis=1
        )
        return u, y
    loop = closed_loop_polynomials(plant, controller_id)
    y = lfilter(*loop["y_r"], r, axis=1) + lfilter(*loop["y_e"], e, axis=1)
    u = lfilter(*loop["u_r"], r, axis=1) + lfilter(*loop["u_e"], e, axis=1)
    return u, y


def validation_rate(
    structure: PolynomialStructure,
    plant: Plant,
    spectrum: DesignedSpectrum,
    requirement: Requirement,
    n_samples: int,
    *,
    n_runs: int = 400,
    seed: int = 0,
    controller_id: Any = None,
) -> ValidationRate:
    """The fraction of R experiments whose identified model meets ``requirement``.

    Parameters
    ----------
    structure : PolynomialStructure
        The identified structure.
    plant : Plant
        The true system.
    spectrum : DesignedSpectrum
        The excitation (an MA spectrum, e.g. ``design.spectrum``).
    requirement : Requirement
        Checked on ``dense_grid(requirement.omega)``.
    n_samples : int
        N of each experiment.
    n_runs : int
        R.
    seed : int
        Seed of :func:`numpy.random.default_rng` (all runs reproducible).
    controller_id : optional
        C_id of closed-loop experiments (u = r − C_id y).

    Returns
    -------
    ValidationRate
    """
    if not isinstance(structure, PolynomialStructure):
        raise InputTypeError(
            f"structure must be a PolynomialStructure, got {type(structure).__name__}"
        )
    if not isinstance(requirement, Requirement):
        raise InputTypeError(f"requirement must be a Requirement, got {type(requirement).__name__}")
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant must be a casadi_oed.Plant, got {type(plant).__name__}")
    n_runs = as_count(n_runs, "n_runs", 2)
    n_samples = as_count(n_samples, "n_samples", 2 * structure.n_params + 1)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise InputTypeError(f"seed must be an integer, got {type(seed).__name__}")
    _check_spectrum(spectrum)
    start = asymptotic_model(structure, plant, spectrum, controller_id=controller_id).theta
    u, y = simulate_records(
        plant, spectrum, n_samples, n_runs, np.random.default_rng(seed), controller_id
    )
    estimates = identify_batch(structure, u, y, start)
    omega = dense_grid(requirement.omega)
    ratio, _ = measure_ratio(requirement.measure, structure, plant, requirement.controller, omega)
    thetas = np.broadcast_to(estimates.theta[:, None, :], (n_runs, omega.size, structure.n_params))
    worst = np.max(ratio.evaluate(thetas) / requirement.bound(omega), axis=1)
    if not np.all(np.isfinite(worst)):
        raise InputError("the measure is not finite for some identified model (G(θ̂) = 0?)")
    return ValidationRate(int(np.sum(worst <= 1.0)), n_runs, worst, estimates, requirement.alpha)
