"""Fisher information of continuous-time experiments and the identifiability report.

For an experiment with sampling times t_i, an input profile and independent
Gaussian output noise of variances σ_j², the information about θ is

    P_θ⁻¹ = Σ_i Σ_j (∂y_j(t_i)/∂θ)ᵀ (∂y_j(t_i)/∂θ) / σ_j²        (+ P_prior⁻¹, (9.2)),

summed over several experiments (batches), with the exact sensitivities of
:meth:`ODEModel.simulate`. It is the information of the whole experiment
(docs/conventions.rst) and its inverse is the Cramér–Rao covariance that the Monte
Carlo of estimates reproduces (tests). The stacked weighted sensitivities R
(P_θ⁻¹ = RᵀR) are kept: eigenvalues of P_θ⁻¹ are computed as the squared
singular values of R, which keeps the small ones accurate when P_θ⁻¹ is
ill-conditioned (the C6 crystalliser's is about 1e13).

:func:`identifiability` reports the rank, the conditioning and the parameter
combinations that the data cannot separate, named with the model's parameter
names (e.g. ``0.577·log kg − 0.577·log a − 0.577·log b``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import as_float_array, as_number, known_fields
from ..errors import DimensionError, InputError, InputTypeError, NotInformativeError
from ..identification import Prior
from .arguments import as_names, as_positive_vector
from .ode import ODEModel
from .profiles import InputProfile, merged_grid

__all__ = [
    "BatchExperiment",
    "IdentifiabilityReport",
    "InformationResult",
    "check_identifiable",
    "describe_combination",
    "fisher_information",
    "identifiability",
]


@known_fields
@dataclass(frozen=True)
class BatchExperiment:
    """One batch experiment: the input profile, when and what is measured, how noisy.

    Parameters
    ----------
    profile : InputProfile
    sampling_times : array_like
        Strictly increasing times inside the profile's span.
    noise_variance : float or array_like
        σ_j² of each measured output (a scalar is used for all).
    outputs : sequence of str, optional
        Names of the measured outputs (all of the model's by default).
    """

    profile: InputProfile
    sampling_times: np.ndarray
    noise_variance: Any = 1.0
    outputs: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.profile, InputProfile):
            raise InputTypeError(f"profile must be an InputProfile, got {type(self.profile)}")
        times = as_float_array(self.sampling_times, "sampling_times")
        merged_grid(self.profile, times)  # strictly increasing, inside the profile's span
        object.__setattr__(self, "sampling_times", times)
        variance = as_positive_vector(self.noise_variance, "noise_variance")
        object.__setattr__(self, "noise_variance", variance)
        if self.outputs is not None:
            object.__setattr__(self, "outputs", as_names(self.outputs, "outputs"))

    def with_profile(self, profile: InputProfile) -> BatchExperiment:
        """The same sampling and noise with another input profile."""
        return BatchExperiment(profile, self.sampling_times, self.noise_variance, self.outputs)

    def measured(self, model: ODEModel) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the measured outputs in ``model`` and their noise variances."""
        names = self.outputs if self.outputs is not None else model.output_names
        unknown = [n for n in names if n not in model.output_names]
        if unknown:
            raise InputError(
                f"outputs {unknown} are not outputs of {model.name}: {model.output_names}"
            )
        indices = np.array([model.output_names.index(n) for n in names], dtype=int)
        variance = self.noise_variance
        if variance.size == 1:
            variance = np.full(indices.size, variance[0])
        if variance.size != indices.size:
            raise DimensionError(
                f"noise_variance has {variance.size} entries for {indices.size} measured outputs"
            )
        return indices, variance


@dataclass(frozen=True)
class InformationResult:
    """P_θ⁻¹ of a set of experiments, with its square root.

    Attributes
    ----------
    information : numpy.ndarray, shape (k, k)
        P_θ⁻¹ (data plus prior).
    root : numpy.ndarray, shape (m, k)
        R with RᵀR = P_θ⁻¹ (weighted sensitivities stacked, then the prior's root).
    parameter_names : list of str
    """

    information: np.ndarray
    root: np.ndarray
    parameter_names: list[str] = field(default_factory=list)

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of P_θ⁻¹, ascending, from the singular values of R (accurate small ones)."""
        singular = np.linalg.svd(self.root, compute_uv=False)
        values = np.zeros(self.information.shape[0])
        values[: singular.size] = singular**2
        return np.sort(values)

    @property
    def covariance(self) -> np.ndarray:
        """P_θ = (P_θ⁻¹)⁻¹; raises NotInformativeError if singular."""
        check_identifiable(self.information, self.parameter_names)
        _, singular, right = np.linalg.svd(self.root, full_matrices=False)
        covariance = (right.T / singular**2) @ right
        return 0.5 * (covariance + covariance.T)


def _prior_root(prior: Prior | None, k: int) -> np.ndarray:
    if prior is None:
        return np.zeros((0, k))
    if not isinstance(prior, Prior):
        raise InputTypeError(f"prior must be a Prior, got {type(prior).__name__}")
    if prior.theta.size != k:
        raise DimensionError(f"prior has {prior.theta.size} parameters, the model {k}")
    values, vectors = np.linalg.eigh(prior.information)
    return (vectors * np.sqrt(np.clip(values, 0.0, None))).T


def fisher_information(
    model: ODEModel,
    experiments: BatchExperiment | Sequence[BatchExperiment],
    theta: Any = None,
    prior: Prior | None = None,
) -> InformationResult:
    """P_θ⁻¹ of one or several experiments at θ, plus a prior's information (9.2).

    Parameters
    ----------
    model : ODEModel
    experiments : BatchExperiment or sequence of BatchExperiment
        Their informations add up (independent batches).
    theta : array_like, optional
        Where the sensitivities are taken (the model's nominal θ by default).
    prior : Prior, optional
        Adds ``prior.information`` (e.g. the previous batches' P⁻¹, (9.2)).

    Returns
    -------
    InformationResult
    """
    if not isinstance(model, ODEModel):
        raise InputTypeError(f"model must be an ODEModel, got {type(model).__name__}")
    experiments = _experiment_list(experiments)
    theta = model.check_theta(theta)
    rows = [weighted_sensitivities(model, experiment, theta) for experiment in experiments]
    rows.append(_prior_root(prior, model.n_params))
    root = np.vstack(rows)
    information = root.T @ root
    return InformationResult(0.5 * (information + information.T), root, model.parameter_names)


def _experiment_list(experiments: Any) -> list[BatchExperiment]:
    if isinstance(experiments, BatchExperiment):
        return [experiments]
    if isinstance(experiments, str | bytes) or not hasattr(experiments, "__iter__"):
        raise InputTypeError(
            f"experiments must be a BatchExperiment or a list of them, got "
            f"{type(experiments).__name__}"
        )
    experiments = list(experiments)
    if not experiments:
        raise InputError("experiments must hold at least one BatchExperiment, got none")
    for index, item in enumerate(experiments):
        if not isinstance(item, BatchExperiment):
            raise InputTypeError(
                f"experiments[{index}] must be a BatchExperiment, got {type(item).__name__}"
            )
    return experiments


def weighted_sensitivities(model: ODEModel, experiment: BatchExperiment, theta: Any) -> np.ndarray:
    """Rows (∂y_j(t_i)/∂θ)/σ_j of one experiment, samples × measured outputs stacked."""
    indices, variance = experiment.measured(model)
    trajectory = model.simulate(experiment.profile, experiment.sampling_times, theta, True)
    sens = trajectory.sensitivities[:, indices, :] / np.sqrt(variance)[None, :, None]
    return sens.reshape(-1, model.n_params)


def describe_combination(direction: np.ndarray, names: Sequence[str], digits: int = 2) -> str:
    """A parameter direction as text, e.g. ``0.71·log kg − 0.71·log a``.

    The sign is chosen so that the first coefficient shown is positive;
    coefficients below 0.5·10⁻ᵈⁱᵍⁱᵗˢ are left out.
    """
    direction = as_float_array(direction, "direction")
    names = list(names)
    if len(names) != direction.size:
        raise DimensionError(f"names has {len(names)} entries for a direction of {direction.size}")
    if not np.any(direction):
        raise InputError("direction must be non-zero to describe a parameter combination")
    direction = direction / np.linalg.norm(direction)
    shown = np.flatnonzero(np.abs(direction) >= 0.5 * 10.0**-digits)
    if shown.size and direction[shown[0]] < 0:
        direction = -direction
    terms = []
    for coefficient, name in zip(direction, names, strict=True):
        if abs(coefficient) < 0.5 * 10.0**-digits:
            continue
        magnitude = f"{abs(coefficient):.{digits}f}·{name}"
        if not terms:
            terms.append(magnitude if coefficient > 0 else f"−{magnitude}")
        else:
            terms.append(("+ " if coefficient > 0 else "− ") + magnitude)
    return " ".join(terms)


@dataclass(frozen=True)
class IdentifiabilityReport:
    """Rank, conditioning and the parameter combinations the data cannot separate.

    Attributes
    ----------
    rank : int
        Numerical rank of the (Jacobi-scaled) information.
    n_params : int
    condition_number : float
        λ_max/λ_min of P_θ⁻¹ in θ coordinates (inf if singular).
    eigenvalues : numpy.ndarray
        Of P_θ⁻¹, ascending.
    directions : numpy.ndarray, shape (k, k − rank)
        Unit θ-directions that the data cannot identify.
    combinations : list of str
        Those directions in the parameter names.
    weakest : str
        The least informed direction (identifiable or not), in the names.
    """

    rank: int
    n_params: int
    condition_number: float
    eigenvalues: np.ndarray
    directions: np.ndarray
    combinations: list[str]
    weakest: str

    @property
    def identifiable(self) -> bool:
        """Whether every parameter is identifiable (full rank)."""
        return self.rank == self.n_params

    def __str__(self) -> str:
        text = (
            f"rank {self.rank} of {self.n_params}, condition number "
            f"{self.condition_number:.3g}; weakest direction {self.weakest}"
        )
        if self.combinations:
            text += "; not identifiable: " + "; ".join(self.combinations)
        return text


def identifiability(
    information: np.ndarray | InformationResult,
    parameter_names: Sequence[str] | None = None,
    tolerance: float = 1e-10,
) -> IdentifiabilityReport:
    """Identifiability of θ from P_θ⁻¹ (before estimation, or after it at θ̂).

    The rank is decided on the Jacobi-scaled matrix D⁻¹ P_θ⁻¹ D⁻¹
    (D = diag(P_θ⁻¹)^½), so that it does not depend on the parameters' units:
    eigenvalues below ``tolerance`` times the largest count as zero. The null
    directions are mapped back to θ coordinates (D⁻¹ v) and named.

    Parameters
    ----------
    information : numpy.ndarray or InformationResult
    parameter_names : sequence of str, optional
        Names in θ order (taken from an InformationResult by default).
    tolerance : float
        Relative eigenvalue threshold for "cannot be identified".
    """
    tolerance = as_number(
        tolerance, "tolerance", lower=0, upper=1, lower_open=True, upper_open=True
    )
    if isinstance(information, InformationResult):
        names = parameter_names or information.parameter_names
        eigenvalues = information.eigenvalues
        # The weakest direction from R's SVD stays accurate when P⁻¹ is ill-conditioned.
        weakest = np.linalg.svd(information.root, full_matrices=True)[2][-1]
        information = information.information
    else:
        information = as_float_array(information, "information", ndim=2)
        if information.shape[0] != information.shape[1]:
            raise DimensionError(f"information must be square, got shape {information.shape}")
        values, vectors = np.linalg.eigh(0.5 * (information + information.T))
        eigenvalues, weakest = values, vectors[:, 0]
        names = parameter_names
    k = information.shape[0]
    names = list(names) if names else [f"theta{i + 1}" for i in range(k)]
    if len(names) != k:
        raise DimensionError(f"{len(names)} parameter names for a {k}x{k} information")
    scale = np.sqrt(np.clip(np.diag(information), 0.0, None))
    largest = scale.max() if scale.size else 0.0
    scale = np.where(scale > 1e-150 * max(largest, 1e-300), scale, max(largest, 1.0))
    scaled_values, scaled_vectors = np.linalg.eigh(information / np.outer(scale, scale))
    null = scaled_values <= tolerance * max(scaled_values.max(), 0.0)
    if scaled_values.max() <= 0:
        null[:] = True
    directions = scaled_vectors[:, null] / scale[:, None]
    if directions.size:
        directions = directions / np.linalg.norm(directions, axis=0)
    smallest = max(float(eigenvalues[0]), 0.0)
    return IdentifiabilityReport(
        rank=int(k - null.sum()),
        n_params=k,
        condition_number=float(eigenvalues[-1] / smallest) if smallest > 0 else np.inf,
        eigenvalues=eigenvalues,
        directions=directions,
        combinations=[describe_combination(column, names) for column in directions.T],
        weakest=describe_combination(weakest, names),
    )


def check_identifiable(
    information: np.ndarray | InformationResult,
    parameter_names: Sequence[str] | None = None,
    tolerance: float = 1e-10,
    theta: np.ndarray | None = None,
) -> IdentifiabilityReport:
    """:func:`identifiability`, raising :class:`NotInformativeError` if not full rank."""
    report = identifiability(information, parameter_names, tolerance)
    if not report.identifiable:
        names = parameter_names or getattr(information, "parameter_names", None) or []
        raise NotInformativeError(
            f"the experiments do not identify every parameter: rank {report.rank} of "
            f"{report.n_params}; the data cannot separate "
            + "; ".join(report.combinations)
            + " (fix a parameter of each combination or add informative experiments)",
            directions=report.directions,
            parameter_names=list(names) or [f"theta{i + 1}" for i in range(report.n_params)],
            theta=theta,
        )
    return report
