"""Excitation spectra as decision variables of experiment design (Bombois (2013) §7.2, Remark 2).

A spectrum object maps a coefficient vector c linearly to Φ_r(ω) ≥ 0, so that
P_θ⁻¹ (6.6) and the cost (7.3) are affine in c. Each gives

* :meth:`Spectrum.linear_map` — (1/2π)∫ X(ω) b_m(ω) dω for the basis functions
  b_m, i.e. the linear functional behind any ∫ X Φ_r (information, costs, powers);
* :meth:`Spectrum.positivity` — the exact cvxpy constraints making Φ_r ≥ 0;
* :meth:`Spectrum.values`, :meth:`Spectrum.power` and :meth:`Spectrum.realize`.

Spectra are two-sided: power = (1/2π)∫_{−π}^{π} Φ(ω) dω; white noise of variance
σ² has Φ = σ².
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
from scipy.signal import lfilter

from .checks import as_float_array, check_fields, count, known_fields, number
from .errors import DimensionError, InputError, InputTypeError, SolverError
from .information import periodic_mean
from .signals import multisine

__all__ = [
    "DesignedSpectrum",
    "MASpectrum",
    "MultisineSpectrum",
    "Spectrum",
    "WhiteSpectrum",
    "spectrum_from_dict",
    "spectrum_to_dict",
]


def _generator(rng: np.random.Generator | int | None) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


class Spectrum(ABC):
    """Linear parametrisation Φ_r(ω) = Σ_m c_m b_m(ω) of an excitation spectrum."""

    @property
    @abstractmethod
    def n_coefficients(self) -> int:
        """Number of coefficients c."""

    @abstractmethod
    def linear_map(self, integrand: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """(1/2π)∫ X(ω) b_m(ω) dω for every m; X = ``integrand(omega)`` of shape (n, ...).

        Returns an array of shape (n_coefficients, ...), real (X is assumed
        Hermitian-symmetric, X(−ω) = conj X(ω)).
        """

    @abstractmethod
    def positivity(self, coefficients: cp.Expression) -> list[cp.Constraint]:
        """Exact constraints on c making Φ_r(ω) ≥ 0 for all ω."""

    @abstractmethod
    def values(self, coefficients: Any, omega: Any) -> np.ndarray:
        """Φ_r(ω) for coefficients c (a density for MA, line powers for multisines)."""

    @abstractmethod
    def realize(
        self, coefficients: Any, n_samples: int, rng: np.random.Generator | int | None = None
    ) -> np.ndarray:
        """A signal r(t), t = 0..N−1, with this spectrum."""

    def nonnegative(self, coefficients: Any) -> np.ndarray:
        """c with an interior-point solver's positivity residual removed: Φ_r ≥ 0 exactly.

        The default, for coefficients that are powers (lines, white noise), sets
        negative entries to zero. Raising Φ_r never lowers the information (6.6),
        so constraints that held still hold; the cost rises by the residual.
        """
        return np.clip(self._check(coefficients), 0.0, None)

    def power(self, coefficients: Any) -> float:
        """(1/2π)∫ Φ_r dω, the power (variance) of r."""
        return float(self.linear_map(lambda omega: np.ones_like(omega)) @ self._check(coefficients))

    def _check(self, coefficients: Any) -> np.ndarray:
        values = as_float_array(coefficients, "coefficients")
        if values.size != self.n_coefficients:
            raise DimensionError(
                f"coefficients must have {self.n_coefficients} entries for {self!r}, "
                f"got {values.size}"
            )
        return values


@known_fields
@dataclass(frozen=True)
class MASpectrum(Spectrum):
    """Φ_r(ω) = c_0 + 2 Σ_{m=1}^{M−1} c_m cos(mω): the spectrum of an MA(M−1) filter
    of white noise; c_m is the autocorrelation of r at lag m.

    Positivity is exact (no gridding) through the trace parametrisation: Φ_r ≥ 0
    on the circle ⇔ there is Q ⪰ 0 (M × M) with c_m = Σ_i Q[i, i + m]
    (the positive-real / KYP lemma for FIR spectra).

    Parameters
    ----------
    M : int
        Number of coefficients (M = 1 is white noise).
    rtol : float
        Accuracy of the quadratures in :meth:`linear_map`.
    """

    M: int
    rtol: float = 1e-11

    def __post_init__(self) -> None:
        check_fields(self, {"M": count(1), "rtol": number(lower=0.0, lower_open=True)})

    @property
    def n_coefficients(self) -> int:
        """M."""
        return int(self.M)

    def _basis(self, omega: np.ndarray) -> np.ndarray:
        lags = np.arange(self.M)
        basis = 2.0 * np.cos(np.outer(omega, lags))
        basis[:, 0] = 1.0
        return basis

    def linear_map(self, integrand: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """(1/2π)∫ X(ω) b_m(ω) dω with b_0 = 1, b_m = 2 cos(mω) (adaptive quadrature)."""

        def weighted(omega: np.ndarray) -> np.ndarray:
            values = np.asarray(integrand(omega))
            basis = self._basis(omega).reshape(omega.size, self.M, *([1] * (values.ndim - 1)))
            return basis * values[:, None]

        return periodic_mean(weighted, self.rtol, what="a spectral integral")

    def positivity(self, coefficients: cp.Expression) -> list[cp.Constraint]:
        """c_m = Σ_i Q[i, i+m] with Q ⪰ 0 (exact for all ω)."""
        if self.M == 1:
            return [coefficients >= 0]
        gram = cp.Variable((self.M, self.M), symmetric=True)
        diagonals = [sum(gram[i, i + m] for i in range(self.M - m)) for m in range(self.M)]
        return [gram >> 0, *(coefficients[m] == diagonals[m] for m in range(self.M))]

    def values(self, coefficients: Any, omega: Any) -> np.ndarray:
        """Φ_r(ω) = c_0 + 2 Σ c_m cos(mω)."""
        omega = as_float_array(np.atleast_1d(omega), "omega")
        return self._basis(omega) @ self._check(coefficients)

    def minimum(self, coefficients: Any) -> float:
        """min over ω of Φ_r(ω), at the roots of Φ_r'(ω) (exact up to rounding).

        Φ_r'(ω) = 0 ⇔ Σ_m m c(|m|) z^m = 0 on z = e^{jω}; Φ_r is evaluated at the
        angle of every root, at 0 and π and on a grid, so a root moved off the
        circle by rounding still gives its critical point to second order.
        """
        c = self._check(coefficients)
        lags = np.arange(1, self.M)
        derivative = np.concatenate([(lags * c[1:])[::-1], [0.0], -lags * c[1:]])
        # np.roots drops leading zeros; trailing ones add roots at z = 0 (angle 0).
        roots = np.roots(derivative)
        grid = np.linspace(0.0, np.pi, 16 * self.M + 1)
        return float(self.values(c, np.concatenate([grid, np.abs(np.angle(roots))])).min())

    def nonnegative(self, coefficients: Any) -> np.ndarray:
        """c with c_0 raised by the deficit −min Φ_r, if any: Φ_r ≥ 0 exactly.

        The Gram-matrix constraint makes Φ_r ≥ 0 only to the solver's tolerance;
        raising the constant term lifts Φ_r uniformly, which never lowers the
        information (6.6), so constraints that held still hold.
        """
        c = self._check(coefficients).copy()
        c[0] += max(0.0, -self.minimum(c))
        return c

    def spectral_factor(self, coefficients: Any) -> np.ndarray:
        """Minimum-phase FIR L(z⁻¹) of order M−1 with |L(e^{jω})|² = Φ_r(ω).

        Roots of the Laurent polynomial z^{M−1}Φ(z) come in pairs (ρ, 1/ρ̄); the
        M−1 of smallest modulus are kept (zeros on the circle, where optimal
        spectra often touch zero, are split by rounding and one of each pair is
        taken). The factor is verified on a grid.
        """
        c = self._check(coefficients)
        if self.M == 1:
            if c[0] < 0:
                raise InputError(f"white-noise variance must be >= 0, got {c[0]}")
            return np.array([np.sqrt(c[0])])
        if c[0] <= 0:
            return np.zeros(self.M)
        laurent = np.concatenate([c[:0:-1], c])  # z^{M-1} Φ(z), descending powers
        roots = np.roots(laurent)
        roots = roots[np.argsort(np.abs(roots))][: self.M - 1]
        factor = np.real(np.poly(roots))
        omega = np.linspace(0, np.pi, 8 * self.M + 1)
        shape = np.abs(np.polyval(factor[::-1], np.exp(-1j * omega))) ** 2
        target = self.values(c, omega)
        scale = c[0] / np.sum(factor**2)
        factor = factor * np.sqrt(scale)
        mismatch = np.max(np.abs(scale * shape - target))
        # Root finding loses accuracy when zeros crowd the unit circle (optimal
        # spectra touch zero): 1e-4 of the peak is far below what a realisation of
        # any practical length can resolve, while a wrong factor is off by O(1).
        if mismatch > 1e-4 * max(target.max(), 1e-300):
            raise SolverError(
                f"spectral factorisation of the MA spectrum failed (mismatch {mismatch:.3g}); "
                "the coefficients may not define a nonnegative spectrum",
                solver="spectral-factor",
                status="inaccurate",
            )
        return factor

    def realize(
        self,
        coefficients: Any,
        n_samples: int,
        rng: np.random.Generator | int | None = None,
        periodic: bool = False,
    ) -> np.ndarray:
        """r = L(q) w with w unit white noise (``periodic=False``), or one period of a
        random-phase multisine whose periodogram equals Φ_r exactly at the N DFT
        frequencies 2πk/N (``periodic=True``)."""
        if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer):
            raise InputTypeError(f"N must be a positive integer (n_samples), got {n_samples!r}")
        if n_samples < 1:
            raise InputError(f"N must be a positive integer (n_samples), got {n_samples!r}")
        generator = _generator(rng)
        if not periodic:
            factor = self.spectral_factor(coefficients)
            white = generator.standard_normal(n_samples + factor.size - 1)
            return lfilter(factor, [1.0], white)[factor.size - 1 :]
        omega = 2.0 * np.pi * np.arange(n_samples // 2 + 1) / n_samples
        density = np.clip(self.values(coefficients, omega), 0.0, None)
        phases = generator.uniform(0.0, 2.0 * np.pi, omega.size)
        phases[0] = 0.0
        if n_samples % 2 == 0:
            phases[-1] = 0.0
        spectrum = np.sqrt(n_samples * density) * np.exp(1j * phases)
        return np.fft.irfft(spectrum, n_samples)


class WhiteSpectrum(MASpectrum):
    """White noise, Φ_r(ω) = c_0: the one-coefficient MA spectrum."""

    def __init__(self, rtol: float = 1e-11) -> None:
        super().__init__(M=1, rtol=rtol)


@known_fields
@dataclass(frozen=True, eq=False)
class MultisineSpectrum(Spectrum):
    """Sum of sinusoids at given frequencies; the coefficients are their powers p_i.

    A line at ω_i ∈ (0, π) of power p_i contributes p_i Re X(ω_i) to
    (1/2π)∫ X Φ_r (the two Dirac masses at ±ω_i); at ω_i = 0 or π it is a single
    line (a constant or an alternating signal) contributing p_i X(ω_i).

    Parameters
    ----------
    frequencies : array_like
        Distinct ω_i in [0, π] (rad/sample).
    """

    frequencies: Any

    def __post_init__(self) -> None:
        omega = np.atleast_1d(as_float_array(self.frequencies, "frequencies", ndim=None))
        if omega.ndim != 1:
            raise DimensionError(f"frequencies must be 1-dimensional, got shape {omega.shape}")
        if omega.size == 0:
            raise InputError("frequencies must contain at least one frequency")
        if np.any(omega < 0) or np.any(omega > np.pi):
            raise InputError(f"frequencies must lie in [0, π], got {omega}")
        if np.unique(omega).size != omega.size:
            raise InputError("frequencies must be distinct")
        object.__setattr__(self, "frequencies", omega)

    def __eq__(self, other: object) -> bool:
        # The generated __eq__ would compare arrays elementwise and fail on truth value.
        return type(other) is type(self) and np.array_equal(self.frequencies, other.frequencies)

    def __hash__(self) -> int:
        return hash(tuple(self.frequencies))

    @property
    def n_coefficients(self) -> int:
        """Number of sinusoids."""
        return int(self.frequencies.size)

    def linear_map(self, integrand: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """p_i-coefficients Re X(ω_i) (point evaluations, exact)."""
        return np.asarray(integrand(self.frequencies)).real

    def positivity(self, coefficients: cp.Expression) -> list[cp.Constraint]:
        """p_i ≥ 0."""
        return [coefficients >= 0]

    def values(self, coefficients: Any, omega: Any = None) -> np.ndarray:
        """The line powers p_i (``omega`` is ignored: a line spectrum has no density)."""
        return self._check(coefficients)

    def amplitudes(self, coefficients: Any) -> np.ndarray:
        """Amplitudes A_i: √(2 p_i) in (0, π), √p_i at 0 and π."""
        powers = np.clip(self._check(coefficients), 0.0, None)
        edge = (self.frequencies == 0.0) | (self.frequencies == np.pi)
        return np.sqrt(np.where(edge, powers, 2.0 * powers))

    def realize(
        self,
        coefficients: Any,
        n_samples: int,
        rng: np.random.Generator | int | None = None,
        iterations: int = 300,
    ) -> np.ndarray:
        """Σ A_i cos(ω_i t + φ_i) with phases chosen for a low crest factor.

        :func:`casadi_oed.signals.multisine` with low-crest phases: Schroeder's
        phases (amplitude-weighted) improved by alternating clipping and
        least-squares re-projection onto the prescribed amplitudes (a Van der
        Ouderaa-type iteration); the powers of the lines are kept exactly.
        ``rng`` is unused (the signal is deterministic) and is
        accepted for a uniform interface.
        """
        return multisine(
            n_samples, self.frequencies, self.amplitudes(coefficients), iterations=iterations
        )


@known_fields
@dataclass(frozen=True)
class DesignedSpectrum:
    """A spectrum with its coefficients: Φ_r(ω) = Σ_m c_m b_m(ω), ready to use.

    What a :class:`~casadi_oed.Design` holds as ``design.spectrum``: call it on
    frequencies, ask its power, realise a signal with it.

    Parameters
    ----------
    parametrization : Spectrum
        The family (MA, white, multisine) the coefficients belong to.
    coefficients : array_like
        c, of length ``parametrization.n_coefficients``.
    """

    parametrization: Spectrum
    coefficients: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.parametrization, Spectrum):
            raise InputTypeError(
                f"parametrization must be a Spectrum, got {type(self.parametrization).__name__}"
            )
        object.__setattr__(self, "coefficients", self.parametrization._check(self.coefficients))

    def __call__(self, omega: Any = None) -> np.ndarray:
        """Φ_r(ω) (a density for MA spectra, the line powers for a multisine)."""
        return self.parametrization.values(self.coefficients, omega)

    @property
    def power(self) -> float:
        """(1/2π)∫ Φ_r dω, the power (variance) of r."""
        return self.parametrization.power(self.coefficients)

    def realize(
        self, n_samples: int, rng: np.random.Generator | int | None = None, **options: Any
    ) -> np.ndarray:
        """A signal r(t), t = 0..N−1, with this spectrum."""
        return self.parametrization.realize(self.coefficients, n_samples, rng, **options)


def check_spectrum(spectrum: Any) -> Spectrum:
    """Return ``spectrum`` if it is a :class:`Spectrum`, else raise naming what is allowed."""
    if not isinstance(spectrum, Spectrum):
        raise InputTypeError(
            "spectrum must be a casadi_oed Spectrum (MASpectrum(M), MultisineSpectrum(freqs), "
            f"WhiteSpectrum()), got {type(spectrum).__name__}"
        )
    return spectrum


def spectrum_to_dict(spectrum: Spectrum) -> dict[str, Any]:
    """JSON-ready description of a parametrisation, type and settings included."""
    if isinstance(spectrum, WhiteSpectrum):
        return {"type": "white", "rtol": spectrum.rtol}
    if isinstance(spectrum, MASpectrum):
        return {"type": "MA", "M": int(spectrum.M), "rtol": spectrum.rtol}
    if isinstance(spectrum, MultisineSpectrum):
        return {"type": "multisine", "frequencies": spectrum.frequencies.tolist()}
    raise InputTypeError(
        f"spectrum {type(spectrum).__name__} cannot be saved: only WhiteSpectrum, "
        "MASpectrum and MultisineSpectrum are described in files"
    )


def spectrum_from_dict(content: dict[str, Any]) -> Spectrum:
    """Inverse of :func:`spectrum_to_dict` (files without ``rtol`` get the default)."""
    if not isinstance(content, dict) or "type" not in content:
        raise InputError(f"spectrum must be described by a dict with a 'type', got {content!r}")
    kind = content["type"]
    if kind == "white":
        return WhiteSpectrum(rtol=content.get("rtol", 1e-11))
    if kind == "MA":
        return MASpectrum(content["M"], rtol=content.get("rtol", 1e-11))
    if kind == "multisine":
        return MultisineSpectrum(content["frequencies"])
    raise InputError(f"spectrum type must be 'white', 'MA' or 'multisine', got {kind!r}")
