"""Prediction-error identification with its covariance (Bombois (2013) §6.1, 8.2.3, 9.2).

:func:`identify` minimises the criterion (6.4), Σ ε²(t, θ), by a damped
Gauss–Newton iteration on the exact gradient ψ = −∂ε/∂θ, with step halving that
keeps the predictor (1/C, 1/F) stable. It starts from linear estimates (least
squares for ARX/FIR, instrumental variables for OE and BJ, Hannan–Rissanen for
the noise polynomials), works on open- and closed-loop data alike (direct
method: only u and y are used), and returns the covariance (6.7)
P_θ = σ̂² (Σ ψψᵀ)⁻¹ with σ̂² = (1/N) Σ ε².

With a Gaussian prior θ ~ N(θ_p, P_p) — e.g. an earlier estimate — it minimises
Σ ε²/σ_e² + (θ − θ_p)ᵀ P_p⁻¹ (θ − θ_p), the criterion (8.6)/(9.1) with σ_e²
written out (Bombois (2013)'s (8.6) takes σ_e² = 1), whose covariance is (8.7)/(9.2):
P = (Σ ψψᵀ/σ_e² + P_p⁻¹)⁻¹.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .checks import (
    as_count,
    as_float_array,
    as_number,
    check_fields,
    check_positive_definite,
    count,
    inverse_of_positive_definite,
    known_fields,
    number,
)
from .errors import DimensionError, InputError, InputTypeError, NotInformativeError
from .experiment import Dataset
from .files import file_fields, read_json, required, save_json
from .identifiability import (
    MIN_STEADY_FACTOR,
    check_informative,
    describe_direction,
    steady_state_start,
    uninformative_directions,
)
from .models import ParametricModel, check_dimensions, model_from_dict
from .multivariable import (
    MultivariableEstimate,
    MultivariableSettings,
    MultivariableStructure,
    identify_multivariable,
)
from .records import Records, gauss_newton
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


_INDEFINITE = -1e-8
"""Scaled eigenvalue below which a stored covariance or information is indefinite."""


@known_fields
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
        open_unit = number(lower=0.0, upper=1.0, lower_open=True, upper_open=True)
        check_fields(
            self,
            {
                "max_iterations": count(1),
                "tolerance": open_unit,
                "informativity_tolerance": open_unit,
            },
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
    structure (Bombois (2013) §6.1) or any other :class:`~casadi_oed.models.ParametricModel`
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
    sampling_time : float or None
        Ts of the data (s); transfer functions then carry ``dt = Ts``.
    """

    structure: ParametricModel
    theta: np.ndarray
    covariance: np.ndarray
    noise_variance: float
    n_samples: int
    iterations: int = 0
    information: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    sampling_time: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.structure, ParametricModel):
            raise InputTypeError(
                f"structure must be a ParametricModel (a polynomial structure or a "
                f"casadi_oed.nonlinear model), got {type(self.structure).__name__}"
            )
        theta = self.structure.check_theta(self.theta)
        covariance = as_float_array(self.covariance, "covariance", ndim=2)
        if covariance.shape != (theta.size, theta.size):
            raise DimensionError(
                f"covariance must be {theta.size}x{theta.size}, got shape {covariance.shape}"
            )
        # Computed covariances of nearly uninformative data can be singular to rounding
        # (scaled eigenvalues ~1e-16, e.g. the inkjet OE(6, 6) models); only a clearly
        # indefinite matrix (an edited file, a sign error) is refused here.
        covariance = check_positive_definite(covariance, "covariance", _INDEFINITE)
        if self.information is None:
            information = inverse_of_positive_definite(covariance, "covariance")
        else:
            information = as_float_array(self.information, "information", ndim=2)
            if information.shape != covariance.shape:
                raise DimensionError(
                    f"information must be {theta.size}x{theta.size}, got shape {information.shape}"
                )
            information = check_positive_definite(information, "information", _INDEFINITE)
        variance = as_number(self.noise_variance, "noise_variance", lower=0.0)
        if not isinstance(self.metadata, dict):
            raise InputTypeError(f"metadata must be a dict, got {type(self.metadata).__name__}")
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "covariance", covariance)
        object.__setattr__(self, "information", information)
        object.__setattr__(self, "noise_variance", variance)
        object.__setattr__(self, "n_samples", as_count(self.n_samples, "n_samples", 1))
        object.__setattr__(self, "iterations", as_count(self.iterations, "iterations", 0))

    @property
    def n_inputs(self) -> int:
        """Inputs of the identified model."""
        return self.structure.n_inputs

    @property
    def n_outputs(self) -> int:
        """Outputs of the identified model."""
        return self.structure.n_outputs

    def ellipsoid(self, alpha: float = 0.95) -> Any:
        """Confidence ellipsoid U (6.8) at probability ``alpha``."""
        from .uncertainty import Ellipsoid

        return Ellipsoid.from_estimate(self, alpha)

    @property
    def fpe(self) -> float:
        """Akaike's final prediction error σ̂² (1 + k/N)/(1 − k/N)."""
        k, n = self.structure.n_params, self.n_samples
        return float(self.noise_variance * (1 + k / n) / (1 - k / n)) if n > k else np.inf

    @property
    def aic(self) -> float:
        """Akaike's information criterion N ln σ̂² + 2k + N (ln 2π + 1) (MATLAB's ``aic``)."""
        k, n = self.structure.n_params, self.n_samples
        return float(n * np.log(self.noise_variance) + 2 * k + n * (np.log(2 * np.pi) + 1))

    def summary(self) -> str:
        """θ̂ ± one standard deviation per parameter, σ̂², fit, FPE, AIC, iterations."""
        sd = np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))
        names = self.structure.parameter_names
        width = max(len(name) for name in names) if names else 1
        lines = [f"{self.structure!r} identified from N = {self.n_samples} samples"]
        if self.sampling_time is not None:
            lines[0] += f" (Ts = {self.sampling_time:g} s)"
        lines += [
            f"  {name:>{width}} = {value: .6g} ± {spread:.3g}"
            for name, value, spread in zip(names, self.theta, sd, strict=True)
        ]
        fit = self.metadata.get("fit_percent")
        lines.append(f"  noise variance σ̂² = {self.noise_variance:.6g}")
        if fit is not None:
            lines.append(f"  fit to estimation data (1-step prediction) = {fit:.2f} %")
        lines.append(f"  FPE = {self.fpe:.6g}, AIC = {self.aic:.6g}")
        lines.append(f"  Gauss–Newton iterations: {self.iterations}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"Estimate({self.structure!r}, theta={np.array2string(self.theta, precision=4)}, "
            f"noise_variance={self.noise_variance:.4g}, n_samples={self.n_samples})"
        )

    def _polynomial_structure(self, what: str) -> PolynomialStructure:
        if not isinstance(self.structure, PolynomialStructure):
            raise InputTypeError(
                f"{what} needs a polynomial model structure, this estimate holds a "
                f"{type(self.structure).__name__}"
            )
        return self.structure

    def transfer_functions(self) -> tuple[Any, Any]:
        """G(z, θ̂) and H(z, θ̂) as ``control.TransferFunction`` (``dt = Ts`` when known)."""
        structure = self._polynomial_structure("transfer_functions")
        return structure.transfer_functions(self.theta, sampling_time=self.sampling_time)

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
            "sampling_time": self.sampling_time,
        }

    @classmethod
    def from_dict(cls, content: dict[str, Any], source: Any = "content") -> Estimate:
        """Inverse of :meth:`to_dict`; ``source`` names the origin in error messages."""
        kind = "casadi_oed.Estimate"
        if not isinstance(content, dict) or content.get("kind") != kind:
            raise InputError(f"{source} should describe a {kind}, got {type(content).__name__}")

        def get(key: str) -> Any:
            return required(content, key, source, kind)

        with file_fields(source, kind):
            return cls(
                structure=model_from_dict(get("structure")),
                theta=np.asarray(get("theta"), dtype=float),
                covariance=np.asarray(get("covariance"), dtype=float),
                noise_variance=get("noise_variance"),
                n_samples=get("n_samples"),
                iterations=get("iterations"),
                information=np.asarray(get("information"), dtype=float),
                metadata=content.get("metadata", {}),
                sampling_time=content.get("sampling_time"),
            )

    def save(self, path: str | Path) -> Path:
        """Write to JSON (lossless; an existing file is replaced atomically)."""
        return save_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> Estimate:
        """Read a file written by :meth:`save`.

        Raises
        ------
        InputError
            If the file is not an Estimate, is truncated, lacks a field or holds
            values an Estimate cannot have (e.g. a covariance that is not positive
            definite); the message names the file.
        """
        content = read_json(path, "casadi_oed.Estimate", versions=(1,))
        return cls.from_dict(content, f"path {str(path)!r}")


