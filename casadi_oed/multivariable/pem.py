"""Prediction-error identification of multivariable models (Bombois (2013) §6.1, vector form).

With p outputs and the noise covariance Λ unknown, the maximum-likelihood
prediction-error criterion is

    V_N(θ) = log det Λ̂_N(θ),     Λ̂_N(θ) = (1/N) Σ_t ε(t, θ) ε(t, θ)ᵀ,

(the scalar criterion (6.4) when p = 1: log of the mean square). Its gradient is
−(2/N) Σ_t ψ_t Λ̂⁻¹ ε_t, so a Gauss–Newton step is the weighted least-squares step
with the weight Λ̂⁻¹ re-estimated at every iterate:

    δ = (Σ_t ψ_t Λ̂⁻¹ ψ_tᵀ)⁻¹ Σ_t ψ_t Λ̂⁻¹ ε_t,

halved until V_N decreases inside the stable-predictor region (the concavity of
log det makes the full step with a frozen weight a descent step). The iteration
stops when the predicted decrease (1/N) δᵀ Σ ψ Λ̂⁻¹ ε of V_N — for one output the
relative decrease of Σ ε² — falls below ``settings.tolerance``. The covariance is
(6.7) with Λ̂ for σ_e²: P_θ = (Σ_t ψ_t Λ̂⁻¹ ψ_tᵀ)⁻¹.

Experiments merged in one Dataset are filtered separately, each from rest. Data
of extreme magnitude are rescaled channel by channel with powers of two (exact)
when the structure can rescale θ (:meth:`MultivariableStructure.theta_scale`).
Only u and y are used, so closed-loop data are handled by the direct method.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import check_fields, count, known_fields, number
from ..errors import DimensionError, InputError, InputTypeError, NotInformativeError, SolverError
from ..identifiability import MIN_STEADY_FACTOR, describe_direction, uninformative_directions
from .estimate import MultivariableEstimate
from .segments import data_segments
from .structure import MultivariableStructure

__all__ = ["MultivariableSettings", "identify_multivariable"]

_SAFE_RANGE = (2.0**-300, 2.0**300)
"""Channels whose peak lies in this range are used as they are (bit-for-bit unchanged)."""

_FLOOR = 1e-30
"""Λ̂ gets this fraction of each output's mean square on its diagonal (zero residuals)."""


@known_fields
@dataclass(frozen=True)
class MultivariableSettings:
    """Settings of the Gauss–Newton iteration of :func:`identify_multivariable`.

    Parameters
    ----------
    max_iterations : int
        Iteration limit; reaching it without convergence raises SolverError.
    tolerance : float
        Convergence when the predicted decrease of log det Λ̂ falls below this value.
    informativity_tolerance : float
        Directions whose scaled information eigenvalue is below this fraction of
        the largest are reported as not identifiable.
    """

    max_iterations: int = 100
    tolerance: float = 1e-12
    informativity_tolerance: float = 1e-10

    def __post_init__(self) -> None:
        open_unit = number(lower=0.0, upper=1.0, lower_open=True, upper_open=True)
        check_fields(
            self,
            {
                "max_iterations": count(1),
                "tolerance": open_unit,
                "informativity_tolerance": open_unit,
            },
        )


