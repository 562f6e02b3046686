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

from .polynomials import shift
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


def _lagged(signal: np.ndarray, first: int, count: int) -> np.ndarray:
    return (
        np.column_stack([shift(signal, first + i) for i in range(count)])
        if count
        else (np.empty((signal.size, 0)))
    )


def _arx(u: np.ndarray, y: np.ndarray, na: int, nb: int, nk: int) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares ARX fit; returns the monic A and the free b coefficients."""
    regressors = np.hstack([-_lagged(y, 1, na), _lagged(u, nk, nb)])
    theta = np.linalg.lstsq(regressors, y, rcond=None)[0]
    return np.concatenate([[1.0], theta[:na]]), theta[na:]


def _instrumental_oe(
    u: np.ndarray, y: np.ndarray, nb: int, nf: int, nk: int
) -> tuple[np.ndarray, np.ndarray]:
    """Plant B/F by two passes of instrumental variables started from ARX."""
    f, b = _arx(u, y, nf, nb, nk)
    if nf == 0:
        return f, b
    regressors = np.hstack([-_lagged(y, 1, nf), _lagged(u, nk, nb)])
    for _ in range(2):
        f = stabilise(f)
        simulated = lfilter(np.concatenate([np.zeros(nk), b]), f, u)
        instruments = np.hstack([-_lagged(simulated, 1, nf), _lagged(u, nk, nb)])
        theta = np.linalg.lstsq(instruments.T @ regressors, instruments.T @ y, rcond=None)[0]
        f, b = np.concatenate([[1.0], theta[:nf]]), theta[nf:]
    return stabilise(f), b


def _arma(v: np.ndarray, nc: int, nd: int) -> tuple[np.ndarray, np.ndarray]:
    """Hannan–Rissanen ARMA fit D v = C e; returns monic C and D."""
    order = max(_LONG_AR_ORDER, 3 * (nc + nd))
    # Long AR by Yule–Walker (FFT autocorrelation + Toeplitz solve): no N × order
    # regressor matrix, ~8x faster than least squares at N = 10⁵ (benchmarks/).
    size = 1 << int(np.ceil(np.log2(2 * v.size)))
    spectrum = np.fft.rfft(v, size)
    autocorrelation = np.fft.irfft(spectrum * spectrum.conj(), size)[: order + 1] / v.size
    coefficients = solve_toeplitz(autocorrelation[:order], autocorrelation[1:])
    innovations = lfilter(np.concatenate([[1.0], -coefficients]), [1.0], v)
    regressors = np.hstack([-_lagged(v, 1, nd), _lagged(innovations, 1, nc)])
    theta = np.linalg.lstsq(regressors, v - innovations, rcond=None)[0]
    d = stabilise(np.concatenate([[1.0], theta[:nd]]))
    c = stabilise(np.concatenate([[1.0], theta[nd:]]))
    return c, d


def initial_estimate(structure: PolynomialStructure, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A predictor-stable starting θ for :func:`casadi_oed.identify`."""
    na, nb, nc, nd, nf, nk = structure.orders.values()
    if nf == 0:
        a, b = _arx(u, y, na, nb, nk)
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
