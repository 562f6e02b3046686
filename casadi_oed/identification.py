"""Prediction-error identification with its covariance (seed 6.1, 8.2.3, 9.2).

:func:`identify` minimises the criterion (6.4), Σ ε²(t, θ), by a damped
Gauss–Newton iteration on the exact gradient ψ = −∂ε/∂θ, with step halving that
keeps the predictor (1/C, 1/F) stable. It starts from linear estimates (least
squares for ARX/FIR, instrumental variables for OE and BJ, Hannan–Rissanen for
the noise polynomials), works on open- and closed-loop data alike (direct
method: only u and y are used), and returns the covariance (6.7)
P_θ = σ̂² (Σ ψψᵀ)⁻¹ with σ̂² = (1/N) Σ ε².

With a Gaussian prior θ ~ N(θ_p, P_p) — e.g. an earlier estimate — it minimises
Σ ε²/σ_e² + (θ − θ_p)ᵀ P_p⁻¹ (θ − θ_p), the criterion (8.6)/(9.1) with σ_e²
written out (the seed's (8.6) takes σ_e² = 1), whose covariance is (8.7)/(9.2):
P = (Σ ψψᵀ/σ_e² + P_p⁻¹)⁻¹.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .checks import as_float_array
from .errors import DimensionError, InputError, InputTypeError, NotInformativeError, SolverError
from .experiment import Dataset
from .files import read_json, save_json
from .models import ParametricModel, model_from_dict
from .polynomials import max_root_modulus
from .structures import PolynomialStructure

__all__ = [
    "Estimate",
    "IdentificationSettings",
    "Prior",
    "describe_direction",
    "identify",
    "steady_state_start",
    "uninformative_directions",
]


@dataclass(frozen=True)
class IdentificationSettings:
    """Settings of the Gauss–Newton iteration of :func:`identify`.

    Parameters
    ----------
    max_iterations : int
        Iteration limit; reaching it without convergence raises SolverError.
    tolerance : float
        Convergence when the Gauss–Newton predicted decrease of the criterion,
        relative to the criterion, falls below this value.
    informativity_tolerance : float
        Directions whose scaled information eigenvalue is below this fraction of
        the largest are reported as not identifiable.
    """

    max_iterations: int = 100
    tolerance: float = 1e-12
    informativity_tolerance: float = 1e-10

    def __post_init__(self) -> None:
        if self.max_iterations < 1:
            raise InputError(f"max_iterations must be >= 1, got {self.max_iterations}")
        if not 0 < self.tolerance < 1:
            raise InputError(f"tolerance must be in (0, 1), got {self.tolerance}")
        if not 0 < self.informativity_tolerance < 1:
            raise InputError(
                f"informativity_tolerance must be in (0, 1), got {self.informativity_tolerance}"
            )


@dataclass(frozen=True)
class Prior:
    """Gaussian prior knowledge θ ~ N(theta, information⁻¹) for (8.6)/(9.1).

    ``information`` may be singular (no prior knowledge along its null space).
    """

    theta: np.ndarray
    information: np.ndarray

    def __post_init__(self) -> None:
        theta = as_float_array(self.theta, "prior.theta")
        information = as_float_array(self.information, "prior.information", ndim=2)
        if information.shape != (theta.size, theta.size):
            raise DimensionError(
                f"prior.information must be {theta.size}x{theta.size}, got {information.shape}"
            )
        information = 0.5 * (information + information.T)
        if np.linalg.eigvalsh(information).min() < -1e-10 * max(1.0, np.abs(information).max()):
            raise InputError("prior.information must be positive semidefinite")
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "information", information)


@dataclass(frozen=True)
class Estimate:
    """An identified model with its uncertainty.

    The same result type serves every model of the toolbox: a polynomial
    structure (seed 6.1) or any other :class:`~casadi_oed.models.ParametricModel`
    (the CasADi models of :mod:`casadi_oed.nonlinear`).

    Attributes
    ----------
    structure : ParametricModel
        The model structure θ ↦ model (a :class:`PolynomialStructure` for the
        linear models).
    theta : numpy.ndarray, shape (k,)
        θ̂_N.
    covariance : numpy.ndarray, shape (k, k)
        P_θ, (6.7) — or (8.7) with a prior.
    noise_variance : float
        σ̂_e² = (1/N) Σ ε²(t, θ̂_N).
    n_samples : int
        N.
    iterations : int
        Gauss–Newton iterations used.
    information : numpy.ndarray, shape (k, k)
        P_θ⁻¹, information of the whole experiment (and the prior, if any).
    """

    structure: ParametricModel
    theta: np.ndarray
    covariance: np.ndarray
    noise_variance: float
    n_samples: int
    iterations: int = 0
    information: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.structure, ParametricModel):
            raise InputTypeError(
                f"structure must be a ParametricModel (a polynomial structure or a "
                f"casadi_oed.nonlinear model), got {type(self.structure).__name__}"
            )
        theta = self.structure.check_theta(self.theta)
        covariance = as_float_array(self.covariance, "covariance", ndim=2)
        if covariance.shape != (theta.size, theta.size):
            raise DimensionError(f"covariance must be {theta.size}x{theta.size}")
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "covariance", covariance)
        if self.information is None:
            object.__setattr__(self, "information", np.linalg.inv(covariance))

    def ellipsoid(self, alpha: float = 0.95) -> Any:
        """Confidence ellipsoid U (6.8) at probability ``alpha``."""
        from .uncertainty import Ellipsoid

        return Ellipsoid.from_estimate(self, alpha)

    def _polynomial_structure(self, what: str) -> PolynomialStructure:
        if not isinstance(self.structure, PolynomialStructure):
            raise InputTypeError(
                f"{what} needs a polynomial model structure, this estimate holds a "
                f"{type(self.structure).__name__}"
            )
        return self.structure

    def transfer_functions(self) -> tuple[Any, Any]:
        """G(z, θ̂) and H(z, θ̂) as ``control.TransferFunction`` (polynomial models)."""
        return self._polynomial_structure("transfer_functions").transfer_functions(self.theta)

    def freqresp(self, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """G and H of the identified model at ``omega`` (rad/sample; polynomial models)."""
        return self._polynomial_structure("freqresp").freqresp(self.theta, omega)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (floats round-trip exactly through ``json``)."""
        describe = getattr(self.structure, "to_dict", None)
        if describe is None:
            raise InputTypeError(
                f"this Estimate holds a {type(self.structure).__name__}, which has no "
                "to_dict(); only models that describe themselves can be saved"
            )
        return {
            "kind": "casadi_oed.Estimate",
            "version": 1,
            "structure": describe(),
            "theta": self.theta.tolist(),
            "covariance": self.covariance.tolist(),
            "information": np.asarray(self.information).tolist(),
            "noise_variance": self.noise_variance,
            "n_samples": self.n_samples,
            "iterations": self.iterations,
            "metadata": self.metadata,
        }

    @classmethod
    def from_dict(cls, content: dict[str, Any]) -> Estimate:
        """Inverse of :meth:`to_dict`."""
        if content.get("kind") != "casadi_oed.Estimate":
            raise InputError("content does not describe a casadi_oed Estimate")
        return cls(
            structure=model_from_dict(content["structure"]),
            theta=np.asarray(content["theta"], dtype=float),
            covariance=np.asarray(content["covariance"], dtype=float),
            noise_variance=float(content["noise_variance"]),
            n_samples=int(content["n_samples"]),
            iterations=int(content["iterations"]),
            information=np.asarray(content["information"], dtype=float),
            metadata=content.get("metadata", {}),
        )

    def save(self, path: str | Path) -> Path:
        """Write to JSON (lossless; an existing file is replaced atomically)."""
        return save_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> Estimate:
        """Read a file written by :meth:`save`."""
        return cls.from_dict(read_json(path, "casadi_oed.Estimate"))