def identify(
    structure: PolynomialStructure | MultivariableStructure,
    data: Dataset,
    *,
    prior: Prior | Estimate | None = None,
    noise_variance: float | None = None,
    theta_init: Any = None,
    settings: IdentificationSettings | MultivariableSettings | None = None,
) -> Estimate | MultivariableEstimate:
    """Prediction-error estimate θ̂_N (6.4) and its covariance (6.7).

    A :class:`~casadi_oed.multivariable.MultivariableStructure` is handed to
    :func:`~casadi_oed.multivariable.identify_multivariable` (the log det
    criterion with the noise covariance Λ unknown; no prior), which returns a
    :class:`~casadi_oed.multivariable.MultivariableEstimate`; an
    IdentificationSettings is then read as the MultivariableSettings with the
    same fields.

    Parameters
    ----------
    structure : PolynomialStructure or MultivariableStructure
        Model structure (ARX, ARMAX, OE, BJ, FIR; or a multivariable one).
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
    Estimate or MultivariableEstimate
        A MultivariableEstimate for a multivariable structure.

    Raises
    ------
    NotInformativeError
        If the data do not identify every parameter; ``error.directions``
        spans the unidentifiable directions.
    SolverError
        If the iteration does not converge.
    """
    if isinstance(structure, MultivariableStructure):
        return _identify_multivariable(structure, data, prior, noise_variance, theta_init, settings)
    if not isinstance(structure, PolynomialStructure):
        raise InputTypeError(
            "structure must be a PolynomialStructure or a MultivariableStructure, got "
            f"{type(structure).__name__}"
        )
    if not isinstance(data, Dataset):
        raise InputTypeError(f"data must be a Dataset, got {type(data).__name__}")
    if isinstance(structure, ParametricModel):
        check_dimensions(structure, "structure", data, "data")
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
    short = [len(part) for part in data.experiments() if len(part) <= longest_lag]
    if short:
        raise DimensionError(
            f"data merges experiments of {short} samples; {structure!r} needs more than its "
            f"longest lag ({longest_lag}) in each"
        )
    if isinstance(prior, Estimate):
        prior = Prior(prior.theta, prior.information)
    if prior is not None and not isinstance(prior, Prior):
        raise InputTypeError(f"prior must be a Prior or an Estimate, got {type(prior).__name__}")
    if prior is not None and prior.theta.size != k:
        raise DimensionError(f"prior.theta has {prior.theta.size} entries, structure needs {k}")
    if noise_variance is not None:
        noise_variance = as_number(noise_variance, "noise_variance", lower=0.0, lower_open=True)
    u, y = data.u, data.y
    if not np.any(y):
        raise InputError(
            "data.y is zero at every sample: there is nothing to identify (the noise "
            "variance estimate would be 0); check the measurement channel"
        )
    if not np.any(u):
        plant = [i for i, name in enumerate(structure.parameter_names) if name[0] in "bf"]
        raise NotInformativeError(
            f"data.u is zero at every sample: the plant G of {structure!r} cannot be "
            f"identified (directions {', '.join(structure.parameter_names[i] for i in plant)})",
            directions=np.eye(k)[:, plant],
            parameter_names=structure.parameter_names,
        )
    # Work on u/s_u, y/s_y with powers of two (exact, so results are unchanged for
    # well-scaled data) that bring both to O(1): data scaled by 1e160 or 1e-160 would
    # otherwise overflow or underflow in the Gram matrices. Only b
    # changes, by s_y/s_u; σ_e² by s_y².
    s_u, s_y = _power_of_two(u), _power_of_two(y)
    scale = np.ones(k)
    offset = structure._offsets()["b"]
    scale[offset : offset + structure.nb] = s_y / s_u
    if theta_init is not None:
        theta_init = structure.check_theta(theta_init, "theta_init") / scale
    if prior is not None:
        prior = Prior(prior.theta / scale, prior.information * np.outer(scale, scale))
    if noise_variance is not None:
        noise_variance = noise_variance / s_y**2
    try:
        records = Records.from_dataset(structure, data).scaled(s_u, s_y)
        estimate = _identify_scaled(records, prior, noise_variance, theta_init, settings)
    except NotInformativeError as error:
        directions = error.directions * scale[:, None]
        directions /= np.linalg.norm(directions, axis=0)
        theta = None if error.theta is None else error.theta * scale
        described = "; ".join(describe_direction(v, error.parameter_names) for v in directions.T)
        message = str(error).rsplit(": ", 1)[0] + ": " + described
        raise NotInformativeError(message, directions, error.parameter_names, theta) from None
    with np.errstate(over="ignore", under="ignore"):
        covariance = estimate["covariance"] * np.outer(scale, scale)
        information = estimate["information"] / np.outer(scale, scale)
        sigma2 = estimate["noise_variance"] * s_y * s_y
    # (σ̂² below the smallest normal float is an underflow: digits, then the value, are lost.)
    underflow = estimate["noise_variance"] > 0 and sigma2 < np.finfo(float).tiny
    finite = np.all(np.isfinite(covariance)) and np.all(np.isfinite(information))
    if underflow or not (np.isfinite(sigma2) and finite):
        raise InputError(
            f"data are too large or too small for float64: with max|data.y| = "
            f"{np.max(np.abs(y)):.3g} and max|data.u| = {np.max(np.abs(u)):.3g} the noise "
            f"variance ({estimate['noise_variance']:.3g} x {s_y:.3g}^2) or the covariance "
            "over- or underflows; rescale data.u and data.y (change their units)"
        )
    return Estimate(
        structure=structure,
        theta=estimate["theta"] * scale,
        covariance=covariance,
        noise_variance=sigma2,
        n_samples=n,
        iterations=estimate["iterations"],
        information=information,
        metadata=dict(estimate["metadata"], criterion=sigma2),
        sampling_time=data.sampling_time,
    )


