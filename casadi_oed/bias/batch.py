"""Many prediction-error estimates at once: the Gauss–Newton search of (6.4) on a stack of records.

Monte Carlo studies identify the same structure on hundreds of records. Calling
:func:`casadi_oed.identify` per record repeats the checks, the linear start and
the informativity analysis each time; here every record is one row of an (R, N)
array, the Gauss–Newton steps of all records are solved together (one batched
linear solve), the step halving that keeps the criterion decreasing and the
predictor stable is decided per record, and records stop iterating as they
converge. The filtering itself is the structure's own (:func:`filter_errors`, a
compiled ``lfilter`` per record, since each record has its own θ).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_float_array
from ..errors import DimensionError, InputTypeError, SolverError
from ..identification import IdentificationSettings
from ..structures import PolynomialStructure, filter_errors, predictor_radius

__all__ = ["BatchEstimates", "identify_batch"]


@dataclass(frozen=True)
class BatchEstimates:
    """Estimates of one structure on R records.

    Attributes
    ----------
    theta : numpy.ndarray, shape (R, k)
    noise_variance : numpy.ndarray, shape (R,)
        σ̂² = (1/N) Σ ε² of each record.
    covariance : numpy.ndarray, shape (R, k, k)
        (6.7), σ̂² (Σ ψψᵀ)⁻¹, per record.
    iterations : numpy.ndarray, shape (R,)
    """

    theta: np.ndarray
    noise_variance: np.ndarray
    covariance: np.ndarray
    iterations: np.ndarray

    def sample_mean(self) -> np.ndarray:
        """The average estimate."""
        return self.theta.mean(axis=0)

    def sample_covariance(self) -> np.ndarray:
        """The sample covariance of the estimates (R − 1 in the denominator)."""
        return np.cov(self.theta, rowvar=False)


def _errors(
    structure: PolynomialStructure, theta: np.ndarray, u: np.ndarray, y: np.ndarray, rows: Any
) -> tuple[np.ndarray, np.ndarray]:
    """ε (len(rows), N) and ψ (len(rows), k, N) of the given records."""
    eps = np.empty((len(rows), u.shape[1]))
    psi = np.empty((len(rows), structure.n_params, u.shape[1]))
    for i, row in enumerate(rows):
        eps[i], psi[i] = filter_errors(structure, structure._split(theta[row]), u[row], y[row])
    return eps, psi


def _losses(
    structure: PolynomialStructure, theta: np.ndarray, u: np.ndarray, y: np.ndarray, rows: Any
) -> np.ndarray:
    """Σ ε² per record, inf where the predictor is unstable."""
    out = np.full(len(rows), np.inf)
    for i, row in enumerate(rows):
        polys = structure._split(theta[i])
        if predictor_radius(polys) < 1.0:
            eps, _ = filter_errors(structure, polys, u[row], y[row], gradient=False)
            out[i] = float(eps @ eps)
    return out


def _check_records(structure: Any, u: Any, y: Any, theta_init: Any) -> tuple[np.ndarray, ...]:
    if not isinstance(structure, PolynomialStructure):
        raise InputTypeError(
            f"structure must be a PolynomialStructure, got {type(structure).__name__}"
        )
    u = as_float_array(u, "u", ndim=2)
    y = as_float_array(y, "y", ndim=2)
    if u.shape != y.shape:
        raise DimensionError(f"u and y must have the same shape (R, N), got {u.shape}, {y.shape}")
    if u.shape[1] <= 2 * structure.n_params:
        raise DimensionError(
            f"records of N={u.shape[1]} samples are too short for {structure.n_params} parameters"
        )
    theta = as_float_array(theta_init, "theta_init", ndim=None)
    theta = np.broadcast_to(theta, (u.shape[0], theta.shape[-1])).copy()
    if theta.shape[1] != structure.n_params:
        raise DimensionError(
            f"theta_init must have {structure.n_params} entries per record, got {theta.shape[1]}"
        )
    if not all(structure.predictor_is_stable(t) for t in theta):
        raise DimensionError("theta_init gives an unstable predictor (roots of C or F outside)")
    return u, y, theta


def identify_batch(
    structure: PolynomialStructure,
    u: Any,
    y: Any,
    theta_init: Any,
    *,
    settings: IdentificationSettings | None = None,
) -> BatchEstimates:
    """Prediction-error estimates (6.4) of ``structure`` on every record (row) of u, y.

    Parameters
    ----------
    structure : PolynomialStructure
    u, y : array_like, shape (R, N)
        One open- or closed-loop record per row (direct method).
    theta_init : array_like, shape (k,) or (R, k)
        Start of every record's search (predictor-stable).
    settings : IdentificationSettings, optional
        ``max_iterations`` and ``tolerance`` as in :func:`casadi_oed.identify`.

    Returns
    -------
    BatchEstimates

    Raises
    ------
    SolverError
        If a record does not converge within ``max_iterations``.
    """
    settings = IdentificationSettings() if settings is None else settings
    if not isinstance(settings, IdentificationSettings):
        raise InputTypeError(
            f"settings must be IdentificationSettings, got {type(settings).__name__}"
        )
    u, y, theta = _check_records(structure, u, y, theta_init)
    records, k = u.shape[0], structure.n_params
    active = np.arange(records)
    iterations = np.zeros(records, dtype=int)
    for iteration in range(1, settings.max_iterations + 1):
        eps, psi = _errors(structure, theta, u, y, active)
        squares = np.einsum("rt,rt->r", eps, eps)
        gradient = np.einsum("rkt,rt->rk", psi, eps)
        hessian = np.einsum("rkt,rjt->rkj", psi, psi)
        scale = np.sqrt(np.einsum("rkk->rk", hessian))
        scaled = hessian / (scale[:, :, None] * scale[:, None, :])
        step = np.linalg.solve(scaled, (gradient / scale)[:, :, None])[:, :, 0] / scale
        predicted = np.einsum("rk,rk->r", gradient, step)
        done = predicted <= settings.tolerance * squares
        iterations[active] = iteration
        searching = ~done
        length = np.ones(searching.sum())
        base, moves, bound = theta[active[searching]], step[searching], squares[searching]
        accepted = np.zeros(length.size, dtype=bool)
        for _ in range(50):
            pending = ~accepted
            if not pending.any():
                break
            candidate = base[pending] + length[pending, None] * moves[pending]
            losses = _losses(structure, candidate, u, y, active[searching][pending])
            better = losses < bound[pending]
            index = np.flatnonzero(pending)[better]
            theta[active[searching][index]] = candidate[better]
            accepted[index] = True
            length[pending & ~accepted] *= 0.5
        # No decrease along the Gauss–Newton direction: at the minimum to rounding.
        stalled = np.flatnonzero(searching)[~accepted]
        done[stalled] = True
        active = active[~done]
        if active.size == 0:
            break
    else:
        raise SolverError(
            f"Gauss–Newton did not converge in max_iterations={settings.max_iterations} "
            f"for {active.size} of {records} records",
            solver="gauss-newton",
            status="max_iterations",
        )
    eps, psi = _errors(structure, theta, u, y, np.arange(records))
    sigma2 = np.einsum("rt,rt->r", eps, eps) / u.shape[1]
    gram = np.einsum("rkt,rjt->rkj", psi, psi)
    covariance = sigma2[:, None, None] * np.linalg.inv(gram)
    del k
    return BatchEstimates(theta, sigma2, covariance, iterations)
