"""Integrator settings, results and failures of :class:`~casadi_oed.nonlinear.ODEModel`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import check_fields, count, known_fields, number
from ..errors import InputError, InputTypeError, SolverError

__all__ = ["IntegrationError", "IntegratorSettings", "Trajectory"]


@known_fields
@dataclass(frozen=True)
class IntegratorSettings:
    """Settings of the CasADi integrator used for every simulation of a model.

    Parameters
    ----------
    method : str
        CasADi integrator plugin (``"cvodes"``; ``"idas"`` also works).
    abstol, reltol : float
        Absolute tolerance (on the scaled states z = x/σ, and their
        sensitivities) and relative tolerance.
    max_steps : int
        Maximum number of internal steps per grid step.
    """

    method: str = "cvodes"
    abstol: float = 1e-9
    reltol: float = 1e-9
    max_steps: int = 20000

    def __post_init__(self) -> None:
        if not isinstance(self.method, str):
            raise InputTypeError(f"method must be 'cvodes' or 'idas', got {self.method!r}")
        if self.method not in ("cvodes", "idas"):
            raise InputError(f"method must be 'cvodes' or 'idas', got {self.method!r}")
        tolerance = number(lower=0, upper=1, lower_open=True, upper_open=True)
        check_fields(self, {"abstol": tolerance, "reltol": tolerance, "max_steps": count(1)})

    def options(self) -> dict[str, Any]:
        """Options dict for ``casadi.integrator``."""
        # Failures are reported by IntegrationError (or handled by IPOPT's
        # backtracking), so SUNDIALS' own warnings would only flood stderr.
        return {
            "abstol": self.abstol,
            "reltol": self.reltol,
            "max_num_steps": self.max_steps,
            "disable_internal_warnings": True,
        }


class IntegrationError(SolverError):
    """The integrator failed: says on which time span and at which parameter values.

    Attributes
    ----------
    time_span : tuple of float
        The grid step (a, b) on which the integration failed.
    parameters : dict
        The physical parameter values used.
    """

    def __init__(
        self, message: str, time_span: tuple[float, float], parameters: dict[str, float]
    ) -> None:
        super().__init__(message, solver="cvodes", status="integration_failed")
        self.time_span = time_span
        self.parameters = parameters


@dataclass(frozen=True)
class Trajectory:
    """A simulated experiment at its sampling times.

    Attributes
    ----------
    times : numpy.ndarray, shape (n,)
        Sampling times.
    states : numpy.ndarray, shape (n, n_x)
        x at the sampling times (physical units).
    outputs : numpy.ndarray, shape (n, n_y)
        y at the sampling times.
    inputs : numpy.ndarray, shape (n, n_u)
        u at the sampling times (the value just before the sample).
    sensitivities : numpy.ndarray, shape (n, n_y, k), or None
        ∂y/∂θ at the sampling times, when asked for.
    """

    times: np.ndarray
    states: np.ndarray
    outputs: np.ndarray
    inputs: np.ndarray
    sensitivities: np.ndarray | None = None
