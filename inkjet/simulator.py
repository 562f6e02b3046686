"""A parametric drop-on-demand printhead in CasADi (Bombois (2013), chapter 10, case C7).

This is, to our knowledge, the first open, parametric printhead benchmark: no
model, code or data of a printhead has been published (only papers: Wijshoff,
Physics Reports 491, 2010; Khalate et al., JMEMS 2012; Groot Wassink 2005;
Dijksman 1999). Its numbers are documented one by one in
:class:`HeadParameters`; where no source exists they are marked ASSUMED and were
chosen to respect the orders of magnitude of case C7 (10 MHz sampling, dwell
≈ L/c ≈ 6–8 µs, drop ≈ 15 µs after the pulse starts, residual oscillation for
≈ 45 µs more, DoD 20–70 kHz, cross-talk a few to 20 %).

Physics (one channel, lumped; units pL, µs, bar, V)
---------------------------------------------------
* Piezo volume source: the wall displacement w follows the voltage through the
  driver/piezo lag τ_p, ``dw/dt = (k_p u − w)/τ_p``; a positive voltage enlarges
  the channel (fill-before-fire), so the pulse first sucks ink in and the
  reflected wave, pushed by the falling flank, jets the drop (Wijshoff 2010).
  Cross-talk: channel n is also displaced by ε (w_{n−1} + w_{n+1}) through the
  shared structure.
* Channel: M segments of a lossy transmission line, node volumes ν_i with
  compliance C = A Δ/(ρ c²) and pressure p_i = (ν_i − W/M)/C, flows q_i through
  inertances L = ρ Δ/A and Poiseuille resistances R = 8 π μ Δ/A².
* Restrictor to the reservoir (gauge pressure 0), nozzle of radius r_n and
  length l_n, meniscus with capillary compliance C_m = π r_n⁴/(8σ).
* Refill: the volume φ that left in drops is missing from the nozzle and is
  refilled with time constant τ_f; the nozzle's ink column is shorter by
  κ φ/(φ + φ_s), which lowers its inertance and resistance. At a DoD frequency
  f the periodic mean of φ grows with f, so the first resonance of the direct
  dynamics G_d moves in frequency and damping (Bombois (2013), Fig. 10.6), while a
  channel that does not jet (cross-talk G_c) keeps its dynamics.
* Output, the corrected PAINT signal (Bombois (2013) §10.2): the time derivative of
  the mean ink pressure with the actuator's own part removed,
  y = (q_restrictor − q_nozzle)/(M C) [bar/µs]; it is a function of the state
  only, so the sampled models have one sample of delay (nk = 1).
* Drops: ink leaves at the flux q_drop = A_n softplus(v_n − v_cap) when the
  nozzle velocity v_n exceeds the capillary threshold v_cap = √(6σ/(ρ r_n));
  the drop speed is √(v_peak² − v_cap²) (kinetic energy minus surface energy),
  its volume ∫ q_drop dt; no drop when v_peak ≤ v_cap.

Balance of the DoD mechanism (Bombois (2013) §10.1): the drop speed is a function of
the channel state when the pulse fires. With the standard pulse the first mode
(70.2 kHz at rest, 72–73.5 kHz at the operating refill of 20–70 kHz; damping
≈ 0.11) still rings 45 µs after the drop, and the next pulse adds to it: the
DoD curve over 20–70 kHz spreads by ≈ 11.5 m/s. Put the channel at rest before
every pulse (keeping the refill, ``dod_curve(..., quiet=True)``) and the spread
falls to ≈ 0.5 m/s: the refill only shifts the first mode by ≈ 1.3 kHz and its
damping by ≈ 0.006 (the model set D_DoD).

Why the first mode sits at the top of the DoD range (checked against Bombois (2013),
not tuned): Bombois (2013)'s chapter 10 gives no resonance frequency (the Bode plots
10.5–10.6 are figures only). Restrictor and nozzle inertances are small beside
the channel's (1/8 and 1/4), so the channel is open at both ends acoustically
and its first mode is the half-wave c/(2L) (≈ 75 kHz; 70 kHz lumped with M = 3);
the fill-before-fire standard pulse is tuned with its dwell at half that period,
L/c. C7's dwell L/c ≈ 6–8 µs therefore puts the first mode at ≈ 62–83 kHz:
moving it "well above" 70 kHz would need L/c < 5 µs, against C7.

Numerics: one RK4 step of Ts = 0.1 µs (10 MHz) with the input held, a CasADi
``Function`` built once per array size; :meth:`Printhead.simulate` re-calls its
``mapaccum`` over chunks of samples with new inputs and parameter numbers, and
:meth:`Printhead.linearise` differentiates the same right-hand side.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.linalg import expm

from casadi_oed.checks import as_count, as_float_array, as_number, check_keys, known_fields
from casadi_oed.errors import DimensionError, InputError
from casadi_oed.nonlinear.arguments import as_instance, as_optional

__all__ = [
    "SAMPLING_TIME_US",
    "DropRecord",
    "HeadParameters",
    "Printhead",
    "Simulation",
    "perturbed",
]

SAMPLING_TIME_US = 0.1
"""Ts = 0.1 µs: the 10 MHz sampling of case C7."""

_PA_PER_BAR = 1e5
_CHUNK = 500


@known_fields
@dataclass(frozen=True)
class HeadParameters:
    """Every physical number of the printhead, with its source.

    SI values unless the name says otherwise. "C7" is the reference case C7; the
    others are ASSUMED, chosen for that case's orders of magnitude.
    """

    speed_of_sound: float = 1200.0
    """c [m/s]; ASSUMED: water's 1480 m/s lowered by the compliant channel walls.
    With ``channel_length`` it gives L/c = 6.7 µs, the dwell of C7 (6–8 µs)."""
    density: float = 1000.0
    """ρ [kg/m³]; ASSUMED (water-like ink)."""
    viscosity: float = 0.010
    """μ [Pa s]; ASSUMED: 10 mPa s, inside the usual 5–20 mPa s of piezo inks."""
    surface_tension: float = 0.030
    """σ [N/m]; ASSUMED."""
    channel_length: float = 8.0e-3
    """L [m]; ASSUMED so that L/c is inside C7's 6–8 µs."""
    channel_area: float = 4.0e-8
    """A [m²]; ASSUMED: a 200 µm × 200 µm channel."""
    n_segments: int = 3
    """M: lumped transmission-line segments per channel; ASSUMED (model choice)."""
    acoustic_loss: float = 3.0
    """Factor on the Poiseuille resistance of channel and restrictor; ASSUMED from the
    Womersley correction: at 70 kHz a 200 µm channel has Womersley number ≈ 20,
    for which the oscillatory wall friction is a few times the steady value. With
    the nozzle below it sets the first mode's damping ≈ 0.12, so that the residual
    oscillation is still visible ≈ 45 µs after the drop (C7)."""
    restrictor_length: float = 0.5e-3
    """[m]; ASSUMED."""
    restrictor_area: float = 2.0e-8
    """[m²]; ASSUMED."""
    nozzle_radius: float = 20e-6
    """r_n [m]; ASSUMED: a 40 µm nozzle, drops of ≈ 25 pL at ≈ 8 m/s from rest. The
    nozzle's Poiseuille loss 8μ/(ωρr_n²) relative to its inertance dominates the
    first mode's damping; a 30 µm nozzle damps it to ≈ 0.25, which kills the
    residual oscillation within ≈ 20 µs, against C7's ≈ 45 µs."""
    nozzle_length: float = 60e-6
    """l_n [m]; ASSUMED."""
    piezo_gain: float = 1.6
    """k_p [pL/V]; ASSUMED: about 40 pL displaced at 25 V, peak pressures ≈ 1 bar."""
    piezo_lag: float = 0.2
    """τ_p [µs]; ASSUMED: driver and piezo capacitance, well below the 1–3 µs flanks."""
    crosstalk: float = 0.12
    """ε: fraction of a neighbour's displacement felt through the shared structure;
    ASSUMED inside C7's "a few to 20 %"."""
    refill_time: float = 150.0
    """τ_f [µs]; ASSUMED: refill slower than the 14–50 µs DoD periods."""
    refill_shortening: float = 0.2
    """κ: largest fraction of the nozzle's ink column missing at high DoD; ASSUMED. It
    moves the first mode by ≈ 3 % in frequency and ≈ 8 % in damping over 20–70 kHz
    (Bombois (2013), Fig. 10.6: a modest shift) and changes the speed of a drop jetted from
    a channel at rest by < 0.6 m/s; the DoD curve's spread comes from the residual
    oscillation (Bombois (2013) §10.1), see :func:`inkjet.evaluation.dod_curve`."""
    refill_half_volume: float = 60.0
    """φ_s [pL]: missing volume at which half of κ is reached; ASSUMED."""
    drop_sharpness: float = 0.3
    """Width [m/s] of the softplus that switches the drop flux on; numerical choice."""

    def __post_init__(self) -> None:
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if item.name == "n_segments":
                checked = as_count(value, item.name, 2)
            else:
                checked = as_number(value, item.name, lower=0, lower_open=True)
            object.__setattr__(self, item.name, checked)
        if not self.crosstalk < 0.5:
            raise InputError(f"crosstalk must be in (0, 0.5), got {self.crosstalk}")
        if not self.refill_shortening < 0.9:
            raise InputError(f"refill_shortening must be in (0, 0.9), got {self.refill_shortening}")

    _VECTOR_FIELDS = (
        "speed_of_sound",
        "density",
        "viscosity",
        "surface_tension",
        "channel_length",
        "channel_area",
        "acoustic_loss",
        "restrictor_length",
        "restrictor_area",
        "nozzle_radius",
        "nozzle_length",
        "piezo_gain",
        "piezo_lag",
        "crosstalk",
        "refill_time",
        "refill_shortening",
        "refill_half_volume",
        "drop_sharpness",
    )

    def vector(self) -> np.ndarray:
        """The numbers the CasADi functions take as their parameter input."""
        return np.array([getattr(self, name) for name in self._VECTOR_FIELDS], dtype=float)

    @property
    def capillary_speed(self) -> float:
        """v_cap = √(6σ/(ρ r_n)) [m/s], the jetting threshold (ASSUMED Weber-number form)."""
        return float(np.sqrt(6.0 * self.surface_tension / (self.density * self.nozzle_radius)))

    @property
    def dwell_time(self) -> float:
        """L/c [µs]."""
        return 1e6 * self.channel_length / self.speed_of_sound


