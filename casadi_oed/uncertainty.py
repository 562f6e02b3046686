"""Uncertainty ellipsoid U (6.8), region D (6.9) and its frequency-domain picture.

U = {θ : (θ − θ̂)ᵀ P_θ⁻¹ (θ − θ̂) ≤ χ}, with χ = χ²_α(k) the α-quantile of a
chi-square with k degrees of freedom, contains θ0 with probability α
(asymptotically). D = {G(z, θ) : θ ∈ U}. At each ω the first-order image of U
in the Nyquist plane is the ellipse G(θ̂) + [Re Λ_G; Im Λ_G] δ,
δᵀ P⁻¹ δ ≤ χ, i.e. {x : (x − G(θ̂))ᵀ M⁻¹ (x − G(θ̂)) ≤ 1} with
M = χ · T P_θ Tᵀ, T = [Re Λ_Gᵀ; Im Λ_Gᵀ] (2 × k).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.polynomial import polynomial as npoly
from scipy.stats import chi2 as chi2_distribution

from .checks import (
    as_count,
    as_float_array,
    as_number,
    inverse_of_positive_definite,
    known_fields,
)
from .errors import DimensionError, InputError, InputTypeError
from .files import file_fields, read_json, required, save_json
from .polynomials import tf_to_polynomials
from .structures import PolynomialStructure

__all__ = [
    "Ellipsoid",
    "FrequencyEllipses",
    "FrequencyEnvelope",
    "UncertaintyRegion",
    "Whitening",
    "chi2_quantile",
    "information_margin",
    "inverse_square_root",
]


def chi2_quantile(alpha: float, dof: int) -> float:
    """χ²_α(dof): the value with Pr(χ²(dof) < value) = alpha."""
    alpha = as_number(alpha, "alpha", lower=0.0, upper=1.0, lower_open=True, upper_open=True)
    return float(chi2_distribution.ppf(alpha, as_count(dof, "dof", 1)))


def inverse_square_root(matrix: np.ndarray, regularisation: float = 1e-6) -> np.ndarray:
    """T = (R + ε λ_max(R) I)^{-1/2} (symmetric), so that T R Tᵀ ≈ I on range(R).

    The whitening of a required information R (which may be singular): the
    information constraints P⁻¹ ⪰ R of (7.7) are imposed and reported as
    λ_min(T (P⁻¹ − R) Tᵀ) ≥ 0, a number of order one whatever the scale of R.
    """
    values, vectors = np.linalg.eigh(matrix)
    floor = regularisation * max(float(values.max()), 1e-300)
    return (vectors / np.sqrt(np.maximum(values, 0.0) + floor)) @ vectors.T


def information_margin(information: Any, requirement: Any) -> np.ndarray | float:
    """λ_min(T (P⁻¹ − R) Tᵀ), T = R^{-1/2} (:func:`inverse_square_root`): ≥ 0 when P⁻¹ ⪰ R.

    The information constraint of (7.7) as one number of order one: −0.1
    means 10 % of the required information is missing in the weakest whitened
    direction. ``information`` may be a stack (…, k, k) (one margin each).
    """
    required = as_float_array(requirement, "requirement", ndim=2)
    information = np.asarray(information, dtype=float)  # a log's stack may hold NaN rows
    if required.shape[0] != required.shape[1] or information.shape[-2:] != required.shape:
        raise DimensionError(
            f"requirement must be square and match information's last two axes, got shapes "
            f"{required.shape} and {information.shape}"
        )
    transform = inverse_square_root(required)
    scaled = transform @ (information - required) @ transform.T
    margins = np.linalg.eigvalsh(0.5 * (scaled + np.swapaxes(scaled, -1, -2)))[..., 0]
    return float(margins) if np.ndim(margins) == 0 else margins


@dataclass(frozen=True)
class Whitening:
    """θ = center + L x with L Lᵀ = χ P_θ: the ellipsoid U becomes the unit ball ‖x‖ ≤ 1.

    The worst-case, stability and Taylor computations all work in these
    coordinates (:meth:`Ellipsoid.whitening`), where the S-lemma problems are
    well scaled however lightly damped the plant is (docs/conventions.rst, "Numerics").
    """

    center: np.ndarray
    factor: np.ndarray

    @property
    def transform(self) -> np.ndarray:
        """T with θ̃ = T x̃, θ̃ = [θ; 1], x̃ = [x; 1]."""
        k = self.center.size
        out = np.zeros((k + 1, k + 1))
        out[:k, :k], out[:k, k], out[k, k] = self.factor, self.center, 1.0
        return out

    def theta(self, x: np.ndarray) -> np.ndarray:
        """θ of the whitened coordinates ``x`` (shape (k,) or (p, k))."""
        return self.center + x @ self.factor.T

    def coordinates(self, theta: np.ndarray) -> np.ndarray:
        """The whitened coordinates x of ``theta`` (shape (p, k)): the inverse of :meth:`theta`."""
        return np.linalg.solve(self.factor, (theta - self.center).T).T


@known_fields
@dataclass(frozen=True)
class Ellipsoid:
    """U = {θ : (θ − center)ᵀ information (θ − center) ≤ chi2} (6.8).

    Parameters
    ----------
    center : array_like, shape (k,)
        θ̂_N.
    information : array_like, shape (k, k)
        P_θ⁻¹ (symmetric positive definite).
    chi2 : float
        χ_α, the squared radius.
    alpha : float or None
        The probability level χ was taken from, for the record.
    """

    center: np.ndarray
    information: np.ndarray
    chi2: float
    alpha: float | None = None

    def __post_init__(self) -> None:
        center = as_float_array(self.center, "center")
        information = as_float_array(self.information, "information", ndim=2)
        if information.shape != (center.size, center.size):
            raise DimensionError(
                f"information must be {center.size}x{center.size} to match center, "
                f"got {information.shape}"
            )
        information = 0.5 * (information + information.T)
        if np.linalg.eigvalsh(information).min() <= 0:
            raise InputError(
                f"information must be positive definite, got smallest eigenvalue "
                f"{np.linalg.eigvalsh(information).min():.3g}"
            )
        chi2 = as_number(self.chi2, "chi2", lower=0.0, lower_open=True)
        if self.alpha is not None:
            alpha = as_number(
                self.alpha, "alpha", lower=0.0, upper=1.0, lower_open=True, upper_open=True
            )
            object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "information", information)
        object.__setattr__(self, "chi2", chi2)

    @classmethod
    def from_covariance(cls, center: Any, covariance: Any, alpha: float = 0.95) -> Ellipsoid:
        """Ellipsoid at probability ``alpha`` around ``center`` with covariance P_θ."""
        center = as_float_array(center, "center")
        covariance = as_float_array(covariance, "covariance", ndim=2)
        if covariance.shape != (center.size, center.size):
            raise DimensionError(
                f"covariance must be {center.size}x{center.size} to match center, "
                f"got {covariance.shape}"
            )
        information = inverse_of_positive_definite(covariance, "covariance")
        return cls(center, information, chi2_quantile(alpha, center.size), alpha)

    @classmethod
    def from_estimate(cls, estimate: Any, alpha: float = 0.95) -> Ellipsoid:
        """U of an :class:`~casadi_oed.identification.Estimate` (6.8)."""
        k = estimate.theta.size
        return cls(estimate.theta, estimate.information, chi2_quantile(alpha, k), alpha)

    def whitening(self) -> Whitening:
        """θ = center + L x with L Lᵀ = χ P_θ, mapping U onto the unit ball."""
        values, vectors = np.linalg.eigh(self.information)
        return Whitening(self.center, vectors * np.sqrt(self.chi2 / values))

    @property
    def dimension(self) -> int:
        """k, the number of parameters."""
        return int(self.center.size)

    @property
    def covariance(self) -> np.ndarray:
        """P_θ = information⁻¹."""
        return np.linalg.inv(self.information)

    def distance(self, theta: Any) -> np.ndarray:
        """(θ − center)ᵀ information (θ − center) / chi2 for one or many θ (rows)."""
        theta = as_float_array(np.atleast_2d(theta), "theta", ndim=2)
        if theta.shape[1] != self.dimension:
            raise DimensionError(f"theta must have {self.dimension} columns, got {theta.shape[1]}")
        offset = theta - self.center
        return np.einsum("ij,jk,ik->i", offset, self.information, offset) / self.chi2

    def contains(self, theta: Any) -> np.ndarray | bool:
        """Membership θ ∈ U (boundary included); vectorised over rows."""
        inside = self.distance(theta) <= 1.0
        return bool(inside[0]) if np.ndim(theta) == 1 else inside

    def _factor(self) -> np.ndarray:
        """L with L Lᵀ = chi2 · P_θ, so that U = center + L · (unit ball)."""
        values, vectors = np.linalg.eigh(self.information)
        return vectors / np.sqrt(values / self.chi2)

    def sample(
        self, n: int, rng: np.random.Generator | int | None = None, surface: bool = False
    ) -> np.ndarray:
        """``n`` points uniformly distributed in U (or on its boundary), shape (n, k)."""
        n = as_count(n, "n", 1)
        generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        directions = generator.standard_normal((n, self.dimension))
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        if not surface:
            directions *= generator.random((n, 1)) ** (1.0 / self.dimension)
        return self.center + directions @ self._factor().T

    def scaled(self, factor: float) -> Ellipsoid:
        """The same ellipsoid with its radius multiplied by ``factor`` (χ → factor² χ)."""
        factor = as_number(factor, "factor", lower=0.0, lower_open=True)
        return Ellipsoid(self.center, self.information, self.chi2 * factor**2, None)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (lossless)."""
        return {
            "kind": "casadi_oed.Ellipsoid",
            "version": 1,
            "center": self.center.tolist(),
            "information": self.information.tolist(),
            "chi2": self.chi2,
            "alpha": self.alpha,
        }

    @classmethod
    def from_dict(cls, content: dict[str, Any], source: Any = "content") -> Ellipsoid:
        """Inverse of :meth:`to_dict`; ``source`` names the origin in error messages."""
        kind = "casadi_oed.Ellipsoid"
        if not isinstance(content, dict) or content.get("kind") != kind:
            raise InputError(f"{source} should describe a {kind}, got {type(content).__name__}")
        with file_fields(source, kind):
            return cls(
                np.asarray(required(content, "center", source, kind), dtype=float),
                np.asarray(required(content, "information", source, kind), dtype=float),
                required(content, "chi2", source, kind),
                content.get("alpha"),
            )

    def save(self, path: str | Path) -> Path:
        """Write to JSON, replacing an existing file atomically."""
        return save_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> Ellipsoid:
        """Read a file written by :meth:`save` (files without a version are version 1)."""
        content = read_json(path, "casadi_oed.Ellipsoid", versions=(None, 1))
        return cls.from_dict(content, f"path {str(path)!r}")


