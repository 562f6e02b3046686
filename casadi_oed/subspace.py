"""Subspace identification of a MIMO state-space model in innovations form.

From input data u (N × m) and output data y (N × p), :func:`subspace_identify`
estimates

x(t+1) = A x(t) + B u(t) + K e(t),   y(t) = C x(t) + D u(t) + e(t),

without any iterative optimisation. The method is the family of subspace
algorithms that started with MOESP (Verhaegen, 1994) and N4SID (Van Overschee
and De Moor, 1996):

1. Block Hankel matrices of past (``past_horizon`` block rows) and future
   (``future_horizon`` block rows) inputs and outputs are factored by one LQ
   (transposed QR) decomposition.
2. The future outputs are projected on the past data with the future inputs
   removed: orthogonally (PO-MOESP, the SVD of L₃₂) or obliquely along the
   future inputs (N4SID with unit weights, the SVD of Y_f /_{U_f} W_p).
3. The leading left singular vectors span the extended observability matrix
   Γ_f; the order n is read off the singular values.
4. The state basis is the one of that SVD: Γ_f = U_n Σ_n^{1/2}. Then C is the
   first block row of Γ_f and A solves the shift equation Γ_f↑ A = Γ_f↓ in the
   least-squares sense.
5. B, D, K (and the initial state) solve one linear least-squares problem:
   with A and C fixed, y − e is linear in them, and the innovations e are
   replaced by the residuals of a high-order VARX fit of order
   ``past_horizon`` (consistent in open loop).
6. Λ, the innovations covariance, is the sample covariance of the one-step
   prediction errors ε(t) of the predictor in Bombois (2013) §6.1, (6.4)
   (see :mod:`casadi_oed.subspace_model`).

The data are assumed collected in open loop (u independent of e).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal

from .checks import check_fields, count, flag, known_fields, number, optional
from .errors import (
    DimensionError,
    InputError,
    InputTypeError,
    NotInformativeError,
    UnstableModelError,
)
from .subspace_model import SubspaceEstimate, as_signal_matrix

__all__ = ["METHODS", "SubspaceEstimate", "SubspaceOptions", "subspace_identify"]

METHODS = ("moesp", "n4sid")
# Relative size below which a singular value of the input Hankel factor is rounding: the
# input is then not persistently exciting of the order the horizons need.
_RANK_TOLERANCE = 1e-9
# Innovations below this fraction of the output are rounding (noise-free data): K is then 0.
_NOISE_FREE = 1e-9


@known_fields
@dataclass(frozen=True)
class SubspaceOptions:
    """Settings of :func:`subspace_identify`.

    Attributes
    ----------
    future_horizon : int
        f >= 2, block rows of the future Hankel matrices; orders up to
        (f − 1)·p can be identified.
    past_horizon : int or None
        Block rows of the past Hankel matrices, also the order of the VARX
        fit of the innovations (``None``: equal to ``future_horizon``). It must
        be long enough for the predictor's transient, ρ(A − KC)^past ≪ 1.
    method : str
        ``"moesp"`` (orthogonal projection) or ``"n4sid"`` (oblique projection).
    feedthrough : bool
        Estimate D (``False``: D = 0, the output does not react to u(t) at t).
    noise_model : bool
        Estimate K (``False``: K = 0, an output-error model).
    max_order : int
        Largest order the automatic selection considers.
    """

    future_horizon: int = 10
    past_horizon: int | None = None
    method: str = "moesp"
    feedthrough: bool = True
    noise_model: bool = True
    max_order: int = 10

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "future_horizon": count(2),
                "past_horizon": optional(count(1)),
                "feedthrough": flag(),
                "noise_model": flag(),
                "max_order": count(1),
            },
        )
        if not isinstance(self.method, str):
            raise InputTypeError(
                f"method must be one of {', '.join(map(repr, METHODS))}, "
                f"got {type(self.method).__name__} {self.method!r}"
            )
        if self.method not in METHODS:
            close = difflib.get_close_matches(self.method, METHODS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(
                f"method must be one of {', '.join(map(repr, METHODS))}, got {self.method!r}{hint}"
            )

    @property
    def past(self) -> int:
        """The past horizon in use."""
        return self.future_horizon if self.past_horizon is None else self.past_horizon


def subspace_identify(
    u: Any,
    y: Any,
    order: int | None = None,
    *,
    options: SubspaceOptions = SubspaceOptions(),
    sampling_time: float | None = None,
) -> SubspaceEstimate:
    """Identify an innovations-form state-space model by subspace projection.

    Parameters
    ----------
    u : array_like, shape (N, m) or (N,)
        Input samples, one column per channel (open loop).
    y : array_like, shape (N, p) or (N,)
        Output samples, one column per channel.
    order : int or None
        n; ``None`` selects it from the singular values: the order with the
        largest gap log σ_n − log σ_{n+1}, n = 1 … min(max_order, (f − 1)·p).
    options : SubspaceOptions
        Horizons, projection and model options.
    sampling_time : float or None
        Ts (s) carried by the estimate.

    Returns
    -------
    SubspaceEstimate
        A, B, C, D, K, Λ, the singular values and the order.

    Raises
    ------
    DimensionError
        u and y of different lengths, no channel, or samples along columns.
    InputError
        NaN or infinite data, or too few samples for the horizons and order.
    InputTypeError
        Text data, or options that are not :class:`SubspaceOptions`.
    NotInformativeError
        An input channel that is constant, input channels that are linearly
        dependent, an input not persistently exciting for the horizons, or a
        constant output.

    Notes
    -----
    The algorithm is described in the module docstring (Van Overschee and
    De Moor, 1996; Verhaegen, 1994). The estimate is consistent for data
    collected in open loop as N → ∞ when the horizons grow with N.
    """
    if not isinstance(options, SubspaceOptions):
        raise InputTypeError(
            f"options must be a SubspaceOptions, got {type(options).__name__} {options!r}"
        )
    if sampling_time is not None:
        sampling_time = number(lower=0.0, lower_open=True)(sampling_time, "sampling_time")
    u, y = _checked_data(u, y)
    past, future = options.past, options.future_horizon
    _check_sample_count(u, y, past, future)
    lower = _lq_factor(u, y, past, future)
    _check_persistent_excitation(lower, u.shape[1], past, future)
    left, values = _projection_svd(lower, u.shape[1], y.shape[1], past, future, options.method)
    largest = (future - 1) * y.shape[1]
    if order is None:
        n = _largest_gap(values, min(options.max_order, largest))
    else:
        n = _checked_order(order, largest, future, y.shape[1])
    a, c = _observability_to_ac(left, values, n, y.shape[1])
    innovations = _varx_innovations(u, y, past, options.feedthrough)
    if not options.noise_model or np.linalg.norm(innovations) <= _NOISE_FREE * np.linalg.norm(y):
        innovations = None
    x_start, b, d, k = _regress_bdk(a, c, u, y, innovations, past, options.feedthrough)
    k = _stable_gain(a, c, k, innovations)
    model = SubspaceEstimate(
        A=a,
        B=b,
        C=c,
        D=d,
        K=k,
        noise_covariance=np.zeros((y.shape[1], y.shape[1])),
        singular_values=values,
        order=n,
        sampling_time=sampling_time,
    )
    errors = y[past:] - model.predict(u[past:], y[past:], x0=x_start)
    covariance = errors.T @ errors / errors.shape[0]
    return SubspaceEstimate(
        A=a,
        B=b,
        C=c,
        D=d,
        K=k,
        noise_covariance=0.5 * (covariance + covariance.T),
        singular_values=values,
        order=n,
        sampling_time=sampling_time,
    )


def _checked_data(u: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
    """u and y as (N, m), (N, p) arrays; channel and excitation checks with named errors."""
    u = as_signal_matrix(u, "u")
    y = as_signal_matrix(y, "y")
    for name, array in (("u", u), ("y", y)):
        if array.shape[1] > array.shape[0]:
            raise DimensionError(
                f"{name} has shape {array.shape}: more channels than samples; samples go "
                f"along rows ({name} is N x channels), transpose it"
            )
    if u.shape[0] != y.shape[0]:
        raise DimensionError(
            f"u and y must have the same number of samples (rows), got u of shape {u.shape} "
            f"and y of shape {y.shape}"
        )
    for name, array in (("u", u), ("y", y)):
        scale = max(1.0, float(np.max(np.abs(array))))
        for channel in range(array.shape[1]):
            if np.ptp(array[:, channel]) <= 1e-12 * scale:
                raise NotInformativeError(
                    f"{name}[:, {channel}] is constant ({array[0, channel]:g}); every "
                    f"{'input' if name == 'u' else 'output'} channel must vary",
                    np.eye(array.shape[1])[[channel]],
                    [f"{name}[:, {j}]" for j in range(array.shape[1])],
                )
    _check_independent_inputs(u)
    return u, y


def _check_independent_inputs(u: np.ndarray) -> None:
    scaled = u / np.linalg.norm(u, axis=0)
    _, values, right = np.linalg.svd(scaled, full_matrices=False)
    if values[-1] <= _RANK_TOLERANCE * values[0]:
        direction = right[-1]
        involved = [j for j in np.argsort(-np.abs(direction)) if abs(direction[j]) > 1e-3]
        names = " and ".join(f"u[:, {j}]" for j in sorted(involved))
        raise NotInformativeError(
            f"the input channels {names} are linearly dependent (proportional or a "
            f"combination of each other); each input needs its own excitation",
            direction[None, :],
            [f"u[:, {j}]" for j in range(u.shape[1])],
        )


def _check_sample_count(u: np.ndarray, y: np.ndarray, past: int, future: int) -> None:
    n_samples, m = u.shape
    rows = (past + future) * (m + y.shape[1])
    needed = past + future - 1 + 2 * rows
    if n_samples < needed:
        raise InputError(
            f"{n_samples} samples cannot carry past_horizon={past} and future_horizon={future} "
            f"with {m} input(s) and {y.shape[1]} output(s): at least {needed} samples are "
            f"needed (twice the {rows} Hankel rows as columns); shorten the horizons or "
            f"collect more data"
        )


def _block_hankel(signal: np.ndarray, start: int, rows: int, columns: int) -> np.ndarray:
    return np.concatenate([signal[start + r : start + r + columns].T for r in range(rows)])


def _lq_factor(u: np.ndarray, y: np.ndarray, past: int, future: int) -> np.ndarray:
    """The lower triangular L of [U_f; U_p; Y_p; Y_f] = L Q (rows scaled by 1/√j)."""
    columns = u.shape[0] - past - future + 1
    stacked = np.concatenate(
        [
            _block_hankel(u, past, future, columns),
            _block_hankel(u, 0, past, columns),
            _block_hankel(y, 0, past, columns),
            _block_hankel(y, past, future, columns),
        ]
    )
    upper = np.linalg.qr(stacked.T / np.sqrt(columns), mode="r")
    return upper.T


def _check_persistent_excitation(lower: np.ndarray, m: int, past: int, future: int) -> None:
    size = (past + future) * m
    values = np.linalg.svd(lower[:size, :size], compute_uv=False)
    if values[-1] <= _RANK_TOLERANCE * values[0]:
        raise NotInformativeError(
            f"u is not persistently exciting of order past_horizon + future_horizon = "
            f"{past + future}: its block Hankel matrix is rank deficient (singular values "
            f"{values[-1]:.3g} to {values[0]:.3g}); excite more frequencies or shorten the "
            f"horizons",
            np.zeros((0, m)),
            [f"u[:, {j}]" for j in range(m)],
        )


def _projection_svd(
    lower: np.ndarray, m: int, p: int, past: int, future: int, method: str
) -> tuple[np.ndarray, np.ndarray]:
    """Left singular vectors and singular values of the projected future outputs."""
    a_rows, b_rows = future * m, past * (m + p)
    l21 = lower[a_rows : a_rows + b_rows, :a_rows]
    l22 = lower[a_rows : a_rows + b_rows, a_rows : a_rows + b_rows]
    l32 = lower[a_rows + b_rows :, a_rows : a_rows + b_rows]
    if method == "moesp":
        projected = l32
    else:  # Y_f /_{U_f} W_p = L32 L22⁻¹ W_p, whose row space is spanned by [L32 L22⁻¹ L21, L32]
        gain = np.linalg.lstsq(l22.T, l32.T, rcond=None)[0].T
        projected = np.hstack([gain @ l21, l32])
    left, values, _ = np.linalg.svd(projected, full_matrices=False)
    return left, values


def _largest_gap(values: np.ndarray, largest: int) -> int:
    floor = values[0] * 1e-300 if values[0] > 0 else 1e-300
    logs = np.log(np.maximum(values[: largest + 1], floor))
    return int(np.argmax(logs[:-1] - logs[1:])) + 1


def _checked_order(order: Any, largest: int, future: int, p: int) -> int:
    n = count(1)(order, "order")
    if n > largest:
        raise InputError(
            f"order {n} is more than future_horizon={future} with {p} output(s) can carry: "
            f"at most (future_horizon - 1) * {p} = {largest}; raise future_horizon"
        )
    return n


def _observability_to_ac(
    left: np.ndarray, values: np.ndarray, n: int, p: int
) -> tuple[np.ndarray, np.ndarray]:
    gamma = left[:, :n] * np.sqrt(values[:n])
    c = gamma[:p].copy()
    a = np.linalg.lstsq(gamma[:-p], gamma[p:], rcond=None)[0]
    return a, c


def _varx_innovations(u: np.ndarray, y: np.ndarray, past: int, feedthrough: bool) -> np.ndarray:
    """Residuals (N − past, p) of a VARX fit of order ``past``: estimates of e(t), t ≥ past."""
    n_samples = u.shape[0]
    blocks = [y[past - lag : n_samples - lag] for lag in range(1, past + 1)]
    blocks += [u[past - lag : n_samples - lag] for lag in range(0 if feedthrough else 1, past + 1)]
    regressors = np.hstack(blocks)
    target = y[past:]
    coefficients = scipy.linalg.lstsq(regressors, target, lapack_driver="gelsy")[0]
    return target - regressors @ coefficients


def _regress_bdk(
    a: np.ndarray,
    c: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    innovations: np.ndarray | None,
    past: int,
    feedthrough: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x(past), B, D, K by least squares: y − ê is linear in them once A and C are fixed."""
    n, (m, p) = a.shape[0], (u.shape[1], y.shape[1])
    inputs, target = u[past:], y[past:]
    if innovations is not None:
        inputs, target = np.hstack([inputs, innovations]), target - innovations
    length, q = inputs.shape
    # y(t) = C Aᵗ x0 + Σ_{s≥1} C A^{s−1} [B K] w(t − s): impulse responses convolved with w.
    impulse = _output_impulse(a, c, length)
    delayed = np.concatenate([np.zeros((1, p, n)), impulse[:-1]])
    driven = scipy.signal.fftconvolve(delayed[:, :, None, :], inputs[:, None, :, None], axes=0)[
        :length
    ]
    columns = [impulse, driven.reshape(length, p, q * n)]
    if feedthrough:
        columns.append(
            (u[past:, None, :, None] * np.eye(p)[None, :, None, :]).reshape(-1, p, m * p)
        )
    regressors = np.concatenate(columns, axis=2).reshape(length * p, -1)
    scale = np.linalg.norm(regressors, axis=0)
    scale[scale == 0] = 1.0
    theta = (
        scipy.linalg.lstsq(regressors / scale, target.reshape(-1), lapack_driver="gelsy")[0] / scale
    )
    x_start = theta[:n]
    gains = theta[n : n + q * n].reshape(q, n).T
    d = theta[n + q * n :].reshape(m, p).T if feedthrough else np.zeros((p, m))
    k = gains[:, m:] if innovations is not None else np.zeros((n, p))
    return x_start, gains[:, :m].copy(), d, k.copy()


