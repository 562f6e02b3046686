"""Polynomials in z⁻¹ and the loop algebra built on them — each helper once.

Conventions (docs/conventions.rst): polynomials in z⁻¹, ascending, ``[1, a1, a2]`` is
1 + a1 z⁻¹ + a2 z⁻²; a plant G = z^-nk B/A keeps ``b`` after the ``nk`` delays;
frequencies ω in rad/sample; the closed loop is u = r − C y, whose
characteristic polynomial is P = D_G D_C + N_G N_C
(:func:`characteristic_polynomial`, the one place it is formed).
Controllers and models cross the API as ``control.TransferFunction`` objects or
``(numerator, denominator)`` pairs in z⁻¹.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import control
import numpy as np

from .checks import as_float_array, as_frequencies
from .errors import DimensionError, InputError, InputTypeError

__all__ = [
    "add_polynomials",
    "characteristic_polynomial",
    "check_controller_dimensions",
    "controller_from_dict",
    "controller_polynomials",
    "controller_response",
    "controller_to_dict",
    "max_root_modulus",
    "plant_polynomials",
    "polynomial_on_circle",
    "shift",
    "tf_to_polynomials",
    "to_transfer_function",
    "transfer_function",
    "trim_polynomial",
]


def check_controller_dimensions(
    controller: Any, name: str = "controller", n_inputs: int = 1, n_outputs: int = 1
) -> None:
    """Refuse a controller whose shape does not close the loop around the plant.

    A controller C of a plant with ``n_inputs`` inputs u and ``n_outputs``
    outputs y maps the y to the u: it has ``n_outputs`` inputs and ``n_inputs``
    outputs. Every model of the toolbox is single-input single-output, so a
    ``control.TransferFunction`` (or ``StateSpace``) with more than one input or
    output is refused; numbers and (num, den) pairs are SISO by construction.

    Raises
    ------
    DimensionError
        Naming ``name``, the controller's shape (outputs x inputs) and the one needed.
    """
    ninputs, noutputs = getattr(controller, "ninputs", 1), getattr(controller, "noutputs", 1)
    if (ninputs, noutputs) != (n_outputs, n_inputs):
        raise DimensionError(
            f"{name} must be {n_inputs}x{n_outputs} (outputs x inputs: it maps the "
            f"{n_outputs} plant output(s) to the {n_inputs} plant input(s)); got "
            f"{noutputs}x{ninputs}: multivariable controllers are not supported"
        )


def tf_to_polynomials(system: Any, name: str = "system") -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of a proper discrete SISO system in z⁻¹, ascending.

    Parameters
    ----------
    system : control.TransferFunction, control.StateSpace, tuple or float
        A discrete-time system (``dt=True`` or a sampling time), a
        ``(numerator, denominator)`` pair already in z⁻¹ ascending powers, or a
        static gain.
    name : str
        Argument name used in error messages.

    Returns
    -------
    numerator, denominator : numpy.ndarray
        Coefficients in ascending powers of z⁻¹, denominator normalised so that
        its first coefficient is 1.
    """
    if isinstance(system, bool | np.bool_):
        raise InputTypeError(f"{name} must be a system or a number, got bool {system!r}")
    if isinstance(system, int | float | np.floating | np.integer):
        gain = float(system)
        if not np.isfinite(gain):
            raise InputError(f"{name} gain must be a finite number, got {system!r}")
        return np.array([gain]), np.array([1.0])
    if isinstance(system, tuple) and len(system) == 2:
        numerator = as_float_array(system[0], f"{name} numerator")
        denominator = as_float_array(system[1], f"{name} denominator")
    else:
        if isinstance(system, control.StateSpace):
            system = control.ss2tf(system)
        if not isinstance(system, control.TransferFunction):
            raise InputTypeError(
                f"{name} must be a control.TransferFunction (dt=True), a (num, den) pair in "
                f"z^-1 or a number, got {type(system).__name__}"
            )
        check_controller_dimensions(system, name)
        if not system.isdtime(strict=True):
            raise InputError(f"{name} must be a discrete-time system (dt=True or dt>0)")
        num_z = np.trim_zeros(
            as_float_array(np.atleast_1d(system.num[0][0]), f"{name} numerator"), "f"
        )
        den_z = np.trim_zeros(
            as_float_array(np.atleast_1d(system.den[0][0]), f"{name} denominator"), "f"
        )
        if den_z.size == 0:
            raise InputError(f"{name} denominator is zero")
        if num_z.size == 0:
            num_z = np.array([0.0])
        if num_z.size > den_z.size:
            raise InputError(f"{name} is not proper (numerator degree > denominator degree)")
        # num(z)/den(z) with deg den = n equals (z^-n num(z))/(z^-n den(z)): pad the front.
        numerator = np.concatenate([np.zeros(den_z.size - num_z.size), num_z])
        denominator = den_z
    if denominator[0] == 0.0:
        raise InputError(f"{name} denominator must have a nonzero leading coefficient")
    return numerator / denominator[0], denominator / denominator[0]