@dataclass(frozen=True)
class FrequencyEllipses:
    """First-order images of U in the Nyquist plane, one ellipse per frequency.

    Attributes
    ----------
    omega : numpy.ndarray, shape (n,)
    center : numpy.ndarray, complex, shape (n,)
        G(e^{jω}, θ̂).
    shape : numpy.ndarray, shape (n, 2, 2)
        M(ω) with the ellipse {x : (x − center)ᵀ M⁻¹ (x − center) ≤ 1} in
        (Re, Im) coordinates.
    """

    omega: np.ndarray
    center: np.ndarray
    shape: np.ndarray

    def boundary(self, n_points: int = 100) -> np.ndarray:
        """Boundary points, complex array of shape (n_omega, n_points)."""
        angle = np.linspace(0.0, 2.0 * np.pi, n_points)
        circle = np.stack([np.cos(angle), np.sin(angle)])
        values, vectors = np.linalg.eigh(self.shape)
        factor = vectors * np.sqrt(np.clip(values, 0.0, None))[:, None, :]
        points = factor @ circle
        return self.center[:, None] + points[:, 0, :] + 1j * points[:, 1, :]

    def magnitude_bounds(self, n_points: int = 720) -> tuple[np.ndarray, np.ndarray]:
        """Smallest and largest |G| over each ellipse (for a Bode band)."""
        modulus = np.abs(self.boundary(n_points))
        upper = modulus.max(axis=1)
        lower = modulus.min(axis=1)
        origin_inside = self.contains_point(np.zeros_like(self.center))
        return np.where(origin_inside, 0.0, lower), upper

    def contains_point(self, point: Any) -> np.ndarray:
        """Whether ``point`` (complex, one per frequency) lies in each ellipse."""
        offset = np.asarray(point, dtype=complex) - self.center
        vector = np.stack([offset.real, offset.imag], axis=-1)[..., None]
        solved = np.linalg.solve(self.shape, vector)
        return (vector[..., 0] * solved[..., 0]).sum(axis=-1) <= 1.0


