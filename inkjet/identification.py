"""Identification of G_d and G_c and the DoD model set D_DoD (Bombois (2013) §10.2).

Per DoD frequency f, channel n of a three-channel head jets a train of standard
pulses at the mean rate f, with random start times (inside the free time of
each period) and amplitudes (± 15 %): the operating point (mean refill) is the
one of a periodic train, but the spectrum is filled between the harmonics of f
(a strictly periodic train, Bombois (2013), footnote 2, is informative only at them, too
sparse above 50 kHz to locate a first resonance near 72 kHz). The record starts
from a channel at rest with the refill at its operating value (found by a
warm-up run). The PAINT signals y_n and y_{n+1}, with white measurement noise,
give Z_d = {u_n, y_n} and Z_c = {u_n, y_{n+1}}; order-6 output-error models
(OE(6, 6, 1), eq. (6.4) with covariance (6.7)) of G_d and G_c are identified
with :func:`casadi_oed.identify`, keeping Ts = 0.1 µs in the metadata, and
checked on a fresh validation experiment with ``casadi_oed.compare(...).fit``
(simulation NRMSE as MATLAB ``compare``). Eq. (10.1):
y_n = G_c u_{n−1} + G_d u_n + G_c u_{n+1}.

The first resonances and the model set D_DoD built from them are
:mod:`inkjet.model_set`.

Workarounds (core limitations met here). At 10 MHz the poles of a 20–150 kHz
channel sit near z = 1 and the OE(6, 6) information matrix is numerically
singular (Jacobi-scaled eigenvalues below 1e-15): :func:`casadi_oed.identify`
raises NotInformativeError, and its Gauss–Newton from the IV start stops with
"no decrease" on many of these records. We therefore identify on every 8th
sample (Ts_id = 0.8 µs, input averaged over the block), start from a
trust-region least-squares fit of the same criterion, let ``identify``
finish (covariance (6.7), up to :data:`MAX_ITERATIONS` iterations), and map
the model to Ts = 0.1 µs through its zero-order-hold equivalent
(:func:`to_fast_rate`), the covariance by the delta method. The validation fit
is computed at 10 MHz on the fast model.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

import casadi_oed as oed
from casadi_oed.checks import as_count, as_float_array, as_number, check_keys
from casadi_oed.errors import InputError, InputTypeError, NotInformativeError, SolverError
from casadi_oed.nonlinear.arguments import as_instance
from casadi_oed.threads import one_blas_thread

from .model_set import ModelSet, Resonance, first_resonance
from .pulse import STANDARD_PULSE, check_zeta, pulse_length, pulse_train
from .simulator import SAMPLING_TIME_US, Printhead

__all__ = [
    "MAX_ITERATIONS",
    "ChannelModels",
    "identify_at",
    "identify_sweep",
    "periodic_experiment",
]

MODEL_ORDER = 6
DECIMATION = 8
"""Identification runs on every 8th sample (Ts_id = 0.8 µs), see the module docstring."""
MAX_ITERATIONS = 300
"""Gauss–Newton iterations of :func:`casadi_oed.identify` from the trust-region start.

