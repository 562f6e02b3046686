"""Linear starting points for the prediction-error iteration.

Least squares for ARX and FIR (already the PEM optimum), instrumental variables
for the plant of OE and BJ (instruments simulated from a first ARX fit, so they
are uncorrelated with the noise in open loop), Hannan–Rissanen for C and D (a
long AR fit supplies the innovations, then a linear regression). Every starting
point is made predictor-stable by reflecting roots into the unit circle.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_toeplitz
from scipy.signal import lfilter

from .structures import PolynomialStructure

__all__ = ["initial_estimate", "stabilise"]

_LONG_AR_ORDER = 20


def stabilise(polynomial: np.ndarray, radius: float = 0.99) -> np.ndarray:
    """Reflect roots of a monic z⁻¹ polynomial outside ``radius`` to 1/conj(root)."""
    polynomial = np.asarray(polynomial, dtype=float)
    if polynomial.size <= 1:
        return polynomial
    roots = np.roots(polynomial)
    outside = np.abs(roots) >= 1.0
    roots[outside] = 1.0 / np.conj(roots[outside])
    roots = np.where(np.abs(roots) > radius, roots * radius / np.abs(roots), roots)
    return np.real(np.poly(roots))


def _regressors(*blocks: tuple[np.ndarray, int, int, float]) -> np.ndarray:
    """Columns sign·q^{-(first+i)} signal, i < count, of each (signal, first, count, sign) block.

    Filled in place (no shifted copies): what stacking ``sign * shift(signal, lag)``
    column by column gives.
    """
    size = blocks[0][0].size
    matrix = np.empty((size, sum(block[2] for block in blocks)), order="F")
    column = 0
    for signal, first, count, sign in blocks:
        for lag in range(first, first + count):
            lag = min(lag, size)
            matrix[:lag, column] = 0.0
            np.multiply(signal[: size - lag], sign, out=matrix[lag:, column])
            column += 1
    return matrix


def _arx(
    u: np.ndarray, y: np.ndarray, na: int, nb: int, nk: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares ARX fit; the monic A, the free b coefficients and the regressors."""
    regressors = _regressors((y, 1, na, -1.0), (u, nk, nb, 1.0))
    theta = np.linalg.lstsq(regressors, y, rcond=None)[0]
    return np.concatenate([[1.0], theta[:na]]), theta[na:], regressors


def _instrumental_oe(
    u: np.ndarray, y: np.ndarray, nb: int, nf: int, nk: int
) -> tuple[np.ndarray, np.ndarray]:
    """Plant B/F by two passes of instrumental variables started from ARX."""
    f, b, regressors = _arx(u, y, nf, nb, nk)
    if nf == 0:
        return f, b
    for _ in range(2):
        f = stabilise(f)
        simulated = lfilter(np.concatenate([np.zeros(nk), b]), f, u)
        # The u columns of the instruments are those of the regressors.
        instruments = regressors.copy(order="F")
        instruments[:, :nf] = _regressors((simulated, 1, nf, -1.0))
        theta = np.linalg.lstsq(instruments.T @ regressors, instruments.T @ y, rcond=None)[0]
        f, b = np.concatenate([[1.0], theta[:nf]]), theta[nf:]
    return stabilise(f), b


def _arma(v: np.ndarray, nc: int, nd: int) -> tuple[np.ndarray, np.ndarray]:
    """Hannan–Rissanen ARMA fit D v = C e; returns monic C and D."""
    order = max(_LONG_AR_ORDER, 3 * (nc + nd))
    # Long AR by Yule–Walker (autocorrelation + Toeplitz solve): no N × order
    # regressor matrix. The order + 1 lags are direct sums, O(N · order), cheaper
    # than the FFT of 2N points they would otherwise come from.
    size = v.size
    lags = range(min(order, size - 1) + 1)
    autocorrelation = np.array([v[lag:] @ v[: size - lag] for lag in lags]) / size
    autocorrelation = np.pad(autocorrelation, (0, order + 1 - autocorrelation.size))
    coefficients = solve_toeplitz(autocorrelation[:order], autocorrelation[1:])
    innovations = lfilter(np.concatenate([[1.0], -coefficients]), [1.0], v)
    regressors = _regressors((v, 1, nd, -1.0), (innovations, 1, nc, 1.0))
    theta = np.linalg.lstsq(regressors, v - innovations, rcond=None)[0]
    d = stabilise(np.concatenate([[1.0], theta[:nd]]))
    c = stabilise(np.concatenate([[1.0], theta[nd:]]))
    return c, d


def initial_estimate(structure: PolynomialStructure, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A predictor-stable starting θ for :func:`casadi_oed.identify`."""
    na, nb, nc, nd, nf, nk = structure.orders.values()
    if nf == 0:
        a, b, _ = _arx(u, y, na, nb, nk)
        c, d = np.ones(1), np.ones(1)
        if nc or nd:
            # Residuals of the ARX model are the coloured noise C/D e (ARMAX: D = 1).
            residual = lfilter(a, [1.0], y) - lfilter(np.concatenate([np.zeros(nk), b]), [1.0], u)
            c, d = _arma(residual, nc, nd)
        return structure.theta_from_polynomials(a=a, b=np.concatenate([np.zeros(nk), b]), c=c, d=d)
    f, b = _instrumental_oe(u, y, nb, nf, nk)
    b_full = np.concatenate([np.zeros(nk), b])
    c, d = np.ones(1), np.ones(1)
    if nc or nd:
        residual = y - lfilter(b_full, f, u)
        c, d = _arma(residual, nc, nd)
    return structure.theta_from_polynomials(b=b_full, f=f, c=c, d=d)