def perturbed(parameters: HeadParameters, **factors: float) -> HeadParameters:
    """A head whose named parameters are multiplied by the given factors.

    ``perturbed(p, speed_of_sound=1.1, viscosity=0.9)``.
    """
    as_instance(parameters, "parameters", HeadParameters)
    changes = {}
    for name, factor in check_keys(factors, "factors", HeadParameters._VECTOR_FIELDS).items():
        factor = as_number(factor, name, lower=0, lower_open=True)
        changes[name] = getattr(parameters, name) * factor
    return dataclasses.replace(parameters, **changes)


def _lumped(p: Any, n_segments: int) -> dict[str, Any]:
    """Lumped elements (pL, µs, bar) from the physical numbers (symbolic or numeric)."""
    (
        c,
        rho,
        mu,
        sigma,
        length,
        area,
        loss,
        l_r,
        a_r,
        r_n,
        l_n,
        k_p,
        tau_p,
        eps,
        tau_f,
        kappa,
        phi_s,
        sharp,
    ) = (p[i] for i in range(len(HeadParameters._VECTOR_FIELDS)))
    delta = length / n_segments
    # SI → (pL, µs, bar): C·1e20, L·1e-8, R·1e-14.
    nozzle_area = np.pi * r_n**2
    return {
        "C": area * delta / (rho * c**2) * 1e20,
        "L": rho * delta / area * 1e-8,
        "R": loss * 8 * np.pi * mu * delta / area**2 * 1e-14,
        "L_r": rho * l_r / a_r * 1e-8,
        "R_r": loss * 8 * np.pi * mu * l_r / a_r**2 * 1e-14,
        "L_n_per_m": rho / nozzle_area * 1e-8,
        "R_n_per_m": 8 * mu / (np.pi * r_n**4) * 1e-14,
        "l_n": l_n,
        "C_m": np.pi * r_n**4 / (8 * sigma) * 1e20,
        "A_n": nozzle_area,
        "v_cap": (6 * sigma / (rho * r_n)) ** 0.5,
        "k_p": k_p,
        "tau_p": tau_p,
        "eps": eps,
        "tau_f": tau_f,
        "kappa": kappa,
        "phi_s": phi_s,
        "sharp": sharp,
    }


