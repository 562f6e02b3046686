"""Worst-case H2 performance of a deconvolution (equalisation) filter over D.

Bombois (2013) (6.14) with the H2 norm, §6.3.1 and §7.4 (J.13, and the training
sequences for telecommunication channels of chapter 12, J.22). A symbol sequence
u(t), white with variance σ_u², crosses the channel G(z, θ₀); the receiver gets
y = G₀ u + v with v white of variance σ_v², and the filter K(z) reconstructs the
delayed symbol, û(t) = K(q) y(t) ≈ u(t − d). The reconstruction error

    ε(t) = u(t − d) − K y(t) = (q^{−d} − K G) u − K v

has the spectrum

    Φ_ε(ω, θ) = σ_u² |e^{−jωd} − K G(e^{jω}, θ)|² + σ_v² |K(e^{jω})|²

and the H2 performance of (6.14) is J(G, K) = ‖T(G, K)‖₂ with
T = [σ_u (q^{−d} − K G), σ_v K], i.e. J² = (1/2π)∫Φ_ε dω = E ε²(t).

**Worst case over D.** J_WC(D, K) = sup_{θ∈U} J(G(θ), K) (6.14). With
G = Z_N θ / (1 + Z_D θ) (:meth:`~casadi_oed.PolynomialStructure.plant_fraction`),
Φ_ε(ω, θ) = Σ_i |a_i θ̃|² / |b θ̃|² (θ̃ = [θ; 1]) at each ω, the ratio of quadratic
forms of §6.3.1. The frequency-wise S-procedure of J.13 bounds Φ_ε(ω, θ) ≤ ζ(ω)
on U by the LMI (6.17) at each ω (exact at each ω by the S-lemma) and integrates:

    J_WC² ≤ (1/2π)∫ ζ_opt(ω) dω = (1/2π)∫ sup_{θ∈U} Φ_ε(ω, θ) dω,      (∗)

an upper bound because the worst θ may change with ω. :func:`h2_worst_case`
computes (∗) by the fast exact path of :mod:`~casadi_oed.robustness.worst_case`
(``method="exact"``) or by the LMI (``method="lmi"``). For an FIR channel G is
linear in θ, J² is one quadratic form in θ̃, and its maximum over U is a
trust-region subproblem: :func:`fir_h2_worst_case` is the exact J_WC, which
measures the gap of (∗).

**Quadrature.** Every integral is the mean over the midpoint grid
ω_i = (i + ½)π/n, i = 0 … n−1, of [0, π] (:attr:`DeconvolutionSetting.omega`);
with its mirror image it is the uniform grid of 2n points of the circle, so the
mean is exact for trigonometric polynomials of degree < 2n (an FIR channel with
an FIR filter) and spectrally accurate otherwise. J(θ) of any θ
(:func:`h2_performance`) uses the same grid, so J(θ) ≤ bound holds for every
θ ∈ U exactly, not only up to quadrature.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_float_array, check_fields, count, known_fields, number
from ..errors import DimensionError, InputError, InputTypeError, UnstableModelError
from ..measures import QuadraticRatio
from ..polynomials import polynomial_on_circle, tf_to_polynomials
from ..structures import PolynomialStructure
from ..uncertainty import UncertaintyRegion
from .stability import (
    check_region,
    check_structure,
    finite_or_none,
    is_robustly_stable,
    min_norm_root,
    two_equations,
)
from .trust_region import maximize_quadratic_on_ball
from .worst_case import _denominator_floor, _exact_worst_case, _lmi_worst_case

__all__ = [
    "DeconvolutionSetting",
    "Equaliser",
    "FIRWorstCaseH2",
    "H2WorstCase",
    "error_spectrum_ratio",
    "fir_h2_worst_case",
    "h2_performance",
    "h2_worst_case",
]

_METHODS = ("exact", "lmi")
_CHUNK = 2048  # θ rows per block in h2_performance (keeps (rows, n, 2) complex small)


@known_fields
@dataclass(frozen=True)
class DeconvolutionSetting:
    """The deconvolution problem: delay, signal and noise variances, quadrature grid.

    Parameters
    ----------
    delay : int
        d ≥ 0: the filter reconstructs u(t − d).
    signal_variance : float
        σ_u² > 0, the variance of the (white) transmitted symbols.
    noise_variance : float
        σ_v² > 0, the variance of the white receiver noise (also the noise of the
        training experiment, which crosses the same channel).
    n_grid : int
        n ≥ 4, the number of midpoints of [0, π] of every integral (the module's
        "Quadrature").
    """

    delay: int = 0
    signal_variance: float = 1.0
    noise_variance: float = 0.01
    n_grid: int = 256

    def __post_init__(self) -> None:
        positive = number(lower=0.0, lower_open=True)
        check_fields(
            self,
            {
                "delay": count(0),
                "signal_variance": positive,
                "noise_variance": positive,
                "n_grid": count(4),
            },
        )

    @property
    def omega(self) -> np.ndarray:
        """The midpoint grid ω_i = (i + ½)π/n, shape (n,)."""
        return (np.arange(self.n_grid) + 0.5) * np.pi / self.n_grid


@dataclass(frozen=True)
class Equaliser:
    """An FIR deconvolution filter K(z) = Σ_m κ_m z^{−m} for a given delay.

    Parameters
    ----------
    taps : array_like, shape (n_taps,)
        κ_0 … κ_{n_taps−1}, ascending powers of z⁻¹.
    delay : int
        The delay d it was designed for (the symbol it reconstructs is u(t − d)).
    """

    taps: np.ndarray
    delay: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "taps", as_float_array(self.taps, "taps"))
        check_fields(self, {"delay": count(0)})

    def polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """(numerator, denominator) in z⁻¹, ascending (denominator [1])."""
        return self.taps.copy(), np.array([1.0])

    def freqresp(self, omega: Any) -> np.ndarray:
        """K(e^{jω}) on ``omega`` (complex, shape (n,))."""
        return polynomial_on_circle(self.taps, as_float_array(np.atleast_1d(omega), "omega"))

    def filter(self, y: Any) -> np.ndarray:
        """û = K(q) y with zero initial conditions (same length as ``y``)."""
        y = as_float_array(y, "y")
        return np.convolve(y, self.taps)[: y.size]

    def transfer_function(self) -> Any:
        """K as a ``control.TransferFunction`` (dt=True)."""
        import control

        # Σ κ_m z^{−m} = (Σ κ_m z^{n−1−m}) / z^{n−1}: descending powers of z.
        denominator = np.zeros(self.taps.size)
        denominator[0] = 1.0
        return control.TransferFunction(self.taps, denominator, True)


@dataclass(frozen=True)
class H2WorstCase:
    """The frequency-wise bound (∗) of the worst-case H2 performance (6.14) over D.

    Attributes
    ----------
    omega : numpy.ndarray, shape (n,)
        The quadrature grid.
    frequency_bound : numpy.ndarray, shape (n,)
        ζ_opt(ω) = sup_{θ∈U} Φ_ε(ω, θ) (``inf`` where some θ ∈ U puts a pole of G on
        the circle).
    theta : numpy.ndarray, shape (n, k)
        The maximising θ ∈ U at each ω.
    bound : float
        sqrt((1/2π)∫ζ_opt): J_WC(D, K) ≤ ``bound``; ``inf`` when some θ ∈ U makes
        the channel unstable (``channel_robustly_stable`` is False).
    nominal : float
        J(G(θ̂), K).
    nominal_spectrum : numpy.ndarray, shape (n,)
        Φ_ε(ω, θ̂).
    method : str
        ``"exact"`` or ``"lmi"``.
    channel_robustly_stable : bool
        Every G(θ), θ ∈ U, is stable (:func:`~casadi_oed.is_robustly_stable` of the
        loop with C = 0; always True for an FIR channel).
    """

    omega: np.ndarray
    frequency_bound: np.ndarray
    theta: np.ndarray
    bound: float
    nominal: float
    nominal_spectrum: np.ndarray
    method: str
    channel_robustly_stable: bool = True

    @property
    def variance_bound(self) -> float:
        """bound², the bound on the worst-case error variance E ε²."""
        return self.bound**2

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``inf`` values as ``None``)."""
        return {
            "kind": "casadi_oed.H2WorstCase",
            "omega": self.omega.tolist(),
            "frequency_bound": [finite_or_none(v) for v in self.frequency_bound],
            "theta": self.theta.tolist(),
            "bound": finite_or_none(self.bound),
            "nominal": self.nominal,
            "nominal_spectrum": self.nominal_spectrum.tolist(),
            "method": self.method,
            "channel_robustly_stable": self.channel_robustly_stable,
        }


