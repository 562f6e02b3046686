"""The least costly training sequence that guarantees the equalisation (Bombois (2013) §7, (9.9)).

The application constraint of Bombois (2013) in its convention (9.8)–(9.9): the
equalisation degradation V(θ̂) ≈ ½ (θ̂ − θ₀)ᵀ V'' (θ̂ − θ₀) (V'' of
:func:`~casadi_oed.channel.equalisation_hessian`) stays below γ on the whole
ellipsoid U of level α if and only if

    P_θ⁻¹ ⪰ χ²_α(k)/(2γ) · V'' =: R,

and the cheapest training spectrum with that guarantee is the least costly design
(7.4)–(7.5) with the input power as cost, solved by
:func:`~casadi_oed.least_costly_design` (open loop, the constraint
:class:`~casadi_oed.ApplicationConstraint`). White noise of power p gives
P_θ⁻¹ = p (N/σ_v²) B₀ (B₀ = I for an FIR channel) and needs the power
p_white = λ_max(B₀^{−1/2} R B₀^{−1/2}) σ_v²/N for the same guarantee.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import check_fields, known_fields, number
from ..design import ApplicationConstraint, Design, ExcitationCost, least_costly_design
from ..errors import InputTypeError
from ..experiment import Experiment
from ..robustness.h2 import DeconvolutionSetting
from ..spectra import MASpectrum
from ..structures import PolynomialStructure
from ..uncertainty import chi2_quantile
from .equalisers import _checked
from .training import (
    TrainingSetting,
    _check_output_error,
    _information_basis,
    equalisation_hessian,
)

__all__ = ["DegradationRequirement", "LeastCostlyTraining", "least_costly_training"]


@known_fields
@dataclass(frozen=True)
class DegradationRequirement:
    """V(θ̂) ≤ γ on the ellipsoid U of level α (9.8)–(9.9).

    Parameters
    ----------
    gamma : float
        γ > 0, the allowed extra error variance of the equaliser designed from θ̂.
    alpha : float
        α in (0, 1), the probability level of U.
    """

    gamma: float = 1e-3
    alpha: float = 0.95

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "gamma": number(lower=0.0, lower_open=True),
                "alpha": number(lower=0.0, upper=1.0, lower_open=True, upper_open=True),
            },
        )


@dataclass(frozen=True)
class LeastCostlyTraining:
    """The cheapest training spectrum with V(θ̂) ≤ γ on U, and what white noise needs.

    It has the attributes :func:`~casadi_oed.channel.degradation_trial` reads
    (``structure``, ``theta``, ``setting``, ``n_taps``, ``training``,
    ``spectrum``, ``coefficients``, ``white_coefficients``).

    Attributes
    ----------
    structure : PolynomialStructure
    theta : numpy.ndarray, shape (k,)
    setting : DeconvolutionSetting
    n_taps : int
    training : TrainingSetting
        Its ``power`` is the designed power.
    design : Design
        The least costly design (7.4)–(7.5), checked a posteriori.
    requirement : DegradationRequirement
    hessian : numpy.ndarray, shape (k, k)
    white_power : float
        The power white noise needs for the same guarantee.
    """

    structure: PolynomialStructure
    theta: np.ndarray
    setting: DeconvolutionSetting
    n_taps: int
    training: TrainingSetting
    design: Design
    requirement: DegradationRequirement
    hessian: np.ndarray
    white_power: float

    @property
    def spectrum(self) -> MASpectrum:
        """The MA family of the designed spectrum."""
        return self.design.spectrum.parametrization

    @property
    def coefficients(self) -> np.ndarray:
        """The designed MA coefficients."""
        return self.design.coefficients

    @property
    def power(self) -> float:
        """The designed power (the design's cost)."""
        return float(self.design.cost)

    @property
    def saving(self) -> float:
        """white_power / power (> 1: the shaped sequence is cheaper)."""
        return self.white_power / self.power

    @property
    def white_coefficients(self) -> np.ndarray:
        """White noise of the designed power (which does not meet the guarantee)."""
        out = np.zeros(self.spectrum.n_coefficients)
        out[0] = self.power
        return out


def least_costly_training(
    structure: PolynomialStructure,
    theta: Any,
    setting: DeconvolutionSetting,
    n_taps: int,
    requirement: DegradationRequirement | None = None,
    training: TrainingSetting | None = None,
) -> LeastCostlyTraining:
    """The least powerful training sequence with V(θ̂) ≤ γ on U (7.4)–(7.5), (9.8)–(9.9).

    Parameters
    ----------
    structure : PolynomialStructure
        The channel structure.
    theta : array_like, shape (k,)
        θ₀ or an initial estimate.
    setting : DeconvolutionSetting
    n_taps : int
        Taps of the Wiener filter that will be designed from θ̂.
    requirement : DegradationRequirement, optional
        γ and α (default ``DegradationRequirement()``).
    training : TrainingSetting, optional
        N and the number of MA lags; its ``power`` is not used (the power is the
        outcome).

    Returns
    -------
    LeastCostlyTraining

    Raises
    ------
    InfeasibleDesignError, SolverError
        From :func:`~casadi_oed.least_costly_design`.
    """
    structure, theta, setting, n_taps = _checked(structure, theta, setting, n_taps)
    _check_output_error(structure, "least_costly_training")
    requirement = DegradationRequirement() if requirement is None else requirement
    training = TrainingSetting() if training is None else training
    for name, value, kind in (
        ("requirement", requirement, DegradationRequirement),
        ("training", training, TrainingSetting),
    ):
        if not isinstance(value, kind):
            raise InputTypeError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")
    spectrum = MASpectrum(structure.n_params if training.n_lags is None else training.n_lags)
    hessian = equalisation_hessian(structure, theta, setting, n_taps)
    experiment = Experiment(
        structure, theta, setting.noise_variance, training.n_samples, setting="open"
    )
    constraint = ApplicationConstraint(hessian, requirement.gamma, requirement.alpha)
    design = least_costly_design(experiment, [constraint], spectrum, ExcitationCost.input_power())
    required = chi2_quantile(requirement.alpha, structure.n_params) / (2 * requirement.gamma)
    white = _information_basis(structure, theta, spectrum)[0] * training.n_samples
    white /= setting.noise_variance
    values, vectors = np.linalg.eigh(white)
    root = vectors / np.sqrt(values)
    white_power = float(np.linalg.eigvalsh(root.T @ (required * hessian) @ root).max())
    power = TrainingSetting(training.n_samples, float(design.cost), training.n_lags)
    return LeastCostlyTraining(
        structure, theta, setting, n_taps, power, design, requirement, hessian, white_power
    )