It converges in 1–25 on almost every record; on a few it crawls along a flat
valley of the OE(6, 6) criterion from a start already at its minimum (105
iterations on one 20 kHz cross-talk record, the cost unchanged to 5 digits).
Stopping at 100 there sent the record to the next decimation (Ts_id = 1.0 µs),
whose model fits fresh data two points worse (94.9 % against 97.1 %)."""
_SETTINGS = oed.IdentificationSettings(max_iterations=MAX_ITERATIONS, informativity_tolerance=1e-13)
NOISE_STD = 3e-4
"""PAINT noise [bar/µs], both sensors; ASSUMED: 0.03 % of the ≈ 1 bar/µs peak of the
direct signal, "small" as in Bombois (2013) §10.2 (model uncertainty negligible). The
cross-talk signal is ≈ 12 % of the direct one; at 3e-4 the noise alone caps its
NRMSE fit on fresh data at ≈ 99.4 % (G_d: 99.9 %). The ≈ 97 % both models reach
is the error of the linear OE(6, 6) model of the nonlinear channel: the same
fit on noise-free validation data, and no higher from a record twice as long."""


def simulate_model(numerator: np.ndarray, denominator: np.ndarray, u: np.ndarray) -> np.ndarray:
    """ŷ = B/F u (polynomials in z⁻¹), zero initial conditions."""
    from scipy.signal import lfilter

    return lfilter(numerator, denominator, u)


def periodic_experiment(
    head: Printhead,
    dod_frequency: float,
    rng: np.random.Generator,
    *,
    duration: float = 1500.0,
    warm_up: float = 400.0,
    noise_std: float = NOISE_STD,
    zeta: np.ndarray = STANDARD_PULSE,
    amplitude_spread: float = 0.15,
    jitter: float = 0.8,
) -> tuple[oed.Dataset, oed.Dataset, float]:
    """One pulse-train experiment on the middle channel of a 3-channel head.

    Pulse k starts at k/f + δ_k, δ_k uniform in [0, jitter · (1/f − pulse length)],
    so consecutive pulses never overlap and the mean DoD frequency (hence the
    mean refill, the operating point) is f; its amplitude is 1 ± ``amplitude_spread``
    (uniform). A strictly periodic train excites only the harmonics of f, which
    at 50–70 kHz are too sparse to locate a first resonance near f; the random
    timing and amplitudes fill the spectrum between them.

    Parameters
    ----------
    head : Printhead
        With ``n_channels == 3``; channel 1 jets, channel 2 records the cross-talk.
    dod_frequency : float
        f [kHz].
    rng : numpy.random.Generator
        For the pulse timing and amplitudes and the measurement noise.
    duration, warm_up : float
        Recorded length and the warm-up [µs] that finds the mean refill φ̄ (the
        refill state settles with τ_f = 150 µs).
    noise_std : float
        Standard deviation of the PAINT noise [bar/µs] on both sensors.
    zeta : array_like
        Pulse parameters.
    amplitude_spread, jitter : float
        Pulse amplitude spread and fraction of the free time used for the timing.

    Returns
    -------
    (Z_d, Z_c, mean refill φ̄ [pL] of the jetting channel over the record)
    """
    as_instance(head, "head", Printhead)
    if head.n_channels != 3:
        raise InputError(f"head must have 3 channels for Z_d and Z_c, got {head.n_channels}")
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    dod_frequency = as_number(dod_frequency, "dod_frequency")
    if not 1.0 <= dod_frequency <= 200.0:
        raise InputError(f"dod_frequency must be in [1, 200] kHz, got {dod_frequency}")
    duration = as_number(duration, "duration", lower=0, lower_open=True)
    warm_up = as_number(warm_up, "warm_up", lower=0, lower_open=True)
    noise_std = as_number(noise_std, "noise_std", lower=0)
    zeta = check_zeta(zeta)
    amplitude_spread = as_number(amplitude_spread, "amplitude_spread", lower=0, upper=1)
    jitter = as_number(jitter, "jitter")
    if not 0.0 <= jitter < 1.0:
        raise InputError(f"jitter must be in [0, 1), got {jitter}")
    period = 1e3 / dod_frequency
    slack = max(period - float(pulse_length(zeta)) - 0.5, 0.0)

    def train(length: float) -> np.ndarray:
        grid = np.arange(0.0, length - period, period)
        starts = grid + jitter * slack * rng.uniform(0.0, 1.0, grid.size)
        amplitudes = 1 + amplitude_spread * rng.uniform(-1, 1, starts.size)
        u = np.zeros((3, round(length / SAMPLING_TIME_US)))
        u[1] = pulse_train(zeta, starts, u.shape[1], amplitudes=amplitudes)
        return u

    # The warm-up only finds the operating point φ̄; the record then starts from a
    # channel at rest with φ = φ̄, so that a model simulated from rest (zero initial
    # conditions, as compare) is not penalised by the warm-up's ringing.
    warm = head.simulate(train(warm_up))
    phi = float(np.mean(warm.refill[1, warm.refill.shape[1] // 2 :]))
    u = train(duration)
    n = u.shape[1]
    simulation = head.simulate(u, x0=head.rest_state(np.array([0.0, phi, 0.0])))
    keep = slice(0, n)
    metadata = {
        "sampling_time_us": SAMPLING_TIME_US,
        "dod_frequency_khz": dod_frequency,
        "noise_std": noise_std,
    }
    direct = oed.Dataset(
        u=u[1, keep],
        y=simulation.y[1, keep] + noise_std * rng.standard_normal(n - keep.start),
        metadata={**metadata, "output": "y_n (direct)"},
    )
    cross = oed.Dataset(
        u=u[1, keep],
        y=simulation.y[2, keep] + noise_std * rng.standard_normal(n - keep.start),
        metadata={**metadata, "output": "y_n+1 (cross-talk)"},
    )
    return direct, cross, float(np.mean(simulation.refill[1, keep]))


def decimate(data: oed.Dataset, factor: int = DECIMATION) -> oed.Dataset:
    """Z^N at Ts_id = factor · 0.1 µs: u averaged over each block, y sampled at its start.

    The block mean is the held input a zero-order-hold model at Ts_id sees, and
    y(t_k) depends on the input before t_k only, so nk = 1 is kept.
    """
    factor = as_count(factor, "factor", 1)
    as_instance(data, "data", oed.Dataset)
    n = (data.n_samples // factor) * factor
    u = data.u[:n].reshape(-1, factor).mean(axis=1)
    y = data.y[:n:factor]
    return oed.Dataset(
        u=u,
        y=y,
        metadata={
            **data.metadata,
            "decimation": factor,
            "sampling_time_us": factor * SAMPLING_TIME_US,
        },
    )


def to_fast_rate(b: np.ndarray, f: np.ndarray, factor: int) -> tuple[np.ndarray, np.ndarray]:
    """B/F identified at Ts_id = factor · Ts mapped to Ts = 0.1 µs.

    Both are zero-order-hold samplings of one continuous system. Mode by mode
    (B/F = Σ r_i/(z − λ_i)), λ_i = e^{s_i Ts_id} becomes μ_i = λ_i^(1/factor),
    and the residue r_i (μ_i − 1)/(λ_i − 1), the ratio of the hold integrals
    ∫ e^{s_i t} dt over the two sample times. A pole on the negative real axis
    has no continuous equivalent: it models content near the slow Nyquist
    frequency, and is mapped to |λ|^(1/factor).
    """
    from scipy.signal import residuez

    numerator = np.trim_zeros(np.asarray(b, float), "b")
    if numerator.size == 0 or numerator[0] != 0.0:
        raise InputError("B/F must be strictly proper (b[0] = 0, nk >= 1) for the fast rate")
    residues, poles, _ = residuez(numerator, np.asarray(f, float))
    if len(set(np.round(poles, 10))) < len(poles):
        raise InputError("B/F has repeated poles: the modal map needs distinct ones")
    negative = (np.abs(poles.imag) < 1e-12) & (poles.real < 0)
    fast_poles = np.where(
        negative, np.abs(poles) ** (1.0 / factor), poles.astype(complex) ** (1.0 / factor)
    )
    # residuez: r/(1 − λ z⁻¹) = z⁻¹ · (r λ)/(1 − λ z⁻¹) + r; the strictly proper form
    # B/F = Σ ρ_i z⁻¹/(1 − λ_i z⁻¹) has ρ_i = r_i λ_i (the constant terms sum to 0).
    rho = residues * poles * (fast_poles - 1) / (poles - 1)
    den = np.real(np.poly(fast_poles))
    num = np.zeros(len(fast_poles) + 1, dtype=complex)
    for index, weight in enumerate(rho):
        num[1:] += weight * np.poly(np.delete(fast_poles, index))
    return np.real(num), den


def fast_estimate(estimate: oed.Estimate) -> oed.Estimate:
    """The Estimate at Ts = 0.1 µs, covariance propagated by the delta method."""
    factor = int(estimate.metadata.get("decimation", 1))
    structure = estimate.structure

    def theta_fast(theta: np.ndarray) -> np.ndarray:
        poly = structure.polynomials(theta)
        b, f = to_fast_rate(poly["b"], poly["f"], factor)
        return np.concatenate(
            [b[structure.nk : structure.nk + structure.nb], f[1 : 1 + structure.nf]]
        )

    center = theta_fast(estimate.theta)
    jacobian = np.zeros((center.size, estimate.theta.size))
    for index in range(estimate.theta.size):
        step = 1e-7 * max(1.0, abs(estimate.theta[index]))
        shifted = estimate.theta.copy()
        shifted[index] += step
        jacobian[:, index] = (theta_fast(shifted) - center) / step
    covariance = jacobian @ estimate.covariance @ jacobian.T
    return oed.Estimate(
        structure=structure,
        theta=center,
        covariance=0.5 * (covariance + covariance.T),
        noise_variance=estimate.noise_variance,
        n_samples=estimate.n_samples * factor,
        iterations=estimate.iterations,
        # At 10 MHz this covariance is numerically singular; its pseudo-inverse is stored.
        information=np.linalg.pinv(covariance, rcond=1e-15, hermitian=True),
        metadata={
            **estimate.metadata,
            "sampling_time_us": SAMPLING_TIME_US,
            "identified_at_us": factor * SAMPLING_TIME_US,
        },
    )


def _least_squares_start(structure: oed.OE, data: oed.Dataset) -> np.ndarray:
    """Minimise Σ ε² (6.4) by trust-region least squares from an ARX(6, 6) start.

    It uses the structure's own ε and ψ; it exists because the Gauss–Newton
    iteration of :func:`casadi_oed.identify` from its IV start stops with "no
    decrease" on many of these lightly damped, periodically excited data sets.
    """
    from scipy.optimize import least_squares

    arx = oed.identify(
        oed.ARX(na=structure.nf, nb=structure.nb, nk=structure.nk), data, settings=_SETTINGS
    )
    start = np.concatenate([arx.theta[structure.nf :], arx.theta[: structure.nf]])
    huge = 1e3 * float(np.linalg.norm(data.y))

    def residual(theta: np.ndarray) -> np.ndarray:
        if not structure.predictor_is_stable(theta):
            return np.full(data.n_samples, huge / np.sqrt(data.n_samples))
        return structure.prediction_error(theta, data.u, data.y)

    def jacobian(theta: np.ndarray) -> np.ndarray:
        return -structure.prediction_error_and_gradient(theta, data.u, data.y)[1]

    result = least_squares(
        residual,
        start,
        jac=jacobian,
        method="trf",
        x_scale="jac",
        xtol=1e-10,
        ftol=1e-10,
        gtol=1e-10,
        max_nfev=80,
    )
    return result.x


def _estimate_at(structure: oed.OE, data: oed.Dataset, theta: np.ndarray) -> oed.Estimate:
    """The Estimate at the least-squares minimum, covariance (6.7) σ̂² (Σ ψ ψᵀ)⁻¹.

    Used when the Gauss–Newton iteration of :func:`casadi_oed.identify` finds no
    decrease from the trust-region minimum (it is already at it to within the
    line search): the point and covariance are then those identify would return.
    """
    eps, psi = structure.prediction_error_and_gradient(theta, data.u, data.y)
    variance = float(eps @ eps) / data.n_samples
    information = psi.T @ psi / variance
    covariance = np.linalg.pinv(information, rcond=1e-15, hermitian=True)
    return oed.Estimate(
        structure=structure,
        theta=theta,
        covariance=0.5 * (covariance + covariance.T),
        noise_variance=variance,
        n_samples=data.n_samples,
        information=information,
        metadata={"fallback": "trust-region least squares (identify found no decrease)"},
    )


def _identify(data: oed.Dataset, factor: int = DECIMATION) -> oed.Estimate:
    structure = oed.OE(nb=MODEL_ORDER, nf=MODEL_ORDER, nk=1)
    data = decimate(data, factor)
    start = _least_squares_start(structure, data)
    try:
        estimate = oed.identify(structure, data, settings=_SETTINGS, theta_init=start)
    except SolverError as error:
        if "no decrease" not in str(error):
            raise
        estimate = _estimate_at(structure, data, start)
    # The PAINT signal is in bar/µs and u in V; the models live on the 10 MHz grid.
    return dataclasses.replace(
        estimate, metadata={**estimate.metadata, **data.metadata, "input": "u_n [V]"}
    )


@dataclass(frozen=True)
class ChannelModels:
    """G_d and G_c identified at one DoD frequency, with their validation.

    Attributes
    ----------
    dod_frequency : float
        [kHz].
    direct, cross : casadi_oed.Estimate
        OE(6, 6, 1) models of G_d and G_c at Ts = 0.1 µs (``metadata``), covariance
        propagated from the identified ones.
    direct_fit, cross_fit : float
        Fit [%] on a fresh validation experiment.
    resonance : Resonance
        First resonance of G_d.
    mean_refill : float
        φ̄ [pL] during the identification experiment.
    direct_identified, cross_identified : casadi_oed.Estimate
        The estimates :func:`casadi_oed.identify` returned, at Ts_id = 0.8 µs.
    """

    dod_frequency: float
    direct: oed.Estimate
    cross: oed.Estimate
    direct_fit: float
    cross_fit: float
    resonance: Resonance
    mean_refill: float
    direct_identified: oed.Estimate
    cross_identified: oed.Estimate


_EXPERIMENT_KEYWORDS = ("duration", "warm_up", "noise_std", "zeta", "amplitude_spread", "jitter")


def identify_at(
    head: Printhead, dod_frequency: float, rng: np.random.Generator, **experiment: Any
) -> ChannelModels:
    """Identify G_d and G_c at one DoD frequency and validate them on fresh data.

    ``experiment`` are keywords of :func:`periodic_experiment` (``duration``,
    ``noise_std``, …); a misspelt one is an error naming the closest.
    """
    check_keys(experiment, "experiment", _EXPERIMENT_KEYWORDS)
    # Small dense solves only: one BLAS thread gives the same numbers without the
    # threads' contention on busy cores (casadi_oed.threads).
    with one_blas_thread():
        return _identify_at(head, dod_frequency, rng, experiment)


def _identify_at(
    head: Printhead, dod_frequency: float, rng: np.random.Generator, experiment: dict[str, Any]
) -> ChannelModels:
    direct, cross, refill = periodic_experiment(head, dod_frequency, rng, **experiment)
    identified, fast = [], []
    for data in (direct, cross):
        for factor in (DECIMATION, DECIMATION + 2, DECIMATION + 4):
            # A spurious negative real pole has no fast-rate equivalent; another
            # decimation of the same record usually avoids it.
            try:
                estimate = _identify(data, factor)
                fast.append(fast_estimate(estimate))
            except (InputError, NotInformativeError, SolverError):
                continue
            identified.append(estimate)
            break
        else:
            raise InputError(
                f"no decimation of the {data.metadata['output']} data at {dod_frequency:g} kHz "
                "gave a model with a fast-rate equivalent"
            )
    validation = periodic_experiment(head, dod_frequency, rng, **experiment)[:2]
    # Simulation fit on fresh data (NRMSE, as MATLAB compare), at 10 MHz.
    fits = [oed.compare(model, data).fit for model, data in zip(fast, validation, strict=True)]
    return ChannelModels(
        dod_frequency,
        fast[0],
        fast[1],
        fits[0],
        fits[1],
        first_resonance(identified[0]),
        refill,
        identified[0],
        identified[1],
    )


def identify_sweep(
    head: Printhead,
    dod_frequencies: Any,
    rng: np.random.Generator,
    **experiment: Any,
) -> tuple[list[ChannelModels], ModelSet]:
    """Identify G_d, G_c at every DoD frequency and build D_DoD (Bombois (2013) §10.2)."""
    check_keys(experiment, "experiment", _EXPERIMENT_KEYWORDS)
    frequencies = as_float_array(dod_frequencies, "dod_frequencies", ndim=None)
    if frequencies.ndim != 1 or frequencies.size < 2:
        raise InputError("dod_frequencies must list at least two frequencies [kHz]")
    models = [identify_at(head, float(f), rng, **experiment) for f in frequencies]
    return models, ModelSet.from_models(models)