@dataclass(frozen=True)
class FIRWorstCaseH2:
    """The exact worst-case H2 performance over U for a channel linear in θ.

    Attributes
    ----------
    value : float
        J_WC(D, K) = max_{θ∈U} J(G(θ), K) (6.14).
    theta : numpy.ndarray, shape (k,)
        A maximiser (on the boundary of U).
    nominal : float
        J(G(θ̂), K).
    form : numpy.ndarray, shape (k+1, k+1)
        M with J(θ)² = θ̃ᵀ M θ̃, θ̃ = [θ; 1].
    """

    value: float
    theta: np.ndarray
    nominal: float
    form: np.ndarray


def _filter_polynomials(equaliser: Any) -> tuple[np.ndarray, np.ndarray]:
    """(num, den) of K, stable (a filter to run at the receiver)."""
    if isinstance(equaliser, Equaliser):
        return equaliser.polynomials()
    numerator, denominator = tf_to_polynomials(equaliser, "equaliser")
    poles = np.roots(denominator) if denominator.size > 1 else np.zeros(0)
    if poles.size and np.max(np.abs(poles)) >= 1.0:
        raise UnstableModelError(
            f"equaliser must be stable, got a pole of modulus {np.max(np.abs(poles)):.6g} >= 1"
        )
    return numerator, denominator