def identify(
    structure: PolynomialStructure,
    data: Dataset,
    *,
    prior: Prior | Estimate | None = None,
    noise_variance: float | None = None,
    theta_init: Any = None,
    settings: IdentificationSettings | None = None,
) -> Estimate:
    """Prediction-error estimate θ̂_N (6.4) and its covariance (6.7).

    Parameters
    ----------
    structure : PolynomialStructure
        Model structure (ARX, ARMAX, OE, BJ, FIR).
    data : Dataset
        Open- or closed-loop data; only ``data.u`` and ``data.y`` are used
        (direct closed-loop identification).
    prior : Prior or Estimate, optional
        Gaussian prior for the regularised criterion (8.6)/(9.1); an Estimate
        contributes its θ̂ and its information P⁻¹.
    noise_variance : float, optional
        σ_e², used only with a prior to weigh data against it. By default it is
        re-estimated from the residuals at every iteration.
    theta_init : array_like, optional
        Starting point; by default a linear (LS/IV/Hannan–Rissanen) estimate.
    settings : IdentificationSettings, optional

    Returns
    -------
    Estimate

    Raises
    ------
    NotInformativeError
        If the data do not identify every parameter; ``error.directions``
        spans the unidentifiable directions.
    SolverError
        If the iteration does not converge.
    """
    if not isinstance(structure, PolynomialStructure):
        raise InputTypeError(
            f"structure must be a PolynomialStructure, got {type(structure).__name__}"
        )
    if not isinstance(data, Dataset):
        raise InputTypeError(f"data must be a Dataset, got {type(data).__name__}")
    settings = settings or IdentificationSettings()
    k, n = structure.n_params, data.n_samples
    longest_lag = max(
        structure.na, structure.nb + structure.nk, structure.nc, structure.nd, structure.nf
    )
    if n <= 2 * k + longest_lag:
        raise DimensionError(
            f"data has N={n} samples; {structure!r} with k={k} parameters and lags up to "
            f"{longest_lag} needs N > {2 * k + longest_lag}"
        )
    if isinstance(prior, Estimate):
        prior = Prior(prior.theta, prior.information)
    if prior is not None and not isinstance(prior, Prior):
        raise InputTypeError(f"prior must be a Prior or an Estimate, got {type(prior).__name__}")
    if prior is not None and prior.theta.size != k:
        raise DimensionError(f"prior.theta has {prior.theta.size} entries, structure needs {k}")
    if noise_variance is not None and not (np.isfinite(noise_variance) and noise_variance > 0):
        raise InputError(f"noise_variance must be finite and > 0, got {noise_variance}")
    from .initialisation import initial_estimate

    u, y = data.u, data.y
    if theta_init is None:
        theta = initial_estimate(structure, u, y)
    else:
        theta = structure.check_theta(theta_init, "theta_init")
        if not structure.predictor_is_stable(theta):
            raise InputError("theta_init gives an unstable predictor (roots of C or F outside)")
    theta, iterations, eps, psi = _gauss_newton(
        structure, u, y, theta, prior, noise_variance, settings
    )
    gram = psi.T @ psi
    sigma2 = max(float(eps @ eps) / n, 1e-32 * float(y @ y) / n)
    weight = noise_variance if noise_variance is not None else sigma2
    information = gram / weight if prior is None else gram / weight + prior.information
    # Informativity is decided on the steady part of the record (item 8 of issue 9):
    # the start-up transient of the predictor filters depends on the unknown state
    # at t = 0 and makes a sinusoid or a constant look informative (λmin/λmax
    # ~1e-3..1e-6), while the spectrum of such data only carries 2 (or 1) directions.
    start = steady_state_start(structure, theta)
    steady = psi[start:]
    if steady.shape[0] >= _MIN_STEADY_FACTOR * k:
        steady_information = (steady.T @ steady) * (n / steady.shape[0]) / weight
        if prior is not None:
            steady_information = steady_information + prior.information
        where = f"in steady state (samples t >= {start} of {n}, after the predictor's start-up)"
    else:
        steady_information, where = information, "over the whole record (it never settles)"
    _check_informative(
        structure, steady_information, theta, settings.informativity_tolerance, where
    )
    _check_informative(structure, information, theta, settings.informativity_tolerance)
    covariance = np.linalg.inv(information)
    return Estimate(
        structure=structure,
        theta=theta,
        covariance=0.5 * (covariance + covariance.T),
        noise_variance=sigma2,
        n_samples=n,
        iterations=iterations,
        information=0.5 * (information + information.T),
        metadata={"criterion": sigma2, "prior": prior is not None, "steady_start": start},
    )


