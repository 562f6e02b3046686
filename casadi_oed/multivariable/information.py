"""The information matrix (6.6) of a multivariable experiment, and which channel lacks excitation.

For y = G u + H e (u ∈ R^m, y ∈ R^p, e white with covariance Λ) in the loop
u = r − C_id y (C_id of shape m × p; open loop: C_id = 0), the input and output
sensitivities are S_i = (I_m + C_id G)⁻¹ and the prediction error's gradient at
θ0 is ψ_k(t) = F_{r,k}(q) r(t) + F_{e,k}(q) e(t) with

    F_{r,k} = H⁻¹ (∂G/∂θ_k) S_i                      (p × m),
    F_{e,k} = H⁻¹ (∂H/∂θ_k − (∂G/∂θ_k) S_i C_id H)     (p × p).

For r independent of e, the information of N samples, Σ_t ψ_tᵀ Λ⁻¹ ψ_t in
expectation, generalises Bombois (2013) (6.6) to

    M_{kl} = N/(2π) ∫_{−π}^{π} Re tr[Λ⁻¹ F_{r,k} Φ_r F_{r,l}ᴴ + Λ⁻¹ F_{e,k} Λ F_{e,l}ᴴ] dω,

Φ_r(ω) the m × m Hermitian matrix spectrum of r (two-sided; off-diagonal
entries are the cross-spectra between channels). M is affine in Φ_r; with
m = p = 1 it is (6.6): N/σ_e² ∫ |F_r|² Φ_r + N ∫ |F_v|², F_v = F_e.

Evaluation: with Λ = L Lᵀ, W = L⁻¹ and Φ_r = R Rᴴ, each trace is the inner
product of W F_{r,k} R and W F_{r,l} R (resp. W F_{e,k} L), so M is
Re(Z Zᴴ) for one stacked matrix Z per frequency. Continuous spectra are
integrated by the trapezoidal rule of :func:`casadi_oed.information.periodic_mean`
(geometric convergence, grid doubled until ``rtol``); a multisine
(:class:`LineSpectrum`) contributes N Σ_l Re tr[Λ⁻¹ F_{r,k}(ω_l) P_l F_{r,l}(ω_l)ᴴ]
exactly, P_l the covariance of its line at ω_l.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_count, as_float_array, as_number, known_fields
from ..errors import DimensionError, InputError, InputTypeError, NotInformativeError
from ..identifiability import describe_direction, uninformative_directions
from ..information import periodic_mean
from ..polynomials import controller_response
from .structure import MultivariableStructure

__all__ = [
    "LineSpectrum",
    "check_channels_informative",
    "multivariable_information",
    "multivariable_information_from_data",
]

_HERMITIAN_TOLERANCE = 1e-10
"""Relative asymmetry a Hermitian (or symmetric) input matrix may have (rounding)."""


@known_fields
@dataclass(frozen=True)
class LineSpectrum:
    """The matrix spectrum of a multisine r(t) = Σ_l Re(a_l e^{jω_l t}), a_l ∈ C^m.

    Parameters
    ----------
    omega : array_like, shape (L,)
        Distinct line frequencies in [0, π] (rad/sample).
    power : array_like, shape (L, m, m)
        P_l, the Hermitian positive semidefinite covariance of line l:
        E r rᵀ = Σ_l Re P_l. From amplitudes a_l, P_l = a_l a_lᴴ / 2 for
        0 < ω_l < π and a_l a_lᵀ (a_l real) at ω_l = 0 or π
        (:meth:`from_amplitudes`). Complex off-diagonal entries are cross-spectra.
    """

    omega: Any
    power: Any

    def __post_init__(self) -> None:
        omega = as_float_array(np.atleast_1d(self.omega), "spectrum.omega")
        if omega.size == 0 or np.any(omega < 0) or np.any(omega > np.pi):
            raise InputError(f"spectrum.omega must hold frequencies in [0, pi], got {omega}")
        if np.unique(omega).size != omega.size:
            raise InputError(f"spectrum.omega must hold distinct frequencies, got {omega}")
        power = _hermitian(self.power, "spectrum.power", omega.size)
        edge = (omega == 0) | (omega == np.pi)
        if np.any(np.abs(power[edge].imag) > 0):
            raise InputError("spectrum.power must be real at the lines at omega = 0 and pi")
        object.__setattr__(self, "omega", omega)
        object.__setattr__(self, "power", power)

    @classmethod
    def from_amplitudes(cls, omega: Any, amplitudes: Any) -> LineSpectrum:
        """Lines of r(t) = Σ_l Re(a_l e^{jω_l t}); ``amplitudes`` (L, m) complex a_l."""
        omega = as_float_array(np.atleast_1d(omega), "omega")
        a = np.asarray(amplitudes, dtype=complex)
        if a.ndim != 2 or a.shape[0] != omega.size:
            raise DimensionError(
                f"amplitudes must have shape (L, m) with L = {omega.size} lines, got {a.shape}"
            )
        edge = (omega == 0) | (omega == np.pi)
        a = np.where(edge[:, None], a.real, a)
        power = np.einsum("li,lj->lij", a, a.conj())
        return cls(omega, np.where(edge[:, None, None], power.real, power / 2))

    @property
    def n_channels(self) -> int:
        """m, the number of excitation channels."""
        return int(self.power.shape[1])


def _hermitian(value: Any, name: str, count: int | None = None) -> np.ndarray:
    """``value`` as finite Hermitian positive semidefinite matrices (…, m, m)."""
    try:
        matrix = np.asarray(value, dtype=complex)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be numbers (matrices), got {value!r}") from None
    if (
        matrix.ndim != 3
        or matrix.shape[1] != matrix.shape[2]
        or (count is not None and matrix.shape[0] != count)
    ):
        what = "lines" if count is None else f"{count} frequencies or lines"
        raise DimensionError(
            f"{name} must have shape (F, m, m) ({what}, m x m matrices), got {matrix.shape}"
        )
    if not np.all(np.isfinite(matrix)):
        raise InputError(f"{name} holds NaN or infinite values")
    scale = max(float(np.abs(matrix).max()), 1e-300)
    if np.abs(matrix - matrix.conj().transpose(0, 2, 1)).max() > _HERMITIAN_TOLERANCE * scale:
        raise InputError(f"{name} must be Hermitian (Φ(ω) = Φ(ω)ᴴ at every frequency)")
    matrix = 0.5 * (matrix + matrix.conj().transpose(0, 2, 1))
    lowest = np.linalg.eigvalsh(matrix).min(axis=1)
    if np.any(lowest < -1e-12 * scale):
        where = int(np.argmin(lowest))
        raise InputError(
            f"{name} must be positive semidefinite; entry {where} has eigenvalue "
            f"{lowest[where]:.3g}"
        )
    return matrix


def _factor(matrix: np.ndarray) -> np.ndarray:
    """R with R Rᴴ = matrix for Hermitian PSD matrices (…, m, m) (eigen-factor, any rank)."""
    values, vectors = np.linalg.eigh(matrix)
    return vectors * np.sqrt(np.clip(values, 0.0, None))[..., None, :]


def _spectrum_on(spectrum: Any, omega: np.ndarray, m: int) -> np.ndarray:
    """Φ_r(ω) on a grid as (F, m, m) from a number, an m × m matrix or a callable."""
    if isinstance(spectrum, bool | np.bool_):
        raise InputTypeError("spectrum must be a number, an m x m matrix or a callable, got a bool")
    if callable(spectrum):
        values = np.asarray(spectrum(omega))
        if m == 1 and values.shape in ((omega.size,), ()):
            values = np.broadcast_to(values, omega.shape)[:, None, None]
        values = _hermitian(values, "spectrum(omega)", omega.size)
        if values.shape[1] != m:
            raise DimensionError(
                f"spectrum(omega) must return (F, {m}, {m}) matrices (one row and column per "
                f"input channel), got {values.shape}"
            )
        return values
    if isinstance(spectrum, int | float | np.integer | np.floating):
        variance = as_number(spectrum, "spectrum", lower=0.0)
        return np.broadcast_to(variance * np.eye(m), (1, m, m))
    matrix = np.asarray(spectrum, dtype=object)
    if matrix.shape != (m, m):
        raise DimensionError(
            f"spectrum must be an {m} x {m} matrix (one row and column per input channel), "
            f"a number, a callable or a LineSpectrum; got shape {matrix.shape}"
        )
    return _hermitian(np.asarray(spectrum)[None], "spectrum")


def _controller_on(controller: Any, omega: np.ndarray, m: int, p: int) -> np.ndarray | None:
    """C_id(e^{jω}) as (F, m, p): None, an m × p gain, a callable or a python-control system."""
    if controller is None:
        return None
    if callable(controller) and not hasattr(controller, "ninputs"):
        values = np.asarray(controller(omega), dtype=complex)
        if m == p == 1 and values.shape == omega.shape:
            values = values[:, None, None]
    elif hasattr(controller, "ninputs"):
        if (controller.noutputs, controller.ninputs) != (m, p):
            raise DimensionError(
                f"controller must map the {p} output(s) to the {m} input(s) ({m} x {p}), got "
                f"{controller.noutputs} x {controller.ninputs}"
            )
        if controller.dt in (0, None):
            raise InputError("controller must be discrete-time (dt=True or a sampling time)")
        values = np.moveaxis(np.asarray(controller(np.exp(1j * omega), squeeze=False)), -1, 0)
    elif m == p == 1 and isinstance(controller, tuple):
        numerator, denominator = controller_response(controller, omega)
        values = (numerator / denominator)[:, None, None]
    else:
        try:
            gain = np.asarray(controller, dtype=complex)
        except (TypeError, ValueError):
            raise InputTypeError(
                f"controller must be an {m} x {p} gain, a callable of omega, a discrete "
                f"python-control system or None, got {type(controller).__name__}"
            ) from None
        if gain.shape != (m, p):
            raise DimensionError(
                f"controller must have the frequency response shape (F, {m}, {p}) or be an "
                f"{m} x {p} gain (it maps the {p} output(s) to the {m} input(s)), got {gain.shape}"
            )
        values = np.broadcast_to(gain, (omega.size, m, p))
    if values.shape != (omega.size, m, p):
        raise DimensionError(
            f"controller must have the frequency response shape (F, {m}, {p}) (it maps the "
            f"{p} output(s) to the {m} input(s)), got {values.shape}"
        )
    if not np.all(np.isfinite(values)):
        raise InputError("controller has NaN or infinite frequency-response values")
    return values


def _sensitivity_factors(
    structure: MultivariableStructure, theta: np.ndarray, omega: np.ndarray, controller: Any
) -> tuple[np.ndarray, np.ndarray]:
    """F_r (k, F, p, m) and F_e (k, F, p, p) of the module docstring on a grid."""
    m, p = structure.n_inputs, structure.n_outputs
    plant, noise = structure.freqresp(theta, omega)
    plant_gradient, noise_gradient = structure.gradients(theta, omega)
    noise_inverse = np.linalg.inv(noise)
    gain = _controller_on(controller, omega, m, p)
    if gain is None:
        return noise_inverse @ plant_gradient, noise_inverse @ noise_gradient
    loop = np.eye(m) + gain @ plant
    conditioning = np.linalg.cond(loop)
    if not np.all(np.isfinite(conditioning)) or conditioning.max() > 1e12:
        where = omega[int(np.nanargmax(np.where(np.isfinite(conditioning), conditioning, np.inf)))]
        raise InputError(
            f"controller: I + C_id G is singular at omega = {where:.4g} rad/sample "
            "(the closed loop is ill-posed there)"
        )
    input_sensitivity = np.linalg.inv(loop)
    excitation = noise_inverse @ plant_gradient @ input_sensitivity
    feedback = input_sensitivity @ gain @ noise
    disturbance = noise_inverse @ (noise_gradient - plant_gradient @ feedback)
    return excitation, disturbance


def _gram(blocks: np.ndarray) -> np.ndarray:
    """Re Σ ⟨Z_k, Z_l⟩ over every axis but the first (k, …)."""
    flat = blocks.reshape(blocks.shape[0], -1)
    return (flat @ flat.conj().T).real


def _noise_factors(noise_covariance: Any, p: int) -> tuple[np.ndarray, np.ndarray]:
    """L (Λ = L Lᵀ) and W = L⁻¹ of a p × p covariance, a number or p variances."""
    if isinstance(noise_covariance, bool | np.bool_):
        raise InputTypeError("noise_covariance must be a number or a p x p matrix, got a bool")
    value = as_float_array(np.atleast_1d(noise_covariance), "noise_covariance", ndim=None)
    if value.size == 1:
        value = value.reshape(()) * np.eye(p)
    elif value.ndim == 1 and value.size == p:
        value = np.diag(value)
    if value.shape != (p, p):
        raise DimensionError(
            f"noise_covariance must be a number, {p} variances or a {p} x {p} matrix "
            f"(one per output), got shape {value.shape}"
        )
    if np.abs(value - value.T).max() > _HERMITIAN_TOLERANCE * np.abs(value).max():
        raise InputError("noise_covariance must be symmetric")
    try:
        lower = np.linalg.cholesky(0.5 * (value + value.T))
    except np.linalg.LinAlgError:
        raise InputError(f"noise_covariance must be positive definite, got {value}") from None
    return lower, np.linalg.inv(lower)


def multivariable_information(
    structure: MultivariableStructure,
    theta: Any,
    noise_covariance: Any,
    n_samples: int,
    spectrum: Any,
    *,
    controller: Any = None,
    rtol: float = 1e-11,
) -> np.ndarray:
    """P_θ⁻¹ of an N-sample multivariable experiment with excitation spectrum Φ_r.

    The formula generalising Bombois (2013) (6.6) is in the module docstring.

    Parameters
    ----------
    structure : MultivariableStructure
        m inputs, p outputs, k parameters.
    theta : array_like, shape (k,)
        θ0 (or θ_init in a design).
    noise_covariance : float or array_like
        Λ: a number (Λ = λ I_p), p variances or a p × p positive definite matrix.
    n_samples : int
        N.
    spectrum : float, array_like (m, m), callable or LineSpectrum
        Φ_r: a number is white noise of that variance on every channel, a
        matrix white noise with that covariance, a callable ω ↦ (F, m, m)
        Hermitian matrices (ω in rad/sample on [−π, π); for m = 1 it may return
        (F,)), a :class:`LineSpectrum` a multisine.
    controller : optional
        C_id of the loop u = r − C_id y, mapping p outputs to m inputs: an m × p
        gain, a callable ω ↦ (F, m, p) frequency response, a discrete
        python-control system with p inputs and m outputs, or for m = p = 1
        a (num, den) pair in z⁻¹. It must stabilise G(θ) (not checked for a
        frequency response; I + C_id G must be invertible on the grid).
    rtol : float
        Relative accuracy of the quadrature.

    Returns
    -------
    numpy.ndarray, shape (k, k)
        Symmetric positive semidefinite information of the N samples.

    Raises
    ------
    InputTypeError, InputError, DimensionError
        A bad argument, named; channel counts that do not match the structure.
    SolverError
        If the quadrature does not reach ``rtol`` on 2²⁰ points.
    """
    if not isinstance(structure, MultivariableStructure):
        raise InputTypeError(
            f"structure must be a MultivariableStructure, got {type(structure).__name__}"
        )
    theta = structure.check_theta(theta)
    m, p = structure.n_inputs, structure.n_outputs
    lower, whitening = _noise_factors(noise_covariance, p)
    n_samples = as_count(n_samples, "n_samples", 1)
    rtol = as_number(rtol, "rtol", lower=0.0, upper=1.0, lower_open=True, upper_open=True)
    lines = spectrum if isinstance(spectrum, LineSpectrum) else None
    if lines is not None and lines.n_channels != m:
        raise DimensionError(
            f"spectrum has {lines.n_channels} channel(s) but the structure has {m} input(s)"
        )
    if spectrum is None:
        raise InputError("spectrum is required: a number, an m x m matrix, a callable or lines")
    if lines is None:
        _spectrum_on(spectrum, np.zeros(1), m)  # checks it once, before the quadrature
    if controller is not None:
        _controller_on(controller, np.zeros(1), m, p)

    def integrand(omega: np.ndarray) -> np.ndarray:
        excitation, disturbance = _sensitivity_factors(structure, theta, omega, controller)
        total = _gram(whitening @ disturbance @ lower)
        if lines is None:
            factor = _factor(_spectrum_on(spectrum, omega, m))
            total = total + _gram(whitening @ excitation @ factor)
        return (total / omega.size)[None]

    information = periodic_mean(integrand, rtol, "the multivariable (6.6)")
    if lines is not None:
        excitation, _ = _sensitivity_factors(structure, theta, lines.omega, controller)
        information = information + _gram(whitening @ excitation @ _factor(lines.power))
    return n_samples * 0.5 * (information + information.T)


def multivariable_information_from_data(
    structure: MultivariableStructure, theta: Any, u: Any, y: Any, noise_covariance: Any
) -> np.ndarray:
    """Σ_t ψ_tᵀ Λ⁻¹ ψ_t, the sample information of one record (the time-domain (6.7)).

    ψ_t (p × k) is :meth:`MultivariableStructure.prediction_error_and_gradient`'s
    gradient at θ on u (N, m), y (N, p).
    """
    if not isinstance(structure, MultivariableStructure):
        raise InputTypeError(
            f"structure must be a MultivariableStructure, got {type(structure).__name__}"
        )
    _, whitening = _noise_factors(noise_covariance, structure.n_outputs)
    _, psi = structure.prediction_error_and_gradient(theta, u, y)
    white = np.einsum("ij,tjk->tik", whitening, psi)
    return np.einsum("tik,til->kl", white, white)


def _excited_inputs(
    structure: MultivariableStructure, theta: np.ndarray, direction: np.ndarray
) -> np.ndarray:
    """Inputs j whose column of ΔG = Σ_k v_k ∂G/∂θ_k the direction v changes (on a grid).

    A column counts when its energy Σ_ω ‖ΔG_{:, j}‖² exceeds 1e-6 of the largest
    column's and 1e-12 of the mean energy of one parameter's ∂G/∂θ_k.
    """
    omega = np.linspace(0.0, np.pi, 64)
    plant_gradient, _ = structure.gradients(theta, omega)
    change = np.tensordot(direction / np.linalg.norm(direction), plant_gradient, axes=(0, 0))
    energy = np.sum(np.abs(change) ** 2, axis=(0, 1))
    reference = np.sum(np.abs(plant_gradient) ** 2) / max(structure.n_params, 1)
    return np.flatnonzero((energy > 1e-6 * energy.max()) & (energy > 1e-12 * reference))


def _direction_inputs(
    structure: MultivariableStructure, theta: np.ndarray, direction: np.ndarray
) -> list[int]:
    """The inputs a direction belongs to: those whose G column it moves, and, for
    structures that say which input owns each parameter (``input_of_parameter``,
    e.g. b_i and f_i of a MISO structure), the owners of its weight (at B_i = 0 a
    step in f_i leaves G unchanged yet is input i's)."""
    inputs = set(_excited_inputs(structure, theta, direction).tolist())
    owners = getattr(structure, "input_of_parameter", None)
    if owners is not None:
        weight = np.abs(direction) / np.abs(direction).max()
        inputs |= {j for j, w in zip(owners(), weight, strict=True) if j is not None and w > 1e-3}
    return sorted(inputs)


def check_channels_informative(
    structure: MultivariableStructure,
    theta: Any,
    information: Any,
    *,
    tolerance: float = 1e-10,
    input_names: Sequence[str] | None = None,
) -> None:
    """Raise :class:`NotInformativeError` naming the input channel and the direction not excited.

    The directions are those whose eigenvalue of the Jacobi-scaled information is
    below ``tolerance`` times the largest. Each is attributed to the inputs j
    whose column of ΔG = Σ_k v_k ∂G/∂θ_k it changes (the plant paths the
    excitation would have had to reveal) and to the inputs owning its
    parameters when the structure says (``input_of_parameter``); a direction
    with neither is a noise-model direction.

    Raises
    ------
    NotInformativeError
        ``directions`` (k × d) the unidentifiable directions; the message names
        each direction's input channels (``input_names``, default u1, u2, …).
    """
    theta = structure.check_theta(theta)
    k = structure.n_params
    information = as_float_array(information, "information", ndim=2)
    if information.shape != (k, k):
        raise DimensionError(f"information must be {k} x {k}, got shape {information.shape}")
    tolerance = as_number(tolerance, "tolerance", lower=0.0, upper=1.0, lower_open=True)
    names = [f"u{j + 1}" for j in range(structure.n_inputs)]
    if input_names is not None:
        names = [str(name) for name in input_names]
        if len(names) != structure.n_inputs:
            raise DimensionError(
                f"input_names must name the {structure.n_inputs} inputs, got {len(names)}"
            )
    directions = uninformative_directions(0.5 * (information + information.T), tolerance)
    if not directions.shape[1]:
        return
    groups: dict[tuple[str, ...], list[str]] = {}
    for direction in directions.T:
        channels = tuple(names[j] for j in _direction_inputs(structure, theta, direction))
        text = describe_direction(direction, structure.parameter_names)
        groups.setdefault(channels, []).append(text)
    parts = []
    for channels, texts in groups.items():
        if not channels:
            which = "the noise model H is not identified"
        elif len(channels) == 1:
            which = f"input channel {channels[0]} lacks excitation"
        else:
            which = f"input channels {', '.join(channels)} lack excitation (jointly)"
        parts.append(f"{which} along {len(texts)} direction(s): " + "; ".join(texts))
    raise NotInformativeError(
        f"the experiment is not informative for {structure!r}: {directions.shape[1]} "
        "parameter direction(s) cannot be identified; " + "; ".join(parts),
        directions=directions,
        parameter_names=structure.parameter_names,
        theta=theta,
    )
