"""Model validation on data: k-step-ahead prediction, simulation and the fit in %.

What MATLAB's ``predict``/``compare``/``sim`` give, for the polynomial models of
:mod:`casadi_oed.structures` (Bombois (2013) §6.1: y = G u + H e).

The k-step-ahead predictor of y(t) from y up to t − k and u up to t is

    ŷ(t | t − k) = W̄_k G u + (1 − W̄_k) y,   W̄_k = H̄_k H⁻¹,

H̄_k(q) = Σ_{i<k} h_i q⁻ⁱ the first k impulse-response terms of H (Ljung,
*System Identification*, 2nd ed., (3.31)); k = 1 gives the one-step predictor of
the prediction-error criterion (W̄_1 = H⁻¹, ε = y − ŷ), k = ∞ the simulation
ŷ = G u. With H = C/(A D), G = B/(A F): W̄_k G = H̄_k D B/(C F) and
W̄_k = H̄_k A D/C, all filtered from rest (zero initial conditions, as the
estimator uses).

The fit is the normalised root-mean-square fit of ``compare``:
fit = 100 (1 − ‖y − ŷ‖ / ‖y − mean(y)‖) %.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import lfilter

from .checks import as_float_array
from .errors import DimensionError, InputError, InputTypeError
from .experiment import Dataset
from .identification import Estimate
from .structures import PolynomialStructure

__all__ = ["Comparison", "compare", "fit_percent", "predict"]


def fit_percent(measured: Any, predicted: Any) -> float:
    """NRMSE fit 100 (1 − ‖y − ŷ‖/‖y − ȳ‖) in % (100: perfect; can be negative).

    Raises
    ------
    InputError
        If ``measured`` is constant (the fit is undefined).
    """
    y = as_float_array(measured, "measured")
    y_hat = as_float_array(predicted, "predicted")
    if y.shape != y_hat.shape:
        raise DimensionError(f"measured has shape {y.shape} but predicted has {y_hat.shape}")
    spread = np.linalg.norm(y - y.mean())
    if spread == 0.0:
        raise InputError("measured is constant: the fit in % is undefined")
    return float(100.0 * (1.0 - np.linalg.norm(y - y_hat) / spread))


def _polynomial_model(model: Any) -> tuple[PolynomialStructure, np.ndarray]:
    if isinstance(model, Estimate) and isinstance(model.structure, PolynomialStructure):
        return model.structure, model.theta
    if isinstance(model, tuple) and len(model) == 2 and isinstance(model[0], PolynomialStructure):
        return model[0], model[0].check_theta(model[1])
    raise InputTypeError(
        "model must be an Estimate of a polynomial structure or a (structure, theta) pair, "
        f"got {type(model).__name__}"
    )


def _horizon(horizon: Any) -> float:
    if horizon == np.inf:
        return np.inf
    if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer) or horizon < 1:
        raise InputError(f"horizon must be a positive integer or numpy.inf, got {horizon!r}")
    return int(horizon)


def predict(model: Any, data: Dataset, horizon: int | float = 1) -> np.ndarray:
    """ŷ(t | t − k) of ``model`` on ``data`` (k = ``horizon``; ``numpy.inf``: simulation).

    Parameters
    ----------
    model : Estimate or (PolynomialStructure, theta)
    data : Dataset
        Measured u and y (open or closed loop: the predictor only uses u and y).
    horizon : int or numpy.inf
        Prediction horizon k ≥ 1 in samples.

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    structure, theta = _polynomial_model(model)
    if not isinstance(data, Dataset):
        raise InputTypeError(f"data must be a Dataset, got {type(data).__name__}")
    data.require_single_channel("predict")
    k = _horizon(horizon)
    p = structure.polynomials(theta)
    plant_den = np.convolve(p["a"], p["f"])
    if k == np.inf:
        return lfilter(p["b"], plant_den, data.u)
    noise_den = np.convolve(p["a"], p["d"])
    impulse = np.zeros(int(k))
    impulse[0] = 1.0
    truncated = lfilter(p["c"], noise_den, impulse)  # H̄_k: the first k terms of H
    weight_num = np.convolve(truncated, noise_den)  # W̄_k = H̄_k A D / C
    from_u = lfilter(
        np.convolve(np.convolve(truncated, p["d"]), p["b"]), np.convolve(p["c"], p["f"]), data.u
    )
    return from_u + data.y - lfilter(weight_num, p["c"], data.y)


@dataclass(frozen=True)
class Comparison:
    """Measured output against a model's prediction (MATLAB's ``compare``).

    Attributes
    ----------
    measured, predicted : numpy.ndarray, shape (N,)
    fit : float
        NRMSE fit in % (:func:`fit_percent`).
    horizon : int or float
        k of the k-step-ahead prediction (``inf``: simulation).
    sampling_time : float or None
        Ts of the data, for the time axis of :meth:`plot`.
    """

    measured: np.ndarray
    predicted: np.ndarray
    fit: float
    horizon: float
    sampling_time: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the fit and the horizon; no signals)."""
        horizon = None if self.horizon == np.inf else int(self.horizon)
        return {"fit_percent": self.fit, "horizon": horizon, "simulation": horizon is None}

    def plot(self, ax: Any = None, *, label: str = "model") -> Any:
        """Measured and predicted output over time, the fit in the legend."""
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(8, 3.5), layout="constrained")
        n = self.measured.size
        time = np.arange(n) * (self.sampling_time or 1.0)
        what = "simulation" if self.horizon == np.inf else f"{int(self.horizon)}-step prediction"
        ax.plot(time, self.measured, color="0.45", lw=0.8, label="measured y")
        ax.plot(time, self.predicted, lw=0.9, label=f"{label}, {what}: fit {self.fit:.1f} %")
        ax.set_xlabel("time [s]" if self.sampling_time else "sample")
        ax.set_ylabel("output y")
        ax.legend(loc="upper right", fontsize="small")
        ax.grid(True, alpha=0.3)
        return ax


def compare(model: Any, data: Dataset, horizon: int | float = np.inf) -> Comparison:
    """Fit of ``model`` on (validation) ``data``: simulation by default, as ``compare``.

    Parameters
    ----------
    model : Estimate or (PolynomialStructure, theta)
    data : Dataset
        Fresh data (not the estimation data, for an honest fit).
    horizon : int or numpy.inf
        ``inf`` (default): simulation ŷ = G u; k ≥ 1: k-step-ahead prediction.

    Returns
    -------
    Comparison
    """
    predicted = predict(model, data, horizon)
    sampling_time = getattr(data, "sampling_time", None)
    return Comparison(
        data.y.copy(), predicted, fit_percent(data.y, predicted), _horizon(horizon), sampling_time
    )
