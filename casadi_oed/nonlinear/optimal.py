"""The entry point of nonlinear experiment design: :func:`optimal_design`, and its check.

See :mod:`~casadi_oed.nonlinear.doe` for the NLP. :func:`checked_result`
re-evaluates a design on the independent, tighter integration of
:func:`~casadi_oed.nonlinear.fisher.weighted_sensitivities` and rounds a
relaxed sample selection to the integer one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..checks import as_count, as_float_array
from ..errors import DimensionError, InputError, InputTypeError, NotInformativeError
from .arguments import as_optional
from .design import _prior_information
from .doe import (
    DesignNLP,
    DesignResult,
    DoESettings,
    ExperimentCost,
    SolverRecord,
    _theta_samples,
)
from .fisher import BatchExperiment, weighted_sensitivities
from .integration import IntegratorSettings
from .ode import ODEModel
from .optimality import DesignCriterion, LeastCost, as_criterion
from .space import DesignLayout, DesignPoint, DesignSpace, settings_variant

__all__ = ["checked_information", "checked_result", "design_problem", "optimal_design"]


def checked_information(
    model: ODEModel, layout: DesignLayout, point: DesignPoint, theta: np.ndarray
) -> np.ndarray:
    """P_θ⁻¹ of one design point with every candidate sample weighted (the model's integrator)."""
    designed, experiment = layout.realise(model, point, selected=False)
    rows = weighted_sensitivities(designed, experiment, theta)
    per_sample = rows.reshape(point.weights.size, -1, model.n_params)
    weighted = per_sample * np.sqrt(point.weights)[:, None, None]
    root = weighted.reshape(-1, model.n_params)
    return root.T @ root


def checking_model(model: ODEModel, settings: IntegratorSettings) -> ODEModel:
    """``model`` with the check's integrator, built once per model and settings."""
    return settings_variant(model, settings)


def rounded(point: DesignPoint, budget: int) -> DesignPoint:
    """The integer selection of the ``budget`` largest weights (ties to the earlier time)."""
    order = np.argsort(-point.weights, kind="stable")[:budget]
    weights = np.zeros_like(point.weights)
    weights[order] = 1.0
    return DesignPoint(point.values, point.initial_states, point.duration, weights)


def checked_result(
    nlp: DesignNLP, vector: np.ndarray, record: SolverRecord, theta: np.ndarray
) -> DesignResult:
    """The :class:`DesignResult` of a solved design vector, checked at ``theta``."""
    layout, model, settings = nlp.layout, nlp.model, nlp.settings
    sampling = layout.space.sampling
    rounding = sampling is not None and sampling.rounding
    checker = checking_model(model, settings.check_settings)
    points, models, experiments = [], [], []
    total, relaxed = nlp.prior.copy(), nlp.prior.copy()
    for block in nlp.blocks(vector):
        point = layout.point(block)
        information = checked_information(checker, layout, point, theta)
        relaxed = relaxed + information
        if rounding:
            point = rounded(point, sampling.budget)
            information = checked_information(checker, layout, point, theta)
        total = total + information
        designed, experiment = layout.realise(model, point, selected=sampling is not None)
        points.append(point)
        models.append(designed)
        experiments.append(experiment)
    singular = nlp.singular_information(total)
    if singular is not None:
        raise NotInformativeError(
            f"IPOPT returned a {nlp.criterion.name} design of {model.name} whose information "
            f"is singular ({singular[0]}; status {record.status}): not a design",
            directions=singular[1],
            parameter_names=model.parameter_names,
            theta=theta,
        )
    criterion = nlp.criterion
    if isinstance(criterion, LeastCost):
        value = float(sum(nlp.cost.expression(layout, layout.vector(p)) for p in points))
        margin = criterion.value(total)
    else:
        value, margin = criterion.value(total), None
    covariance = np.linalg.inv(total)
    return DesignResult(
        points=tuple(points),
        models=tuple(models),
        experiments=tuple(experiments),
        criterion=criterion.name,
        value=float(value),
        relaxed_value=criterion.value(relaxed) if rounding and margin is None else None,
        information=total,
        standard_deviations=np.sqrt(np.diag(covariance)),
        margin=margin,
        solver=record,
        names=layout.names,
        vector=vector,
    )


def start_vector(layout: DesignLayout, start: Any, n: int) -> np.ndarray:
    """The stacked start of ``n`` experiments from None, DesignPoint(s) or an array."""
    if start is None:
        return np.tile(layout.start, n)
    if isinstance(start, DesignPoint):
        start = [start]
    if isinstance(start, Sequence) and all(isinstance(p, DesignPoint) for p in start):
        if len(start) != n:
            raise DimensionError(f"start has {len(start)} design points for {n} experiments")
        vector = np.concatenate([layout.vector(p) for p in start])
    elif isinstance(start, np.ndarray | Sequence) and not isinstance(start, str | bytes):
        vector = as_float_array(start, "start", ndim=None).ravel()
    else:
        raise InputTypeError(
            f"start must be a DesignPoint, a list of them or a design vector, got "
            f"{type(start).__name__}"
        )
    if vector.size != n * layout.size:
        raise DimensionError(
            f"start has {vector.size} entries, the design space {n} x {layout.size}"
        )
    lower, upper = np.tile(layout.lower, n), np.tile(layout.upper, n)
    outside = np.flatnonzero((vector < lower) | (vector > upper))
    if outside.size:
        name = layout.names[outside[0] % layout.size]
        raise InputError(
            f"start value {vector[outside[0]]:.6g} of {name} lies outside its bounds "
            f"[{lower[outside[0]]:.6g}, {upper[outside[0]]:.6g}]"
        )
    return vector


def design_problem(
    model: ODEModel,
    template: BatchExperiment,
    space: DesignSpace | None,
    criterion: Any,
    options: dict[str, Any],
) -> DesignNLP:
    """The :class:`DesignNLP` of :func:`optimal_design`'s arguments (``options`` its keywords)."""
    settings = as_optional(options.get("settings"), "settings", DoESettings, DoESettings)
    criterion = as_criterion(criterion)
    space = as_optional(space, "space", DesignSpace, DesignSpace)
    layout = space.layout(model, template)
    n = as_count(options.get("n_experiments", 1), "n_experiments", 1)
    thetas = _theta_samples(model, options.get("theta"), options.get("samples"))
    prior = _prior_information(options.get("prior_information"), model.n_params)
    cost = as_optional(options.get("cost"), "cost", ExperimentCost, lambda: None)
    if isinstance(criterion, LeastCost) and cost is None:
        raise InputError("the least costly design needs cost=ExperimentCost(...)")
    order_by = options.get("order_by")
    if order_by is None:
        order = 0
    elif order_by in layout.names:
        order = layout.names.index(order_by)
    else:
        raise InputError(
            f"order_by must name a design variable {list(layout.names)}, got {order_by!r}"
        )
    return DesignNLP(
        model,
        layout,
        criterion,
        n_experiments=n,
        thetas=thetas,
        prior=prior,
        cost=cost,
        order=order,
        settings=settings,
    )


def optimal_design(
    model: ODEModel,
    template: BatchExperiment,
    space: DesignSpace | None = None,
    criterion: str | DesignCriterion = "D",
    *,
    n_experiments: int = 1,
    start: Any = None,
    prior_information: Any = None,
    theta: Any = None,
    samples: Any = None,
    cost: ExperimentCost | None = None,
    order_by: str | None = None,
    settings: DoESettings | None = None,
) -> DesignResult:
    """The optimal design of ``n_experiments`` experiments over ``space`` from one start.

    Parameters
    ----------
    model : ODEModel
    template : BatchExperiment
        The profile's knots, the candidate sampling times, the noise; its
        values are the default start.
    space : DesignSpace, optional
        What is designed (default: the input profile's values).
    criterion : str or DesignCriterion
        ``"D"``, ``"A"``, ``"E"``, ``"ME"``, ``"pseudo-A"`` or
        :class:`~casadi_oed.nonlinear.optimality.LeastCost`.
    n_experiments : int
        Experiments designed together (their informations add up).
    start : DesignPoint, list of DesignPoint or array, optional
        The start (default: the template's values, repeated).
    prior_information : array_like, optional
        Information of earlier experiments, added (Bombois (2013), (9.2)).
    theta : array_like, optional
        Where the information is evaluated (the nominal θ by default).
    samples : array_like, shape (n, k), optional
        Robust design: the criterion averaged over these θ (instead of ``theta``).
    cost : ExperimentCost, optional
        The least costly design's objective.
    order_by : str, optional
        Design variable that orders the experiments (default: the first).
    settings : DoESettings, optional

    Raises
    ------
    NotInformativeError
        The start's information is singular (or the design's).
    InputError
        A design variable does not enter the information; bad arguments.
    InfeasibleDesignError, SolverError
        IPOPT failed (names the violated constraint, or its status).
    """
    options = {
        "n_experiments": n_experiments,
        "prior_information": prior_information,
        "theta": theta,
        "samples": samples,
        "cost": cost,
        "order_by": order_by,
        "settings": settings,
    }
    nlp = design_problem(model, template, space, criterion, options)
    vector = nlp.ordered(start_vector(nlp.layout, start, nlp.n))
    singular = nlp.singular(vector)
    if singular is not None:
        raise NotInformativeError(
            f"the start of the {nlp.criterion.name} design of {model.name} gives a singular "
            f"information ({singular[0]}): a stationary point of every criterion, IPOPT would "
            "return it as solved; start elsewhere or use multistart_design (which re-seeds)",
            directions=singular[1],
            parameter_names=model.parameter_names,
        )
    nlp.check_entering(vector)
    solution, record = nlp.solve(vector)
    return checked_result(nlp, solution, record, nlp.centre)