@known_fields
@dataclass(frozen=True)
class UncertaintyRegion:
    """D = {G(z, θ) : θ ∈ U} (6.9) for a model structure.

    Parameters
    ----------
    ellipsoid : Ellipsoid
    structure : PolynomialStructure
    """

    ellipsoid: Ellipsoid
    structure: PolynomialStructure

    def __post_init__(self) -> None:
        if not isinstance(self.ellipsoid, Ellipsoid):
            raise InputTypeError(
                f"ellipsoid must be an Ellipsoid, got {type(self.ellipsoid).__name__}"
            )
        if not isinstance(self.structure, PolynomialStructure):
            raise InputTypeError(
                f"structure must be a PolynomialStructure, got {type(self.structure).__name__}"
            )
        if self.ellipsoid.dimension != self.structure.n_params:
            raise DimensionError(
                f"ellipsoid has dimension {self.ellipsoid.dimension} but {self.structure!r} "
                f"has {self.structure.n_params} parameters "
                f"({', '.join(self.structure.parameter_names)})"
            )

    def contains(self, plant: Any, noise: Any = None) -> bool:
        """Whether a transfer function (and noise model) belongs to D.

        ``plant`` may be a θ vector or a ``control.TransferFunction``/(num, den)
        of the structure's orders.
        """
        if isinstance(plant, np.ndarray | list) and np.ndim(plant) == 1:
            theta = self.structure.check_theta(plant)
        else:
            tf_to_polynomials(plant, "plant")
            theta = self.structure.theta_from_transfer_functions(plant, noise)
        return bool(self.ellipsoid.contains(theta))

    def sample(
        self, n: int, rng: np.random.Generator | int | None = None, surface: bool = False
    ) -> np.ndarray:
        """θ samples of U, shape (n, k) (transfer functions via the structure)."""
        return self.ellipsoid.sample(n, rng, surface)

    def sample_frequency_responses(
        self, omega: Any, n: int, rng: np.random.Generator | int | None = None
    ) -> np.ndarray:
        """G(e^{jω}, θ) for ``n`` θ sampled in U, complex array (n, len(omega))."""
        thetas = self.sample(n, rng)
        return np.array([self.structure.freqresp(theta, omega)[0] for theta in thetas])

    def frequency_ellipses(self, omega: Any) -> FrequencyEllipses:
        """Per-frequency ellipses in the Nyquist plane (first order in θ)."""
        omega = as_float_array(np.atleast_1d(omega), "omega")
        center, _ = self.structure.freqresp(self.ellipsoid.center, omega)
        gradient, _ = self.structure.gradients(self.ellipsoid.center, omega)
        mapping = np.stack([gradient.real, gradient.imag], axis=1)  # (n, 2, k)
        covariance = self.ellipsoid.covariance * self.ellipsoid.chi2
        shape = mapping @ covariance @ mapping.transpose(0, 2, 1)
        return FrequencyEllipses(omega, center, 0.5 * (shape + shape.transpose(0, 2, 1)))

    def frequency_envelope(
        self, omega: Any, n_samples: int = 1000, rng: np.random.Generator | int | None = 0
    ) -> FrequencyEnvelope:
        """Range of |G(e^{jω}, θ)| and of its phase over θ ∈ U, per frequency.

        Evaluated exactly (no linearisation) at ``n_samples`` points uniform on
        the boundary of U, plus, at each ω, the two boundary points along the
        first-order gradient of |G| and the two along that of arg G (where the
        linearised extremes lie). The envelope is an inner approximation of the
        exact range that tightens with ``n_samples``; unlike the first-order
        ellipses it has no notch where the ellipse is large.
        """
        omega = as_float_array(np.atleast_1d(omega), "omega")
        if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 1:
            raise InputError(f"n_samples must be a positive integer, got {n_samples!r}")
        center, _ = self.structure.freqresp(self.ellipsoid.center, omega)
        gradient, _ = self.structure.gradients(self.ellipsoid.center, omega)
        factor = self.ellipsoid.whitening().factor  # θ = center + L x, ‖x‖ ≤ 1
        responses = [_plant_responses(self.structure, self.sample(n_samples, rng, True), omega)]
        safe = np.where(np.abs(center) > 0, center, 1.0)
        for direction in (
            np.real(np.conj(safe)[:, None] * gradient) / np.abs(safe)[:, None],  # ∇|G|
            np.imag(np.conj(safe)[:, None] * gradient) / np.abs(safe)[:, None] ** 2,  # ∇ arg G
        ):
            white = direction @ factor  # gradient in x
            norm = np.linalg.norm(white, axis=1, keepdims=True)
            unit = np.where(norm > 0, white / np.where(norm > 0, norm, 1.0), 0.0)
            for sign in (1.0, -1.0):
                thetas = self.ellipsoid.center + sign * unit @ factor.T  # one θ per ω
                responses.append(_plant_responses_diagonal(self.structure, thetas, omega))
        values = np.vstack([center[None, :], *responses])
        magnitude = np.abs(values)
        # Phases relative to the nominal, wrapped to (−π, π], so the band follows G(θ̂).
        nominal_phase = np.unwrap(np.angle(center))
        relative = np.angle(values * np.conj(center)[None, :])
        return FrequencyEnvelope(
            omega,
            center,
            magnitude.min(axis=0),
            magnitude.max(axis=0),
            nominal_phase + relative.min(axis=0),
            nominal_phase + relative.max(axis=0),
        )


