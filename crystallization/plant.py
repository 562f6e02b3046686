"""The "true" C6 crystalliser: the plant that batch-to-batch learning and ILC run on.

The plant is the C6 moment model of the reference cases with *different
kinetics* from the nominal model's (:data:`TRUE_KINETICS`): nucleation five
times faster (kb = 1425 instead of 285 (s·µm³)⁻¹) and more sensitive to the
supersaturation (b = 1.6 instead of 1.45), growth slower (kg = 0.6 × 1.44e8
µm/s) and less sensitive (g = 1.4 instead of 1.5); the activation energies
Eb/R, Eg/R are the nominal ones. These are the four parameters the learning
estimates (:func:`learning_model`), each within about one standard deviation
of the prior (:func:`nominal_prior`): the mismatch is parametric, which is
what lets the learning reach the true optimum (Bombois (2013) §9.2: θ̂ → θ0). Under the
recipe optimised on the nominal model the plant makes more fines than
predicted (φ_n ≈ 0.25 instead of 0.15).

A batch measures the concentration C (σ = 1e-3 g/g) and the seed mean size L10
(σ = 1 µm) every 60 s (:data:`~crystallization.C6_NOISE_VARIANCE`), with
Gaussian noise drawn from the caller's ``numpy.random.Generator``; the plant
is integrated at tighter tolerances than the models.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from casadi_oed.checks import known_fields
from casadi_oed.errors import InputTypeError
from casadi_oed.identification import Prior
from casadi_oed.nonlinear import Batch, InputProfile, IntegratorSettings, ODEModel, Trajectory
from casadi_oed.nonlinear.arguments import as_instance

from .estimation import C6_MEASURED, C6_NOISE_VARIANCE, c6_experiment
from .model import C6_NOMINAL, c6_model, check_c6_kinetics

__all__ = ["LEARNED", "TRUE_KINETICS", "TruePlant", "learning_model", "nominal_prior"]

#: Kinetics of the true plant (C6 otherwise; see the module docstring).
TRUE_KINETICS: dict[str, float] = {
    "kb": 5.0 * C6_NOMINAL["kb"],
    "b": 1.6,
    "kg": 0.6 * C6_NOMINAL["kg"],
    "g": 1.4,
}
#: The kinetic parameters batch-to-batch learning estimates (as logarithms).
LEARNED = ("kb", "b", "kg", "g")
#: Prior standard deviations of log kb, log b, log kg, log g (Bombois (2013), (9.2), P_1).
PRIOR_SPREAD = (1.5, 0.15, 0.5, 0.1)


def learning_model(nominal: Mapping[str, float] | None = None) -> ODEModel:
    """The C6 model with θ = (log kb, log b, log kg, log g); Eb/R, Eg/R fixed."""
    fixed = [name for name in C6_NOMINAL if name not in LEARNED]
    return c6_model(fixed=fixed, nominal=dict(nominal or {}))


def nominal_prior(model: ODEModel | None = None) -> Prior:
    """The prior before the first batch: θ_1 = nominal, P_1 = diag(:data:`PRIOR_SPREAD`)²."""
    model = learning_model() if model is None else as_instance(model, "model", ODEModel)
    return Prior(model.nominal_theta, np.diag(1.0 / np.square(PRIOR_SPREAD)))


@known_fields
@dataclass(frozen=True)
class TruePlant:
    """The plant: C6 with ``kinetics`` (default :data:`TRUE_KINETICS`) and measurement noise.

    Parameters
    ----------
    kinetics : mapping of str to float
        Kinetic values replacing the nominal ones.
    settings : IntegratorSettings
        Integrator of the plant (tighter than the models').
    """

    kinetics: Mapping[str, float] = field(default_factory=lambda: dict(TRUE_KINETICS))
    settings: IntegratorSettings = field(
        default_factory=lambda: IntegratorSettings(abstol=1e-11, reltol=1e-11)
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "kinetics", check_c6_kinetics(self.kinetics, "kinetics"))
        as_instance(self.settings, "settings", IntegratorSettings)

    @property
    def model(self) -> ODEModel:
        """The plant as an ODE model (all parameters fixed at the true values)."""
        return c6_model(fixed=list(C6_NOMINAL), nominal=dict(self.kinetics), settings=self.settings)

    def theta(self, model: ODEModel) -> np.ndarray:
        """The true θ0 in ``model``'s coordinates (e.g. :func:`learning_model`)."""
        as_instance(model, "model", ODEModel)
        return model.theta_from(dict(self.kinetics))

    def trajectory(self, profile: InputProfile, times: Any) -> Trajectory:
        """The noise-free batch sampled at ``times`` (raises InputError outside 303.15–323.15 K)."""
        return self.model.simulate(profile, times)

    def run(self, profile: InputProfile, *, rng: np.random.Generator) -> Batch:
        """One batch under ``profile``: C and L10 every 60 s with Gaussian noise.

        Raises
        ------
        InputError
            The profile leaves the input bounds.
        """
        if not isinstance(rng, np.random.Generator):
            raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        experiment = c6_experiment(profile)
        model = self.model
        indices = [model.output_names.index(name) for name in C6_MEASURED]
        clean = model.simulate(profile, experiment.sampling_times).outputs[:, indices]
        noise = rng.standard_normal(clean.shape) * np.sqrt(C6_NOISE_VARIANCE)
        return Batch(experiment, clean + noise)
