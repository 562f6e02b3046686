"""Scaling an excitation until it meets a required information (Bombois (2013), chapter 7).

How a criterion-optimal design is made comparable with a least costly one:
the excitation u − u_ref is scaled up until P⁻¹ ⪰ R ("scaled to meet the
same bound"), by bisection on the scaling with the numerical information.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..checks import as_float_array, as_number
from ..errors import InfeasibleDesignError, InputError
from .arguments import as_instance
from .fisher import BatchExperiment, fisher_information
from .integration import IntegratorSettings
from .ode import ODEModel
from .profiles import InputProfile
from .requirements import RequiredInformation

__all__ = ["scaled_to_requirement"]


def scaled_to_requirement(
    model: ODEModel,
    experiment: BatchExperiment,
    reference: InputProfile,
    required: RequiredInformation,
    *,
    prior_information: Any = None,
    theta: Any = None,
    settings: IntegratorSettings | None = None,
    tolerance: float = 1e-6,
) -> tuple[InputProfile, float]:
    """The smallest scaling s of the excitation, u_ref + s (u − u_ref), that meets ``required``.

    Bisection on s with the numerical information; how a criterion-optimal
    design is made comparable with a least costly one ("scaled to meet the
    same bound"). Returns the scaled profile and s.

    Raises
    ------
    InfeasibleDesignError
        If even the largest scaling within the input bounds does not meet it.
    """
    as_instance(model, "model", ODEModel)
    as_instance(experiment, "experiment", BatchExperiment)
    as_instance(required, "required", RequiredInformation)
    as_instance(reference, "reference", InputProfile)
    profile = experiment.profile
    if type(reference) is not type(profile) or not np.array_equal(reference.times, profile.times):
        raise InputError(
            "reference must have the experiment's profile kind and knots "
            f"({type(profile).__name__} at {profile.times.tolist()})"
        )
    tolerance = as_number(
        tolerance, "tolerance", lower=0, upper=1, lower_open=True, upper_open=True
    )
    checker = model if settings is None else model.with_settings(settings)
    prior = (
        0.0
        if prior_information is None
        else as_float_array(prior_information, "prior_information", ndim=2)
    )
    lower, upper = model.input_bounds
    direction = experiment.profile.values - reference.values
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(direction > 0, (upper - reference.values) / direction, np.inf)
        room = np.minimum(
            room, np.where(direction < 0, (lower - reference.values) / direction, np.inf)
        )
    largest = float(np.min(room)) if np.isfinite(np.min(room)) else 1e6

    def margin(s: float) -> float:
        profile = reference.with_values(reference.values + s * direction)
        information = fisher_information(
            checker, experiment.with_profile(profile), theta
        ).information
        return required.margin(information + prior)

    if margin(largest) < 0:
        raise InfeasibleDesignError(
            f"scaling the profile up to the input bounds (s = {largest:.3g}) does not meet the "
            "required information",
            constraint="required information",
        )
    low, high = 0.0, largest
    while high - low > tolerance * high:
        middle = 0.5 * (low + high)
        if margin(middle) >= 0:
            high = middle
        else:
            low = middle
    return reference.with_values(reference.values + high * direction), high