def _criterion(eps: np.ndarray, theta: np.ndarray, prior: Prior | None, variance: float) -> float:
    value = float(eps @ eps) / variance
    if prior is not None:
        offset = theta - prior.theta
        value += float(offset @ prior.information @ offset)
    return value


def _gauss_newton(
    structure: PolynomialStructure,
    u: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    prior: Prior | None,
    noise_variance: float | None,
    settings: IdentificationSettings,
) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
    """Damped Gauss–Newton with step halving inside the stable-predictor region.

    Returns θ, the iterations used, and ε, ψ at θ (reused for the covariance).
    """
    floor = 1e-30 * max(float(y @ y), 1e-300)
    for iteration in range(1, settings.max_iterations + 1):
        eps, psi = structure.prediction_error_and_gradient(theta, u, y)
        variance = noise_variance or (max(float(eps @ eps) / eps.size, 1e-300) if prior else 1.0)
        cost = _criterion(eps, theta, prior, variance)
        gradient = psi.T @ eps / variance
        hessian = psi.T @ psi / variance
        if prior is not None:
            gradient -= prior.information @ (theta - prior.theta)
            hessian += prior.information
        scale = np.sqrt(np.diag(hessian))
        scale[scale == 0.0] = 1.0
        step = np.linalg.lstsq(hessian / np.outer(scale, scale), gradient / scale, rcond=1e-14)[0]
        step /= scale
        predicted = float(gradient @ step)
        if float(eps @ eps) <= floor or predicted <= settings.tolerance * cost:
            return theta, iteration, eps, psi
        length = 1.0
        for _ in range(50):
            candidate = theta + length * step
            if structure.predictor_is_stable(candidate):
                candidate_eps = structure.prediction_error(candidate, u, y)
                if _criterion(candidate_eps, candidate, prior, variance) < cost:
                    break
            length *= 0.5
        else:
            # No decrease along the Gauss–Newton direction: we are at the minimum
            # to within rounding (typical of zero-residual, noise-free data).
            if predicted <= 1e-8 * cost or float(eps @ eps) <= 1e6 * floor:
                return theta, iteration, eps, psi
            raise SolverError(
                f"Gauss–Newton found no decrease of the criterion at iteration {iteration} "
                f"(predicted relative decrease {predicted / cost:.3g})",
                solver="gauss-newton",
                status="line_search_failed",
            )
        theta = candidate
    raise SolverError(
        f"Gauss–Newton did not converge in max_iterations={settings.max_iterations}",
        solver="gauss-newton",
        status="max_iterations",
    )


