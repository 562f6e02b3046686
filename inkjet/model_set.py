"""D_DoD, the model set of the direct dynamics over the DoD range (Bombois (2013) §10.2).

The first resonance of an identified G_d (the lowest-frequency lightly damped
pole pair of F) is mapped to continuous time, s = ln z / Ts, frequency |s|/2π
and damping −Re s/|s|, with its covariance by the delta method. D_DoD is the
polytope (a box) on (frequency, damping) spanned by the identified points,
widened by their 99 % confidence half-widths: it contains every first resonance
between the identified ones as long as frequency and damping move monotonically
with f (the refill mechanism). Grid models replace the first pole pair of the
nominal G_d by one from the box, keeping its static gain. The identification
itself is :mod:`inkjet.identification`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import norm

import casadi_oed as oed
from casadi_oed.checks import as_count, as_float_array, as_number, known_fields
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.nonlinear.arguments import as_instance

from .simulator import SAMPLING_TIME_US, Printhead

__all__ = ["MODEL_ERROR_MARGIN", "ModelSet", "Resonance", "first_resonance", "linearised_resonance"]

MODEL_ERROR_MARGIN = (0.003, 0.02)
"""Relative widening of D_DoD in (frequency, damping) for the bias of the order-6
models: the simulator has 9 acoustic states per channel and the models are
identified at Ts_id = 0.8 µs, so the identified first resonance differs from the
linearised one by ≈ 0.1 % in frequency and ≈ 1 % in damping, far more than the
noise-only 99 % confidence half-widths (≈ 0.01 %); ASSUMED ×2–3 of that."""


@known_fields
@dataclass(frozen=True)
class Resonance:
    """A pole pair as continuous-time frequency [kHz] and damping, with covariance."""

    frequency: float
    damping: float
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "frequency", as_number(self.frequency, "frequency", lower=0, lower_open=True)
        )
        object.__setattr__(self, "damping", as_number(self.damping, "damping"))
        covariance = as_float_array(self.covariance, "covariance", ndim=2)
        if covariance.shape != (2, 2):
            raise DimensionError(
                f"covariance must be 2x2 (frequency, damping), got {covariance.shape}"
            )
        object.__setattr__(self, "covariance", covariance)

    @property
    def std(self) -> np.ndarray:
        """Standard deviations of (frequency, damping)."""
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))


def _pole_to_resonance(pole: complex, sampling_time: float = SAMPLING_TIME_US) -> tuple:
    s = np.log(pole) / (sampling_time * 1e-6)
    return float(abs(s) / (2e3 * np.pi)), float(-s.real / abs(s))


def _first_pair(denominator: np.ndarray, sampling_time: float = SAMPLING_TIME_US) -> complex:
    return _first_pole(np.roots(denominator), sampling_time)


def _first_pole(poles: np.ndarray, sampling_time: float = SAMPLING_TIME_US) -> complex:
    """The lowest-frequency pole (upper half plane) with damping below 0.35.

    The meniscus mode near 8 kHz (damping ≈ 0.65 and more) is not a resonance of
    the channel and is left out.
    """
    pairs = [p for p in poles if p.imag > 1e-9]
    if not pairs:
        raise InputError("the model has no complex pole pair: no resonance to describe")
    resonances = [(_pole_to_resonance(p, sampling_time), p) for p in pairs]
    lightly = [item for item in resonances if item[0][1] < 0.35] or resonances
    return min(lightly, key=lambda item: item[0][0])[1]


def first_resonance(estimate: oed.Estimate) -> Resonance:
    """First resonance of an identified G (OE structure) with its covariance.

    The covariance is J P_θ Jᵀ, J the finite-difference Jacobian of
    (frequency, damping) with respect to θ (delta method on (6.7)).
    """
    structure = estimate.structure
    theta = estimate.theta
    ts = float(estimate.metadata.get("sampling_time_us", SAMPLING_TIME_US))

    def resonance_of(values: np.ndarray) -> tuple[float, float]:
        return _pole_to_resonance(_first_pair(structure.polynomials(values)["f"], ts), ts)

    frequency, damping = resonance_of(theta)
    jacobian = np.zeros((2, theta.size))
    offset = structure.nb
    for index in range(offset, theta.size):
        step = 1e-7 * max(1.0, abs(theta[index]))
        shifted = theta.copy()
        shifted[index] += step
        f_shift, d_shift = resonance_of(shifted)
        jacobian[:, index] = [(f_shift - frequency) / step, (d_shift - damping) / step]
    covariance = jacobian @ estimate.covariance @ jacobian.T
    return Resonance(frequency, damping, covariance)


@dataclass(frozen=True)
class ModelSet:
    """D_DoD: a box on the first resonance (frequency [kHz], damping) of G_d.

    Attributes
    ----------
    frequency_bounds, damping_bounds : tuple of float
    dod_range : tuple of float
        The identified DoD frequencies [kHz], first and last.
    nominal : casadi_oed.Estimate
        The G_d whose first pole pair the grid replaces (the one identified
        closest to the middle of the DoD range).
    cross : casadi_oed.Estimate
        G_c (it does not depend on the DoD frequency, Bombois (2013) §10.2).
    points : list of Resonance
        The identified first resonances.
    """

    frequency_bounds: tuple[float, float]
    damping_bounds: tuple[float, float]
    dod_range: tuple[float, float]
    nominal: oed.Estimate
    cross: oed.Estimate
    points: list[Resonance]

    @classmethod
    def from_models(
        cls,
        models: list[Any],
        confidence: float = 0.99,
        margin: tuple[float, float] = MODEL_ERROR_MARGIN,
    ) -> ModelSet:
        """The box around the identified resonances, widened per point by the larger
        of its ``confidence`` half-width and the relative ``margin`` (frequency,
        damping) for the order-6 truncation error (:data:`MODEL_ERROR_MARGIN`).

        ``models`` are :class:`inkjet.identification.ChannelModels` (typed loosely:
        that module imports this one)."""
        confidence = as_number(
            confidence, "confidence", lower=0, upper=1, lower_open=True, upper_open=True
        )
        margin = tuple(as_float_array(margin, "margin").tolist())
        if len(margin) != 2 or min(margin) < 0:
            raise InputError(f"margin must be two relative widths >= 0, got {margin}")
        models = list(models)
        if len(models) < 2:
            raise InputError(f"need models at >= 2 DoD frequencies, got {len(models)}")
        for index, item in enumerate(models):
            if not (hasattr(item, "resonance") and hasattr(item, "dod_frequency")):
                raise InputTypeError(
                    f"models[{index}] must be a ChannelModels, got {type(item).__name__}"
                )
        z = float(norm.ppf(0.5 + confidence / 2))
        points = [m.resonance for m in models]
        freq = np.array([p.frequency for p in points])
        damp = np.array([p.damping for p in points])
        widths = np.array(
            [np.maximum(z * p.std, np.abs([p.frequency, p.damping]) * margin) for p in points]
        )
        dods = np.array([m.dod_frequency for m in models])
        middle = int(np.argmin(np.abs(dods - dods.mean())))
        return cls(
            (float(np.min(freq - widths[:, 0])), float(np.max(freq + widths[:, 0]))),
            (float(np.min(damp - widths[:, 1])), float(np.max(damp + widths[:, 1]))),
            (float(dods.min()), float(dods.max())),
            models[middle].direct,
            models[middle].cross,
            points,
        )

    def contains(self, frequency: float, damping: float) -> bool:
        """Whether a first resonance (kHz, damping) lies in D_DoD."""
        frequency, damping = as_number(frequency, "frequency"), as_number(damping, "damping")
        return bool(
            self.frequency_bounds[0] <= frequency <= self.frequency_bounds[1]
            and self.damping_bounds[0] <= damping <= self.damping_bounds[1]
        )

    def check_dod(self, dod_frequency: float) -> float:
        """Return f, or raise InputError when it is outside the identified range."""
        low, high = self.dod_range
        dod_frequency = as_number(dod_frequency, "dod_frequency")
        if not low <= dod_frequency <= high:
            raise InputError(
                f"dod_frequency = {dod_frequency:g} kHz is outside the identified range "
                f"[{low:g}, {high:g}] kHz of D_DoD"
            )
        return float(dod_frequency)

    def model(self, frequency: float, damping: float) -> tuple[np.ndarray, np.ndarray]:
        """(b, f) of the nominal G_d with its first resonance moved to (frequency, damping)."""
        poly = self.nominal.structure.polynomials(self.nominal.theta)
        b, f = poly["b"], poly["f"]
        old = _first_pair(f)
        s = 2e3 * np.pi * frequency * (-damping + 1j * np.sqrt(max(1 - damping**2, 0.0)))
        new = np.exp(s * SAMPLING_TIME_US * 1e-6)
        old_factor = np.real(np.poly([old, np.conj(old)]))
        new_factor = np.real(np.poly([new, np.conj(new)]))
        rest, _remainder = np.polydiv(f, old_factor)
        f_new = np.real(np.convolve(rest, new_factor))
        # Scaling B with the factor keeps B/F unchanged at low frequency (z = 1).
        b_new = b * new_factor.sum() / old_factor.sum()
        return b_new, f_new

    def grid(self, n_frequency: int, n_damping: int) -> list[tuple[float, float]]:
        """(frequency, damping) points of a regular grid of the box (Remark 1)."""
        n_frequency = as_count(n_frequency, "n_frequency", 1)
        n_damping = as_count(n_damping, "n_damping", 1)
        freq = (
            np.linspace(*self.frequency_bounds, n_frequency)
            if n_frequency > 1
            else [float(np.mean(self.frequency_bounds))]
        )
        damp = (
            np.linspace(*self.damping_bounds, n_damping)
            if n_damping > 1
            else [float(np.mean(self.damping_bounds))]
        )
        return [(float(a), float(b)) for a in freq for b in damp]


def linearised_resonance(head: Printhead, refill: float) -> Resonance:
    """First resonance of the simulator's linearisation for one channel at φ = ``refill``."""
    as_instance(head, "head", Printhead)
    if head.n_channels != 1:
        raise InputError(f"head must have one channel, got {head.n_channels}")
    eigenvalues = np.linalg.eigvals(head.linearise(refill)["A"])
    return Resonance(*_pole_to_resonance(_first_pole(eigenvalues)))