def _output_impulse(a: np.ndarray, c: np.ndarray, length: int) -> np.ndarray:
    """C Aᵗ for t = 0 … length − 1, shape (length, p, n), by repeated doubling."""
    responses, power = c[None, :, :], a
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below
        while responses.shape[0] < length:
            responses = np.concatenate([responses, responses @ power])
            power = power @ power
    if not np.all(np.isfinite(responses)):
        radius = float(np.max(np.abs(np.linalg.eigvals(a))))
        raise UnstableModelError(
            f"the estimated A has spectral radius {radius:.4g} >= 1 and its responses "
            f"overflow over {length} samples; choose a lower order or longer horizons"
        )
    return responses[:length]


def _stable_gain(
    a: np.ndarray, c: np.ndarray, k: np.ndarray, innovations: np.ndarray | None
) -> np.ndarray:
    """K with a stable predictor A − KC: the minimum-phase factor of the same noise spectrum.

    A least-squares K may leave ρ(A − KC) ≥ 1 (H with zeros outside the unit circle);
    the Kalman gain of the state-space noise model w = K e, v = e (Riccati equation)
    gives the stable predictor with the same output noise spectrum.
    """
    if innovations is None or np.max(np.abs(np.linalg.eigvals(a - k @ c))) < 1.0:
        return k
    covariance = innovations.T @ innovations / innovations.shape[0]
    q, s = k @ covariance @ k.T, k @ covariance
    try:
        x = scipy.linalg.solve_discrete_are(a.T, c.T, q, covariance, s=s)
    except (np.linalg.LinAlgError, ValueError):
        return np.zeros_like(k)
    return (a @ x @ c.T + s) @ np.linalg.inv(c @ x @ c.T + covariance)