def _check_setting(setting: Any) -> DeconvolutionSetting:
    if not isinstance(setting, DeconvolutionSetting):
        raise InputTypeError(
            f"setting must be a DeconvolutionSetting, got {type(setting).__name__}"
        )
    return setting


def _check_channel(structure: PolynomialStructure, theta: np.ndarray) -> None:
    """G(θ̂) must be stable: an unstable channel has no H2 norm."""
    polynomials = structure.polynomials(theta)
    letter = "a" if structure.na else "f"
    denominator = polynomials[letter]
    poles = np.roots(denominator) if denominator.size > 1 else np.zeros(0)
    if poles.size and np.max(np.abs(poles)) >= 1.0:
        raise UnstableModelError(
            f"the channel G(θ̂) of {structure!r} is unstable (pole modulus "
            f"{np.max(np.abs(poles)):.6g} >= 1); its H2 performance is undefined"
        )


def error_spectrum_ratio(
    structure: PolynomialStructure,
    equaliser: Any,
    setting: DeconvolutionSetting,
    omega: Any = None,
) -> QuadraticRatio:
    """Φ_ε(ω, θ) = Σ_i |a_i θ̃|² / |b θ̃|² as a :class:`~casadi_oed.measures.QuadraticRatio`.

    With G = Z_N θ/(1 + Z_D θ) and K = K_num/K_den at ω: b = [Z_D, 1],
    a_1 = σ_u (e^{−jωd} b − K [Z_N, 0]), a_2 = σ_v K b.

    Parameters
    ----------
    structure : PolynomialStructure
        The channel's model structure (na = 0 or nf = 0).
    equaliser : Equaliser, control.TransferFunction (dt=True), (num, den) in z⁻¹ or number
    setting : DeconvolutionSetting
    omega : array_like, optional
        Frequencies in [0, π] (default: ``setting.omega``).
    """
    structure = check_structure(structure)
    setting = _check_setting(setting)
    omega = setting.omega if omega is None else as_float_array(np.atleast_1d(omega), "omega")
    numerator, denominator = _filter_polynomials(equaliser)
    gain = polynomial_on_circle(numerator, omega) / polynomial_on_circle(denominator, omega)
    plant_rows, den_rows = structure.plant_fraction(omega)
    ones = np.ones((omega.size, 1))
    b = np.concatenate([den_rows, ones], axis=1)
    plant = np.concatenate([plant_rows, np.zeros_like(ones)], axis=1)
    shift = np.exp(-1j * setting.delay * omega)[:, None]
    a1 = np.sqrt(setting.signal_variance) * (shift * b - gain[:, None] * plant)
    a2 = np.sqrt(setting.noise_variance) * gain[:, None] * b
    return QuadraticRatio(omega, np.stack([a1, a2], axis=1), b)