def identify_multivariable(
    structure: MultivariableStructure,
    data: Any,
    *,
    theta_init: Any = None,
    settings: MultivariableSettings | None = None,
) -> MultivariableEstimate:
    """Prediction-error estimate of a multivariable structure and its covariance.

    Parameters
    ----------
    structure : MultivariableStructure
    data : Dataset
        With as many input and output channels as the structure; open or closed
        loop; merged experiments are never filtered across their boundaries.
    theta_init : array_like, optional
        Starting point (its predictor must be stable); by default
        ``structure.initial_theta`` on all the data.
    settings : MultivariableSettings, optional

    Returns
    -------
    MultivariableEstimate

    Raises
    ------
    DimensionError
        If the channel counts of data and structure differ, or the data are too
        short for the structure's order and lags.
    InputError
        If an output channel is zero at every sample, the prediction errors of
        some outputs are exactly related (Λ̂ singular; the outputs are named),
        ``theta_init`` gives an unstable predictor, or the result over- or
        underflows float64.
    NotInformativeError
        If the data do not identify every parameter; the message names the input
        channel(s) that lack excitation and the parameter directions.
    SolverError
        If the iteration does not converge.
    """
    if not isinstance(structure, MultivariableStructure):
        raise InputTypeError(
            f"structure must be a MultivariableStructure, got {type(structure).__name__}"
        )
    settings = MultivariableSettings() if settings is None else settings
    if not isinstance(settings, MultivariableSettings):
        raise InputTypeError(
            f"settings must be a MultivariableSettings, got {type(settings).__name__}"
        )
    segments, names = data_segments(structure, data)
    _check_sizes(structure, segments)
    y_all = np.vstack([y for _, y in segments])
    u_all = np.vstack([u for u, _ in segments])
    silent = np.flatnonzero(~np.any(y_all, axis=0))
    if silent.size:
        raise InputError(
            f"output channel {names['outputs'][silent[0]]!r} of data is zero at every sample: "
            "there is nothing to identify (its noise variance estimate would be 0)"
        )
    input_scale, output_scale = _power_of_two(u_all), _power_of_two(y_all)
    scale = structure.theta_scale(input_scale, output_scale)
    if scale is None:
        input_scale, output_scale = np.ones_like(input_scale), np.ones_like(output_scale)
        scale = np.ones(structure.n_params)
    scaled = [(u / input_scale, y / output_scale) for u, y in segments]
    if theta_init is None:
        theta = structure.initial_theta(u_all / input_scale, y_all / output_scale)
    else:
        theta = structure.check_theta(theta_init, "theta_init") / scale
        if not structure.predictor_is_stable(theta * scale):
            raise InputError("theta_init gives an unstable predictor")
    fit = _gauss_newton(structure, scaled, theta, settings, names["outputs"])
    theta, information, noise = fit["theta"], fit["information"], fit["noise_covariance"]
    _check_informative(structure, fit, scale, names, u_all, settings)
    with np.errstate(over="ignore", under="ignore"):
        information = information / np.outer(scale, scale)
        noise = noise * np.outer(output_scale, output_scale)
        covariance = np.linalg.inv(information)
    if not (np.all(np.isfinite(covariance)) and np.all(np.isfinite(noise))):
        raise InputError(
            "data are too large or too small for float64: the covariance or the noise "
            "covariance over- or underflows; rescale data.u and data.y (change their units)"
        )
    eps = fit["eps"] * output_scale
    return MultivariableEstimate(
        structure=structure,
        theta=theta * scale,
        covariance=0.5 * (covariance + covariance.T),
        noise_covariance=noise,
        n_samples=y_all.shape[0],
        information=0.5 * (information + information.T),
        iterations=fit["iterations"],
        metadata={
            "criterion": float(np.linalg.slogdet(noise)[1]),
            "method": "prediction error, log det criterion (Gauss–Newton)",
            "experiments": len(segments),
            "steady_start": fit["steady_start"],
            "input_names": names["inputs"],
            "output_names": names["outputs"],
            # MATLAB's "fit to estimation data" (1-step prediction focus), per output.
            "fit_percent": _prediction_fit(y_all, eps),
        },
        sampling_time=names["sampling_time"],
    )


