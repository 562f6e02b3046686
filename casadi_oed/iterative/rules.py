"""The fixed control-design rule C(·) of the iterative scheme (Bombois (2013) §9.2: "a control
design method has been fixed a-priori and the controller is thus a direct function
C(.) of the model").

A rule maps θ to the numerator gains of a controller with a fixed denominator,
C(θ) = (r0 + r1 z⁻¹ + ...)/D_c(z⁻¹). :class:`PIDRule` is the rule of
:mod:`casadi_oed.control_design` shared with validation and the demo
(:func:`~casadi_oed.control_design.tune_pid`, the PID with the largest modulus
margin under a pole-radius bound), with *unrounded* gains so that its Jacobian
can be taken by finite differences (``pid_for_model`` rounds to 6 decimals,
which would break a difference quotient). Conventions: z⁻¹
polynomials ascending, ``b`` after the ``nk`` delays, u = r − C y.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from ..checks import as_float_array, known_fields
from ..control_design import INTEGRATOR, PID_POLE_RADIUS, tune_pid
from ..errors import InputError, InputTypeError
from ..polynomials import transfer_function
from ..structures import PolynomialStructure

__all__ = ["ControllerRule", "PIDRule", "PolePlacementPI"]


def _real(value: Any, name: str, wanted: str) -> None:
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise InputTypeError(f"{name} must be {wanted}, got {type(value).__name__} {value!r}")


def check_positive(value: Any, name: str) -> float:
    """A finite real number > 0 (not text, not a bool), or an error naming ``name``."""
    _real(value, name, "finite and > 0")
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"{name} must be finite and > 0, got {value!r}")
    return float(value)


def check_open_unit(value: Any, name: str) -> float:
    """A real number in (0, 1) (a pole radius, a relative step), or an error naming ``name``."""
    _real(value, name, "in (0, 1)")
    if not 0.0 < value < 1.0:
        raise InputError(f"{name} must be in (0, 1), got {value!r}")
    return float(value)


def check_integer(value: Any, name: str, minimum: int = 1) -> int:
    """An integer >= ``minimum`` (Python or numpy, not a bool or a float)."""
    wanted = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InputTypeError(f"{name} must be {wanted}, got {type(value).__name__} {value!r}")
    if value < minimum:
        raise InputError(f"{name} must be {wanted}, got {value!r}")
    return int(value)


def check_structure(structure: Any) -> PolynomialStructure:
    """``structure`` if it is a :class:`PolynomialStructure`, else an InputTypeError."""
    if not isinstance(structure, PolynomialStructure):
        raise InputTypeError(
            f"structure must be a PolynomialStructure, got {type(structure).__name__}"
        )
    return structure


class ControllerRule(ABC):
    """A design rule θ ↦ C(θ) = N_c(θ)/D_c with a fixed denominator D_c.

    Subclasses implement :meth:`gains`; :meth:`controller` and
    :meth:`gain_jacobian` (central differences) follow.
    """

    #: D_c in z⁻¹, ascending (monic).
    denominator: tuple[float, ...] = INTEGRATOR

    @abstractmethod
    def gains(self, structure: PolynomialStructure, theta: Any, start: Any = None) -> np.ndarray:
        """The numerator coefficients of C(θ) (z⁻¹ ascending); ``start`` is a hint."""

    def controller(self, structure: PolynomialStructure, theta: Any) -> control.TransferFunction:
        """C(θ) as a ``control.TransferFunction`` (``dt=True``)."""
        return transfer_function(self.gains(structure, theta), self.denominator)

    def gain_jacobian(
        self, structure: PolynomialStructure, theta: Any, step: float = 1e-3
    ) -> tuple[np.ndarray, np.ndarray]:
        """(c(θ), ∂c/∂θ) with ∂c/∂θ by central differences.

        The step is ``step`` · max(1, |θ_j|) per coordinate; every perturbed
        design starts from c(θ) (the rules here are local searches), so the
        difference quotient follows one branch of the rule.

        Returns
        -------
        gains : numpy.ndarray, shape (m,)
        jacobian : numpy.ndarray, shape (m, k)
        """
        structure = check_structure(structure)
        theta = structure.check_theta(theta)
        if not (np.isfinite(step) and 0.0 < step < 1.0):
            raise InputError(f"step must be in (0, 1), got {step!r}")
        centre = self.gains(structure, theta)
        jacobian = np.empty((centre.size, theta.size))
        for j in range(theta.size):
            h = step * max(1.0, abs(theta[j]))
            delta = np.zeros(theta.size)
            delta[j] = h
            up = self.gains(structure, theta + delta, start=centre)
            down = self.gains(structure, theta - delta, start=centre)
            jacobian[:, j] = (up - down) / (2.0 * h)
        return centre, jacobian


@known_fields
@dataclass(frozen=True)
class PIDRule(ControllerRule):
    """C(θ) = :func:`~casadi_oed.control_design.tune_pid` on G(θ) = z^-nk B/(A F).

    The same rule as :func:`~casadi_oed.control_design.pid_for_model` (validation,
    demo), without its rounding. C = (r0 + r1 z⁻¹ + r2 z⁻²)/(1 − z⁻¹).

    Parameters
    ----------
    pole_radius : float
        Closed-loop poles of the design model in |z| ≤ ``pole_radius``.
    start : tuple of 3 floats, optional
        Starting gains of the (local) search when no better hint is given.
    """

    pole_radius: float = PID_POLE_RADIUS
    start: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "pole_radius", check_open_unit(self.pole_radius, "pole_radius"))
        if self.start is not None:
            start = as_float_array(self.start, "start")
            if start.shape != (3,):
                raise InputError(f"start must hold 3 gains (r0, r1, r2), got {self.start!r}")
            object.__setattr__(self, "start", tuple(float(v) for v in start))

    def gains(self, structure: PolynomialStructure, theta: Any, start: Any = None) -> np.ndarray:
        structure = check_structure(structure)
        p = structure.polynomials(structure.check_theta(theta))
        nk = structure.nk
        hint = self.start if start is None else start
        return tune_pid(np.convolve(p["a"], p["f"]), p["b"][nk:], nk, self.pole_radius, start=hint)


@known_fields
@dataclass(frozen=True)
class PolePlacementPI(ControllerRule):
    """C = (r0 + r1 z⁻¹)/(1 − z⁻¹) placing both closed-loop poles of G = b z⁻¹/(1 + f z⁻¹) at p.

    A smooth, closed-form rule for first-order models (e.g. case D2's plant, any
    structure with nb = nf = 1, na = 0, nk = 1): (1 − z⁻¹)(1 + f z⁻¹) + b z⁻¹(r0 + r1 z⁻¹)
    = (1 − p z⁻¹)² gives r0 = (1 − f − 2p)/b, r1 = (p² + f)/b.

    Parameters
    ----------
    pole : float
        The double closed-loop pole p of the design model, in (0, 1).
    """

    pole: float = 0.6

    def __post_init__(self) -> None:
        object.__setattr__(self, "pole", check_open_unit(self.pole, "pole"))

    def gains(self, structure: PolynomialStructure, theta: Any, start: Any = None) -> np.ndarray:
        structure = check_structure(structure)
        if (structure.na, structure.nb, structure.nf, structure.nk) != (0, 1, 1, 1):
            raise InputError(
                f"structure must have na = 0, nb = nf = nk = 1 for PolePlacementPI, "
                f"got {structure!r}"
            )
        p = structure.polynomials(structure.check_theta(theta))
        b, f = p["b"][1], p["f"][1]
        if b == 0:
            raise InputError("the model's b1 must not be 0 for PolePlacementPI")
        return np.array([(1 - f - 2 * self.pole) / b, (self.pole**2 + f) / b])
