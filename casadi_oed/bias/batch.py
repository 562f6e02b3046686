"""Many prediction-error estimates at once: the Gauss–Newton search of (6.4) on a stack of records.

Monte Carlo studies identify the same structure on hundreds of records. Calling
:func:`casadi_oed.identify` per record repeats the checks, the linear start and
the informativity analysis each time; here every record is one row of an (R, N)
array, the Gauss–Newton steps of all records are solved together (one batched
linear solve), the step halving that keeps the criterion decreasing and the
predictor stable is decided per record, and records stop iterating as they
converge. For OE and FIR (H = 1) the filters of all records run as one recursion
over time on the (N, R) array, each column with its own coefficients; other
structures use the structure's own :func:`filter_errors` record by record.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_float_array
from ..errors import DimensionError, InputError, InputTypeError, SolverError
from ..identification import IdentificationSettings
from ..structures import PolynomialStructure, filter_errors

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


def _all_pole(x: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    """x / F(q) along axis 0 of x (N, R), each column with its own monic F (R, n + 1).

    One recursion over time for all records (numpy on the R columns): for the
    short denominators of a model, far fewer Python steps than one ``lfilter``
    call per record.
    """
    out = np.array(x, dtype=float, copy=True)
    order = denominator.shape[1] - 1
    coefficients = [np.ascontiguousarray(denominator[:, i]) for i in range(1, order + 1)]
    for t in range(1, out.shape[0]):
        row = out[t]
        for i in range(min(order, t)):
            row -= coefficients[i] * out[t - 1 - i]
    return out


def _moving_average(x: np.ndarray, numerator: np.ndarray) -> np.ndarray:
    """B(q) x along axis 0 of x (N, R), column r with the coefficients numerator[r]."""
    out = np.zeros_like(x)
    for lag in range(numerator.shape[1]):
        if lag < x.shape[0]:
            out[lag:] += numerator[:, lag] * x[: x.shape[0] - lag]
    return out


def _shift(x: np.ndarray, lag: int) -> np.ndarray:
    out = np.zeros_like(x)
    if lag < x.shape[0]:
        out[lag:] = x[: x.shape[0] - lag]
    return out


def _output_error_terms(
    structure: PolynomialStructure, theta: np.ndarray, u: np.ndarray, y: np.ndarray, gradient: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """ε (N, R) and ψ (k, N, R) of OE/FIR structures (H = 1) for all records at once."""
    offsets, nb, nf, nk = structure._offsets(), structure.nb, structure.nf, structure.nk
    b = np.concatenate([np.zeros((theta.shape[0], nk)), theta[:, offsets["b"] :][:, :nb]], axis=1)
    f = np.concatenate([np.ones((theta.shape[0], 1)), theta[:, offsets["f"] :][:, :nf]], axis=1)
    w = _moving_average(u, b)
    if nf:
        w = _all_pole(w, f)
    eps = y - w
    if not gradient:
        return eps, None
    psi = np.empty((structure.n_params, *eps.shape))
    u_filtered = _all_pole(u, f) if nf else u
    for i in range(nb):
        psi[offsets["b"] + i] = _shift(u_filtered, nk + i)
    if nf:
        w_filtered = _all_pole(w, f)
        for i in range(nf):
            psi[offsets["f"] + i] = -_shift(w_filtered, i + 1)
    return eps, psi


def _errors(
    structure: PolynomialStructure, theta: np.ndarray, u: np.ndarray, y: np.ndarray, rows: Any
) -> tuple[np.ndarray, np.ndarray]:
    """ε (len(rows), N) and ψ (len(rows), k, N) of the given records."""
    if _output_error(structure):
        eps, psi = _output_error_terms(structure, theta[rows], u[rows].T, y[rows].T, True)
        return np.ascontiguousarray(eps.T), np.ascontiguousarray(psi.transpose(2, 0, 1))
    eps = np.empty((len(rows), u.shape[1]))
    psi = np.empty((len(rows), structure.n_params, u.shape[1]))
    for i, row in enumerate(rows):
        eps[i], psi[i] = filter_errors(structure, structure._split(theta[row]), u[row], y[row])
    return eps, psi


def _output_error(structure: PolynomialStructure) -> bool:
    """OE and FIR (no A, C, D): the batched filters apply."""
    return not (structure.na or structure.nc or structure.nd)


def _stable(structure: PolynomialStructure, theta: np.ndarray) -> np.ndarray:
    """Whether each row of θ has a stable predictor (roots of C and F inside the circle).

    The roots are the eigenvalues of the companion matrices of all rows at once
    (what :func:`~casadi_oed.structures.predictor_radius` computes one row at a time).
    """
    offsets = structure._offsets()
    stable = np.ones(theta.shape[0], dtype=bool)
    for letter in ("c", "f"):
        order = getattr(structure, f"n{letter}")
        if order == 0:
            continue
        coefficients = theta[:, offsets[letter] : offsets[letter] + order]
        companion = np.zeros((theta.shape[0], order, order))
        companion[:, 0, :] = -coefficients
        companion[:, np.arange(1, order), np.arange(order - 1)] = 1.0
        stable &= np.max(np.abs(np.linalg.eigvals(companion)), axis=1) < 1.0
    return stable


def _losses(
    structure: PolynomialStructure, theta: np.ndarray, u: np.ndarray, y: np.ndarray, rows: Any
) -> np.ndarray:
    """Σ ε² per record, inf where the predictor is unstable."""
    out = np.full(len(rows), np.inf)
    stable = np.flatnonzero(_stable(structure, theta))
    if _output_error(structure) and stable.size:
        picked = np.asarray(rows)[stable]
        eps, _ = _output_error_terms(structure, theta[stable], u[picked].T, y[picked].T, False)
        out[stable] = np.einsum("tr,tr->r", eps, eps)
        return out
    for i in stable:
        polys = structure._split(theta[i])
        eps, _ = filter_errors(structure, polys, u[rows[i]], y[rows[i]], gradient=False)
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
    if not np.all(_stable(structure, theta)):
        raise InputError("theta_init gives an unstable predictor (roots of C or F outside)")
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
    records = u.shape[0]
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
    return BatchEstimates(theta, sigma2, covariance, iterations)
