"""Evaluation on the simulator, not on the identified models (Bombois (2013) §10.4).

* DoD curve (Figs. 10.3, 10.10): one channel jets ten drops from rest at each
  DoD frequency; the speed of every drop against the frequency. The spread is
  the fastest minus the slowest drop over the whole DoD range.
* Printed bitmap (Figs. 10.11–10.13): a 9-channel head prints a pattern, even
  channels delayed by t_a; a drop's landing error on a substrate moving at
  ``substrate_speed`` at ``gap`` from the nozzles is
  substrate_speed · gap · (1/v − 1/v_ref), v_ref the speed of a lone drop
  from rest (the printer compensates t_a itself).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from casadi_oed.checks import as_count, as_flag, as_float_array, as_number
from casadi_oed.errors import InputError
from casadi_oed.nonlinear.arguments import as_instance, as_optional

from .pulse import check_zeta, pulse_length, pulse_train
from .simulator import SAMPLING_TIME_US, HeadParameters, Printhead, Simulation, drops

__all__ = [
    "DoDCurve",
    "dod_curve",
    "jetting_instant",
    "neighbour_bitmap",
    "neighbour_effect",
    "placement_errors",
]


@dataclass(frozen=True)
class DoDCurve:
    """Drop speeds [m/s], shape (n_frequencies, n_drops); NaN where no drop."""

    frequencies: np.ndarray
    speeds: np.ndarray

    @property
    def spread(self) -> float:
        """Fastest minus slowest drop over the DoD range [m/s] (missing drops count as 0)."""
        speeds = np.nan_to_num(self.speeds, nan=0.0)
        return float(speeds.max() - speeds.min())

    @property
    def lone_speed(self) -> float:
        """Speed [m/s] of the first drop, jetted from rest (the same at every frequency)."""
        return float(self.speeds[0, 0])

    @property
    def missing(self) -> int:
        """Number of pulses that jetted no drop."""
        return int(np.isnan(self.speeds).sum())

    @property
    def relative_spread(self) -> float:
        """:attr:`spread` divided by :attr:`lone_speed`: the spread at equal drop speed.

        A pulse that jets slower drops has a smaller residual oscillation and so a
        smaller spread in m/s; this ratio compares pulses like for like.
        """
        return self.spread / self.lone_speed if self.lone_speed > 0 else float("inf")


def _check_head(head: Printhead, channels: int, purpose: str = "") -> None:
    as_instance(head, "head", Printhead)
    if head.n_channels != channels:
        count = "one channel" if channels == 1 else f"{channels} channels"
        raise InputError(
            f"head must have {count}{' ' + purpose if purpose else ''}, got {head.n_channels}"
        )


def dod_curve(
    head: Printhead,
    zeta: np.ndarray,
    frequencies: np.ndarray,
    n_drops: int = 10,
    parameters: HeadParameters | None = None,
    quiet: bool = False,
) -> DoDCurve:
    """Ten drops from rest at each DoD frequency on a one-channel head.

    Parameters
    ----------
    head : Printhead
        One channel.
    zeta : array_like, shape (9,)
        The pulse.
    frequencies : array_like
        DoD frequencies [kHz].
    n_drops : int
        Drops per frequency.
    parameters : HeadParameters, optional
        Another head for the same functions.
    quiet : bool
        Diagnostic: put the channel artificially at rest before every pulse,
        keeping only the refill state φ. The spread left is the refill effect
        alone; the difference to ``quiet=False`` is the residual oscillation's.
    """
    _check_head(head, 1, "for a DoD curve")
    zeta = check_zeta(zeta)
    frequencies = as_float_array(frequencies, "frequencies", ndim=None).ravel()
    if frequencies.size == 0 or np.any(frequencies <= 0):
        raise InputError(
            f"frequencies must hold at least one DoD frequency > 0 kHz, got {frequencies.tolist()}"
        )
    n_drops = as_count(n_drops, "n_drops", 1)
    quiet = as_flag(quiet, "quiet")
    parameters = as_optional(parameters, "parameters", HeadParameters, lambda: head.parameters)
    period_min = 1e3 / frequencies.max()
    if float(pulse_length(zeta)) > period_min:
        raise InputError(
            f"the pulse ({float(pulse_length(zeta)):.3g} µs) is longer than the period "
            f"{period_min:.3g} µs at {frequencies.max():g} kHz"
        )
    speeds = np.zeros((frequencies.size, n_drops))
    if quiet:
        for row, frequency in enumerate(frequencies):
            samples = round(1e3 / frequency / SAMPLING_TIME_US)
            single = pulse_train(zeta, [0.0], samples)[None, :]
            state = head.rest_state()
            for k in range(n_drops):
                simulation = head.simulate(single, x0=state, parameters=parameters)
                speeds[row, k] = drops(simulation, np.zeros(1, dtype=int), parameters)[0].speed[0]
                state = head.rest_state(simulation.final_state[-1])
        return DoDCurve(frequencies, speeds)
    for row, frequency in enumerate(frequencies):
        starts = np.arange(n_drops) * 1e3 / frequency
        n = round((starts[-1] + 40.0) / SAMPLING_TIME_US)
        u = pulse_train(zeta, starts, n)
        simulation = head.simulate(u, parameters=parameters)
        record = drops(simulation, np.ceil(starts / SAMPLING_TIME_US).astype(int), parameters)
        speeds[row] = record[0].speed
    return DoDCurve(frequencies, speeds)


def jetting_instant(
    head: Printhead, zeta: np.ndarray, parameters: HeadParameters | None = None
) -> float:
    """Time [µs] after the pulse start at which a lone drop from rest is jetted.

    The instant of the peak nozzle velocity, which fixes the drop speed in
    :func:`inkjet.simulator.drops` (speed √(v_peak² − v_cap²)): nothing after it
    changes this drop. It ends part A of y_ref (Bombois (2013) §10.3, Fig. 10.8: the
    real head jets ≈ 15 µs after the start, the default head 12.6 µs).

    Parameters
    ----------
    head : Printhead
        One channel.
    zeta : array_like, shape (9,)
        The pulse (the standard pulse for y_ref).
    parameters : HeadParameters, optional
        Another head for the same functions.
    """
    _check_head(head, 1)
    zeta = check_zeta(zeta)
    parameters = as_optional(parameters, "parameters", HeadParameters, lambda: head.parameters)
    n = round((float(pulse_length(zeta)) + 30.0) / SAMPLING_TIME_US)
    simulation = head.simulate(pulse_train(zeta, [0.0], n), parameters=parameters)
    record = drops(simulation, np.zeros(1, dtype=int), parameters)[0]
    if np.isnan(record.speed[0]):
        raise InputError("the pulse jets no drop from rest: there is no jetting instant")
    return float(record.time[0])


def neighbour_effect(head: Printhead, zeta: np.ndarray, delay: float) -> float:
    """|Δv| [m/s] of the middle channel's drop when both neighbours jet too.

    The cross-talk of eq. (10.2) measured on the simulator: channels 0 and 2 of
    a three-channel head jet the same pulse delayed by ``delay`` (t_a, the even
    channels), channel 1 jets at t = 0; the difference to channel 1 jetting alone.
    """
    _check_head(head, 3)
    zeta = check_zeta(zeta)
    delay = as_number(delay, "delay", lower=0)
    n = round((float(pulse_length(zeta)) + delay + 40.0) / SAMPLING_TIME_US)
    u = np.zeros((3, n))
    u[1] = pulse_train(zeta, [0.0], n)
    alone = _channel_drops(head.simulate(u), 1, np.zeros(1), head.parameters)[0]
    u[0] = u[2] = pulse_train(zeta, [delay], n)
    together = _channel_drops(head.simulate(u), 1, np.zeros(1), head.parameters)[0]
    return float(abs(np.nan_to_num(together) - np.nan_to_num(alone)))


def neighbour_bitmap() -> np.ndarray:
    """The bitmap printed by nine channels (rows: channels, columns: pixel lines).

    Solid blocks, single lines and a checkerboard, so a channel jets with none,
    one or both neighbours jetting at the same time.
    """
    bitmap = np.zeros((9, 24), dtype=bool)
    bitmap[:, 0:6] = True
    bitmap[4, 6:12] = True
    bitmap[:, 12:18] = (np.add.outer(np.arange(9), np.arange(6)) % 2) == 0
    bitmap[2:7, 18:24] = True
    return bitmap


def placement_errors(
    head: Printhead,
    zeta: np.ndarray,
    delay: float,
    bitmap: np.ndarray,
    line_frequency: float = 20.0,
    substrate_speed: float = 1.0,
    gap: float = 1.0e-3,
) -> dict[str, np.ndarray]:
    """Landing error of every printed drop [µm] and the RMS per channel.

    Parameters
    ----------
    head : Printhead
        With as many channels as ``bitmap`` has rows.
    zeta, delay : pulse and even-channel delay t_a [µs]
    bitmap : bool array, shape (n_channels, n_lines)
    line_frequency : float
        Pixel lines per ms [kHz] (ASSUMED 20 kHz).
    substrate_speed, gap : float
        [m/s] and [m] (ASSUMED 1 m/s, 1 mm).
    """
    as_instance(head, "head", Printhead)
    zeta = check_zeta(zeta)
    delay = as_number(delay, "delay", lower=0)
    line_frequency = as_number(line_frequency, "line_frequency", lower=0, lower_open=True)
    substrate_speed = as_number(substrate_speed, "substrate_speed", lower=0, lower_open=True)
    gap = as_number(gap, "gap", lower=0, lower_open=True)
    bitmap = np.asarray(bitmap, dtype=bool)
    if bitmap.ndim != 2 or bitmap.shape[0] != head.n_channels:
        raise InputError(f"bitmap has {bitmap.shape[0]} rows, the head {head.n_channels} channels")
    period = 1e3 / line_frequency
    n = round((bitmap.shape[1] * period + delay + 40.0) / SAMPLING_TIME_US)
    u = np.zeros((head.n_channels, n))
    starts = []
    for channel in range(head.n_channels):
        shift = delay if channel % 2 == 1 else 0.0
        times = np.flatnonzero(bitmap[channel]) * period + shift
        u[channel] = pulse_train(zeta, times, n)
        starts.append(times)
    simulation = head.simulate(u)
    middle = head.n_channels // 2
    lone_input = np.zeros((head.n_channels, 400))
    lone_input[middle] = pulse_train(zeta, [0.0], 400)
    v_ref = _channel_drops(head.simulate(lone_input), middle, np.zeros(1), head.parameters)[0]
    errors = np.full(bitmap.shape, np.nan)
    for channel, times in enumerate(starts):
        if times.size == 0:
            continue
        record = _channel_drops(simulation, channel, times, head.parameters)
        columns = np.flatnonzero(bitmap[channel])
        speed = np.where(np.isnan(record), np.inf, record)
        errors[channel, columns] = 1e6 * substrate_speed * gap * (1 / speed - 1 / v_ref)
    rms = np.sqrt(np.nanmean(errors**2, axis=1))
    return {"errors_um": errors, "rms_um": rms, "reference_speed": float(v_ref)}


def _channel_drops(
    simulation: Simulation, channel: int, times: np.ndarray, parameters: HeadParameters
) -> np.ndarray:
    starts = np.full((simulation.u.shape[0], times.size), 0, dtype=int)
    starts[channel] = np.ceil(times / SAMPLING_TIME_US).astype(int)
    return drops(simulation, starts, parameters)[channel].speed
