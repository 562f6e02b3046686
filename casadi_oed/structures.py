"""SISO polynomial model structures of prediction-error identification.

The general structure (Bombois (2013) §6.1, Ljung's family) is

    A(z) y(t) = B(z)/F(z) u(t) + C(z)/D(z) e(t),
    G(z, θ) = B / (A F),     H(z, θ) = C / (A D),

with all polynomials in z⁻¹, ascending (``[1, a1, a2]`` is 1 + a1 z⁻¹ + a2 z⁻²);
A, C, D, F are monic and B = z^{-nk} (b1 + b2 z⁻¹ + ...). θ stacks the free
coefficients polynomial by polynomial in the order a, b, c, d, f (as MATLAB's
``idpoly``): ARX [a; b], ARMAX [a; b; c], OE [b; f], BJ [b; c; d; f], FIR [b].

Frequencies ω are in rad/sample. The frequency responses and their exact
gradients Λ_G = ∂G/∂θ, Λ_H = ∂H/∂θ come from one symbolic CasADi expression per
structure, differentiated by automatic differentiation and evaluated on all
frequencies at once. The prediction error ε(t, θ) = H⁻¹(y − G u) and
ψ(t, θ) = −∂ε/∂θ on long records use ``scipy.signal.lfilter`` (compiled, no
Python loop over samples) with zero initial conditions; ψ is the exact
derivative of that ε.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import casadi as ca
import control
import numpy as np
from scipy.signal import lfilter

from .checks import as_float_array
from .errors import DimensionError, InputError, InputTypeError
from .models import ParametricModel, register_model_kind
from .polynomials import (
    max_root_modulus,
    tf_to_polynomials,
    to_transfer_function,
    trim_polynomial,
)

__all__ = [
    "ARMAX",
    "ARX",
    "BJ",
    "FIR",
    "OE",
    "PolynomialStructure",
    "structure_from_dict",
]

_POLYNOMIALS = ("a", "b", "c", "d", "f")


def _poly_on_circle(coefficients: list[Any], omega: ca.SX) -> tuple[Any, Any]:
    """Real and imaginary part of Σ p_k e^{-jkω} as CasADi expressions."""
    real = sum(
        coefficient * ca.cos(power * omega) for power, coefficient in enumerate(coefficients)
    )
    imag = -sum(
        coefficient * ca.sin(power * omega) for power, coefficient in enumerate(coefficients)
    )
    return real, imag


def _complex_product(x: tuple[Any, Any], y: tuple[Any, Any]) -> tuple[Any, Any]:
    return x[0] * y[0] - x[1] * y[1], x[0] * y[1] + x[1] * y[0]


def _complex_ratio(x: tuple[Any, Any], y: tuple[Any, Any]) -> tuple[Any, Any]:
    norm = y[0] ** 2 + y[1] ** 2
    return (x[0] * y[0] + x[1] * y[1]) / norm, (x[1] * y[0] - x[0] * y[1]) / norm


class PolynomialStructure(ParametricModel):
    """A SISO model structure A y = B/F u + C/D e (Bombois (2013) §6.1).

    Use the named structures :class:`ARX`, :class:`ARMAX`, :class:`OE`,
    :class:`BJ` and :class:`FIR`; this class holds what they share.

    Parameters
    ----------
    na, nb, nc, nd, nf : int
        Numbers of free coefficients of A, B, C, D and F (``nb >= 1``).
    nk : int
        Input delay in samples (``nk >= 0``; ``nk = 0`` means a direct feedthrough).
    """

    name = "polynomial"

    def __init__(
        self, *, na: int = 0, nb: int = 1, nc: int = 0, nd: int = 0, nf: int = 0, nk: int = 1
    ) -> None:
        orders = {"na": na, "nb": nb, "nc": nc, "nd": nd, "nf": nf, "nk": nk}
        for key, value in orders.items():
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise InputTypeError(f"{key} must be an integer, got {value!r}")
            if value < 0:
                raise InputError(f"{key} must be >= 0, got {value}")
        if nb < 1:
            raise InputError(f"nb must be >= 1 (the model needs an input path), got {nb}")
        self.na, self.nb, self.nc, self.nd, self.nf, self.nk = (int(v) for v in orders.values())

    # -- bookkeeping --------------------------------------------------------------
    @property
    def orders(self) -> dict[str, int]:
        """The orders as a dict ``{"na": ..., "nb": ..., ..., "nk": ...}``."""
        return {
            "na": self.na,
            "nb": self.nb,
            "nc": self.nc,
            "nd": self.nd,
            "nf": self.nf,
            "nk": self.nk,
        }

    @property
    def n_params(self) -> int:
        """Number k of free parameters."""
        return self.na + self.nb + self.nc + self.nd + self.nf

    @property
    def parameter_names(self) -> list[str]:
        """Names of the parameters in θ order, e.g. ``["a1", "a2", "b1", "b2"]``."""
        names = []
        for letter in _POLYNOMIALS:
            names += [f"{letter}{i + 1}" for i in range(getattr(self, f"n{letter}"))]
        return names

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v}" for k, v in self._constructor_args().items())
        return f"{type(self).__name__}({fields})"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.orders == self.orders  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, tuple(self.orders.values())))

    def _constructor_args(self) -> dict[str, int]:
        return self.orders

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description; :func:`structure_from_dict` inverts it."""
        return {"structure": type(self).__name__, **self._constructor_args()}

    def check_theta(self, theta: Any, name: str = "theta") -> np.ndarray:
        """Return θ as a float vector of length ``n_params`` or raise."""
        theta = as_float_array(theta, name)
        if theta.size != self.n_params:
            raise DimensionError(
                f"{name} must have {self.n_params} entries for {self!r} "
                f"({', '.join(self.parameter_names)}), got {theta.size}"
            )
        return theta

    def polynomials(self, theta: Any) -> dict[str, np.ndarray]:
        """Split θ into the full polynomials a, b, c, d, f (b includes the nk leading zeros)."""
        return self._split(self.check_theta(theta))

    def _split(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`polynomials` of an already checked float vector θ."""
        out: dict[str, np.ndarray] = {}
        start = 0
        for letter in _POLYNOMIALS:
            count = getattr(self, f"n{letter}")
            part = theta[start : start + count]
            start += count
            if letter == "b":
                out[letter] = np.concatenate([np.zeros(self.nk), part])
            else:
                out[letter] = np.concatenate([[1.0], part])
        return out

    def theta_from_polynomials(self, **polynomials: Any) -> np.ndarray:
        """Inverse of :meth:`polynomials`; missing monic polynomials default to 1."""
        unknown = set(polynomials) - set(_POLYNOMIALS)
        if unknown:
            raise InputError(f"unknown polynomial(s) {sorted(unknown)}; allowed: a, b, c, d, f")
        parts = []
        for letter in _POLYNOMIALS:
            count = getattr(self, f"n{letter}")
            default = np.zeros(self.nk + count) if letter == "b" else np.array([1.0])
            poly = as_float_array(polynomials.get(letter, default), letter)
            if letter == "b":
                if np.any(poly[: self.nk] != 0.0):
                    raise InputError(f"b must start with nk={self.nk} zeros, got {poly}")
                free = poly[self.nk :]
            else:
                if poly.size == 0 or poly[0] != 1.0:
                    raise InputError(f"{letter} must be monic (start with 1), got {poly}")
                free = poly[1:]
            if free.size > count and np.any(free[count:] != 0.0):
                raise DimensionError(
                    f"{letter} has {free.size} free coefficients, {self!r} allows {count}"
                )
            parts.append(np.pad(free[:count], (0, max(0, count - free.size))))
        return np.concatenate(parts)

    # -- symbolic frequency response ---------------------------------------------
    @cached_property
    def _frequency_function(self) -> ca.Function:
        """CasADi Function (θ, ω) ↦ (Re G, Im G, Re H, Im H, and their θ-gradients)."""
        theta = ca.SX.sym("theta", self.n_params)
        omega = ca.SX.sym("omega")
        polys: dict[str, list[Any]] = {}
        start = 0
        for letter in _POLYNOMIALS:
            count = getattr(self, f"n{letter}")
            free = [theta[start + i] for i in range(count)]
            start += count
            polys[letter] = [0] * self.nk + free if letter == "b" else [1, *free]
        a, b, c, d, f = (_poly_on_circle(polys[x], omega) for x in _POLYNOMIALS)
        g = _complex_ratio(b, _complex_product(a, f))
        h = _complex_ratio(c, _complex_product(a, d))
        outputs = [g[0], g[1], h[0], h[1]]
        gradients = [ca.jacobian(v, theta).T for v in outputs]
        return ca.Function(
            f"{self.name}_frequency_response",
            [theta, omega],
            outputs + gradients,
            ["theta", "omega"],
            ["g_re", "g_im", "h_re", "h_im", "dg_re", "dg_im", "dh_re", "dh_im"],
        )

    def _evaluate(self, theta: Any, omega: Any) -> list[np.ndarray]:
        theta = self.check_theta(theta)
        omega = as_float_array(np.atleast_1d(omega), "omega")
        # Calling a CasADi Function with a 1 x n row evaluates it at every column.
        values = self._frequency_function(theta, omega.reshape(1, -1))
        return [np.asarray(v) for v in values]

    def freqresp(self, theta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """Frequency responses G(e^{jω}, θ) and H(e^{jω}, θ).

        Parameters
        ----------
        theta : array_like, shape (k,)
            Parameter vector in the order a, b, c, d, f.
        omega : array_like, shape (n,)
            Frequencies in rad/sample.

        Returns
        -------
        G, H : numpy.ndarray, complex, shape (n,)
        """
        v = self._evaluate(theta, omega)
        return (v[0] + 1j * v[1]).ravel(), (v[2] + 1j * v[3]).ravel()

    def gradients(self, theta: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """Exact gradients Λ_G = ∂G/∂θ and Λ_H = ∂H/∂θ by automatic differentiation.

        Returns
        -------
        dG, dH : numpy.ndarray, complex, shape (n, k)
        """
        v = self._evaluate(theta, omega)
        return (v[4] + 1j * v[5]).T, (v[6] + 1j * v[7]).T

    def plant_fraction(self, omega: Any) -> tuple[np.ndarray, np.ndarray]:
        """G as a linear-fractional map of θ: G(e^{jω}, θ) = (Z_N θ) / (1 + Z_D θ).

        Every structure here has G = B/(A F) with B linear and (for ARX/ARMAX: A,
        for OE/BJ: F) the denominator affine in θ. This is what makes the
        worst-case analysis of Bombois (2013) §6.3 exact (the S-lemma on a ratio of
        quadratic forms).

        Returns
        -------
        numerator_rows, denominator_rows : numpy.ndarray, complex, shape (n, k)
        """
        if self.na and self.nf:
            raise InputError(f"{self!r}: G = B/(AF) is not linear-fractional when na and nf > 0")
        omega = as_float_array(np.atleast_1d(omega), "omega")
        k = self.n_params
        numerator = np.zeros((omega.size, k), dtype=complex)
        denominator = np.zeros((omega.size, k), dtype=complex)
        offsets = self._offsets()
        for i in range(self.nb):
            numerator[:, offsets["b"] + i] = np.exp(-1j * (self.nk + i) * omega)
        letter = "a" if self.na else "f"
        for i in range(getattr(self, f"n{letter}")):
            denominator[:, offsets[letter] + i] = np.exp(-1j * (i + 1) * omega)
        return numerator, denominator

    def _offsets(self) -> dict[str, int]:
        offsets, start = {}, 0
        for letter in _POLYNOMIALS:
            offsets[letter] = start
            start += getattr(self, f"n{letter}")
        return offsets

    # -- time domain ---------------------------------------------------------------
    def predictor_is_stable(self, theta: Any, margin: float = 0.0) -> bool:
        """True when the one-step predictor filters 1/C and 1/F are stable."""
        return predictor_radius(self._split(self.check_theta(theta))) < 1.0 - margin

    def prediction_error(self, theta: Any, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """ε(t, θ) = H(θ)⁻¹ (y − G(θ) u) = (D/C)(A y − (B/F) u), zero initial conditions."""
        return self.prediction_error_and_gradient(theta, u, y, gradient=False)[0]

    def prediction_error_and_gradient(
        self, theta: Any, u: np.ndarray, y: np.ndarray, gradient: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """ε(t, θ) and ψ(t, θ) = −∂ε/∂θ (shape (N, k)) on a whole record.

        The columns of ψ are filtered, shifted copies of y, u, B/F u, ε and
        A y − B/F u, e.g. ψ_{b_i} = D/(C F) u(t − nk − i + 1) and
        ψ_{c_i} = (1/C) ε(t − i); shifting commutes with the filters because all
        of them start at rest.
        """
        polys = self._split(self.check_theta(theta))
        u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
        eps, psi = filter_errors(self, polys, u, y, gradient)
        # ψ is computed as the k x N array of its columns (what the Gauss–Newton search
        # uses); callers get the (N, k) array in row-major order.
        return eps, None if psi is None else np.ascontiguousarray(psi.T)

    # -- interchange -------------------------------------------------------------
    def transfer_functions(
        self, theta: Any, sampling_time: float | None = None
    ) -> tuple[control.TransferFunction, ...]:
        """G(z, θ) and H(z, θ) as ``control.TransferFunction``.

        ``dt = sampling_time`` when given (s), ``dt=True`` (unspecified) otherwise.
        """
        p = self.polynomials(theta)
        dt = True if sampling_time is None else float(sampling_time)
        return (
            to_transfer_function(p["b"], np.convolve(p["a"], p["f"]), dt),
            to_transfer_function(p["c"], np.convolve(p["a"], p["d"]), dt),
        )

    def theta_from_transfer_functions(self, plant: Any, noise: Any = None) -> np.ndarray:
        """θ such that G(θ) = plant and H(θ) = noise (exact when the orders fit).

        Parameters
        ----------
        plant, noise : control.TransferFunction or (num, den) in z⁻¹
            ``noise`` may be omitted for structures without a noise model (OE, FIR)
            and for ARX (H = 1/A follows from G).
        """
        g_num, g_den = tf_to_polynomials(plant, "plant")
        h_num, h_den = (
            tf_to_polynomials(noise, "noise") if noise is not None else (np.ones(1), None)
        )
        g_num, g_den = trim_polynomial(g_num), trim_polynomial(g_den)
        if self.na and not self.nf:
            a, b = g_den, g_num
            if h_den is not None:
                a_noise = trim_polynomial(h_den)
                if a_noise.size != a.size or not np.allclose(a_noise, a, atol=1e-10):
                    # H = C/(A D): the extra denominator factor is D.
                    d, rem = _deconvolve(a_noise, a)
                    if self.nd == 0 or rem > 1e-8:
                        raise InputError(f"noise denominator does not contain A for {self!r}")
                    return self.theta_from_polynomials(a=a, b=b, c=trim_polynomial(h_num), d=d)
            return self.theta_from_polynomials(a=a, b=b, c=trim_polynomial(h_num))
        theta = {"b": g_num, "f": g_den}
        if h_den is not None:
            theta.update(c=trim_polynomial(h_num), d=trim_polynomial(h_den))
        return self.theta_from_polynomials(**theta)


def _deconvolve(numerator: np.ndarray, divisor: np.ndarray) -> tuple[np.ndarray, float]:
    quotient, remainder = np.polydiv(numerator[::-1], divisor[::-1])
    return quotient[::-1], float(np.max(np.abs(remainder))) if remainder.size else 0.0


class ARX(PolynomialStructure):
    """ARX: A y = B u + e, θ = [a; b]. G = B/A, H = 1/A."""

    name = "arx"

    def __init__(self, na: int, nb: int, nk: int = 1) -> None:
        super().__init__(na=na, nb=nb, nk=nk)

    def _constructor_args(self) -> dict[str, int]:
        return {"na": self.na, "nb": self.nb, "nk": self.nk}


class ARMAX(PolynomialStructure):
    """ARMAX: A y = B u + C e, θ = [a; b; c]. G = B/A, H = C/A."""

    name = "armax"

    def __init__(self, na: int, nb: int, nc: int, nk: int = 1) -> None:
        super().__init__(na=na, nb=nb, nc=nc, nk=nk)

    def _constructor_args(self) -> dict[str, int]:
        return {"na": self.na, "nb": self.nb, "nc": self.nc, "nk": self.nk}


class OE(PolynomialStructure):
    """Output error: y = B/F u + e, θ = [b; f]. G = B/F, H = 1."""

    name = "oe"

    def __init__(self, nb: int, nf: int, nk: int = 1) -> None:
        super().__init__(nb=nb, nf=nf, nk=nk)

    def _constructor_args(self) -> dict[str, int]:
        return {"nb": self.nb, "nf": self.nf, "nk": self.nk}


class BJ(PolynomialStructure):
    """Box–Jenkins: y = B/F u + C/D e, θ = [b; c; d; f]. G = B/F, H = C/D."""

    name = "bj"

    def __init__(self, nb: int, nc: int, nd: int, nf: int, nk: int = 1) -> None:
        super().__init__(nb=nb, nc=nc, nd=nd, nf=nf, nk=nk)

    def _constructor_args(self) -> dict[str, int]:
        return {"nb": self.nb, "nc": self.nc, "nd": self.nd, "nf": self.nf, "nk": self.nk}


class FIR(PolynomialStructure):
    """Finite impulse response: y = B u + e, θ = [b]. G = B, H = 1."""

    name = "fir"

    def __init__(self, nb: int, nk: int = 1) -> None:
        super().__init__(nb=nb, nk=nk)

    def _constructor_args(self) -> dict[str, int]:
        return {"nb": self.nb, "nk": self.nk}


_STRUCTURES = {cls.__name__: cls for cls in (ARX, ARMAX, OE, BJ, FIR)}


def structure_from_dict(description: dict[str, Any]) -> PolynomialStructure:
    """Rebuild a structure from :meth:`PolynomialStructure.to_dict`."""
    kind = description.get("structure")
    if kind not in _STRUCTURES:
        raise InputError(f"structure must be one of {sorted(_STRUCTURES)}, got {kind!r}")
    args = {k: int(v) for k, v in description.items() if k != "structure"}
    return _STRUCTURES[kind](**args)


for _name in _STRUCTURES:
    register_model_kind(_name, structure_from_dict)


def predictor_radius(polys: dict[str, np.ndarray]) -> float:
    """Largest root modulus of C and F (the predictor poles; < 1: stable predictor)."""
    return max(max_root_modulus(polys["c"]), max_root_modulus(polys["f"]))


def _fir(numerator: np.ndarray, signal: np.ndarray) -> np.ndarray:
    """lfilter(numerator, [1], signal) along the last axis, by the convolution lfilter uses."""
    if signal.ndim == 1:
        return np.convolve(numerator, signal)[: signal.size]
    out = np.empty_like(signal)
    for index in np.ndindex(signal.shape[:-1]):
        out[index] = np.convolve(numerator, signal[index])[: signal.shape[-1]]
    return out


def _shifted_into(target: np.ndarray, signal: np.ndarray, lag: int) -> None:
    """target = q^{-lag} signal along the last axis, from rest (no temporary array)."""
    length = signal.shape[-1]
    lag = min(lag, length)
    target[..., :lag] = 0.0
    target[..., lag:] = signal[..., : length - lag]


def filter_errors(
    structure: PolynomialStructure,
    polys: dict[str, np.ndarray],
    u: np.ndarray,
    y: np.ndarray,
    gradient: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """ε and the columns of ψ of every record at once, filtering along the last axis.

    ``u`` and ``y`` hold one record per row (any leading shape); every filter
    starts at rest at the row's first sample, so zeros in front of a record leave
    its ε and ψ unchanged and give zero ε and ψ themselves. ``polys`` are the
    checked polynomials (:meth:`PolynomialStructure.polynomials`).

    Returns
    -------
    eps : numpy.ndarray, shape of ``u``
    psi : numpy.ndarray, shape (k, *u.shape), or None without ``gradient``
        ψ_j in row j, e.g. ψ_{b_i} = D/(C F) u(t − nk − i + 1).
    """
    a, b, c, d, f = (polys[x] for x in _POLYNOMIALS)
    s = structure
    noise = bool(s.nc or s.nd)
    w = lfilter(b, f, u) if s.nf else _fir(b, u)
    v = (_fir(a, y) if s.na else y) - w  # (filtering by [1] would copy y)
    eps = lfilter(d, c, v) if noise else v
    if not gradient:
        return eps, None
    psi = np.empty((s.n_params, *eps.shape))
    offsets = s._offsets()
    cf = np.convolve(c, f)
    if s.na:
        y_filtered = lfilter(d, c, y) if noise else y
        for i in range(s.na):
            _shifted_into(psi[offsets["a"] + i], y_filtered, i + 1)
        psi[offsets["a"] : offsets["a"] + s.na] *= -1.0
    u_filtered = lfilter(d, cf, u) if cf.size > 1 or d.size > 1 else u
    for i in range(s.nb):
        _shifted_into(psi[offsets["b"] + i], u_filtered, s.nk + i)
    if s.nc:
        eps_filtered = lfilter([1.0], c, eps)
        for i in range(s.nc):
            _shifted_into(psi[offsets["c"] + i], eps_filtered, i + 1)
    if s.nd:
        v_filtered = lfilter([1.0], c, v)
        for i in range(s.nd):
            _shifted_into(psi[offsets["d"] + i], v_filtered, i + 1)
        psi[offsets["d"] : offsets["d"] + s.nd] *= -1.0
    if s.nf:
        w_filtered = lfilter(d, cf, w)
        for i in range(s.nf):
            _shifted_into(psi[offsets["f"] + i], w_filtered, i + 1)
        psi[offsets["f"] : offsets["f"] + s.nf] *= -1.0
    return eps, psi