def _identify_multivariable(
    structure: MultivariableStructure,
    data: Dataset,
    prior: Any,
    noise_variance: Any,
    theta_init: Any,
    settings: Any,
) -> MultivariableEstimate:
    """:func:`identify` for a multivariable structure (the arguments it does not take refused)."""
    for value, name in ((prior, "prior"), (noise_variance, "noise_variance")):
        if value is not None:
            raise InputError(
                f"{name} is not available for a multivariable structure ({structure!r}): the "
                "log det criterion estimates the noise covariance; leave it None"
            )
    if isinstance(settings, IdentificationSettings):
        settings = MultivariableSettings(
            max_iterations=settings.max_iterations,
            tolerance=settings.tolerance,
            informativity_tolerance=settings.informativity_tolerance,
        )
    return identify_multivariable(structure, data, theta_init=theta_init, settings=settings)


_SAFE_RANGE = (2.0**-300, 2.0**300)
"""Data whose peak lies in this range are used as they are (bit-for-bit unchanged)."""


def _power_of_two(signal: np.ndarray) -> float:
    """1 for a signal whose peak is in :data:`_SAFE_RANGE` (or zero), otherwise 2^e
    with max|signal| / 2^e in [0.5, 1). Scaling by a power of two is exact except
    where it moves values across the subnormal range, which is why well-scaled data
    are left alone."""
    peak = float(np.max(np.abs(signal)))
    if peak == 0 or _SAFE_RANGE[0] <= peak <= _SAFE_RANGE[1]:
        return 1.0
    return float(np.ldexp(1.0, int(np.frexp(peak)[1])))


