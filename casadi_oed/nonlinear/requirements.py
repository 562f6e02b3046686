"""What an experiment design asks for: required information, excitation cost, path constraints.

* :class:`RequiredInformation` — P⁻¹ ⪰ R (e.g. the application bound
  R = χ²_α(k)/(2γ) · V'' of Bombois (2013), (9.8)–(9.9), docs/conventions.rst) and/or variance
  bounds per parameter;
* :class:`ProfileCost` — the cost of perturbing the process, input deviation
  energy plus output deviation from the nominal recipe (the analogue of (7.3)
  for a batch);
* :class:`PathConstraints` — rate limits, monotone inputs and output bounds
  (state limits such as the metastable zone).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..checks import as_float_array, as_number, check_keys, known_fields
from ..errors import DimensionError, InputError, InputTypeError
from ..uncertainty import chi2_quantile
from .arguments import as_instance, as_positive_vector, as_values
from .fisher import BatchExperiment
from .ode import ODEModel
from .profiles import InputProfile, PiecewiseLinear

__all__ = [
    "PathConstraints",
    "ProfileCost",
    "RequiredInformation",
    "cost_expression",
    "excitation_cost",
]


def _bounds_vector(value: Any, name: str) -> np.ndarray:
    """Numbers > 0 where ``inf`` means "no bound" (as_float_array refuses inf)."""
    if isinstance(value, str | bytes | bool) or (
        isinstance(value, list | tuple)
        and any(isinstance(v, str | bytes | bool) for v in np.ravel(np.asarray(value, object)))
    ):
        raise InputTypeError(f"{name} must be numbers (inf for none), got {value!r}")
    try:
        vector = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InputTypeError(f"{name} must be numbers, got {type(value).__name__}") from error
    return vector


@known_fields
@dataclass(frozen=True)
class RequiredInformation:
    """What the experiment must deliver: P⁻¹ ⪰ ``matrix`` and/or [P]_ii ≤ ``variances[i]``.

    Parameters
    ----------
    matrix : array_like, shape (k, k), optional
        Required information R (symmetric positive semidefinite).
    variances : array_like, shape (k,), optional
        Upper bounds on the variance of each parameter (``inf`` for none).
    """

    matrix: np.ndarray | None = None
    variances: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.matrix is None and self.variances is None:
            raise InputError("RequiredInformation needs a matrix, variances or both")
        if self.matrix is not None:
            matrix = as_float_array(self.matrix, "matrix", ndim=2)
            if matrix.shape[0] != matrix.shape[1]:
                raise DimensionError(f"matrix must be square, got {matrix.shape}")
            matrix = 0.5 * (matrix + matrix.T)
            if np.linalg.eigvalsh(matrix).min() < -1e-12 * max(1.0, np.abs(matrix).max()):
                raise InputError("the required information matrix must be positive semidefinite")
            object.__setattr__(self, "matrix", matrix)
        if self.variances is not None:
            variances = _bounds_vector(self.variances, "variances")
            if variances.ndim != 1 or np.any(np.isnan(variances)) or np.any(variances <= 0):
                raise InputError("variances must be a vector of positive bounds (inf for none)")
            object.__setattr__(self, "variances", variances)

    @classmethod
    def application(cls, hessian: Any, gamma: float, alpha: float = 0.95) -> RequiredInformation:
        """R = χ²_α(k)/(2γ) · V'' — the application bound of Bombois (2013), (9.8)–(9.9).

        V(θ) ≈ ½ (θ − θ̂)ᵀ V'' (θ − θ̂) stays below γ over the α-ellipsoid iff
        P⁻¹ ⪰ χ²_α(k)/(2γ) V'' (docs/conventions.rst; Bombois (2013)'s (7.7) writes the same
        constraint as γ² P⁻¹ ⪰ R with the factors inside R).
        """
        hessian = as_float_array(hessian, "hessian", ndim=2)
        gamma = as_number(gamma, "gamma", lower=0, lower_open=True)
        alpha = as_number(alpha, "alpha", lower=0, upper=1, lower_open=True, upper_open=True)
        return cls(matrix=chi2_quantile(alpha, hessian.shape[0]) / (2 * gamma) * hessian)

    def size(self) -> int:
        """Number of parameters k the requirement is written for."""
        return self.matrix.shape[0] if self.matrix is not None else self.variances.size

    def margin(self, information: np.ndarray) -> float:
        """Smallest relative slack: ≥ 0 iff the information meets the requirement.

        min of λ_min(D⁻¹(P⁻¹ − R)D⁻¹) and 1 − [P]_ii / v_i, with D = diag(P⁻¹)^½.
        """
        information = as_float_array(information, "information", ndim=2)
        if information.shape != (self.size(), self.size()):
            raise DimensionError(
                f"information must be {self.size()}x{self.size()} (the requirement's size), "
                f"got {information.shape}"
            )
        margins = []
        scale = np.sqrt(np.diag(information))
        if self.matrix is not None:
            excess = (information - self.matrix) / np.outer(scale, scale)
            margins.append(float(np.linalg.eigvalsh(0.5 * (excess + excess.T)).min()))
        if self.variances is not None:
            try:
                covariance = np.linalg.inv(information)
            except np.linalg.LinAlgError:
                # A singular information bounds no variance: the requirement is not met.
                return -np.inf
            margins.append(float(np.min(1.0 - np.diag(covariance) / self.variances)))
        return min(margins)


@known_fields
@dataclass(frozen=True)
class ProfileCost:
    """Cost of an experiment: input deviation energy plus output deviation (cf. (7.3)).

    J = Σ_u w_u ∫ (u(t) − u_ref(t))² dt + Σ_j w_j Σ_i (y_j(t_i) − y_ref,j(t_i))²,

    with u_ref the ``reference`` profile (the nominal recipe; the same knots as
    the designed profile) and y_ref the model's outputs under it.

    Parameters
    ----------
    reference : InputProfile
    input_weight : float or array_like
        w_u per input.
    output_weight : mapping of str to float, optional
        w_j per model output.
    """

    reference: InputProfile
    input_weight: Any = 1.0
    output_weight: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        as_instance(self.reference, "reference", InputProfile)
        weights = as_positive_vector(self.input_weight, "input_weight", allow_zero=True)
        object.__setattr__(self, "input_weight", weights if weights.size > 1 else weights[0])
        # Output names are checked against the model where the cost is evaluated.
        check_keys(self.output_weight, "output_weight", self.output_weight)
        weights = {
            key: as_number(value, f"output_weight[{key!r}]", lower=0)
            for key, value in self.output_weight.items()
        }
        object.__setattr__(self, "output_weight", weights)


@known_fields
@dataclass(frozen=True)
class PathConstraints:
    """Constraints along the experiment (the input bounds come from the model).

    Parameters
    ----------
    rate_limit : float or array_like, optional
        |du/dt| ≤ rate_limit per input (piecewise linear: the slopes; piecewise
        constant: each jump divided by the hold length).
    output_bounds : mapping of str to (lower, upper), optional
        Bounds on model outputs (e.g. the supersaturation), imposed at ``times``.
    times : array_like, optional
        Where the output bounds are imposed (default: the sampling times).
    monotone : {None, "decreasing", "increasing"}
        A monotone input (e.g. monotone cooling).
    """

    rate_limit: Any = None
    output_bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    times: Any = None
    monotone: str | None = None

    def __post_init__(self) -> None:
        if self.monotone not in (None, "decreasing", "increasing"):
            raise InputError(
                f"monotone must be None, 'decreasing' or 'increasing', got {self.monotone!r}"
            )
        if self.rate_limit is not None:
            as_positive_vector(self.rate_limit, "rate_limit", allow_zero=True)
        if self.times is not None:
            object.__setattr__(self, "times", as_float_array(self.times, "times"))
        check_keys(self.output_bounds, "output_bounds", self.output_bounds)
        object.__setattr__(
            self,
            "output_bounds",
            {key: _bound_pair(value, key) for key, value in self.output_bounds.items()},
        )


def _bound_pair(value: Any, key: str) -> tuple[float, float]:
    name = f"output_bounds[{key!r}]"
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != 2:
        raise InputTypeError(f"{name} must be a pair (lower, upper), got {value!r}")
    lower, upper = (float(v) for v in _bounds_vector(list(value), name))
    if np.isnan(lower) or np.isnan(upper) or lower > upper:
        raise InputError(f"{name} must satisfy lower <= upper (inf for none), got {value!r}")
    return lower, upper


def excitation_cost(model: ODEModel, experiment: BatchExperiment, cost: ProfileCost) -> float:
    """J of :class:`ProfileCost` for the experiment's profile (numbers)."""
    return float(cost_expression(model, experiment, cost, experiment.profile.values, True))