def uninformative_directions(information: np.ndarray, tolerance: float = 1e-10) -> np.ndarray:
    """Unit vectors (columns) spanning the directions an information matrix cannot see.

    The matrix is scaled to unit diagonal first (Jacobi), so the test is
    invariant to the units of the parameters; eigenvalues below ``tolerance``
    times the largest count as zero.
    """
    scale = np.sqrt(np.abs(np.diag(information)))
    largest = scale.max() if scale.size else 0.0
    # Near-zero columns are scaled like the largest one, so they show up as tiny eigenvalues.
    scale[scale <= np.sqrt(tolerance) * largest] = largest if largest > 0 else 1.0
    values, vectors = np.linalg.eigh(information / np.outer(scale, scale))
    small = (values <= tolerance * values.max()) if values.max() > 0 else np.ones_like(values, bool)
    directions = vectors[:, small] / scale[:, None]
    return directions / np.linalg.norm(directions, axis=0) if directions.size else directions


def describe_direction(direction: np.ndarray, names: list[str]) -> str:
    """A direction in parameter space as text, e.g. ``+0.707*a1 -0.707*b1``."""
    return " ".join(f"{c:+.3g}*{names[i]}" for i, c in enumerate(direction) if abs(c) > 1e-3)


_MIN_STEADY_FACTOR = 2
"""The steady part of a record decides informativity when it has >= 2k samples."""

_TRANSIENT_DECAY = 1e-8
"""Start-up transients count as decayed below this fraction of their initial size."""


def steady_state_start(structure: PolynomialStructure, theta: Any) -> int:
    """First sample at which the predictor's start-up transient has decayed.

    ψ(t, θ) is made of y, u, ε filtered by D/(C F), B D/(C F²), 1/C² … (all
    started at rest) and shifted by up to the model's lags. The part due to the
    unknown signals before t = 0 is a free response of these filters: a sum of
    modes t^m ρ^t (m < 4, ρ the largest root modulus of C and F) after the
    numerator and shift lags. It is below :data:`_TRANSIENT_DECAY` of its size
    from the returned sample on; FIR and ARX predictors settle after their lags.

    Parameters
    ----------
    structure : PolynomialStructure
    theta : array_like, shape (k,)
        Where the predictor is evaluated (its C and F must be stable).

    Returns
    -------
    int
        t₀ ≥ 0.
    """
    polynomials = structure.polynomials(theta)
    lags = sum(structure.orders.values())
    radius = max(max_root_modulus(polynomials["c"]), max_root_modulus(polynomials["f"]))
    if radius <= 0.0:
        return int(lags)
    if radius >= 1.0:
        return np.iinfo(np.int64).max // 2
    # Smallest t with (t + 1)^3 ρ^t <= decay: iterate t = (3 ln(t + 1) − ln decay)/(−ln ρ),
    # a contraction from t = 0 (the fixed point is approached from below).
    rate, settle = -np.log(radius), 0.0
    for _ in range(200):
        settle = (3.0 * np.log1p(settle) - np.log(_TRANSIENT_DECAY)) / rate
    return int(lags + np.ceil(settle))


def _check_informative(
    structure: PolynomialStructure,
    information: np.ndarray,
    theta: np.ndarray,
    tolerance: float,
    where: str = "",
) -> None:
    """Raise NotInformativeError naming the directions the data cannot identify."""
    directions = uninformative_directions(information, tolerance)
    if not directions.shape[1]:
        return
    names = structure.parameter_names
    described = [describe_direction(column, names) for column in directions.T]
    why = (
        f" {where}; the excitation is not persistently exciting enough for this structure "
        "(seed 11.2: e.g. one sinusoid carries 2 directions, a constant 1)"
        if where
        else ""
    )
    raise NotInformativeError(
        f"the data are not informative for {structure!r}{why}: {directions.shape[1]} "
        f"parameter direction(s) cannot be identified: " + "; ".join(described),
        directions=directions,
        parameter_names=names,
        theta=theta,
    )
