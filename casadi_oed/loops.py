"""Loop analysis of u = r − C y: closed-loop poles, ‖S‖∞, modulus/gain/phase/delay margins.

The plant is given by its raw polynomials G = z^-nk B/A (``a``, ``b``, ``nk``;
z⁻¹ ascending, ``b`` after the ``nk`` delays, as in :mod:`casadi_oed.cases`),
so that unstable or integrating plants can be analysed too. The controller C
is anything :func:`casadi_oed.structures.tf_to_polynomials` accepts: a
discrete ``control.TransferFunction``, a ``(numerator, denominator)`` pair in
z⁻¹ or a static gain.

Everything is computed from the polynomials of the loop gain

    L = C G = N_L/D_L = (z^-nk B N_c)/(A D_c),   P = D_L + N_L,

P being the closed-loop characteristic polynomial, S = D_L/P and T = N_L/P: no
frequency response is ever divided by zero at an integrator of C or G.
Frequencies are in rad/sample on [0, π].
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npoly
from scipy import optimize

from .errors import InputError, InputTypeError, UnstableModelError
from .polynomials import (
    characteristic_polynomial,
    controller_polynomials,
    plant_polynomials,
    polynomial_on_circle,
)

__all__ = [
    "LoopMargins",
    "closed_loop_poles",
    "loop_margins",
    "sensitivity_peak",
]


# ---------------------------------------------------------------------------
# Polynomial plumbing (z⁻¹ ascending everywhere)
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _Loop:
    """The polynomials of L = C G = N_L/D_L and of the closed loop, z⁻¹ ascending."""

    numerator: np.ndarray  # N_L = z^-nk B N_c
    denominator: np.ndarray  # D_L = A D_c
    characteristic: np.ndarray  # P = D_L + N_L
    controller_denominator: np.ndarray  # D_c

    @classmethod
    def of(
        cls,
        a: Sequence[float] | np.ndarray,
        b: Sequence[float] | np.ndarray,
        nk: int,
        controller: Any,
    ) -> _Loop:
        """Validate the plant and the controller and form the loop polynomials."""
        a_arr, b_full = plant_polynomials(a, b, nk)
        num_c, den_c = controller_polynomials(controller)
        numerator, denominator = np.convolve(b_full, num_c), np.convolve(a_arr, den_c)
        # Trailing zeros of the sum are dropped (a pole at z = 0 cancelled in
        # both terms is then not counted); one coefficient always remains.
        characteristic = npoly.polytrim(characteristic_polynomial(b_full, a_arr, num_c, den_c))
        return cls(numerator, denominator, characteristic, den_c)

    def poles(self) -> np.ndarray:
        """Roots in z of P(z⁻¹) = 0.

        z^n P(z⁻¹) has the descending coefficients P[0..n], so this is
        ``numpy.roots(P)``.
        """
        if self.characteristic[0] == 0.0:
            raise InputError("the loop is ill-posed (algebraic loop: 1 + C(∞) G(∞) = 0)")
        return np.roots(self.characteristic)


def closed_loop_poles(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    nk: int,
    controller: Any,
) -> np.ndarray:
    """Poles of the loop u = r − C y around G = z^-nk B/A.

    Parameters
    ----------
    a, b : sequence of float
        Plant polynomials in z⁻¹ ascending (``b`` after the delays).
    nk : int
        Plant input delay.
    controller : control.TransferFunction, (numerator, denominator) or float
        Discrete SISO proper controller (see :func:`casadi_oed.polynomials.controller_polynomials`).

    Returns
    -------
    numpy.ndarray
        The deg(plant) + deg(controller) roots in z of A·Dc + z^-nk B·Nc
        (complex), including poles at z = 0 from pure delays (trailing zeros
        shared by both terms, a non-minimal realisation, are dropped).

    Raises
    ------
    InputError
        If the loop is ill-posed (1 + C(∞) G(∞) = 0).
    """
    return _Loop.of(a, b, nk, controller).poles()


def check_grid(n_grid: int) -> int:
    if isinstance(n_grid, bool) or not isinstance(n_grid, int | np.integer):
        raise InputTypeError(f"n_grid must be an integer, got {n_grid!r}")
    if n_grid < 16:
        raise InputError(f"n_grid must be >= 16, got {n_grid}")
    return int(n_grid)


def _peak(func: Callable[[np.ndarray], np.ndarray], grid: np.ndarray) -> tuple[float, float]:
    """Maximum of a smooth func on [0, π]: dense grid, then a bounded 1-D refine."""
    values = func(grid)
    i = int(np.argmax(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = optimize.minimize_scalar(
        lambda w: -float(func(np.array([w]))[0]),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-12},
    )
    if -res.fun > values[i]:
        return float(-res.fun), float(res.x)
    return float(values[i]), float(grid[i])


def _sensitivity_peak(loop: _Loop, grid: np.ndarray) -> tuple[float, float]:
    """(‖S‖∞, frequency) with S = D_L/P."""

    def s_mag(w: np.ndarray) -> np.ndarray:
        return np.abs(
            polynomial_on_circle(loop.denominator, w) / polynomial_on_circle(loop.characteristic, w)
        )

    return _peak(s_mag, grid)


def sensitivity_peak(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    nk: int,
    controller: Any,
    n_grid: int = 8192,
) -> float:
    """‖S‖∞ = max over ω ∈ [0, π] of |1/(1 + C G)|, G = z^-nk B/A.

    Evaluated on ``n_grid`` equispaced frequencies, the largest value refined
    by a bounded scalar search between its neighbours. The modulus margin is
    its inverse (the distance of the Nyquist curve to −1). Meaningful only when
    the closed loop is stable (see :func:`closed_loop_poles`).

    Parameters
    ----------
    a, b, nk
        Plant, z⁻¹ ascending, ``b`` after the ``nk`` delays.
    controller : control.TransferFunction, (numerator, denominator) or float
        Discrete SISO proper controller (see :func:`casadi_oed.polynomials.controller_polynomials`).
    n_grid : int, optional
        Number of grid frequencies on [0, π].

    Returns
    -------
    float
        The peak of |S|.
    """
    loop = _Loop.of(a, b, nk, controller)
    return _sensitivity_peak(loop, np.linspace(0.0, np.pi, check_grid(n_grid)))[0]


@dataclass(frozen=True)
class LoopMargins:
    """Robustness margins of a stable SISO discrete loop (all computed).

    Attributes
    ----------
    modulus_margin : float
        1/‖S‖∞, the smallest distance of the Nyquist curve L(e^{jω}) to −1.
    sensitivity_peak_frequency : float
        Where |S| peaks, rad/sample.
    gain_margin : float
        Smallest k > 1 for which the loop with k·C is unstable (inf if none).
    gain_margin_frequency : float
        The phase crossover giving ``gain_margin`` (nan if none).
    lower_gain_margin : float
        Largest k < 1 for which k·C destabilises (0 if none).
    phase_margin : float
        Smallest |∠L + 180°| over the gain crossovers, in degrees (inf if none).
    phase_margin_frequency : float
        The gain crossover giving ``phase_margin`` (nan if none).
    delay_margin : float
        Smallest extra delay (samples, non-integer allowed) that destabilises:
        min over the gain crossovers ω_c of ((∠L(ω_c) + π) mod 2π)/ω_c.
    delay_margin_frequency : float
        The gain crossover giving ``delay_margin`` (nan if none).
    bandwidth : float
        First frequency where |T| falls below 1/√2 (−3 dB), rad/sample
        (π if it never does).
    gain_crossover_frequencies : tuple of float
        Every ω with |L| = 1, ascending (lightly damped plants have several).
    closed_loop_pole_moduli : tuple of float
        |p| of every closed-loop pole, descending.
    controller_pole_moduli : tuple of float
        |p| of every controller pole, descending.
    integral_action : bool
        Whether the controller has a pole at z = 1.
    sampling_time : float
        Ts in seconds, used by the ``*_seconds`` / ``*_hz`` properties only.
    """

    modulus_margin: float
    sensitivity_peak_frequency: float
    gain_margin: float
    gain_margin_frequency: float
    lower_gain_margin: float
    phase_margin: float
    phase_margin_frequency: float
    delay_margin: float
    delay_margin_frequency: float
    bandwidth: float
    gain_crossover_frequencies: tuple[float, ...]
    closed_loop_pole_moduli: tuple[float, ...]
    controller_pole_moduli: tuple[float, ...]
    integral_action: bool
    sampling_time: float

    @property
    def sensitivity_peak(self) -> float:
        """‖S‖∞ = 1/modulus margin."""
        return 1.0 / self.modulus_margin

    @property
    def spectral_radius(self) -> float:
        """Largest closed-loop pole modulus."""
        return self.closed_loop_pole_moduli[0]

    @property
    def delay_margin_seconds(self) -> float:
        """Delay margin in seconds."""
        return self.delay_margin * self.sampling_time

    @property
    def bandwidth_hz(self) -> float:
        """Bandwidth in Hz."""
        return self.bandwidth / (2.0 * math.pi * self.sampling_time)

    def summary(self) -> str:
        """One line per margin, for logs and docs."""

        def db(x: float) -> float:
            return 20.0 * math.log10(x)

        return "\n".join(
            [
                f"modulus margin  {self.modulus_margin:.4f} (‖S‖∞ = {db(self.sensitivity_peak):.2f}"
                f" dB at ω = {self.sensitivity_peak_frequency:.4f})",
                f"gain margin     {self.gain_margin:.4f} ({db(self.gain_margin):.2f} dB"
                f" at ω = {self.gain_margin_frequency:.4f})",
                f"phase margin    {self.phase_margin:.2f}°"
                f" at ω = {self.phase_margin_frequency:.4f}",
                f"delay margin    {self.delay_margin:.3f} samples"
                f" ({self.delay_margin_seconds:.4f} s) at ω = {self.delay_margin_frequency:.4f}",
                f"bandwidth (T)   {self.bandwidth:.4f} rad/sample ({self.bandwidth_hz:.4f} Hz)",
                "closed-loop |p| " + ", ".join(f"{m:.4f}" for m in self.closed_loop_pole_moduli),
            ]
        )


def _bracketed_roots(func: Callable[[np.ndarray], np.ndarray], grid: np.ndarray) -> list[float]:
    """Zeros of a smooth real func strictly inside the grid, by sign change + brentq."""
    values = func(grid)
    roots: list[float] = []
    for i in range(grid.size - 1):
        if values[i] == 0.0:
            roots.append(float(grid[i]))
        elif values[i] * values[i + 1] < 0.0:
            roots.append(float(optimize.brentq(func, grid[i], grid[i + 1], xtol=1e-14)))
    return roots


def loop_margins(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    nk: int,
    controller: Any,
    *,
    sampling_time: float = 1.0,
    n_grid: int = 8192,
) -> LoopMargins:
    """Modulus, gain, phase and delay margins, bandwidth and poles of a loop.

    The loop is u = r − C y around G = z^-nk B/A, L = C G. Everything is
    computed from the polynomials: crossovers by sign changes on an
    ``n_grid``-point grid of [0, π] refined with Brent's method; several gain
    and phase crossovers are handled (resonant plants have them), which is why
    this does not rely on ``control.stability_margins`` (tests cross-check it).

    Parameters
    ----------
    a, b, nk
        Plant, z⁻¹ ascending, ``b`` after the ``nk`` delays.
    controller : control.TransferFunction, (numerator, denominator) or float
        Discrete SISO proper controller (see :func:`casadi_oed.polynomials.controller_polynomials`).
    sampling_time : float, optional
        Ts in seconds, only to express the delay margin and bandwidth in s, Hz.
    n_grid : int, optional
        Grid size on [0, π].

    Returns
    -------
    LoopMargins

    Raises
    ------
    UnstableModelError
        If the closed loop is not stable (margins would be meaningless).
    """
    n_grid = check_grid(n_grid)
    if not (isinstance(sampling_time, int | float) and sampling_time > 0):
        raise InputError(f"sampling_time must be a positive number, got {sampling_time!r}")
    loop = _Loop.of(a, b, nk, controller)
    pole_moduli = np.sort(np.abs(loop.poles()))[::-1]
    if pole_moduli[0] >= 1.0:
        raise UnstableModelError(
            f"the closed loop is unstable: largest pole modulus {pole_moduli[0]:.6f} >= 1"
        )
    grid = np.linspace(0.0, np.pi, n_grid)

    def num_at(w):
        return polynomial_on_circle(loop.numerator, w)

    def den_at(w):
        return polynomial_on_circle(loop.denominator, w)

    s_peak, s_freq = _sensitivity_peak(loop, grid)

    # Gain crossovers |L| = 1  <=>  |num|² − |den|² = 0 (finite even at an integrator).
    def cross_gain(w):
        return np.abs(num_at(w)) ** 2 - np.abs(den_at(w)) ** 2

    # Phase crossovers: L real  <=>  Im(num·conj(den)) = 0; ω = 0 and π are always
    # zeros (real coefficients) and are checked separately.
    def cross_phase(w):
        return np.imag(num_at(w) * np.conj(den_at(w)))

    crossovers = [w for w in _bracketed_roots(cross_gain, grid) if w > 0.0]
    phase_candidates = _bracketed_roots(cross_phase, grid[1:-1])
    phase_candidates.append(math.pi)
    if abs(den_at(0.0)) > 1e-12:
        phase_candidates.append(0.0)

    critical: list[tuple[float, float]] = []
    for w in phase_candidates:
        num_w = complex(num_at(w))
        den_w = complex(den_at(w))
        if abs(num_w) == 0.0:
            continue
        value = (num_w / den_w).real
        if value < 0.0:
            critical.append((-1.0 / value, w))
    upper = [(k, w) for k, w in critical if k > 1.0]
    lower = [(k, w) for k, w in critical if k < 1.0]
    gain_margin, gm_freq = min(upper) if upper else (math.inf, math.nan)
    lower_gain_margin = max(lower)[0] if lower else 0.0

    phase_margin, pm_freq = math.inf, math.nan
    delay_margin, dm_freq = math.inf, math.nan
    for w in crossovers:
        angle = float(np.angle(num_at(w) / den_at(w)))
        pm = abs(math.degrees(math.remainder(angle + math.pi, 2.0 * math.pi)))
        if pm < phase_margin:
            phase_margin, pm_freq = pm, w
        # A delay τ multiplies L by e^{-jωτ}: a clockwise rotation reaching −1
        # after (∠L + π) mod 2π radians.
        dm = ((angle + math.pi) % (2.0 * math.pi)) / w
        if dm < delay_margin:
            delay_margin, dm_freq = dm, w

    def t_minus_3db(w):
        t = num_at(w) / polynomial_on_circle(loop.characteristic, w)
        return np.abs(t) - 1.0 / math.sqrt(2.0)

    # |T| starts at 1 with integral action; the bandwidth is where it first drops
    # below 1/√2 (0 if it starts below, π if it never drops).
    if float(t_minus_3db(np.array([0.0]))[0]) <= 0.0:
        bandwidth = 0.0
    else:
        bandwidth_roots = _bracketed_roots(t_minus_3db, grid)
        bandwidth = bandwidth_roots[0] if bandwidth_roots else math.pi

    den_c = loop.controller_denominator
    ctrl_poles = np.roots(den_c) if den_c.size > 1 else np.zeros(0)
    return LoopMargins(
        modulus_margin=1.0 / s_peak,
        sensitivity_peak_frequency=s_freq,
        gain_margin=float(gain_margin),
        gain_margin_frequency=float(gm_freq),
        lower_gain_margin=float(lower_gain_margin),
        phase_margin=float(phase_margin),
        phase_margin_frequency=float(pm_freq),
        delay_margin=float(delay_margin),
        delay_margin_frequency=float(dm_freq),
        bandwidth=float(bandwidth),
        gain_crossover_frequencies=tuple(float(w) for w in crossovers),
        closed_loop_pole_moduli=tuple(float(m) for m in pole_moduli),
        controller_pole_moduli=tuple(float(m) for m in np.sort(np.abs(ctrl_poles))[::-1]),
        integral_action=bool(abs(npoly.polyval(1.0, den_c)) <= 1e-9 * np.abs(den_c).sum()),
        sampling_time=float(sampling_time),
    )
