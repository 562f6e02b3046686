"""Prediction errors, their gradients and linear starts of the MISO polynomial structures.

ε = (D/C)(A y − Σ_i w_i), w_i = B_i/F_i u_i, and ψ = −∂ε/∂θ on whole records,
one ``scipy.signal.lfilter`` call per parameter group (not per parameter): the
columns of a group are shifted copies of one filtered signal, because shifting
commutes with filters started at rest,

    ψ_{a_j} = −(D/C) y(t − j),          ψ_{b_{i,j}} = D/(C F_i) u_i(t − nk_i − j + 1),
    ψ_{c_j} = (1/C) ε(t − j),           ψ_{d_j} = −(1/C) v(t − j),   v = A y − Σ_i w_i,
    ψ_{f_{i,j}} = −D/(C F_i) w_i(t − j).

With one input these are the operations of :func:`casadi_oed.structures.filter_errors`,
in the same order, so a one-input structure gives the SISO ε and ψ bit for bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.signal import lfilter

from ..initialisation import initial_estimate, stabilise
from ..structures import ARMAX, ARX, BJ, OE, _fir, _shifted_into

__all__ = ["filter_miso_errors", "miso_initial_theta"]

_LONG_ORDER = 20
"""Order of the long ARX/AR fits behind the starts (as the SISO Hannan–Rissanen start)."""


def _fill(psi: np.ndarray, start: int, count: int, signal: np.ndarray, first: int) -> None:
    """Rows start … start+count−1 of ψ: ``signal`` delayed by first, first+1, …"""
    for j in range(count):
        _shifted_into(psi[start + j], signal, first + j)


def filter_miso_errors(
    structure: Any,
    polys: dict[str, Any],
    u: np.ndarray,
    y: np.ndarray,
    gradient: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """ε and the rows of ψ of every record at once, filtering along the last axis.

    Parameters
    ----------
    structure : MISOPolynomial
    polys : dict
        :meth:`MISOPolynomial.polynomials` at θ (checked).
    u : numpy.ndarray, shape (..., m, N)
        Inputs, one channel per row of the second-to-last axis.
    y : numpy.ndarray, shape (..., N)
        Outputs; leading axes are independent records, each started at rest.
    gradient : bool
        Whether to form ψ.

    Returns
    -------
    eps : numpy.ndarray, shape (..., N)
    psi : numpy.ndarray, shape (k, ..., N), or None without ``gradient``
    """
    s = structure
    a, c, d = polys["a"], polys["c"], polys["d"]
    noise = bool(s.nc or s.nd)
    w = [
        lfilter(b, f, u[..., i, :]) if s.nf[i] else _fir(b, u[..., i, :])
        for i, (b, f) in enumerate(zip(polys["b"], polys["f"], strict=True))
    ]
    v = (_fir(a, y) if s.na else y) - w[0]
    for w_i in w[1:]:
        v -= w_i
    eps = lfilter(d, c, v) if noise else v
    if not gradient:
        return eps, None
    psi = np.empty((s.n_params, *eps.shape))
    offsets = s.offsets()
    if s.na:
        _fill(psi, 0, s.na, lfilter(d, c, y) if noise else y, 1)
        psi[: s.na] *= -1.0
    for i in range(s.n_inputs):
        u_i, cf = u[..., i, :], np.convolve(c, polys["f"][i])
        if s.nf[i]:
            # One call filters u_i and w_i, which share D/(C F_i).
            u_filtered, w_filtered = lfilter(d, cf, np.stack([u_i, w[i]]))
            start = offsets["f"][i]
            _fill(psi, start, s.nf[i], w_filtered, 1)
            psi[start : start + s.nf[i]] *= -1.0
        else:
            u_filtered = lfilter(d, cf, u_i) if cf.size > 1 or d.size > 1 else u_i
        _fill(psi, offsets["b"][i], s.nb[i], u_filtered, s.nk[i])
    if s.nc:
        _fill(psi, offsets["c"], s.nc, lfilter([1.0], c, eps), 1)
    if s.nd:
        _fill(psi, offsets["d"], s.nd, lfilter([1.0], c, v), 1)
        psi[offsets["d"] : offsets["d"] + s.nd] *= -1.0
    return eps, psi


def siso_equivalent(structure: Any) -> Any:
    """The SISO structure of a one-input MISO structure (same θ layout)."""
    (nb,), (nf,), (nk,) = structure.nb, structure.nf, structure.nk
    na, nc, nd = structure.na, structure.nc, structure.nd
    if nf:
        return BJ(nb, nc, nd, nf, nk) if (nc or nd) else OE(nb, nf, nk)
    return ARMAX(na, nb, nc, nk) if nc else ARX(na, nb, nk)


def _regressors(columns: list[tuple[np.ndarray, int, int, float]]) -> np.ndarray:
    """Columns sign·q^{-(first+j)} signal, j < count, of each (signal, first, count, sign)."""
    size = columns[0][0].size
    matrix = np.zeros((size, sum(block[2] for block in columns)), order="F")
    column = 0
    for signal, first, count, sign in columns:
        for lag in range(first, first + count):
            lag = min(lag, size)
            matrix[lag:, column] = sign * signal[: size - lag]
            column += 1
    return matrix


def _least_squares(matrix: np.ndarray, target: np.ndarray) -> np.ndarray:
    """argmin ‖matrix x − target‖ by the Jacobi-scaled normal equations, lstsq if ill-posed.

    The normal equations cost one Gram product, far less than the SVD behind
    ``numpy.linalg.lstsq`` for the long regressions of the starts; they are
    used only while the scaled Gram matrix is well conditioned (< 1e8).
    """
    gram = matrix.T @ matrix
    scale = np.sqrt(np.diag(gram))
    scale[scale == 0.0] = 1.0
    scaled = gram / np.outer(scale, scale)
    if np.linalg.cond(scaled) < 1e8:
        return np.linalg.solve(scaled, (matrix.T @ target) / scale) / scale
    return np.linalg.lstsq(matrix, target, rcond=None)[0]


def _long_arx(structure: Any, u: np.ndarray, y: np.ndarray, na: int, nb: list[int]):
    """Least squares A y = Σ B_i u_i + e with the structure's delays; (A, [B_i]) full."""
    blocks = [(y, 1, na, -1.0)]
    blocks += [(u[i], structure.nk[i], nb[i], 1.0) for i in range(structure.n_inputs)]
    theta = _least_squares(_regressors(blocks), y)
    a, start, b = np.concatenate([[1.0], theta[:na]]), na, []
    for i, count in enumerate(nb):
        b.append(np.concatenate([np.zeros(structure.nk[i]), theta[start : start + count]]))
        start += count
    return a, b


