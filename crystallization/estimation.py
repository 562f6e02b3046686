"""Measurements and kinetic estimation for the crystallisers (Bombois (2013) §9.5, C.54).

The measured outputs and their noise are those the tests, the example and the
benchmark use: C6 measures the concentration C (σ = 1e-3 g/g) and the seed mean
size L10 (σ = 1 µm) every 60 s; C6b the mean length Ln (σ = 0.05 µm), the spread
CV (σ = 0.01) and C (σ = 1e-4 g/cm³) every minute. :func:`estimate_kinetics`
estimates the free kinetic parameters of a model from batches, with the
previous estimate as Gaussian prior (9.1) and covariance (9.2), after checking
that the batches identify them (the C6b growth constant kg and the growth-law
coefficients a, b only as kg·a, kg·b: fix one).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from casadi_oed.checks import as_number
from casadi_oed.identification import Estimate, Prior
from casadi_oed.nonlinear import (
    Batch,
    BatchExperiment,
    EstimationSettings,
    InputProfile,
    ODEModel,
    check_identifiable,
    estimate,
    fisher_information,
)
from casadi_oed.nonlinear.arguments import as_instance
from casadi_oed.nonlinear.estimation import batch_list

from .model import C6_DURATION, C6B_DURATION

__all__ = [
    "C6B_MEASURED",
    "C6B_NOISE_VARIANCE",
    "C6_MEASURED",
    "C6_NOISE_VARIANCE",
    "c6_experiment",
    "c6b_experiment",
    "estimate_kinetics",
]

C6_MEASURED = ("C", "L10")
C6_NOISE_VARIANCE = (1e-3**2, 1.0**2)
C6B_MEASURED = ("Ln", "CV", "C")
C6B_NOISE_VARIANCE = (0.05**2, 0.01**2, 1e-4**2)


def c6_experiment(profile: InputProfile, interval: float = 60.0) -> BatchExperiment:
    """A C6 batch: C and L10 measured every ``interval`` s over the 1800 s batch."""
    interval = as_number(interval, "interval", lower=0, upper=C6_DURATION, lower_open=True)
    times = np.arange(interval, C6_DURATION + 1e-9, interval)
    return BatchExperiment(profile, times, C6_NOISE_VARIANCE, C6_MEASURED)


def c6b_experiment(profile: InputProfile, interval: float = 1.0) -> BatchExperiment:
    """A C6b batch: Ln, CV and C measured every ``interval`` min over the 30 min batch."""
    interval = as_number(interval, "interval", lower=0, upper=C6B_DURATION, lower_open=True)
    times = np.arange(interval, C6B_DURATION + 1e-9, interval)
    return BatchExperiment(profile, times, C6B_NOISE_VARIANCE, C6B_MEASURED)


def estimate_kinetics(
    model: ODEModel,
    batches: Batch | Sequence[Batch],
    *,
    prior: Prior | Estimate | None = None,
    theta_init: Any = None,
    settings: EstimationSettings | None = None,
) -> Estimate:
    """Estimate the model's free kinetic parameters from batches, with an optional prior.

    The identifiability of the free parameters is checked first, at the
    starting point: a :class:`~casadi_oed.errors.NotInformativeError` names
    the combinations to fix (e.g. ``0.58·log kg − 0.58·log a − 0.58·log b``).
    The estimate's metadata records the identifiability report.
    """
    as_instance(model, "model", ODEModel)
    batches = batch_list(batches)
    start = model.check_theta(
        theta_init if theta_init is not None else getattr(prior, "theta", None)
    )
    if isinstance(prior, Estimate):
        prior = Prior(prior.theta, prior.information)
    information = fisher_information(model, [b.experiment for b in batches], start, prior)
    report = check_identifiable(information, model.parameter_names, theta=start)
    result = estimate(model, batches, theta_init=start, prior=prior, settings=settings)
    metadata = dict(result.metadata, identifiability=str(report))
    return Estimate(
        structure=result.structure,
        theta=result.theta,
        covariance=result.covariance,
        noise_variance=result.noise_variance,
        n_samples=result.n_samples,
        iterations=result.iterations,
        information=result.information,
        metadata=metadata,
    )