@dataclass(frozen=True)
class FrequencyEnvelope:
    """Per-frequency range of the plants of D (:meth:`UncertaintyRegion.frequency_envelope`).

    Attributes
    ----------
    omega : numpy.ndarray
        Frequencies, rad/sample.
    nominal : numpy.ndarray, complex
        G(e^{jω}, θ̂) at the centre of U.
    magnitude_low, magnitude_high : numpy.ndarray
        min and max of |G| over the evaluated θ.
    phase_low, phase_high : numpy.ndarray
        min and max of the phase (rad), continuous along ω with the nominal's.
    """

    omega: np.ndarray
    nominal: np.ndarray
    magnitude_low: np.ndarray
    magnitude_high: np.ndarray
    phase_low: np.ndarray
    phase_high: np.ndarray


def _plant_responses(structure: PolynomialStructure, thetas: np.ndarray, omega: np.ndarray):
    """G(e^{jω}, θ) for each θ (rows) at every ω: shape (len(thetas), len(omega))."""
    z = np.exp(-1j * omega)
    out = np.empty((thetas.shape[0], omega.size), dtype=complex)
    for row, theta in enumerate(thetas):
        p = structure.polynomials(theta)
        denominator = np.convolve(p["a"], p["f"])
        out[row] = npoly.polyval(z, p["b"]) / npoly.polyval(z, denominator)
    return out


def _plant_responses_diagonal(
    structure: PolynomialStructure, thetas: np.ndarray, omega: np.ndarray
) -> np.ndarray:
    """G(e^{jω_i}, θ_i): one θ per frequency."""
    z = np.exp(-1j * omega)
    out = np.empty(omega.size, dtype=complex)
    for i, theta in enumerate(thetas):
        p = structure.polynomials(theta)
        out[i] = npoly.polyval(z[i], p["b"]) / npoly.polyval(z[i], np.convolve(p["a"], p["f"]))
    return out