def h2_performance(
    structure: PolynomialStructure, theta: Any, equaliser: Any, setting: DeconvolutionSetting
) -> np.ndarray | float:
    """J(G(θ), K) = sqrt((1/2π)∫Φ_ε(ω, θ) dω) (6.14) on the setting's grid.

    Parameters
    ----------
    structure : PolynomialStructure
    theta : array_like, shape (k,) or (p, k)
        One or many channels (rows).
    equaliser : Equaliser, control.TransferFunction (dt=True), (num, den) or number
    setting : DeconvolutionSetting

    Returns
    -------
    float or numpy.ndarray, shape (p,)
        ``inf`` for a θ whose G has a pole on a grid frequency.
    """
    ratio = error_spectrum_ratio(structure, equaliser, setting)
    single = np.ndim(theta) == 1
    rows = as_float_array(np.atleast_2d(theta), "theta", ndim=2)
    if rows.shape[1] != structure.n_params:
        raise DimensionError(
            f"theta must have {structure.n_params} entries per row for {structure!r}, "
            f"got shape {np.shape(theta)}"
        )
    tilde = np.concatenate([rows, np.ones((rows.shape[0], 1))], axis=1)
    out = np.empty(rows.shape[0])
    for start in range(0, rows.shape[0], _CHUNK):
        block = tilde[start : start + _CHUNK]
        top = np.abs(np.einsum("nmj,pj->pnm", ratio.numerator, block)) ** 2
        bottom = np.abs(np.einsum("nj,pj->pn", ratio.denominator, block)) ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            spectrum = np.where(bottom > 0, top.sum(axis=-1) / bottom, np.inf)
        out[start : start + block.shape[0]] = np.sqrt(spectrum.mean(axis=1))
    return float(out[0]) if single else out