def _check_sizes(structure: MultivariableStructure, segments: list[Any]) -> None:
    """Refuse data too short for the structure (an order the data cannot carry)."""
    lag, k, p = structure.longest_lag, structure.n_params, structure.n_outputs
    lengths = [u.shape[0] for u, _ in segments]
    short = [length for length in lengths if length <= lag]
    if short:
        raise DimensionError(
            f"data merges experiments of {short} samples; {structure!r} needs more than its "
            f"longest lag ({lag}) in each"
        )
    usable = sum(lengths) - lag * len(segments)
    if p * usable <= 2 * k or usable <= p:
        need = max(2 * k // p + 1, p + 1) + lag * len(segments)
        raise DimensionError(
            f"data have N={sum(lengths)} samples in {len(segments)} experiment(s): too few for "
            f"{structure!r}, whose k={k} parameters, {p} outputs and lags up to {lag} need "
            f"N >= {need} (p (N - lags) > 2k and N - lags > p); shorten the orders or "
            "collect more data"
        )


def _power_of_two(signals: np.ndarray) -> np.ndarray:
    """Per channel: 1 when the peak is in :data:`_SAFE_RANGE` (or zero), else 2^e ≈ the peak."""
    peaks = np.max(np.abs(signals), axis=0)
    inside = (peaks == 0) | ((peaks >= _SAFE_RANGE[0]) & (peaks <= _SAFE_RANGE[1]))
    exponents = np.frexp(np.where(peaks > 0, peaks, 1.0))[1]
    return np.where(inside, 1.0, np.ldexp(1.0, exponents))


def _errors(
    structure: MultivariableStructure, segments: list[Any], theta: np.ndarray, gradient: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """ε (N, p) and, when asked, ψ (N, p, k), each experiment from rest."""
    if not gradient:
        return np.vstack([structure.prediction_error(theta, u, y) for u, y in segments]), None
    parts = [structure.prediction_error_and_gradient(theta, u, y) for u, y in segments]
    return np.vstack([part[0] for part in parts]), np.concatenate([part[1] for part in parts])


def _log_det(eps: np.ndarray, floor: np.ndarray) -> tuple[float, np.ndarray]:
    """V_N = log det Λ̂ and Λ̂ = εᵀε/N + floor."""
    noise = eps.T @ eps / eps.shape[0] + floor
    sign, value = np.linalg.slogdet(noise)
    return (float(value) if sign > 0 else -np.inf), noise


def _whitened(eps: np.ndarray, psi: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, ...]:
    """L⁻¹ε and L⁻¹ψ per sample with Λ̂ = L Lᵀ, so Σ ψ Λ̂⁻¹ ψᵀ is a plain Gram matrix."""
    # L is p x p (a few channels): its explicit inverse is as accurate as a
    # triangular solve and lets one broadcast product whiten all N samples.
    inverse = np.linalg.inv(np.linalg.cholesky(noise))
    return eps @ inverse.T, np.matmul(inverse, psi)


def _check_noise(noise: np.ndarray, output_names: list[str]) -> None:
    """Refuse a singular Λ̂: outputs whose prediction errors are exactly related."""
    scale = np.sqrt(np.diag(noise))
    values, vectors = np.linalg.eigh(noise / np.outer(scale, scale))
    if values[0] > 1e-12:
        return
    related = [output_names[i] for i in np.flatnonzero(np.abs(vectors[:, 0]) > 0.1)]
    raise InputError(
        f"the prediction errors of the outputs {related} are linearly dependent (the noise "
        f"covariance estimate is singular, smallest scaled eigenvalue {values[0]:.2g}): one "
        "output is an exact combination of the others; remove it (data.channels(outputs=...))"
    )


def _gauss_newton(
    structure: MultivariableStructure,
    segments: list[Any],
    theta: np.ndarray,
    settings: MultivariableSettings,
    output_names: list[str],
) -> dict[str, Any]:
    """The log det minimiser from ``theta``, with ε, whitened ψ and Σ ψ Λ̂⁻¹ ψᵀ there."""
    y = np.vstack([y for _, y in segments])
    n = y.shape[0]
    power = np.mean(y * y, axis=0)
    floor = np.diag(_FLOOR * power)
    eps, psi = _errors(structure, segments, theta, True)
    for iteration in range(1, settings.max_iterations + 1):
        value, noise = _log_det(eps, floor)
        _check_noise(noise, output_names)
        white_eps, white_psi = _whitened(eps, psi, noise)
        jacobian = white_psi.reshape(-1, theta.size)
        gradient = jacobian.T @ white_eps.ravel()
        information = jacobian.T @ jacobian
        scale = np.sqrt(np.diag(information))
        scale[scale == 0.0] = 1.0
        step = np.linalg.lstsq(information / np.outer(scale, scale), gradient / scale, rcond=1e-14)[
            0
        ]
        step /= scale
        predicted = float(gradient @ step) / n
        zero_residual = np.all(np.diag(eps.T @ eps) <= 1e6 * n * _FLOOR * power)
        if predicted <= settings.tolerance or zero_residual:
            break
        found = None
        for halving in range(50):
            candidate = theta + 0.5**halving * step
            if not structure.predictor_is_stable(candidate):
                continue
            if _log_det(_errors(structure, segments, candidate, False)[0], floor)[0] < value:
                found = candidate
                break
        if found is None:
            # No decrease along the Gauss–Newton direction: the minimum to within
            # rounding, or a minimum on the boundary of the stable-predictor region.
            if predicted <= 1e-8:
                break
            raise SolverError(
                f"Gauss–Newton found no decrease of log det Λ̂ at iteration {iteration} "
                f"(predicted decrease {predicted:.3g}); the minimum may lie on the stability "
                "boundary of the predictor",
                solver="gauss-newton",
                status="line_search_failed",
            )
        theta = found
        eps, psi = _errors(structure, segments, theta, True)
    else:
        raise SolverError(
            f"Gauss–Newton did not converge in max_iterations={settings.max_iterations}",
            solver="gauss-newton",
            status="max_iterations",
        )
    return {
        "theta": theta,
        "iterations": iteration,
        "eps": eps,
        "white_psi": white_psi,
        "information": information,
        "noise_covariance": noise,
        "lengths": [u.shape[0] for u, _ in segments],
        "steady_start": int(structure.transient_length(theta)),
    }


def _check_informative(
    structure: MultivariableStructure,
    fit: dict[str, Any],
    scale: np.ndarray,
    names: dict[str, Any],
    u: np.ndarray,
    settings: MultivariableSettings,
) -> None:
    """NotInformativeError naming the unexcited input channels and the directions.

    Judged on the steady part of each experiment (after the predictor's
    start-up, whose dependence on the unknown past makes poor excitation look
    informative) when it has at least 2k scalar samples, and on the whole record.
    """
    start, white_psi, k = fit["steady_start"], fit["white_psi"], structure.n_params
    rows, offset = [], 0
    for length in fit["lengths"]:
        rows.append(np.arange(offset + min(start, length), offset + length))
        offset += length
    steady = np.concatenate(rows)
    candidates = [(fit["information"], "")]
    if steady.size * structure.n_outputs >= MIN_STEADY_FACTOR * k:
        part = white_psi[steady].reshape(-1, k)
        where = f" in steady state (samples t >= {start} of each experiment)"
        candidates.insert(0, (part.T @ part, where))
    for information, where in candidates:
        directions = uninformative_directions(information, settings.informativity_tolerance)
        if directions.shape[1]:
            directions = directions * scale[:, None]
            directions /= np.linalg.norm(directions, axis=0)
            theta = fit["theta"] * scale
            described = [
                _describe(structure, theta, column, names["inputs"], u) for column in directions.T
            ]
            raise NotInformativeError(
                f"the data are not informative for {structure!r}{where}: "
                f"{directions.shape[1]} parameter direction(s) cannot be identified: "
                + "; ".join(described),
                directions=directions,
                parameter_names=structure.parameter_names,
                theta=theta,
            )


def _describe(
    structure: MultivariableStructure,
    theta: np.ndarray,
    direction: np.ndarray,
    input_names: list[str],
    u: np.ndarray,
) -> str:
    """Which input channel does not excite ``direction``: the columns of G it moves."""
    omega = np.linspace(0.0, np.pi, 34)[1:-1]
    change = np.einsum("k,kfij->fij", direction, structure.gradients(theta, omega)[0])
    columns = np.sqrt(np.sum(np.abs(change) ** 2, axis=(0, 1)))
    text = describe_direction(direction, structure.parameter_names)
    if columns.max() <= 1e-9 * max(1.0, np.abs(theta).max()):
        return f"direction {text} (it changes the noise model H only)"
    channels = []
    for j in np.flatnonzero(columns >= 0.1 * columns.max()):
        note = " (zero at every sample)" if not np.any(u[:, j]) else ""
        channels.append(f"{input_names[j]!r}{note}")
    return f"input {', '.join(channels)} lacks excitation along direction {text}"


def _prediction_fit(y: np.ndarray, eps: np.ndarray) -> list[float | None]:
    spread = np.linalg.norm(y - y.mean(axis=0), axis=0)
    error = np.linalg.norm(eps, axis=0)
    return [
        None if width == 0 else float(100.0 * (1.0 - miss / width))
        for width, miss in zip(spread, error, strict=True)
    ]
