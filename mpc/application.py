"""Application cost of an MPC designed from a model, and its Hessian V'' for (7.7).

The application cost measures how much worse the loop behaves when the MPC is
designed with the model θ instead of the true θ0 (Larsson et al., C.58; the
"application set" of MOOSE2):

    V(θ) = (1/M) Σ_{t=1}^{M} (y_t(θ) − y_t(θ0))²,

where y_t(θ) is the noise-free output of the true system G(θ0) when the MPC
uses the prediction model θ (its own predictor state, so the loop is the one
the MPC would run), from rest, tracking a given reference over M samples. V ≥ 0
and V(θ0) = 0, so θ0 is a minimum and

    V''(θ0) = (2/M) Σ_t J_tᵀ J_t,   J_t = ∂y_t/∂θ (θ0),

exactly (the Gauss–Newton form: the term Σ r_t ∇²r_t vanishes with the
residuals r_t(θ0) = 0). J is computed by central differences of the closed loop
(each evaluation re-runs the MPC, IPOPT at tolerance 1e-12); the MPC's active
set (input bounds) is locally constant around θ0 for the cases here, so y_t(θ)
is smooth there and the difference step h only trades truncation O(h²) against
solver noise O(tol/h); for case C5, h = 10⁻³, 10⁻⁴ and 10⁻⁵ agree to 4 digits.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from casadi_oed.checks import as_float_array, as_number
from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.nonlinear import PolynomialModel
from casadi_oed.structures import PolynomialStructure

from .controller import MPC
from .settings import MPCSettings

__all__ = ["ApplicationCost"]


class ApplicationCost:
    """V(θ) of an MPC designed with the model θ, on the true system θ0.

    Parameters
    ----------
    structure : casadi_oed.PolynomialStructure
        Model structure (the true system is the structure at θ0, noise-free).
    theta0 : array_like
        True parameters.
    settings : MPCSettings
        The MPC of the application (its solver tolerance is tightened to 1e-12).
    reference : array_like, shape (M,)
        r(1), ..., r(M); the MPC at time t sees r(t+1), ..., r(t+N_p), the last
        value held beyond M.
    """

    def __init__(
        self,
        structure: PolynomialStructure,
        theta0: Any,
        settings: MPCSettings,
        reference: Any,
    ) -> None:
        if not isinstance(structure, PolynomialStructure):
            raise InputTypeError(
                f"structure must be a PolynomialStructure, got {type(structure).__name__}"
            )
        if not isinstance(settings, MPCSettings):
            raise InputTypeError(f"settings must be MPCSettings, got {type(settings).__name__}")
        self.structure = structure
        self.theta0 = structure.check_theta(theta0)
        self.reference = as_float_array(reference, "reference")
        if self.reference.size < 1:
            raise InputError("reference must hold at least one sample")
        solver = replace(settings.solver, tolerance=1e-12, acceptable_tolerance=1e-10)
        self.settings = replace(settings, solver=solver)
        self._controller = MPC(PolynomialModel(structure, self.theta0), self.settings)
        self._plant = PolynomialModel(structure, self.theta0)
        self._nominal = self.outputs(self.theta0)

    @property
    def n_samples(self) -> int:
        """M."""
        return int(self.reference.size)

    def outputs(self, theta: Any) -> np.ndarray:
        """y_1(θ), ..., y_M(θ): the true system under the MPC designed with θ."""
        theta = self.structure.check_theta(theta, "theta")
        controller = self._controller
        controller.theta = theta
        controller.reset()
        plant, z = self._plant, self._plant.initial_state()
        predictor = plant.numeric_predictor(self.theta0)
        outputs = np.empty(self.n_samples)
        padded = np.concatenate([self.reference, np.full(controller.preview, self.reference[-1])])
        y = 0.0
        for t in range(self.n_samples):
            u = controller.step(y, padded[t : t + controller.preview])
            z = predictor.update(z, y, u)
            y = predictor.output(z)
            outputs[t] = y
        return outputs

    def __call__(self, theta: Any) -> float:
        """V(θ) = (1/M) Σ (y_t(θ) − y_t(θ0))²."""
        return float(np.mean((self.outputs(theta) - self._nominal) ** 2))

    def jacobian(self, step: float = 1e-4) -> np.ndarray:
        """J (M × k) = ∂y_t/∂θ at θ0 by central differences with relative ``step``."""
        step = as_number(step, "step", lower=0.0, upper=1.0, lower_open=True, upper_open=True)
        k = self.theta0.size
        jacobian = np.empty((self.n_samples, k))
        for i in range(k):
            h = step * max(1.0, abs(self.theta0[i]))
            delta = np.zeros(k)
            delta[i] = h
            jacobian[:, i] = (
                self.outputs(self.theta0 + delta) - self.outputs(self.theta0 - delta)
            ) / (2 * h)
        return jacobian

    def hessian(self, step: float = 1e-4) -> np.ndarray:
        """V''(θ0) = (2/M) JᵀJ (exact at θ0, see the module docstring)."""
        jacobian = self.jacobian(step)
        hessian = 2.0 / self.n_samples * jacobian.T @ jacobian
        return 0.5 * (hessian + hessian.T)