def _hannan_rissanen(v: np.ndarray, nc: int, nd: int) -> tuple[np.ndarray, np.ndarray]:
    """ARMA D v = C e: a long AR gives the innovations, then a linear regression."""
    order = max(_LONG_ORDER, 3 * (nc + nd))
    innovations = lfilter(_long_ar(v, order), [1.0], v)
    regressors = _regressors([(v, 1, nd, -1.0), (innovations, 1, nc, 1.0)])
    theta = _least_squares(regressors, v - innovations)
    return stabilise(np.concatenate([[1.0], theta[nd:]])), stabilise(
        np.concatenate([[1.0], theta[:nd]])
    )


def _long_ar(v: np.ndarray, order: int) -> np.ndarray:
    """Monic A of a least-squares AR fit A v = e (the innovations filter)."""
    order = max(1, min(order, v.size // 4))
    theta = _least_squares(_regressors([(v, 1, order, -1.0)]), v)
    return np.concatenate([[1.0], theta])


def miso_initial_theta(structure: Any, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A predictor-stable linear start; ``u`` of shape (m, N), ``y`` of shape (N,).

    One input: the SISO start (:func:`casadi_oed.initialisation.initial_estimate`).
    ARX/ARMAX: least squares on the structure's own regressors (then
    Hannan–Rissanen for C on the residual). OE/BJ: a long ARX (order 20 or 3×
    the orders, at most N/(4(m+1))) gives each input's contribution
    ŷ_i = B̂_i/Â u_i, to which B_i/F_i is fitted by the SISO instrumental
    variables; C and D by Hannan–Rissanen on y − Σ B_i/F_i u_i.
    """
    s = structure
    if s.n_inputs == 1:
        return initial_estimate(siso_equivalent(s), u[0], y)
    c, d = np.ones(1), np.ones(1)
    if not any(s.nf):
        a, b = _long_arx(s, u, y, s.na, list(s.nb))
        if s.nc or s.nd:
            residual = lfilter(a, [1.0], y) - sum(
                lfilter(b_i, [1.0], u_i) for b_i, u_i in zip(b, u, strict=True)
            )
            c, d = _hannan_rissanen(residual, s.nc, s.nd)
        return s.theta_from_polynomials(a=a, b=b, c=c, d=d, f=[np.ones(1)] * s.n_inputs)
    size = max(_LONG_ORDER, 3 * max(nb + nf for nb, nf in zip(s.nb, s.nf, strict=True)))
    size = max(1, min(size, y.size // (4 * (s.n_inputs + 1))))
    a_long, b_long = _long_arx(s, u, y, size, [size] * s.n_inputs)
    b, f, simulated = [], [], np.zeros_like(y)
    for i in range(s.n_inputs):
        if not np.any(u[i]):
            # Nothing to fit (the estimator reports the unexcited input by name).
            b.append(np.zeros(s.nk[i] + s.nb[i]))
            f.append(np.ones(1))
            continue
        contribution = lfilter(b_long[i], a_long, u[i])
        theta = initial_estimate(OE(s.nb[i], s.nf[i], s.nk[i]), u[i], contribution)
        b.append(np.concatenate([np.zeros(s.nk[i]), theta[: s.nb[i]]]))
        f.append(stabilise(np.concatenate([[1.0], theta[s.nb[i] :]])))
        simulated += lfilter(b[i], f[i], u[i])
    if s.nc or s.nd:
        c, d = _hannan_rissanen(y - simulated, s.nc, s.nd)
    return s.theta_from_polynomials(b=b, c=c, d=d, f=f)
