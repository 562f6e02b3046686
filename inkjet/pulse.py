"""The trapezoidal actuation pulse u(t, ζ) of Bombois (2013), Figure 10.7 and its bounds.

ζ = [t_rR, t_wR, t_fR, V_R, t_dQ, t_rQ, t_wQ, t_fQ, V_Q] (times in µs, voltages
in V): a first trapezoid R (rise, width, fall, amplitude) that jets the drop,
then, t_dQ after R has ended, a second trapezoid Q that damps the residual
oscillation. Even channels get the same pulse delayed by t_a (Bombois (2013) §10.3).

The corners are smoothed, ramp(x) ≈ ε log(1 + e^{x/ε}) with ε = 0.05 µs (half a
sample), so that the same formula, evaluated by numpy for the simulator and by
CasADi for IPOPT, has gradients in every entry of ζ.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import as_count, as_float_array, as_number, check_fields, known_fields
from casadi_oed.checks import number as number_rule
from casadi_oed.errors import DimensionError, InputError

__all__ = [
    "PULSE_NAMES",
    "STANDARD_PULSE",
    "PulseBounds",
    "check_zeta",
    "pulse_length",
    "pulse_signal",
    "pulse_train",
]

PULSE_NAMES = ("t_rR", "t_wR", "t_fR", "V_R", "t_dQ", "t_rQ", "t_wQ", "t_fQ", "V_Q")
"""Names of the entries of ζ, in order (Fig. 10.7)."""

STANDARD_PULSE = np.array([2.0, 7.0, 2.0, 25.0, 0.0, 0.5, 0.0, 0.5, 0.0])
"""u_std (Fig. 10.2), ASSUMED numbers inside C7: 2 µs flanks, a 7 µs dwell ≈ L/c,
25 V, and no Q part (V_Q = 0)."""

SMOOTHING_US = 0.05


def check_zeta(zeta: Any, name: str = "zeta") -> np.ndarray:
    """ζ as a vector of 9 finite numbers (:data:`PULSE_NAMES`), or an error naming ``name``."""
    zeta = as_float_array(zeta, name, ndim=None)
    if zeta.shape != (9,):
        raise DimensionError(
            f"{name} must have 9 entries ({', '.join(PULSE_NAMES)}), got shape {zeta.shape}"
        )
    return zeta


@known_fields
@dataclass(frozen=True)
class PulseBounds:
    """Physical limits of the pulse driver (ASSUMED, C7's orders of magnitude).

    Parameters
    ----------
    lower, upper : array_like, shape (9,)
        Box on ζ.
    max_slew_rate : float
        |V| / (rise or fall time) ≤ this [V/µs], for both trapezoids.
    max_length : float
        t_rR + t_wR + t_fR + t_dQ + t_rQ + t_wQ + t_fQ ≤ this [µs]: the pulse ends
        before the next one starts at 70 kHz (period 14.3 µs). Not what limits
        the robust design: at 20 µs the optimum of (10.4) is 14.4 µs long and
        its worst case only 14 % lower (docs/decisions.rst); the Q part sits on
        ``max_slew_rate``.
    max_delay : float
        Largest even/odd delay t_a [µs].
    """

    lower: tuple[float, ...] = (0.5, 0.5, 0.5, 0.0, 0.0, 0.5, 0.0, 0.5, -20.0)
    upper: tuple[float, ...] = (5.0, 12.0, 5.0, 35.0, 10.0, 5.0, 8.0, 5.0, 35.0)
    max_slew_rate: float = 20.0
    max_length: float = 14.0
    max_delay: float = 12.0

    def __post_init__(self) -> None:
        lower, upper = check_zeta(self.lower, "lower"), check_zeta(self.upper, "upper")
        if np.any(lower > upper):
            raise InputError("every lower bound must be <= its upper bound")
        object.__setattr__(self, "lower", tuple(lower.tolist()))
        object.__setattr__(self, "upper", tuple(upper.tolist()))
        positive = number_rule(lower=0, lower_open=True)
        check_fields(self, {"max_slew_rate": positive, "max_length": positive})
        check_fields(self, {"max_delay": number_rule(lower=0)})

    def check(self, zeta: Any, delay: float = 0.0) -> np.ndarray:
        """Return ζ as an array, or raise InputError naming the violated bound.

        Parameters
        ----------
        zeta : array_like, shape (9,)
        delay : float
            t_a [µs].
        """
        zeta = check_zeta(zeta)
        delay = as_number(delay, "delay")
        for name, value, low, high in zip(PULSE_NAMES, zeta, self.lower, self.upper, strict=True):
            if not np.isfinite(value) or not low <= value <= high:
                unit = "V" if name.startswith("V") else "µs"
                raise InputError(
                    f"pulse parameter {name} = {value:g} {unit} is outside the allowed "
                    f"range [{low:g}, {high:g}] {unit}"
                )
        for flank, (time_index, volt_index) in {
            "t_rR": (0, 3),
            "t_fR": (2, 3),
            "t_rQ": (5, 8),
            "t_fQ": (7, 8),
        }.items():
            rate = abs(zeta[volt_index]) / zeta[time_index]
            if rate > self.max_slew_rate * (1 + 1e-6):
                raise InputError(
                    f"pulse flank {flank} = {zeta[time_index]:g} µs with "
                    f"{PULSE_NAMES[volt_index]} = {zeta[volt_index]:g} V has slew rate "
                    f"{rate:.3g} V/µs; allowed at most {self.max_slew_rate:g} V/µs"
                )
        length = pulse_length(zeta)
        if length > self.max_length * (1 + 1e-6):
            raise InputError(
                f"pulse length {length:g} µs exceeds max_length = {self.max_length:g} µs"
            )
        if not (np.isfinite(delay) and 0.0 <= delay <= self.max_delay):
            raise InputError(
                f"delay t_a = {delay:g} µs is outside the allowed range [0, {self.max_delay:g}] µs"
            )
        return zeta


def pulse_length(zeta: Any) -> Any:
    """Total length of the pulse [µs] (works on numbers and CasADi symbols)."""
    return zeta[0] + zeta[1] + zeta[2] + zeta[4] + zeta[5] + zeta[6] + zeta[7]


def _ramp(x: Any, symbolic: bool) -> Any:
    """ε log(1 + e^{x/ε}), written so that it never overflows."""
    if symbolic:
        return ca.fmax(x, 0) + SMOOTHING_US * ca.log1p(ca.exp(-ca.fabs(x) / SMOOTHING_US))
    return np.maximum(x, 0) + SMOOTHING_US * np.log1p(np.exp(-np.abs(x) / SMOOTHING_US))


def _trapezoid(t: Any, start: Any, rise: Any, width: Any, fall: Any, volts: Any, symbolic: bool):
    top = start + rise + width
    return volts * (
        (_ramp(t - start, symbolic) - _ramp(t - start - rise, symbolic)) / rise
        - (_ramp(t - top, symbolic) - _ramp(t - top - fall, symbolic)) / fall
    )


def pulse_signal(zeta: Any, time: Any, delay: Any = 0.0) -> Any:
    """u(t − t_a, ζ) [V] at the times ``time`` [µs] (eq. (10.2)'s pulse).

    Parameters
    ----------
    zeta : array_like or casadi.MX/SX, 9 entries
    time : array_like or casadi DM column
        Sample times [µs].
    delay : float or casadi symbol
        t_a [µs].

    Returns
    -------
    numpy.ndarray, or a CasADi expression when ``zeta`` or ``delay`` is symbolic.
    """
    symbolic = isinstance(zeta, ca.MX | ca.SX) or isinstance(delay, ca.MX | ca.SX)
    if not symbolic:
        zeta = check_zeta(zeta)
        time = time if isinstance(time, ca.DM) else as_float_array(time, "time", ndim=None)
        delay = as_number(delay, "delay")
    first = _trapezoid(time, delay, zeta[0], zeta[1], zeta[2], zeta[3], symbolic)
    start_q = delay + zeta[0] + zeta[1] + zeta[2] + zeta[4]
    second = _trapezoid(time, start_q, zeta[5], zeta[6], zeta[7], zeta[8], symbolic)
    return first + second


def pulse_train(
    zeta: Any, starts: Any, n_samples: int, delay: float = 0.0, amplitudes: Any = None
) -> np.ndarray:
    """A train of pulses starting at the times ``starts`` [µs], sampled at 10 MHz.

    Parameters
    ----------
    zeta : array_like, shape (9,)
    starts : array_like
        Start times [µs]; consecutive pulses must not overlap.
    n_samples : int
    delay : float
        Extra delay t_a [µs] added to every start.
    amplitudes : array_like, optional
        Factor on each pulse's voltages (default all 1).
    """
    zeta = check_zeta(zeta)
    starts = as_float_array(starts, "starts", ndim=None)
    n_samples = as_count(n_samples, "n_samples", 1)
    delay = as_number(delay, "delay")
    length = float(pulse_length(zeta)) + 10 * SMOOTHING_US
    if starts.size > 1 and np.min(np.diff(starts)) < length - 10 * SMOOTHING_US:
        raise InputError(
            f"pulses of length {length - 10 * SMOOTHING_US:.3g} µs overlap: the smallest "
            f"spacing of starts is {np.min(np.diff(starts)):.3g} µs"
        )
    time = 0.1 * np.arange(n_samples)
    u = np.zeros(n_samples)
    factors = (
        np.ones(starts.size)
        if amplitudes is None
        else as_float_array(amplitudes, "amplitudes", None)
    )
    if factors.shape != starts.shape:
        raise DimensionError(f"amplitudes must have {starts.size} entries, got {factors.shape}")
    for start, factor in zip(starts + delay, factors, strict=True):
        lo = max(int(np.floor((start - 1.0) / 0.1)), 0)
        hi = min(int(np.ceil((start + length + 1.0) / 0.1)), n_samples)
        if lo < hi:
            u[lo:hi] += factor * pulse_signal(zeta, time[lo:hi] - start)
    return u