@dataclass(frozen=True)
class DropRecord:
    """Drops jetted by one channel: one entry per pulse.

    Attributes
    ----------
    time : numpy.ndarray
        Time of the peak nozzle velocity after each pulse [µs].
    speed : numpy.ndarray
        Drop speed [m/s]; NaN where no drop was jetted.
    volume : numpy.ndarray
        Drop volume [pL] (0 where no drop).
    """

    time: np.ndarray
    speed: np.ndarray
    volume: np.ndarray


@dataclass(frozen=True)
class Simulation:
    """Sampled trajectories of a head, shape (n_channels, N) each, Ts = 0.1 µs."""

    time: np.ndarray
    u: np.ndarray
    y: np.ndarray
    velocity: np.ndarray
    drop_flux: np.ndarray
    refill: np.ndarray
    final_state: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)


class Printhead:
    """An array of ``n_channels`` acoustic channels in a row (CasADi, Ts = 0.1 µs).

    Parameters
    ----------
    parameters : HeadParameters, optional
        The physical numbers; they enter the CasADi functions as an input, so
        perturbed heads reuse the functions built here.
    n_channels : int
        Channels in the row (1 for the DoD curve, 3 for cross-talk
        identification, ≥ 9 for the printed bitmap).
    """

    def __init__(self, parameters: HeadParameters | None = None, n_channels: int = 9) -> None:
        parameters = as_optional(parameters, "parameters", HeadParameters, HeadParameters)
        n_channels = as_count(n_channels, "n_channels", 1)
        self.parameters = parameters
        self.n_channels = int(n_channels)
        self.n_segments = int(parameters.n_segments)
        # Per channel: w, ν_1..ν_M, q_0..q_M, ν_m, φ.
        self.states_per_channel = 2 * self.n_segments + 4
        self.n_states = self.n_channels * self.states_per_channel
        self._build()

    # ------------------------------------------------------------------ model
    def _channel_rhs(self, x: Any, displacement: Any, u: Any, e: dict[str, Any]) -> tuple:
        m = self.n_segments
        w, nu, q = x[0], x[1 : 1 + m], x[1 + m : 2 + 2 * m]
        meniscus, refill = x[2 + 2 * m], x[3 + 2 * m]
        pressure = [(nu[i] - displacement / m) / e["C"] for i in range(m)]
        column = e["l_n"] * (1 - e["kappa"] * refill / (refill + e["phi_s"]))
        nozzle_inertance = e["L_n_per_m"] * column
        nozzle_resistance = e["R_n_per_m"] * column
        velocity = q[m] * 1e-9 / e["A_n"]
        drop_flux = (
            e["A_n"] * 1e9 * e["sharp"] * ca.log1p(ca.exp((velocity - e["v_cap"]) / e["sharp"]))
        )
        dq = [(-pressure[0] - e["R_r"] * q[0]) / e["L_r"]]
        dq += [(pressure[i - 1] - pressure[i] - e["R"] * q[i]) / e["L"] for i in range(1, m)]
        dq.append(
            (pressure[m - 1] - meniscus / e["C_m"] - nozzle_resistance * q[m]) / nozzle_inertance
        )
        dnu = [q[i] - q[i + 1] for i in range(m)]
        derivative = ca.vertcat(
            (e["k_p"] * u - w) / e["tau_p"],
            *dnu,
            *dq,
            q[m],
            drop_flux - refill / e["tau_f"],
        )
        paint = (q[0] - q[m]) / (m * e["C"])
        return derivative, paint, velocity, drop_flux

    def _rhs(self, x: Any, u: Any, p: Any) -> tuple:
        e = _lumped(p, self.n_segments)
        n, s = self.n_channels, self.states_per_channel
        blocks = [x[j * s : (j + 1) * s] for j in range(n)]
        derivatives, outputs = [], []
        for j in range(n):
            neighbours = 0
            if j > 0:
                neighbours += blocks[j - 1][0]
            if j < n - 1:
                neighbours += blocks[j + 1][0]
            displacement = blocks[j][0] + e["eps"] * neighbours
            derivative, paint, velocity, flux = self._channel_rhs(blocks[j], displacement, u[j], e)
            derivatives.append(derivative)
            outputs.append(ca.vertcat(paint, velocity, flux, blocks[j][3 + 2 * self.n_segments]))
        return ca.vertcat(*derivatives), ca.horzcat(*outputs)

    def _build(self) -> None:
        x = ca.SX.sym("x", self.n_states)
        u = ca.SX.sym("u", self.n_channels)
        p = ca.SX.sym("p", len(HeadParameters._VECTOR_FIELDS))
        f, out = self._rhs(x, u, p)
        self._jacobians = ca.Function(
            "printhead_jacobians",
            [x, u, p],
            [ca.jacobian(f, x), ca.jacobian(f, u), ca.jacobian(out[0, :].T, x)],
        )
        self.rhs = ca.Function("printhead_rhs", [x, u, p], [f, out], ["x", "u", "p"], ["dx", "out"])
        h = SAMPLING_TIME_US
        k1 = f
        k2 = ca.substitute(f, x, x + h / 2 * k1)
        k3 = ca.substitute(f, x, x + h / 2 * k2)
        k4 = ca.substitute(f, x, x + h * k3)
        x_next = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        # Outputs at the start of the step: y(t) depends on x(t) only (nk = 1 after sampling).
        self.step = ca.Function(
            "printhead_step", [x, u, p], [x_next, ca.vec(out)], ["x", "u", "p"], ["x_next", "out"]
        )
        self._chunk = self.step.mapaccum("printhead_chunk", _CHUNK, [0], [0])

    # ------------------------------------------------------------- simulation
    def rest_state(self, refill: float | np.ndarray = 0.0) -> np.ndarray:
        """The state at rest, with the given missing volume φ [pL] per channel."""
        refill = as_float_array(refill, "refill", ndim=None)
        if np.any(refill < 0):
            raise InputError(f"refill (missing volume, pL) must be >= 0, got {refill.tolist()}")
        if refill.size not in (1, self.n_channels):
            raise DimensionError(
                f"refill must be one value or one per channel ({self.n_channels}), "
                f"got {refill.size}"
            )
        x = np.zeros((self.n_channels, self.states_per_channel))
        x[:, -1] = refill.ravel()
        return x.ravel()

    def simulate(
        self,
        u: np.ndarray,
        *,
        x0: np.ndarray | None = None,
        parameters: HeadParameters | None = None,
    ) -> Simulation:
        """Simulate the head for the sampled voltages ``u`` (Ts = 0.1 µs).

        Parameters
        ----------
        u : array_like, shape (n_channels, N) or (N,) for one channel
            Actuation voltages [V], held over each sample.
        x0 : array_like, optional
            Initial state (default: at rest, nothing missing).
        parameters : HeadParameters, optional
            Other physical numbers for the same functions (default: the head's).

        Returns
        -------
        Simulation
        """
        u = np.atleast_2d(as_float_array(u, "u", ndim=None))
        if u.shape[0] != self.n_channels or u.ndim != 2:
            raise DimensionError(
                f"u must have {self.n_channels} rows (one per channel), got shape {u.shape}"
            )
        parameters = as_optional(parameters, "parameters", HeadParameters, lambda: self.parameters)
        if parameters.n_segments != self.n_segments:
            raise InputError(
                f"parameters.n_segments={parameters.n_segments} differs from the head's "
                f"{self.n_segments}; build a new Printhead for another discretisation"
            )
        p = parameters.vector()
        x = self.rest_state() if x0 is None else as_float_array(x0, "x0", ndim=None).ravel()
        if x.size != self.n_states:
            raise DimensionError(f"x0 must have {self.n_states} entries, got {x.size}")
        n = u.shape[1]
        out, final = self._run_chunks(x, u, p)
        out = out[:, :n].reshape(self.n_channels, 4, n)
        return Simulation(
            time=SAMPLING_TIME_US * np.arange(n),
            u=u,
            y=out[:, 0, :],
            velocity=out[:, 1, :],
            drop_flux=out[:, 2, :],
            refill=out[:, 3, :],
            final_state=final,
        )

    def _run_chunks(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> tuple:
        """Outputs (4 · n_channels rows, u's length padded to chunks) and the state x_N.

        The chunk function is called through a CasADi ``FunctionBuffer`` that reads
        and writes numpy arrays in place: a call through DM arguments and results
        costs about as much again as the RK4 steps themselves (conversion of the
        500 states and outputs per chunk); the numbers are the same.
        """
        n = u.shape[1]
        n_chunks = -(-n // _CHUNK)
        # Column-major (CasADi) n_rows × _CHUNK arrays are C-order _CHUNK × n_rows ones.
        padded = np.zeros((n_chunks * _CHUNK, self.n_channels))
        padded[:n] = u.T
        state = np.array(x, dtype=float)
        parameters = np.ascontiguousarray(np.broadcast_to(p, (_CHUNK, p.size)))
        states = np.empty((_CHUNK, self.n_states))
        outputs = np.empty((n_chunks, _CHUNK, 4 * self.n_channels))
        buffer, evaluate = self._chunk.buffer()
        buffer.set_arg(0, memoryview(state))
        buffer.set_arg(2, memoryview(parameters))
        buffer.set_res(0, memoryview(states))
        final = state.copy()
        for index in range(n_chunks):
            start = index * _CHUNK
            block = padded[start : start + _CHUNK]
            buffer.set_arg(1, memoryview(block))
            buffer.set_res(1, memoryview(outputs[index]))
            evaluate()
            if start <= n - 1 < start + _CHUNK:
                final = states[n - 1 - start].copy()
            state[:] = states[-1]
        return outputs.reshape(n_chunks * _CHUNK, -1).T, final

    # ----------------------------------------------------------- linearisation
    def linearise(
        self, refill: float | np.ndarray = 0.0, parameters: HeadParameters | None = None
    ) -> dict[str, np.ndarray]:
        """The sampled LTI model around rest with the missing volume φ frozen.

        The refill state is slow (τ_f ≫ the acoustics) and driven only by drops,
        so it is held as a parameter; the returned state excludes it.

        Returns
        -------
        dict
            ``A, B, C`` of x(t+1) = A x(t) + B u(t), y(t) = C x(t) (ZOH, Ts = 0.1 µs,
            y the PAINT signals), and ``Ac, Bc`` in continuous time (per µs).
        """
        parameters = as_optional(parameters, "parameters", HeadParameters, lambda: self.parameters)
        x0 = self.rest_state(refill)
        a, b, c = (
            np.asarray(m)
            for m in self._jacobians(x0, np.zeros(self.n_channels), parameters.vector())
        )
        keep = np.ones(self.n_states, dtype=bool)
        keep[self.states_per_channel - 1 :: self.states_per_channel] = False
        a, b, c = a[np.ix_(keep, keep)], b[keep], c[:, keep]
        n, m = a.shape[0], b.shape[1]
        block = np.zeros((n + m, n + m))
        block[:n, :n], block[:n, n:] = a, b
        discrete = expm(block * SAMPLING_TIME_US)
        return {"A": discrete[:n, :n], "B": discrete[:n, n:], "C": c, "Ac": a, "Bc": b}


def drops(
    simulation: Simulation,
    pulse_starts: np.ndarray,
    parameters: HeadParameters,
    window: float = 30.0,
) -> list[DropRecord]:
    """Drop speed and volume per pulse and channel, from the nozzle state at jetting.

    For each pulse start t_k the jetting window is [t_k, min(t_k + window, t_{k+1})];
    the peak nozzle velocity v_peak in it gives the speed √(v_peak² − v_cap²)
    (NaN when v_peak ≤ v_cap: no drop), the drop flux integrated over it the volume.

    Parameters
    ----------
    simulation : Simulation
    pulse_starts : array_like, shape (n_channels, K) or (K,)
        Sample indices of the pulse starts per channel.
    parameters : HeadParameters
        The head simulated (for v_cap).
    window : float
        Longest jetting window [µs].
    """
    starts = np.atleast_2d(np.asarray(pulse_starts, dtype=int))
    if starts.shape[0] == 1 and simulation.u.shape[0] > 1:
        starts = np.repeat(starts, simulation.u.shape[0], axis=0)
    v_cap = parameters.capillary_speed
    width = round(window / SAMPLING_TIME_US)
    n = simulation.velocity.shape[1]
    records = []
    for channel, channel_starts in enumerate(starts):
        times, speeds, volumes = [], [], []
        for k, start in enumerate(channel_starts):
            stop = min(start + width, n)
            if k + 1 < len(channel_starts):
                stop = min(stop, channel_starts[k + 1])
            velocity = simulation.velocity[channel, start:stop]
            if velocity.size == 0:
                times.append(np.nan)
                speeds.append(np.nan)
                volumes.append(0.0)
                continue
            peak = int(np.argmax(velocity))
            v_peak = float(velocity[peak])
            times.append(simulation.time[start + peak])
            speeds.append(np.sqrt(v_peak**2 - v_cap**2) if v_peak > v_cap else np.nan)
            volumes.append(
                float(np.sum(simulation.drop_flux[channel, start:stop])) * SAMPLING_TIME_US
            )
        records.append(DropRecord(np.array(times), np.array(speeds), np.array(volumes)))
    return records