def add_polynomials(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Sum of two polynomials in z⁻¹ (ascending) of possibly different lengths."""
    # 0 + x_i + y_i term by term, as the padded sum computes it, without np.pad's copies
    # (this runs inside the design searches' inner loops).
    out = np.zeros(max(x.size, y.size), dtype=np.result_type(x, y))
    out[: x.size] += x
    out[: y.size] += y
    return out


def shift(signal: np.ndarray, lag: int) -> np.ndarray:
    """q^{-lag} signal with zero initial conditions."""
    if lag == 0:
        return signal
    out = np.zeros_like(signal)
    out[lag:] = signal[: signal.size - lag]
    return out


def max_root_modulus(polynomial: np.ndarray) -> float:
    """Largest |root| of the monic polynomial 1 + p1 z⁻¹ + ... (0 if constant)."""
    polynomial = np.asarray(polynomial, dtype=float)
    nonzero = np.flatnonzero(polynomial)
    trimmed = polynomial[: nonzero[-1] + 1] if nonzero.size else polynomial[:0]
    if trimmed.size <= 1:
        return 0.0
    if trimmed.size == 2:  # the one root −p1/p0, as numpy.roots finds it
        return float(abs(-trimmed[1] / trimmed[0]))
    return float(np.max(np.abs(np.roots(trimmed))))


def trim_polynomial(polynomial: np.ndarray) -> np.ndarray:
    trimmed = np.trim_zeros(polynomial, "b")
    return trimmed if trimmed.size else np.zeros(1)


def to_transfer_function(
    numerator: np.ndarray, denominator: np.ndarray, dt: float | bool = True
) -> control.TransferFunction:
    """z⁻¹-ascending polynomials to a TransferFunction in z (multiply by z^n).

    ``dt``: the sampling time in s, or ``True`` (discrete, unspecified).
    """
    size = max(numerator.size, denominator.size)
    return control.tf(
        np.pad(numerator, (0, size - numerator.size)),
        np.pad(denominator, (0, size - denominator.size)),
        dt,
    )


def polynomial_on_circle(coefficients: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Σ_k p_k e^{-jkω}: a polynomial in z⁻¹ (ascending) evaluated on the unit circle."""
    return np.polynomial.polynomial.polyval(np.exp(-1j * omega), coefficients)


def controller_response(controller: Any, omega: Any) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator responses C_num(e^{jω}), C_den(e^{jω}) of a controller.

    Parameters
    ----------
    controller : control.TransferFunction, (num, den) in z⁻¹, number, or tuple of arrays
        A discrete SISO controller (``dt=True``), a static gain, or already
        evaluated responses ``("response", C_num, C_den)`` on ``omega``.
    omega : array_like, shape (n,)
        Frequencies in rad/sample.

    Returns
    -------
    c_num, c_den : numpy.ndarray, complex, shape (n,)
        With C(e^{jω}) = c_num / c_den and the denominator normalised monic, so
        c_den may vanish (integrators) while the pair stays finite.
    """
    omega = as_frequencies(omega)
    numerator, denominator = tf_to_polynomials(controller, "controller")
    return polynomial_on_circle(numerator, omega), polynomial_on_circle(denominator, omega)


def plant_polynomials(
    a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray, nk: int
) -> tuple[np.ndarray, np.ndarray]:
    """Return (A, z^-nk B), both divided by a[0] so that A is monic."""
    a_arr = as_float_array(a, "a")
    b_arr = as_float_array(b, "b")
    for name, arr in (("a", a_arr), ("b", b_arr)):
        if arr.size == 0:
            raise InputError(f"{name} must be a non-empty coefficient vector")
    if isinstance(nk, bool) or not isinstance(nk, int | np.integer):
        raise InputTypeError(f"nk must be an integer, got {nk!r}")
    if nk < 0:
        raise InputError(f"nk must be >= 0, got {nk}")
    if a_arr[0] == 0.0:
        raise InputError(f"a[0] must be non-zero (A is monic by convention), got a = {a_arr}")
    return a_arr / a_arr[0], np.concatenate([np.zeros(int(nk)), b_arr]) / a_arr[0]


def transfer_function(
    numerator: Sequence[float] | np.ndarray,
    denominator: Sequence[float] | np.ndarray,
    nk: int = 0,
) -> control.TransferFunction:
    """Build z^-nk N(z⁻¹)/D(z⁻¹) as a discrete ``control.TransferFunction``.

    Parameters
    ----------
    numerator : sequence of float
        N in z⁻¹ ascending, *after* the ``nk`` delays (the ``b`` convention).
    denominator : sequence of float
        D in z⁻¹ ascending, ``denominator[0] != 0``.
    nk : int, optional
        Pure delay in samples.

    Returns
    -------
    control.TransferFunction
        The same system as a ratio of polynomials in z (``dt=True``): both
        z⁻¹ polynomials are divided by ``denominator[0]`` and multiplied by
        z^n, n the larger of their degrees.
    """
    den, num = plant_polynomials(denominator, numerator, nk)
    return to_transfer_function(num, den)


def controller_polynomials(controller: Any) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of a discrete SISO controller in z⁻¹ form.

    :func:`casadi_oed.structures.tf_to_polynomials`, with the shorter of the
    two vectors padded with trailing zeros: for a proper num(z)/den(z) both are
    divided by z^deg(den), which turns the descending z coefficients of ``den``
    into ascending z⁻¹ coefficients and left-pads ``num`` with
    deg(den) − deg(num) zeros (pure delays).

    Parameters
    ----------
    controller : control.TransferFunction, (numerator, denominator) or float
        Discrete-time (``dt`` not 0/None), SISO, proper; or a pair already in
        z⁻¹ ascending powers; or a static gain.

    Returns
    -------
    numerator, denominator : numpy.ndarray
        Equal-length ascending z⁻¹ coefficient vectors, ``denominator[0] == 1``.

    Raises
    ------
    InputTypeError
        If ``controller`` is none of the accepted types.
    InputError
        If it is continuous-time, not SISO or improper.
    """
    num, den = tf_to_polynomials(controller, "controller")
    size = max(num.size, den.size)
    return np.pad(num, (0, size - num.size)), np.pad(den, (0, size - den.size))


def characteristic_polynomial(
    plant_numerator: np.ndarray,
    plant_denominator: np.ndarray,
    controller_numerator: np.ndarray,
    controller_denominator: np.ndarray,
) -> np.ndarray:
    """P = D_G D_C + N_G N_C of the loop u = r − C y around G = N_G/D_G, C = N_C/D_C.

    All four polynomials in z⁻¹ ascending; the sum is padded, not trimmed
    (trailing zeros are the caller's to drop).
    """
    return add_polynomials(
        np.convolve(plant_denominator, controller_denominator),
        np.convolve(plant_numerator, controller_numerator),
    )


def controller_to_dict(controller: Any) -> dict[str, Any] | None:
    """JSON-ready description of a controller that keeps its form.

    A ``control.TransferFunction`` is stored as its z-domain numerator and
    denominator with its ``dt``, a (num, den) pair as z⁻¹ polynomials, a number
    as a gain; a ``control.StateSpace`` is stored as its transfer function.
    """
    if controller is None:
        return None
    if isinstance(controller, control.StateSpace):
        controller = control.ss2tf(controller)
    if isinstance(controller, control.TransferFunction):
        tf_to_polynomials(controller, "controller")  # SISO, discrete, proper, finite
        dt = controller.dt
        return {
            "form": "tf",
            "num": np.asarray(controller.num[0][0], dtype=float).tolist(),
            "den": np.asarray(controller.den[0][0], dtype=float).tolist(),
            "dt": dt if isinstance(dt, bool) else float(dt),
        }
    numerator, denominator = tf_to_polynomials(controller, "controller")
    if isinstance(controller, tuple):
        return {
            "form": "polynomials",
            "numerator": numerator.tolist(),
            "denominator": denominator.tolist(),
        }
    return {"form": "gain", "value": float(numerator[0])}


def controller_from_dict(content: Any) -> Any:
    """Inverse of :func:`controller_to_dict`; a plain [num, den] list (older files) is a pair."""
    if content is None:
        return None
    if isinstance(content, list | tuple) and len(content) == 2:
        return tuple(np.asarray(p, dtype=float) for p in content)
    if not isinstance(content, dict) or content.get("form") not in ("tf", "polynomials", "gain"):
        raise InputError(
            f"controller must be described with form 'tf', 'polynomials' or 'gain', got {content!r}"
        )
    form = content["form"]
    if form == "tf":
        return control.tf(content["num"], content["den"], content["dt"])
    if form == "polynomials":
        return (
            np.asarray(content["numerator"], dtype=float),
            np.asarray(content["denominator"], dtype=float),
        )
    return float(content["value"])
