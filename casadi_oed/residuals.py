"""Residual tests of an identified model: whiteness of ε and independence from u.

For a model that contains the true system, ε(t, θ̂) is (asymptotically) the
white noise e(t), uncorrelated with past inputs. With R_ε(τ) = (1/N) Σ ε(t+τ)ε(t)
and R_εu(τ) = (1/N) Σ ε(t+τ)u(t):

* whiteness: √N R_ε(τ)/R_ε(0), τ = 1..M, are asymptotically i.i.d. N(0, 1);
  per-lag band ±z/√N and the portmanteau statistic N Σ ρ(τ)² ~ χ²(M);
* independence: √N R_εu(τ) is asymptotically Gaussian with
  cov(τ1, τ2) = R_ε(0) R_u(τ1 − τ2) (ε white, independent of u), so the per-lag
  band is ±z √(R_ε(0) R_u(0)/N) and N rᵀ Σ⁻¹ r ~ χ²(number of lags).

In closed loop u(t) depends on ε at earlier times (feedback), so only τ ≥ 1 is
tested there (ε(t+τ) against the past input); in open loop −M..M.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.linalg import toeplitz
from scipy.stats import chi2, norm

from .errors import InputError, InputTypeError
from .experiment import Dataset

__all__ = ["ResidualAnalysis", "residual_tests"]


@dataclass(frozen=True)
class ResidualAnalysis:
    """Result of :func:`residual_tests` (normalised correlations and their bands)."""

    lags: np.ndarray
    autocorrelation: np.ndarray
    autocorrelation_bound: float
    whiteness_statistic: float
    whiteness_threshold: float
    cross_lags: np.ndarray
    cross_correlation: np.ndarray
    cross_bound: float
    independence_statistic: float
    independence_threshold: float
    alpha: float

    @property
    def white(self) -> bool:
        """Portmanteau whiteness test passed at level alpha."""
        return self.whiteness_statistic <= self.whiteness_threshold

    @property
    def independent(self) -> bool:
        """Input–residual independence test passed at level alpha."""
        return self.independence_statistic <= self.independence_threshold

    @property
    def passed(self) -> bool:
        """Both tests passed."""
        return self.white and self.independent

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        content = {
            k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(self).items()
        }
        content.update(white=self.white, independent=self.independent, passed=self.passed)
        return content


def _correlation(x: np.ndarray, y: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """(1/N) Σ_t x(t + τ) y(t) for each τ (FFT-based, zero padded)."""
    n = x.size
    size = 1 << int(np.ceil(np.log2(2 * n)))
    full = np.fft.irfft(np.fft.rfft(x, size) * np.conj(np.fft.rfft(y, size)), size) / n
    return full[np.mod(lags, size)]


def residual_tests(
    estimate: Any, data: Dataset, *, max_lag: int = 25, alpha: float = 0.99
) -> ResidualAnalysis:
    """Whiteness and independence tests of the residuals of ``estimate`` on ``data``.

    Parameters
    ----------
    estimate : Estimate
        Identified model (its structure and θ̂ are used).
    data : Dataset
        Validation data (may be the estimation data).
    max_lag : int
        Number M of lags tested.
    alpha : float
        Confidence level of the bands and the χ² thresholds.

    Returns
    -------
    ResidualAnalysis
    """
    if not isinstance(data, Dataset):
        raise InputTypeError(f"data must be a Dataset, got {type(data).__name__}")
    data.require_single_channel("residual_tests")
    if not 0.0 < alpha < 1.0:
        raise InputError(f"alpha must be in (0, 1), got {alpha}")
    n = data.n_samples
    if not 1 <= max_lag < n // 2:
        raise InputError(f"max_lag must be in [1, N/2) = [1, {n // 2}), got {max_lag}")
    eps = estimate.structure.prediction_error(estimate.theta, data.u, data.y)
    u = data.u - data.u.mean()
    z = float(norm.ppf(0.5 + alpha / 2))
    lags = np.arange(1, max_lag + 1)
    r_eps = _correlation(eps, eps, np.arange(max_lag + 1))
    rho = r_eps[1:] / r_eps[0]
    closed_loop = data.controller is not None
    cross_lags = lags if closed_loop else np.arange(-max_lag, max_lag + 1)
    r_cross = _correlation(eps, u, cross_lags)
    r_u = _correlation(u, u, np.arange(2 * max_lag + 1))
    covariance = r_eps[0] * toeplitz(r_u[: cross_lags.size])
    statistic = n * float(r_cross @ np.linalg.solve(covariance, r_cross))
    scale = np.sqrt(r_eps[0] * r_u[0])
    return ResidualAnalysis(
        lags=lags,
        autocorrelation=rho,
        autocorrelation_bound=z / np.sqrt(n),
        whiteness_statistic=n * float(rho @ rho),
        whiteness_threshold=float(chi2.ppf(alpha, max_lag)),
        cross_lags=cross_lags,
        cross_correlation=r_cross / scale,
        cross_bound=z / np.sqrt(n),
        independence_statistic=statistic,
        independence_threshold=float(chi2.ppf(alpha, cross_lags.size)),
        alpha=alpha,
    )
