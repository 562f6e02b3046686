"""The inputs of the joint design (8.16), checked once: :class:`JointSettings`.

Shared by :func:`~casadi_oed.diagnosis.joint_design` and
:func:`~casadi_oed.diagnosis.separate_designs` (the two-stage baseline); the
meaning of every field is documented there (Bombois (2013) §8.3: θ_0,H0^init, θ_0,H1^init of
the two-scenario initialisation, the H0 cost bound β, the levels α0, α1 of
(8.13)/(8.17) and α_id of (8.15), the diagnosis data as prior (8.6)–(8.7)).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_float_array, check_fields, flag, known_fields, number
from ..design import ExcitationCost
from ..errors import InputError, InputTypeError
from ..spectra import MASpectrum, Spectrum, check_spectrum
from .admissible import AdmissibleSet

__all__ = ["JointSettings"]

#: A probability level α in (0, 1) (α0, α1, α_id).
LEVEL = number(lower=0.0, upper=1.0, lower_open=True, upper_open=True)


def _real(value: Any, name: str, wanted: str) -> None:
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise InputTypeError(f"{name} must be {wanted}, got {type(value).__name__} {value!r}")


def _positive(value: Any, name: str) -> float:
    """A finite number > 0 (β, σ_e²)."""
    _real(value, name, "finite and > 0")
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"{name} must be finite and > 0, got {value!r}")
    return float(value)


def _positive_integer(value: Any, name: str) -> int:
    """An integer >= 1 (N)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InputTypeError(
            f"{name} must be a positive integer, got {type(value).__name__} {value!r}"
        )
    if value < 1:
        raise InputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


@known_fields
@dataclass(frozen=True)
class JointSettings:
    """The inputs of (8.16), checked once, shared by :func:`joint_design` and
    :func:`separate_designs` (their arguments, documented there).

    Attributes
    ----------
    admissible : AdmissibleSet
    theta_h0, theta_h1 : numpy.ndarray
    noise_variance_h0, noise_variance_h1 : float
    N : int
    beta : float
    new_controller : control.TransferFunction or (num, den)
    spectrum : Spectrum
        ``None`` gives ``MASpectrum(10)`` (never ``None`` once constructed).
    cost : ExcitationCost
        ``None`` gives the output power (β_y = 1).
    alpha0, alpha1, alpha_id : float
    omega : numpy.ndarray
        ``None`` gives 60 points on [0.001, π].
    use_prior : bool
        Re-identification with the diagnosis data as prior, (8.6)–(8.7).

    Raises
    ------
    InputTypeError, InputError
        Naming the argument (``admissible``, ``beta``, ``N``, ``theta_h0``, ...).
    """

    admissible: AdmissibleSet
    theta_h0: np.ndarray
    theta_h1: np.ndarray
    noise_variance_h0: float
    noise_variance_h1: float
    N: int
    beta: float
    new_controller: Any
    spectrum: Spectrum | None = None
    cost: ExcitationCost | None = None
    alpha0: float = 0.9
    alpha1: float = 0.9
    alpha_id: float = 0.9
    omega: Any = None
    use_prior: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.admissible, AdmissibleSet):
            raise InputTypeError(
                f"admissible must be an AdmissibleSet, got {type(self.admissible).__name__}"
            )
        check_fields(
            self,
            {
                "beta": _positive,
                "N": _positive_integer,
                "noise_variance_h0": _positive,
                "noise_variance_h1": _positive,
                "alpha0": LEVEL,
                "alpha1": LEVEL,
                "alpha_id": LEVEL,
                "use_prior": flag(),
            },
        )
        cost = ExcitationCost() if self.cost is None else self.cost
        if not isinstance(cost, ExcitationCost):
            raise InputTypeError(f"cost must be an ExcitationCost, got {type(cost).__name__}")
        omega = np.linspace(1e-3, np.pi, 60) if self.omega is None else self.omega
        structure = self.admissible.structure
        fixed = {
            "theta_h0": structure.check_theta(self.theta_h0, "theta_h0"),
            "theta_h1": structure.check_theta(self.theta_h1, "theta_h1"),
            "spectrum": check_spectrum(MASpectrum(10) if self.spectrum is None else self.spectrum),
            "cost": cost,
            "omega": as_float_array(np.atleast_1d(omega), "omega"),
        }
        for name, value in fixed.items():
            object.__setattr__(self, name, value)
