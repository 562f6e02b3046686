"""Performance monitoring from routine closed-loop data (Bombois (2013) §8.1).

Two indicators, each with a confidence interval so that an alarm is a
statistical statement rather than a heuristic threshold:

* **variance monitoring** — the variances of u and y against the commissioning
  requirements (Bombois (2013) §8.1: "estimating the present input/output variances and
  verifying whether the performance requirements are still satisfied"); the
  interval uses Bartlett's formula var(σ̂²) ≈ (2/N) Σ_k r(k)² with the
  autocovariance r(k) of an AR model of the signal;
* **the minimum-variance (Harris) index** η = σ²_mv / σ²_y from the output alone
  and the known delay d: an AR(p) fit y = e/Â(z⁻¹) gives the impulse response h
  of the closed-loop disturbance model, whose first d terms no feedback can
  change, so σ²_mv = σ_e² Σ_{i<d} h_i² and η = Σ_{i<d} h_i² / Σ_i h_i² (1 under
  minimum-variance control, smaller otherwise). Its interval is the delta method
  on the least-squares covariance of Â.

Signals are mean-removed; the AR fit is ordinary least squares on t = p..N−1.

Both indicators assume a stationary signal. A random walk (an integrating
disturbance, a drift) fitted by least squares gives an A with a root just
inside the unit circle, which looks stationary, and an index or interval
that means nothing. The fit is therefore refused (:class:`UnstableModelError`)
unless the augmented Dickey–Fuller test (Dickey and Fuller, 1979) rejects a
unit root at the 5 % level: in the AR(p) regression the statistic is
τ = −Â(1)/sd(Â(1)), Â(1) = 1 + Σ â_i the coefficient of y(t−1) in the
differenced form Δy(t) = −A(1) y(t−1) + Σ φ_i Δy(t−i) + e(t), and its
critical value for a mean-removed signal is −2.86. Refusing is preferred to a
warning: the numbers returned for a non-stationary signal are not estimates
of anything, and the remedy (difference the signal, remove the trend) is the
user's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats
from scipy.signal import lfilter

from ..checks import as_count, as_float_array, as_number
from ..errors import DimensionError, InputError, InputTypeError, UnstableModelError

__all__ = [
    "ARFit",
    "HarrisIndex",
    "VarianceCheck",
    "fit_ar",
    "harris_index",
    "monitor_variances",
]

_IMPULSE_LENGTH = 4096
#: 5 % critical value of the Dickey–Fuller τ for a mean-removed signal (asymptotic).
UNIT_ROOT_CRITICAL = -2.86


@dataclass(frozen=True)
class ARFit:
    """Least-squares AR(p) model y(t) = e(t)/A(z⁻¹), A = 1 + a_1 z⁻¹ + … + a_p z⁻ᵖ.

    Attributes
    ----------
    a : numpy.ndarray, shape (p + 1,)
        A in z⁻¹ ascending (monic).
    covariance : numpy.ndarray, shape (p, p)
        Covariance of (a_1 … a_p), σ̂² (ΦᵀΦ)⁻¹.
    noise_variance : float
        σ̂_e², the residual variance.
    n_samples : int
    """

    a: np.ndarray
    covariance: np.ndarray
    noise_variance: float
    n_samples: int

    def impulse_response(self, length: int = _IMPULSE_LENGTH) -> np.ndarray:
        """h_i of 1/A, i = 0..length−1."""
        return _impulse(self.a, length)

    def autocovariance(self, lags: int) -> np.ndarray:
        """r(k) = σ_e² Σ_i h_i h_{i+k}, k = 0..lags−1."""
        h = self.impulse_response(_IMPULSE_LENGTH + lags)
        return self.noise_variance * np.array([h[: h.size - k] @ h[k:] for k in range(lags)])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "a": self.a.tolist(),
            "covariance": self.covariance.tolist(),
            "noise_variance": self.noise_variance,
            "n_samples": self.n_samples,
        }


def _impulse(a: np.ndarray, length: int) -> np.ndarray:
    unit = np.zeros(length)
    unit[0] = 1.0
    return lfilter([1.0], a, unit)


def _check_signal(signal: Any, name: str, minimum: int) -> np.ndarray:
    values = as_float_array(signal, name)
    if values.size < minimum:
        raise DimensionError(f"{name} needs at least {minimum} samples, got {values.size}")
    return values - values.mean()


def fit_ar(signal: Any, order: int, *, name: str = "signal") -> ARFit:
    """Least-squares AR(``order``) fit of a (mean-removed) stationary signal.

    Parameters
    ----------
    signal : array_like, shape (N,)
        At least 10 ``order`` samples.
    order : int
        p ≥ 1.
    name : str
        The signal's name in error messages.

    Raises
    ------
    UnstableModelError
        If the fitted A is unstable or the signal has a unit root (module docstring).
    InputError
        If ``order`` is not a positive integer or the signal is constant.
    """
    order = as_count(order, "order", 1)
    y = _check_signal(signal, name, 10 * order)
    if not np.any(y):
        raise InputError(f"{name} is constant: it has no variance to model")
    n = y.size
    regressors = np.column_stack([-y[order - i - 1 : n - i - 1] for i in range(order)])
    target = y[order:]
    coefficients, *_ = np.linalg.lstsq(regressors, target, rcond=None)
    residual = target - regressors @ coefficients
    sigma2 = float(residual @ residual) / residual.size
    a = np.concatenate([[1.0], coefficients])
    if np.abs(np.roots(a)).max(initial=0.0) >= 1.0:
        raise UnstableModelError(
            f"the AR({order}) fit of {name} is unstable; {name} is not stationary "
            "(drift, integrating disturbance?): difference it or remove the trend first"
        )
    gram = regressors.T @ regressors
    if np.linalg.matrix_rank(gram) < order:
        raise InputError(f"{name} does not determine an AR({order}) model; lower the order")
    covariance = sigma2 * np.linalg.inv(gram)
    _check_unit_root(a, covariance, order, name)
    return ARFit(a, covariance, sigma2, n)


def _check_unit_root(a: np.ndarray, covariance: np.ndarray, order: int, name: str) -> None:
    level = float(a.sum())  # A(1)
    spread = float(np.sqrt(max(covariance.sum(), 0.0)))
    tau = -level / spread if spread > 0 else -np.inf
    if tau > UNIT_ROOT_CRITICAL:
        raise UnstableModelError(
            f"{name} has a unit root (random walk, drift, integrating disturbance): the "
            f"Dickey–Fuller statistic of its AR({order}) fit is τ = {tau:.3g} > "
            f"{UNIT_ROOT_CRITICAL} (5 %), so stationarity is not established; difference "
            "it or remove the trend first"
        )


@dataclass(frozen=True)
class HarrisIndex:
    """The minimum-variance (Harris) index with its confidence interval.

    Attributes
    ----------
    index : float
        η = σ²_mv / σ²_y in (0, 1].
    lower, upper : float
        Confidence interval at level ``alpha`` (delta method), clipped to [0, 1].
    minimum_variance : float
        σ²_mv = σ̂_e² Σ_{i<d} h_i².
    output_variance : float
        σ²_y of the AR model (σ̂_e² Σ_i h_i²).
    delay : int
    alpha : float
    fit : ARFit
    """

    index: float
    lower: float
    upper: float
    minimum_variance: float
    output_variance: float
    delay: int
    alpha: float
    fit: ARFit

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "index": self.index,
            "lower": self.lower,
            "upper": self.upper,
            "minimum_variance": self.minimum_variance,
            "output_variance": self.output_variance,
            "delay": self.delay,
            "alpha": self.alpha,
            "fit": self.fit.to_dict(),
        }


def _index_of(a: np.ndarray, delay: int) -> float:
    h = _impulse(a, _IMPULSE_LENGTH)
    return float(h[:delay] @ h[:delay] / (h @ h))


def harris_index(y: Any, delay: int, *, order: int = 20, alpha: float = 0.95) -> HarrisIndex:
    """Minimum-variance index of routine output data, known delay d (module docstring).

    Parameters
    ----------
    y : array_like, shape (N,)
        Routine closed-loop output (deviation from set point).
    delay : int
        The plant delay d ≥ 1 in samples (the horizon no controller can act on).
    order : int
        AR order p of the closed-loop disturbance model.
    alpha : float
        Confidence level of the interval.

    Returns
    -------
    HarrisIndex

    Raises
    ------
    UnstableModelError
        A non-stationary output (an unstable AR fit, or a unit root: module docstring).
    InputError, InputTypeError
        Bad delay, order or level.
    """
    if isinstance(delay, bool) or not isinstance(delay, int | np.integer):
        raise InputTypeError(f"delay must be a positive integer (samples), got {delay!r}")
    if delay < 1:
        raise InputError(f"delay must be a positive integer (samples), got {delay!r}")
    delay, alpha = int(delay), _level(alpha)
    fit = fit_ar(y, order, name="y")
    index = _index_of(fit.a, delay)
    # Delta method: central differences of η(a) in the AR coefficients.
    gradient = np.empty(order)
    for i in range(order):
        step = 1e-6 * max(1.0, abs(fit.a[i + 1]))
        up, down = fit.a.copy(), fit.a.copy()
        up[i + 1] += step
        down[i + 1] -= step
        gradient[i] = (_index_of(up, delay) - _index_of(down, delay)) / (2 * step)
    spread = stats.norm.ppf(0.5 + alpha / 2) * np.sqrt(max(gradient @ fit.covariance @ gradient, 0))
    h = fit.impulse_response()
    return HarrisIndex(
        index=index,
        lower=float(max(index - spread, 0.0)),
        upper=float(min(index + spread, 1.0)),
        minimum_variance=float(fit.noise_variance * (h[:delay] @ h[:delay])),
        output_variance=float(fit.noise_variance * (h @ h)),
        delay=int(delay),
        alpha=alpha,
        fit=fit,
    )


@dataclass(frozen=True)
class VarianceCheck:
    """A signal's variance against its commissioning requirement.

    Attributes
    ----------
    signal : str
    variance : float
        Sample variance σ̂².
    lower, upper : float
        Confidence interval at level ``alpha`` (Bartlett, AR autocovariance).
    requirement : float
        The commissioning bound.
    alarm : bool
        The requirement is violated with confidence: ``lower > requirement``.
    alpha : float
    """

    signal: str
    variance: float
    lower: float
    upper: float
    requirement: float
    alarm: bool
    alpha: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return dict(vars(self))


def _level(alpha: Any) -> float:
    if isinstance(alpha, bool) or not isinstance(alpha, int | float | np.integer | np.floating):
        raise InputTypeError(f"alpha must be in (0, 1), got {type(alpha).__name__} {alpha!r}")
    if not 0 < alpha < 1:
        raise InputError(f"alpha must be in (0, 1), got {alpha}")
    return float(alpha)


def variance_interval(
    signal: Any, *, order: int = 20, alpha: float = 0.95, name: str = "signal"
) -> tuple:
    """Sample variance and its interval by Bartlett's formula (2/N) Σ_k r(k)²."""
    order = as_count(order, "order", 1)
    alpha = _level(alpha)
    values = _check_signal(signal, name, 10 * order)
    variance = float(values @ values) / values.size
    fit = fit_ar(values, order, name=name)
    r = fit.autocovariance(_IMPULSE_LENGTH // 4)
    spread_var = 2.0 / values.size * (r[0] ** 2 + 2.0 * (r[1:] @ r[1:]))
    spread = stats.norm.ppf(0.5 + alpha / 2) * np.sqrt(spread_var)
    return variance, max(variance - spread, 0.0), variance + spread


def monitor_variances(
    u: Any,
    y: Any,
    requirements: dict[str, float],
    *,
    order: int = 20,
    alpha: float = 0.95,
) -> dict[str, VarianceCheck]:
    """Input/output variance monitoring against the commissioning requirements (Bombois (2013)
    §8.1).

    Parameters
    ----------
    u, y : array_like, shape (N,)
        Routine closed-loop input and output.
    requirements : dict
        Upper bounds on the variances, keys among ``"u"`` and ``"y"``.
    order : int
        AR order behind the interval.
    alpha : float
        Confidence level; an alarm is raised when the whole interval lies above
        the requirement (false-alarm probability ≤ (1 − α)/2 asymptotically).

    Returns
    -------
    dict of str to VarianceCheck
    """
    if not isinstance(requirements, dict):
        raise InputTypeError(
            f"requirements must be a non-empty dict like {{'y': 0.5}}, got {requirements!r}"
        )
    if not requirements:
        raise InputError("requirements must be a non-empty dict like {'y': 0.5}, got {}")
    signals = {"u": u, "y": y}
    for name in requirements:
        if name not in signals:
            raise InputError(f"requirements keys must be 'u' or 'y', got {name!r}")
    order, alpha = as_count(order, "order", 1), _level(alpha)
    bounds = {
        name: as_number(bound, f"requirements[{name!r}]", lower=0.0, lower_open=True)
        for name, bound in requirements.items()
    }
    checks = {}
    for name, bound in bounds.items():
        variance, lower, upper = variance_interval(
            signals[name], order=order, alpha=alpha, name=name
        )
        checks[name] = VarianceCheck(name, variance, lower, upper, bound, lower > bound, alpha)
    return checks
