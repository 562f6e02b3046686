"""Experiment design over input profiles: D/A/E criteria and the least costly form.

Bombois (2013) chapters 7 and 9.

The decision variables are the values of an input profile (the knots of a
:class:`~casadi_oed.nonlinear.profiles.PiecewiseConstant` or
:class:`~casadi_oed.nonlinear.profiles.PiecewiseLinear` profile). The Fisher
information of the experiment at the nominal θ,

    P_θ⁻¹(u) = Σ_i ψ(t_i, u)ᵀ Σ⁻¹ ψ(t_i, u) + P_prior⁻¹,

is a CasADi expression of those values through the sensitivity integrator of
the model (exact forward sensitivities, integrated with the states), and IPOPT
optimises it with a limited-memory Hessian.

* :func:`design_experiment` — maximise log det P⁻¹ (D), minimise tr P (A) or
  maximise λ_min(P⁻¹) (E) within the input bounds, path constraints and an
  optional cost budget.
* :func:`least_costly_experiment` — the least costly form of Bombois (2013), chapter 7
  ((7.4)–(7.7)) for a nonlinear model: minimise the excitation cost subject to
  P⁻¹ ⪰ R, a required information — an application bound
  R = χ²_α(k)/(2γ) · V'' (Bombois (2013), (9.8)–(9.9), the convention of docs/conventions.rst;
  (7.7) writes it γ² P⁻¹ ⪰ R) — and/or per-parameter variance bounds
  [P]_ii ≤ v_i.

The matrix inequality P⁻¹ − R ⪰ 0 is imposed through a Cholesky slack,
D⁻¹(P⁻¹ − R)D⁻¹ = L Lᵀ with L lower triangular and diag(L) ≥ 0, in coordinates
scaled by the information of the initial profile (D = diag^½), which keeps
the ill-conditioned informations of process models (1e13 for the C6
crystalliser) tractable. The information is zero at zero excitation, a saddle
of these problems: the initial profile must excite the system, and the slack
starts from the Cholesky factor at that profile. Every design is checked a
posteriori on an independent, tighter simulation (docs/conventions.rst, "Numerics").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..checks import as_float_array, as_number, check_fields, count, known_fields, number
from ..errors import DimensionError, InfeasibleDesignError, InputError, InputTypeError, SolverError
from .arguments import as_instance, as_optional
from .fisher import BatchExperiment, check_identifiable, fisher_information
from .integration import IntegratorSettings
from .ode import ODEModel
from .profiles import InputProfile, PiecewiseLinear, merged_grid
from .requirements import (
    PathConstraints,
    ProfileCost,
    RequiredInformation,
    cost_expression,
    excitation_cost,
)

__all__ = [
    "DesignSettings",
    "ExperimentDesign",
    "design_experiment",
    "least_costly_experiment",
]


@known_fields
@dataclass(frozen=True)
class DesignSettings:
    """Settings of the design NLPs.

    Parameters
    ----------
    max_iterations : int
    tolerance : float
        IPOPT tolerance.
    check_settings : IntegratorSettings
        Integrator of the a-posteriori check (independent of the design's).
    safety : float
        Relative back-off of the required information in the least costly NLP
        (R·(1 + safety), v_i·(1 − safety)), so that the design meets the
        requirement on the independent check despite IPOPT's tolerance.
    """

    max_iterations: int = 300
    tolerance: float = 1e-7
    safety: float = 1e-4
    check_settings: IntegratorSettings = field(
        default_factory=lambda: IntegratorSettings(abstol=1e-12, reltol=1e-12)
    )

    def __post_init__(self) -> None:
        as_instance(self.check_settings, "check_settings", IntegratorSettings)
        check_fields(
            self,
            {
                "max_iterations": count(1),
                "tolerance": number(lower=0, upper=1, lower_open=True, upper_open=True),
                "safety": number(lower=0, upper=1, upper_open=True),
            },
        )


def _prior_information(prior_information: Any, k: int) -> np.ndarray:
    """Information already available: a k × k symmetric positive semidefinite matrix."""
    if prior_information is None:
        return np.zeros((k, k))
    prior = as_float_array(prior_information, "prior_information", ndim=2)
    if prior.shape != (k, k):
        raise DimensionError(f"prior_information must be {k}x{k}, got {prior.shape}")
    prior = 0.5 * (prior + prior.T)
    if np.linalg.eigvalsh(prior).min() < -1e-12 * max(1.0, float(np.abs(prior).max())):
        raise InputError("prior_information must be positive semidefinite (an information)")
    return prior


@dataclass(frozen=True)
class ExperimentDesign:
    """A designed experiment with its a-posteriori check.

    Attributes
    ----------
    experiment : BatchExperiment
        The template experiment with the designed profile.
    information : numpy.ndarray
        P⁻¹ of the designed experiment (plus prior) from the independent check.
    cost : float
        The excitation cost of the designed profile.
    criterion : str
        ``"D"``, ``"A"``, ``"E"`` or ``"least costly"``.
    margin : float or None
        :meth:`RequiredInformation.margin` on the check (least costly designs).
    status : str
        IPOPT's return status.
    iterations : int
    """

    experiment: BatchExperiment
    information: np.ndarray
    cost: float
    criterion: str
    margin: float | None
    status: str
    iterations: int

    @property
    def profile(self) -> InputProfile:
        """The designed input profile."""
        return self.experiment.profile


def _information_expression(
    model: ODEModel, experiment: BatchExperiment, values: ca.MX, theta: np.ndarray
):
    indices, variance = experiment.measured(model)
    times = experiment.sampling_times
    outputs, dy = model.symbolic_samples(
        experiment.profile, times, theta, values, sensitivities=True
    )
    k = model.n_params
    sens = ca.reshape(dy, model.n_outputs, -1)
    blocks = []
    weight = ca.DM(1.0 / np.sqrt(variance))
    for sample in range(times.size):
        block = sens[[int(i) for i in indices], sample * k : (sample + 1) * k]
        blocks.append(ca.diag(weight) @ block)
    root = ca.vertcat(*blocks)
    return root.T @ root, outputs


class _DesignProblem:
    """Shared NLP pieces: variables, bounds, path constraints, the scaled information."""

    def __init__(
        self,
        model: ODEModel,
        experiment: BatchExperiment,
        constraints: PathConstraints | None,
        prior_information: Any,
        theta: Any,
    ) -> None:
        if not isinstance(model, ODEModel):
            raise InputTypeError(f"model must be an ODEModel, got {type(model).__name__}")
        if not isinstance(experiment, BatchExperiment):
            raise InputTypeError(
                f"experiment must be a BatchExperiment, got {type(experiment).__name__}"
            )
        model.check_profile(experiment.profile)
        self.model, self.experiment = model, experiment
        self.theta = model.check_theta(theta)
        self.constraints = as_optional(constraints, "constraints", PathConstraints, PathConstraints)
        self.prior = _prior_information(prior_information, model.n_params)
        initial = fisher_information(model, experiment, self.theta).information + self.prior
        diagonal = np.diag(initial)
        if np.any(diagonal <= 0):
            bad = [model.parameter_names[i] for i in np.flatnonzero(diagonal <= 0)]
            raise InputError(
                f"the initial profile gives no information on {bad}: start the design from an "
                "exciting profile (zero excitation is a saddle of the design problem)"
            )
        # A start where a parameter combination is unidentifiable is a stationary
        # point of every criterion: IPOPT would return it as "solved".
        check_identifiable(initial, model.parameter_names, theta=self.theta)
        self.scale = np.sqrt(diagonal)
        self.initial_information = initial
        profile = experiment.profile
        self.values = ca.MX.sym("values", profile.n_values, profile.n_inputs)
        information, self.outputs = _information_expression(
            model, experiment, self.values, self.theta
        )
        self.information = information + ca.DM(self.prior)
        self.scaled = self.information / ca.DM(np.outer(self.scale, self.scale))
        self.groups: list[tuple[str, ca.MX, np.ndarray, np.ndarray]] = []
        self._path_constraints()

    def _path_constraints(self) -> None:
        model, profile, limits = self.model, self.experiment.profile, self.constraints
        values = self.values
        if limits.rate_limit is not None:
            rate = np.broadcast_to(np.asarray(limits.rate_limit, dtype=float), (model.n_inputs,))
            lengths = np.diff(profile.times)
            if isinstance(profile, PiecewiseLinear):
                slopes = (values[1:, :] - values[:-1, :]) / ca.repmat(
                    ca.DM(lengths), 1, model.n_inputs
                )
            else:
                slopes = (values[1:, :] - values[:-1, :]) / ca.repmat(
                    ca.DM(lengths[:-1]), 1, model.n_inputs
                )
            bound = np.tile(rate, (slopes.shape[0], 1))
            self.groups.append(("rate limit", ca.vec(slopes), -bound.ravel("F"), bound.ravel("F")))
        if limits.monotone is not None:
            steps = ca.vec(values[1:, :] - values[:-1, :])
            infinite = np.full(steps.numel(), np.inf)
            if limits.monotone == "decreasing":
                self.groups.append(("monotone input", steps, -infinite, np.zeros(steps.numel())))
            else:
                self.groups.append(("monotone input", steps, np.zeros(steps.numel()), infinite))
        if limits.output_bounds:
            times = self.experiment.sampling_times if limits.times is None else limits.times
            merged_grid(profile, times)
            outputs, _ = model.symbolic_samples(profile, times, self.theta, values)
            for name, (lower, upper) in limits.output_bounds.items():
                if name not in model.output_names:
                    raise InputError(f"output_bounds names unknown output {name!r}")
                row = outputs[model.output_names.index(name), :].T
                n = row.numel()
                self.groups.append(
                    (f"output {name} bounds", row, np.full(n, lower), np.full(n, upper))
                )

    def input_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lower, upper = self.model.input_bounds
        profile = self.experiment.profile
        return (
            np.tile(lower, (profile.n_values, 1)).ravel("F"),
            np.tile(upper, (profile.n_values, 1)).ravel("F"),
        )

    def solve(
        self,
        objective: ca.MX,
        extra: list[tuple[str, ca.MX, np.ndarray, np.ndarray]],
        slack: ca.MX,
        slack_start: np.ndarray,
        slack_bounds: tuple[np.ndarray, np.ndarray],
        settings: DesignSettings,
        criterion: str,
    ) -> tuple[np.ndarray, str, int]:
        groups = self.groups + extra
        variables = ca.vertcat(ca.vec(self.values), slack)
        constraint = ca.vertcat(*[g[1] for g in groups]) if groups else ca.MX(0, 1)
        lower = np.concatenate([g[2] for g in groups]) if groups else np.zeros(0)
        upper = np.concatenate([g[3] for g in groups]) if groups else np.zeros(0)
        solver = ca.nlpsol(
            f"{self.model.name}_design",
            "ipopt",
            {"x": variables, "f": objective, "g": constraint},
            {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.sb": "yes",
                "ipopt.hessian_approximation": "limited-memory",
                "ipopt.max_iter": settings.max_iterations,
                "ipopt.tol": settings.tolerance,
                "calc_lam_p": False,
                # A failed integration at a trial point makes IPOPT backtrack.
                "show_eval_warnings": False,
            },
        )
        input_lower, input_upper = self.input_bounds()
        start = np.concatenate([self.experiment.profile.values.ravel("F"), slack_start])
        try:
            result = solver(
                x0=start,
                lbx=np.concatenate([input_lower, slack_bounds[0]]),
                ubx=np.concatenate([input_upper, slack_bounds[1]]),
                lbg=lower,
                ubg=upper,
            )
        except RuntimeError as error:
            raise SolverError(
                f"IPOPT could not evaluate the {criterion} design NLP of {self.model.name}: "
                f"{str(error).splitlines()[0] if str(error) else error!r}",
                solver="ipopt",
                status="evaluation_error",
            ) from error
        stats = solver.stats()
        solution = np.asarray(result["x"]).ravel()
        status = str(stats["return_status"])
        if not stats["success"]:
            values = np.asarray(result["g"]).ravel()
            violation, offset, worst = 0.0, 0, "none"
            for name, expression, low, high in groups:
                size = expression.numel()
                part = values[offset : offset + size]
                excess = float(np.max(np.concatenate([low - part, part - high, [0.0]])))
                if excess > violation:
                    violation, worst = excess, name
                offset += size
            if violation > 1e-6:
                raise InfeasibleDesignError(
                    f"the {criterion} design of {self.model.name} cannot meet its constraints: "
                    f"'{worst}' is violated by {violation:.3g} at IPOPT's last point "
                    f"(status {status}); relax it, widen the input bounds or lengthen the "
                    "experiment",
                    constraint=worst,
                )
            raise SolverError(
                f"IPOPT did not solve the {criterion} design of {self.model.name}: {status}",
                solver="ipopt",
                status=status,
            )
        n_values = self.values.numel()
        profile = self.experiment.profile
        designed = solution[:n_values].reshape(profile.n_values, profile.n_inputs, order="F")
        return designed, status, int(stats.get("iter_count", 0))

    def result(
        self,
        values: np.ndarray,
        cost: ProfileCost | None,
        criterion: str,
        required: RequiredInformation | None,
        status: str,
        iterations: int,
        settings: DesignSettings,
    ) -> ExperimentDesign:
        lower, upper = self.model.input_bounds
        values = np.clip(values, lower, upper)  # IPOPT may overstep a bound by its tolerance
        experiment = self.experiment.with_profile(self.experiment.profile.with_values(values))
        checker = self.model.with_settings(settings.check_settings)
        information = fisher_information(checker, experiment, self.theta).information + self.prior
        check_identifiable(information, self.model.parameter_names, theta=self.theta)
        return ExperimentDesign(
            experiment=experiment,
            information=information,
            cost=excitation_cost(self.model, experiment, cost)
            if cost is not None
            else float("nan"),
            criterion=criterion,
            margin=None if required is None else required.margin(information),
            status=status,
            iterations=iterations,
        )


def _cholesky_slack(scaled: ca.MX, target: np.ndarray, start: np.ndarray, name: str):
    """Equalities scaled − target = L Lᵀ (lower triangle) with diag(L) ≥ 0, and L's start."""
    k = target.shape[0]
    rows, columns = np.tril_indices(k)
    slack = ca.MX.sym(f"{name}_cholesky", rows.size)
    factor = ca.MX(k, k)
    for index, (i, j) in enumerate(zip(rows, columns, strict=True)):
        factor[i, j] = slack[index]
    difference = scaled - ca.DM(target) - factor @ factor.T
    equations = ca.vertcat(*[difference[i, j] for i, j in zip(rows, columns, strict=True)])
    lower = np.where(rows == columns, 0.0, -np.inf)
    upper = np.full(rows.size, np.inf)
    shifted = 0.5 * (start + start.T) - target
    smallest = np.linalg.eigvalsh(shifted).min()
    shifted = shifted + max(0.0, 1e-3 - smallest) * np.eye(k)
    initial = np.linalg.cholesky(shifted)[rows, columns]
    zeros = np.zeros(rows.size)
    return slack, (name, equations, zeros, zeros), initial, (lower, upper)


def design_experiment(
    model: ODEModel,
    experiment: BatchExperiment,
    *,
    criterion: str = "D",
    cost: ProfileCost | None = None,
    budget: float | None = None,
    constraints: PathConstraints | None = None,
    prior_information: Any = None,
    theta: Any = None,
    settings: DesignSettings | None = None,
) -> ExperimentDesign:
    """The D-, A- or E-optimal input profile of an experiment.

    Parameters
    ----------
    model : ODEModel
    experiment : BatchExperiment
        Template: sampling, noise and the profile to optimise (its knots are
        kept, its values are the starting point and must excite the system).
    criterion : {"D", "A", "E"}
        max log det P⁻¹, min tr P, max λ_min(P⁻¹), in θ coordinates (log-
        parameters where the model has them).
    cost, budget : ProfileCost, float, optional
        J ≤ budget.
    constraints : PathConstraints, optional
    prior_information : array_like, optional
        Information already available (earlier batches, (9.2)).
    theta : array_like, optional
        Where the information is evaluated (nominal θ by default).
    settings : DesignSettings, optional
    """
    settings = as_optional(settings, "settings", DesignSettings, DesignSettings)
    if criterion not in ("D", "A", "E"):
        raise InputError(f"criterion must be 'D', 'A' or 'E', got {criterion!r}")
    if (cost is None) != (budget is None):
        raise InputError("cost and budget go together: give both or neither")
    if cost is not None:
        as_instance(cost, "cost", ProfileCost)
        budget = as_number(budget, "budget", lower=0)
    problem = _DesignProblem(model, experiment, constraints, prior_information, theta)
    k = model.n_params
    scaled_start = problem.initial_information / np.outer(problem.scale, problem.scale)
    extra = []
    if budget is not None:
        expression = cost_expression(model, experiment, cost, problem.values, False)
        extra.append(("cost budget", expression, np.array([-np.inf]), np.array([float(budget)])))
    if criterion == "D":
        slack, equations, start, bounds = _cholesky_slack(
            problem.scaled, np.zeros((k, k)), scaled_start, "D"
        )
        diagonal = [slack[i * (i + 1) // 2 + i] for i in range(k)]
        objective = -2.0 * ca.sum1(ca.log(ca.vertcat(*diagonal)))
        extra.append(equations)
        bounds = (np.where(bounds[0] == 0.0, 1e-8, bounds[0]), bounds[1])
    elif criterion == "A":
        # tr P = Σ [P̃]_ii / D_i², normalised by its value at the start.
        slack, start, bounds = ca.MX.sym("none", 0), np.zeros(0), (np.zeros(0), np.zeros(0))
        weights = ca.DM(1.0 / problem.scale**2)
        trace = ca.dot(ca.diag(ca.solve(problem.scaled, ca.DM.eye(k))), weights)
        objective = trace / float(np.trace(np.linalg.inv(problem.initial_information)))
    else:
        # λ_min(P⁻¹) ≥ t ⇔ D⁻¹(P⁻¹ − t I)D⁻¹ = P̃ − t D⁻² ⪰ 0; t in units of its start value.
        smallest = float(np.linalg.eigvalsh(problem.initial_information).min())
        level = ca.MX.sym("lambda_min")
        shift = ca.DM(np.diag(smallest / problem.scale**2))
        cholesky, equations, start, bounds = _cholesky_slack(
            problem.scaled - level * shift,
            np.zeros((k, k)),
            scaled_start - 0.5 * np.diag(smallest / problem.scale**2),
            "E",
        )
        slack = ca.vertcat(level, cholesky)
        start = np.concatenate([[0.5], start])
        bounds = (np.concatenate([[-np.inf], bounds[0]]), np.concatenate([[np.inf], bounds[1]]))
        objective = -level
        extra.append(equations)
    values, status, iterations = problem.solve(
        objective, extra, slack, start, bounds, settings, criterion
    )
    return problem.result(values, cost, criterion, None, status, iterations, settings)


def least_costly_experiment(
    model: ODEModel,
    experiment: BatchExperiment,
    required: RequiredInformation,
    cost: ProfileCost,
    *,
    constraints: PathConstraints | None = None,
    prior_information: Any = None,
    theta: Any = None,
    settings: DesignSettings | None = None,
) -> ExperimentDesign:
    """The cheapest input profile whose information meets ``required`` (Bombois (2013), (7.4)–(7.7),
    (9.9)).

    min J(u) subject to P⁻¹(u) ⪰ R and/or [P(u)]_ii ≤ v_i, the input bounds of
    the model and the path constraints.

    Raises
    ------
    InfeasibleDesignError
        The requirement (or a path constraint) cannot be met: names it.
    SolverError
        IPOPT failed otherwise.
    """
    settings = as_optional(settings, "settings", DesignSettings, DesignSettings)
    if not isinstance(required, RequiredInformation):
        raise InputTypeError(
            f"required must be a RequiredInformation, got {type(required).__name__}"
        )
    as_instance(cost, "cost", ProfileCost)
    if required.size() != model.n_params:
        raise DimensionError(
            f"required information is for {required.size()} parameters, the model has "
            f"{model.n_params}"
        )
    problem = _DesignProblem(model, experiment, constraints, prior_information, theta)
    scale = np.outer(problem.scale, problem.scale)
    extra, slack, start, lower, upper = [], [], [], [], []
    scaled_start = problem.initial_information / scale
    if required.matrix is not None:
        variable, equations, initial, bounds = _cholesky_slack(
            problem.scaled,
            (1 + settings.safety) * required.matrix / scale,
            scaled_start,
            "required information",
        )
        extra.append(equations)
        slack.append(variable)
        start.append(initial)
        lower.append(bounds[0])
        upper.append(bounds[1])
    if required.variances is not None:
        finite = np.flatnonzero(np.isfinite(required.variances))
        covariance = ca.solve(problem.scaled, ca.DM.eye(model.n_params))
        # [P]_ii = [P̃]_ii / D_i² in the scaled coordinates.
        variances = ca.vertcat(*[covariance[i, i] / problem.scale[i] ** 2 for i in finite])
        extra.append(
            (
                "parameter variance bounds",
                variances,
                np.full(finite.size, -np.inf),
                (1 - settings.safety) * required.variances[finite],
            )
        )
    objective = cost_expression(model, experiment, cost, problem.values, False)
    reference_cost = max(abs(excitation_cost(model, experiment, cost)), 1e-12)
    values, status, iterations = problem.solve(
        objective / reference_cost,
        extra,
        ca.vertcat(*slack) if slack else ca.MX.sym("none", 0),
        np.concatenate(start) if start else np.zeros(0),
        (
            np.concatenate(lower) if lower else np.zeros(0),
            np.concatenate(upper) if upper else np.zeros(0),
        ),
        settings,
        "least costly",
    )
    return problem.result(values, cost, "least costly", required, status, iterations, settings)
