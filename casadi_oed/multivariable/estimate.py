"""A multivariable prediction-error estimate with its uncertainty.

:class:`MultivariableEstimate` holds θ̂_N, P_θ = (Σ_t ψ_t Λ̂⁻¹ ψ_tᵀ)⁻¹ (Bombois
(2013) (6.7) with the scalar σ_e² replaced by the noise covariance matrix Λ), Λ̂
and what the identification recorded. Its frequency-domain uncertainty is the
first-order image of P_θ in each channel G_ij(e^{jω}) (the construction of
Bombois (2013) §6.2 applied entry by entry); predictions and MATLAB-style
``compare`` fits are per output.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import norm

from ..checks import (
    as_count,
    as_float_array,
    as_number,
    check_positive_definite,
    inverse_of_positive_definite,
)
from ..errors import DimensionError, InputError, InputTypeError
from ..files import file_fields, read_json, required, save_json
from ..models import model_from_dict
from ..uncertainty import Ellipsoid, FrequencyEllipses, chi2_quantile
from .segments import data_segments, markov_parameters
from .structure import MultivariableStructure

__all__ = ["FrequencyUncertainty", "MultivariableEstimate"]

_INDEFINITE = -1e-8
"""Scaled eigenvalue below which a stored covariance or information is indefinite."""

_KIND = "casadi_oed.MultivariableEstimate"


@dataclass(frozen=True)
class FrequencyUncertainty:
    """First-order uncertainty of every channel G_ij(e^{jω}) of an estimate.

    Attributes
    ----------
    omega : numpy.ndarray, shape (F,)
        Frequencies, rad/sample.
    response : numpy.ndarray, complex, shape (F, p, m)
        G(e^{jω}, θ̂).
    covariance : numpy.ndarray, shape (F, p, m, 2, 2)
        Covariance of (Re G_ij, Im G_ij): T P_θ Tᵀ with T = [Re ∂G_ij/∂θ; Im ∂G_ij/∂θ]
        (2 × k).
    magnitude_sd : numpy.ndarray, shape (F, p, m)
        Standard deviation of |G_ij| to first order, √(uᵀ C u) with u the unit
        vector along G_ij in the (Re, Im) plane (the largest spread where G_ij = 0).
    magnitude_low, magnitude_high : numpy.ndarray, shape (F, p, m)
        The band |G_ij| ∓ z σ with z the (1 + α)/2 normal quantile (the low
        edge clipped at 0): a pointwise α-confidence interval of |G_ij(e^{jω})|.
    alpha : float
        The probability of the band.
    parameter_chi2 : float
        χ²_α(k), the size of the ellipsoid U (6.8) used by :meth:`ellipses`.
    """

    omega: np.ndarray
    response: np.ndarray
    covariance: np.ndarray
    magnitude_sd: np.ndarray
    magnitude_low: np.ndarray
    magnitude_high: np.ndarray
    alpha: float
    parameter_chi2: float

    def ellipses(self, output: int, input: int) -> FrequencyEllipses:
        """The first-order image of U (6.8) in the Nyquist plane of G_ij.

        ``output`` and ``input`` count from 0. The ellipses have shape
        χ²_α(k) · C(ω), so they contain G_ij(θ) for every θ of U to first order.
        """
        p, m = self.response.shape[1:]
        for value, name, size in ((output, "output", p), (input, "input", m)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise InputTypeError(f"{name} must be an integer channel index, got {value!r}")
            if not 0 <= value < size:
                raise DimensionError(f"{name} must be in 0..{size - 1}, got {value}")
        return FrequencyEllipses(
            self.omega,
            self.response[:, output, input],
            self.parameter_chi2 * self.covariance[:, output, input],
        )


@dataclass(frozen=True)
class MultivariableEstimate:
    """An identified multivariable model y = G(q, θ̂) u + H(q, θ̂) e with its uncertainty.

    Attributes
    ----------
    structure : MultivariableStructure
    theta : numpy.ndarray, shape (k,)
        θ̂_N.
    covariance : numpy.ndarray, shape (k, k)
        P_θ = (Σ_t ψ_t Λ̂⁻¹ ψ_tᵀ)⁻¹, (6.7) with the noise covariance matrix.
    noise_covariance : numpy.ndarray, shape (p, p)
        Λ̂ = (1/N) Σ_t ε(t, θ̂) ε(t, θ̂)ᵀ.
    n_samples : int
        N (all experiments together).
    information : numpy.ndarray, shape (k, k)
        P_θ⁻¹ (computed from ``covariance`` when not given).
    iterations : int
        Gauss–Newton iterations used.
    metadata : dict
        JSON-ready facts of the identification (criterion, fits, ...).
    sampling_time : float or None
        Ts of the data in seconds, None when unknown.
    """

    structure: MultivariableStructure
    theta: np.ndarray
    covariance: np.ndarray
    noise_covariance: np.ndarray
    n_samples: int
    information: np.ndarray | None = None
    iterations: int = 0
    metadata: dict[str, Any] = field(default_factory=dict)
    sampling_time: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.structure, MultivariableStructure):
            raise InputTypeError(
                f"structure must be a MultivariableStructure, got {type(self.structure).__name__}"
            )
        theta = self.structure.check_theta(self.theta)
        k, p = theta.size, self.structure.n_outputs
        covariance = _square(self.covariance, "covariance", k)
        covariance = check_positive_definite(covariance, "covariance", _INDEFINITE)
        if self.information is None:
            information = inverse_of_positive_definite(covariance, "covariance")
        else:
            information = _square(self.information, "information", k)
            information = check_positive_definite(information, "information", _INDEFINITE)
        noise = _square(self.noise_covariance, "noise_covariance", p)
        noise = check_positive_definite(noise, "noise_covariance", _INDEFINITE)
        if not isinstance(self.metadata, dict):
            raise InputTypeError(f"metadata must be a dict, got {type(self.metadata).__name__}")
        if self.sampling_time is not None:
            ts = as_number(self.sampling_time, "sampling_time", lower=0.0, lower_open=True)
            object.__setattr__(self, "sampling_time", ts)
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "covariance", covariance)
        object.__setattr__(self, "information", information)
        object.__setattr__(self, "noise_covariance", noise)
        object.__setattr__(self, "n_samples", as_count(self.n_samples, "n_samples", 1))
        object.__setattr__(self, "iterations", as_count(self.iterations, "iterations", 0))

    @property
    def n_inputs(self) -> int:
        """Inputs m of the identified model."""
        return self.structure.n_inputs

    @property
    def n_outputs(self) -> int:
        """Outputs p of the identified model."""
        return self.structure.n_outputs

    def ellipsoid(self, alpha: float = 0.95) -> Ellipsoid:
        """Confidence ellipsoid U (6.8) at probability ``alpha``."""
        return Ellipsoid.from_estimate(self, alpha)

    def freqresp(self, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """G (F, p, m) and H (F, p, p) of the identified model at ``omega`` (rad/sample)."""
        return self.structure.freqresp(self.theta, omega)

    def frequency_uncertainty(self, omega: Any, alpha: float = 0.95) -> FrequencyUncertainty:
        """Per-channel covariance of (Re G_ij, Im G_ij) and a band of |G_ij| at ``omega``.

        First order in θ: G_ij(θ) ≈ G_ij(θ̂) + ∂G_ij/∂θ (θ − θ̂) with θ̂ ~ N(θ0, P_θ).
        """
        alpha = as_number(alpha, "alpha", lower=0.0, upper=1.0, lower_open=True, upper_open=True)
        omega = self.structure.check_omega(omega)
        response = self.structure.freqresp(self.theta, omega)[0]
        gradient = self.structure.gradients(self.theta, omega)[0]  # (k, F, p, m)
        mapping = np.stack([gradient.real, gradient.imag], axis=-1)  # (k, F, p, m, 2)
        covariance = np.einsum("kfijr,kl,lfijs->fijrs", mapping, self.covariance, mapping)
        covariance = 0.5 * (covariance + np.swapaxes(covariance, -1, -2))
        modulus = np.abs(response)
        along = np.stack([response.real, response.imag], axis=-1)
        safe = np.where(modulus > 0, modulus, 1.0)[..., None]
        unit = along / safe
        spread = np.einsum("fijr,fijrs,fijs->fij", unit, covariance, unit)
        largest = np.linalg.eigvalsh(covariance)[..., -1]
        sd = np.sqrt(np.clip(np.where(modulus > 0, spread, largest), 0.0, None))
        z = float(norm.ppf(0.5 * (1.0 + alpha)))
        return FrequencyUncertainty(
            omega=omega,
            response=response,
            covariance=covariance,
            magnitude_sd=sd,
            magnitude_low=np.clip(modulus - z * sd, 0.0, None),
            magnitude_high=modulus + z * sd,
            alpha=alpha,
            parameter_chi2=chi2_quantile(alpha, self.theta.size),
        )

    def predict(self, data: Any, horizon: int | None = None) -> np.ndarray:
        """Predicted outputs (N, p) on ``data`` (each experiment from rest).

        ``horizon`` None is pure simulation G(q, θ̂) u; k ≥ 1 is the k-step-ahead
        predictor ŷ(t | t−k) = y(t) − Σ_{l<k} h_l ε(t − l), with h_l the Markov
        parameters of H (k = 1: ŷ = y − ε).
        """
        if horizon is not None:
            horizon = as_count(horizon, "horizon", 1)
        segments, _ = data_segments(self.structure, data, "data")
        parts = []
        for u, y in segments:
            if horizon is None or horizon >= u.shape[0]:
                # From rest, ŷ(t | t−k) with t < k uses no output: it is the simulation.
                parts.append(self.structure.simulate(self.theta, u))
                continue
            eps = self.structure.prediction_error(self.theta, u, y)
            h = markov_parameters(self.structure, self.theta, horizon)
            correction = np.zeros_like(eps)
            for lag in range(horizon):
                correction[lag:] += eps[: eps.shape[0] - lag] @ h[lag].T
            parts.append(y - correction)
        return np.vstack(parts)

    def compare(self, data: Any, horizon: int | None = None) -> np.ndarray:
        """MATLAB ``compare``'s NRMSE fit per output, 100 (1 − ‖y_i − ŷ_i‖ / ‖y_i − ȳ_i‖) %.

        ``horizon`` as in :meth:`predict` (None, the default, compares the
        simulation, as MATLAB's ``compare`` does). An output that is constant
        on ``data`` has no defined fit (NaN).
        """
        predicted = self.predict(data, horizon)
        y = np.vstack([y for _, y in data_segments(self.structure, data, "data")[0]])
        spread = np.linalg.norm(y - y.mean(axis=0), axis=0)
        error = np.linalg.norm(y - predicted, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(spread > 0, 100.0 * (1.0 - error / spread), np.nan)

    def summary(self) -> str:
        """θ̂ ± one standard deviation per parameter, Λ̂ and the iterations."""
        sd = np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))
        names = self.structure.parameter_names
        width = max(len(name) for name in names)
        lines = [f"{self.structure!r} identified from N = {self.n_samples} samples"]
        lines += [
            f"  {name:>{width}} = {value: .6g} ± {spread:.3g}"
            for name, value, spread in zip(names, self.theta, sd, strict=True)
        ]
        lines.append(
            f"  noise covariance Λ̂ = {np.array2string(self.noise_covariance, precision=4)}"
        )
        lines.append(f"  Gauss–Newton iterations: {self.iterations}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"MultivariableEstimate({self.structure!r}, "
            f"theta={np.array2string(self.theta, precision=4)}, n_samples={self.n_samples})"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (floats round-trip exactly through ``json``)."""
        return {
            "kind": _KIND,
            "version": 1,
            "structure": self.structure.to_dict(),
            "theta": self.theta.tolist(),
            "covariance": self.covariance.tolist(),
            "information": np.asarray(self.information).tolist(),
            "noise_covariance": self.noise_covariance.tolist(),
            "n_samples": self.n_samples,
            "iterations": self.iterations,
            "metadata": self.metadata,
            "sampling_time": self.sampling_time,
        }

    @classmethod
    def from_dict(cls, content: dict[str, Any], source: Any = "content") -> MultivariableEstimate:
        """Inverse of :meth:`to_dict`; ``source`` names the origin in error messages."""
        if not isinstance(content, dict) or content.get("kind") != _KIND:
            raise InputError(f"{source} should describe a {_KIND}, got {type(content).__name__}")

        def get(key: str) -> Any:
            return required(content, key, source, _KIND)

        with file_fields(source, _KIND):
            return cls(
                structure=model_from_dict(get("structure")),
                theta=as_float_array(get("theta"), "theta", ndim=1),
                covariance=as_float_array(get("covariance"), "covariance", ndim=2),
                noise_covariance=as_float_array(
                    get("noise_covariance"), "noise_covariance", ndim=2
                ),
                n_samples=get("n_samples"),
                information=as_float_array(get("information"), "information", ndim=2),
                iterations=get("iterations"),
                metadata=content.get("metadata", {}),
                sampling_time=content.get("sampling_time"),
            )

    def save(self, path: str | Path) -> Path:
        """Write to JSON (lossless; an existing file is replaced atomically)."""
        return save_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> MultivariableEstimate:
        """Read a file written by :meth:`save`.

        Raises
        ------
        InputError
            If the file is not a MultivariableEstimate, is truncated, lacks a field or
            holds values an estimate cannot have; the message names the file.
        """
        content = read_json(path, _KIND, versions=(1,))
        return cls.from_dict(content, f"path {str(path)!r}")


def _square(value: Any, name: str, size: int) -> np.ndarray:
    matrix = as_float_array(value, name, ndim=2)
    if matrix.shape != (size, size):
        raise DimensionError(f"{name} must be {size}x{size}, got shape {matrix.shape}")
    return matrix