def _input_energy(profile: InputProfile, deviation: Any) -> Any:
    """∫ deviation(t)² dt per input column, exact for both profile kinds."""
    lengths = np.diff(profile.times)
    if isinstance(profile, PiecewiseLinear):
        first, second = deviation[:-1, :], deviation[1:, :]
        per_interval = (first**2 + first * second + second**2) / 3.0
    else:
        per_interval = deviation**2
    if isinstance(deviation, ca.MX):
        return ca.DM(lengths).T @ per_interval
    return lengths @ per_interval


def cost_expression(
    model: ODEModel, experiment: BatchExperiment, cost: ProfileCost, values: Any, numeric: bool
) -> Any:
    """J for numeric profile values or as a CasADi expression of symbolic ones."""
    profile = experiment.profile
    reference = cost.reference
    if type(reference) is not type(profile) or not np.array_equal(reference.times, profile.times):
        raise InputError(
            "the cost's reference profile must have the designed profile's kind and knots"
        )
    try:
        weights = np.broadcast_to(np.asarray(cost.input_weight, dtype=float), (model.n_inputs,))
    except ValueError as error:
        raise DimensionError(
            f"input_weight must be one number or one per input ({model.n_inputs})"
        ) from error
    deviation = values - reference.values
    energy = _input_energy(profile, deviation)
    total = energy @ weights if numeric else ca.dot(ca.vec(energy), ca.DM(weights))
    if cost.output_weight:
        times = experiment.sampling_times
        as_values(cost.output_weight, "output_weight", model.output_names)
        nominal = model.simulate(reference, times).outputs.T
        if numeric:
            outputs = model.simulate(profile.with_values(values), times).outputs.T
        else:
            outputs, _ = model.symbolic_samples(profile, times, model.nominal_theta, values)
        for name, weight in cost.output_weight.items():
            row = model.output_names.index(name)
            difference = outputs[row, :] - nominal[row, :]
            total = total + weight * (
                float(difference @ difference) if numeric else ca.sumsqr(difference)
            )
    return total