def _identify_scaled(
    records: Records,
    prior: Prior | None,
    noise_variance: float | None,
    theta_init: np.ndarray | None,
    settings: IdentificationSettings,
) -> dict[str, Any]:
    """The estimate on (scaled) records, as the fields of an :class:`Estimate`."""
    from .initialisation import initial_estimate

    structure = records.structure
    u, y = records.u, records.y
    k, n = structure.n_params, u.size
    if theta_init is None:
        # On several records the linear start sees a few regressors across each
        # seam; it is only a starting point, the criterion below does not.
        theta = initial_estimate(structure, u, y)
    else:
        theta = theta_init
        if not structure.predictor_is_stable(theta):
            raise InputError("theta_init gives an unstable predictor (roots of C or F outside)")
    theta, iterations, eps, psi = gauss_newton(records, theta, prior, noise_variance, settings)
    gram = psi @ psi.T
    sigma2 = max(float(eps @ eps) / n, 1e-32 * float(y @ y) / n)
    weight = noise_variance if noise_variance is not None else sigma2
    information = gram / weight if prior is None else gram / weight + prior.information
    # Informativity is decided on the steady part of the record:
    # the start-up transient of the predictor filters depends on the unknown state
    # at t = 0 and makes a sinusoid or a constant look informative (λmin/λmax
    # ~1e-3..1e-6), while the spectrum of such data only carries 2 (or 1) directions.
    start = steady_state_start(structure, theta)
    steady_gram, steady_count = records.steady_gram(psi, start)
    if steady_count >= MIN_STEADY_FACTOR * k:
        steady_information = steady_gram * (n / steady_count) / weight
        if prior is not None:
            steady_information = steady_information + prior.information
        where = f"in steady state (samples t >= {start} of {n}, after the predictor's start-up" + (
            f", in each of {len(records.inputs)} experiments)" if len(records.inputs) > 1 else ")"
        )
    else:
        steady_information, where = information, "over the whole record (it never settles)"
    check_informative(structure, steady_information, theta, settings.informativity_tolerance, where)
    check_informative(structure, information, theta, settings.informativity_tolerance)
    covariance = np.linalg.inv(information)
    return {
        "theta": theta,
        "covariance": 0.5 * (covariance + covariance.T),
        "noise_variance": sigma2,
        "iterations": iterations,
        "information": 0.5 * (information + information.T),
        "metadata": {
            "criterion": sigma2,
            "prior": prior is not None,
            "steady_start": start,
            # MATLAB's "fit to estimation data (prediction focus)": 1-step NRMSE fit.
            "fit_percent": _prediction_fit(y, eps),
        },
    }


def _prediction_fit(y: np.ndarray, eps: np.ndarray) -> float | None:
    spread = float(np.linalg.norm(y - y.mean()))
    return None if spread == 0.0 else float(100.0 * (1.0 - np.linalg.norm(eps) / spread))