def h2_worst_case(
    region: UncertaintyRegion,
    equaliser: Any,
    setting: DeconvolutionSetting,
    method: str = "exact",
) -> H2WorstCase:
    """Upper bound (∗) of the worst-case H2 performance J_WC(D, K) over D (6.14).

    At each ω of the grid ζ_opt(ω) = sup_{θ∈U} Φ_ε(ω, θ) is the exact worst case of
    a ratio of quadratic forms, i.e. the S-procedure LMI (6.15)–(6.17) of that
    frequency (J.13's frequency-wise multiplier τ(ω)); the bound is
    sqrt((1/2π)∫ζ_opt). It is ≥ J(G(θ), K) for every θ ∈ U.

    Parameters
    ----------
    region : UncertaintyRegion
        D: the ellipsoid U (6.8) and the channel structure (na = 0 or nf = 0).
    equaliser : Equaliser, control.TransferFunction (dt=True), (num, den) in z⁻¹ or number
        A stable filter K.
    setting : DeconvolutionSetting
    method : {"exact", "lmi"}
        ``"exact"`` (default): the batched Dinkelbach/trust-region path of
        :func:`~casadi_oed.worst_case_performance`; ``"lmi"``: the cvxpy LMI per
        frequency (Clarabel), the reference path.

    Returns
    -------
    H2WorstCase

    Raises
    ------
    UnstableModelError
        If G(θ̂) or K is unstable.
    SolverError
        If a worst-case solver fails (with its status).
    """
    if not isinstance(method, str) or method not in _METHODS:
        raise InputError(f"method must be one of {_METHODS}, got {method!r}")
    U, structure = check_region(region)
    ratio = error_spectrum_ratio(structure, equaliser, setting)
    _check_channel(structure, U.center)
    whitening = U.whitening()
    white = ratio.congruence(whitening.transform)
    scale = np.linalg.norm(white.denominator, axis=1)[:, None]
    white = QuadraticRatio(
        white.omega, white.numerator / scale[:, :, None], white.denominator / scale
    )
    system = two_equations(white.denominator)
    rho2, x_root, _ = min_norm_root(white.denominator, system)
    unbounded = rho2 <= 1.0
    zeta = np.full(ratio.omega.size, np.inf)
    x = np.where(unbounded[:, None], x_root, 0.0)
    bounded = np.flatnonzero(~unbounded)
    if bounded.size:
        part = QuadraticRatio(
            white.omega[bounded], white.numerator[bounded], white.denominator[bounded]
        )
        if method == "exact":
            floor = _denominator_floor(tuple(piece[bounded] for piece in system))
            zeta[bounded], x[bounded], _ = _exact_worst_case(part, floor)
        else:
            zeta[bounded], x[bounded], _ = _lmi_worst_case(part)
    top, bottom = ratio.squared_parts(U.center)
    nominal_spectrum = top / bottom
    # An unstable G(θ) has no H2 norm, although Φ_ε stays finite on the grid.
    stable = not (structure.na or structure.nf) or is_robustly_stable(region, 0.0).stable
    return H2WorstCase(
        omega=ratio.omega,
        frequency_bound=zeta,
        theta=whitening.theta(x),
        bound=float(np.sqrt(np.mean(zeta))) if stable else float("inf"),
        nominal=float(np.sqrt(np.mean(nominal_spectrum))),
        nominal_spectrum=nominal_spectrum,
        method=method,
        channel_robustly_stable=bool(stable),
    )


def fir_h2_worst_case(
    region: UncertaintyRegion, equaliser: Any, setting: DeconvolutionSetting
) -> FIRWorstCaseH2:
    """Exact worst-case H2 performance J_WC(D, K) (6.14) for a channel linear in θ (FIR).

    Then b θ̃ = 1 and J(θ)² = θ̃ᵀ M θ̃ with M = mean_ω Re Σ_i a_iᴴ a_i, a single
    quadratic form; in the whitened coordinates θ = θ̂ + L x of U its maximum over
    ‖x‖ ≤ 1 is a trust-region subproblem, solved through one eigendecomposition
    (:func:`~casadi_oed.robustness.trust_region.maximize_quadratic_on_ball`).
    This is the exact value that the frequency-wise bound of :func:`h2_worst_case`
    over-estimates.

    Parameters
    ----------
    region : UncertaintyRegion
        D with a structure whose G is linear in θ (FIR: na = nf = 0).
    equaliser : Equaliser, control.TransferFunction (dt=True), (num, den) in z⁻¹ or number
    setting : DeconvolutionSetting

    Returns
    -------
    FIRWorstCaseH2

    Raises
    ------
    InputError
        If G is not linear in θ (a structure with na > 0 or nf > 0).
    """
    U, structure = check_region(region)
    if structure.na or structure.nf:
        raise InputError(
            f"fir_h2_worst_case needs a channel linear in θ (FIR: na = nf = 0), got "
            f"{structure!r}; use h2_worst_case for the frequency-wise bound"
        )
    ratio = error_spectrum_ratio(structure, equaliser, setting)
    numerator, _ = ratio.forms()
    form = numerator.mean(axis=0)
    transform = U.whitening().transform
    white = transform.T @ form @ transform
    x, value, _ = maximize_quadratic_on_ball(white[None, :-1, :-1], white[None, :-1, -1])
    value = float(value[0] + white[-1, -1])
    center = np.r_[U.center, 1.0]
    return FIRWorstCaseH2(
        value=float(np.sqrt(max(value, 0.0))),
        theta=U.whitening().theta(x[0]),
        nominal=float(np.sqrt(max(center @ form @ center, 0.0))),
        form=form,
    )
