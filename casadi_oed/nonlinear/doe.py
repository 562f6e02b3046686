"""Optimal design of nonlinear experiments over a :class:`~casadi_oed.nonlinear.space.DesignSpace`.

Bombois (2013) chapters 7 and 9, for batch experiments whose input profile,
initial states, duration and sampling are designed together
(:mod:`~casadi_oed.nonlinear.space`), for one experiment or N experiments that
share the parameters, at one θ or averaged over parameter samples (robust
design, :mod:`~casadi_oed.nonlinear.robust`):

    maximise / minimise  φ( Σ_j P_θ⁻¹(z_j) + P_prior⁻¹ )     over z_j in their bounds,

with φ one of the criteria of :mod:`~casadi_oed.nonlinear.optimality`. The
information is a CasADi expression of the design vectors through the model's
sensitivity integrator (:mod:`~casadi_oed.nonlinear.design_information`), and
IPOPT solves the NLP with a limited-memory Hessian. N experiments are
interchangeable: the NLP orders them by one design variable
(z_1[o] ≤ z_2[o] ≤ …), which removes the N! equivalent optima.

A start whose information (plus prior) is singular is a stationary point of
every criterion: it is refused with :class:`~casadi_oed.errors.NotInformativeError`
(:func:`~casadi_oed.nonlinear.multistart.multistart_design` re-seeds it
instead), and so is a design variable that no information depends on. Every
design is checked a posteriori on an independent, tighter integration
(:func:`~casadi_oed.nonlinear.fisher.fisher_information`'s integrators).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..checks import as_float_array, check_fields, count, flag, known_fields, number, optional
from ..errors import InfeasibleDesignError, InputError, SolverError
from .arguments import as_instance
from .design_information import information_function
from .fisher import BatchExperiment, identifiability
from .integration import IntegratorSettings
from .ode import ODEModel
from .optimality import DesignCriterion
from .profiles import InputProfile
from .requirements import _input_energy
from .space import DesignLayout, DesignPoint

__all__ = [
    "DesignNLP",
    "DesignResult",
    "DoESettings",
    "ExperimentCost",
    "SolverRecord",
]


@known_fields
@dataclass(frozen=True)
class DoESettings:
    """Settings of :func:`optimal_design` and the designs built on it.

    Parameters
    ----------
    max_iterations : int
        IPOPT's iteration limit.
    tolerance : float
        IPOPT's tolerance.
    acceptable_change : float
        IPOPT stops at an "acceptable" point when the objective changes by less
        than this (relative) for five iterations.
    scale_variables : bool or None
        Let IPOPT work on ξ ∈ [0, 1] with z = lower + ξ (upper − lower) where
        the bounds are finite (see :meth:`DesignNLP.unit_map`). None: only for
        the criteria with slack variables (E, modified E, least costly), whose
        order-one slacks next to design variables of order 100 (temperatures)
        defeat the limited-memory Hessian's start; D, A and pseudo-A converge
        in fewer iterations on the original variables.
    singular_tolerance : float
        Relative eigenvalue of the Jacobi-scaled information below which a
        start (or a design) counts as singular.
    check_settings : IntegratorSettings
        Integrator of the a-posteriori check (independent of the design's).
    """

    max_iterations: int = 500
    tolerance: float = 1e-8
    singular_tolerance: float = 1e-10
    acceptable_change: float = 1e-9
    scale_variables: bool | None = None
    check_settings: IntegratorSettings = field(
        default_factory=lambda: IntegratorSettings(abstol=1e-12, reltol=1e-12)
    )

    def __post_init__(self) -> None:
        as_instance(self.check_settings, "check_settings", IntegratorSettings)
        open_unit = number(lower=0, upper=1, lower_open=True, upper_open=True)
        check_fields(
            self,
            {
                "max_iterations": count(1),
                "tolerance": open_unit,
                "singular_tolerance": open_unit,
                "acceptable_change": open_unit,
                "scale_variables": optional(flag()),
            },
        )


@known_fields
@dataclass(frozen=True)
class ExperimentCost:
    """Cost of an experiment for the least costly design (cf. Bombois (2013), (7.3)).

    J = w_u ∫ (u − u_ref)² dt + sample_cost · Σ_i w_i + duration_cost · duration
    (summed over the experiments).

    Parameters
    ----------
    reference : InputProfile, optional
        u_ref, with the template's knots (no input term without it).
    input_weight : float
    sample_cost : float
        Cost per (weighted) sample.
    duration_cost : float
        Cost per unit of experiment time.
    """

    reference: InputProfile | None = None
    input_weight: float = 1.0
    sample_cost: float = 0.0
    duration_cost: float = 0.0

    def __post_init__(self) -> None:
        if self.reference is not None:
            as_instance(self.reference, "reference", InputProfile)
        nonnegative = number(lower=0)
        check_fields(
            self,
            {
                "input_weight": nonnegative,
                "sample_cost": nonnegative,
                "duration_cost": nonnegative,
            },
        )

    def expression(self, layout: DesignLayout, vector: Any) -> Any:
        """J of one experiment's design vector (numbers or CasADi)."""
        values, _, duration, weights = layout.split(vector)
        profile = layout.template.profile
        ratio = duration / (profile.end - profile.start)
        total = self.sample_cost * (
            ca.sum1(weights) if isinstance(vector, ca.MX) else np.sum(weights)
        )
        total = total + self.duration_cost * duration
        if self.reference is not None:
            reference = self.reference
            if type(reference) is not type(profile) or not np.array_equal(
                reference.times, profile.times
            ):
                raise InputError(
                    "the cost's reference profile must have the template profile's kind and knots"
                )
            energy = _input_energy(profile, values - reference.values)
            total = total + self.input_weight * ratio * (
                ca.sum2(energy) if isinstance(vector, ca.MX) else float(np.sum(energy))
            )
        return total


@dataclass(frozen=True)
class SolverRecord:
    """What IPOPT reported: status, iterations, CPU seconds and success."""

    status: str
    iterations: int
    seconds: float
    success: bool


@dataclass(frozen=True)
class DesignResult:
    """Designed experiments with their a-posteriori check.

    Attributes
    ----------
    points : tuple of DesignPoint
        One per experiment (ordered by the symmetry-breaking variable).
    models : tuple of ODEModel
        The model with each experiment's designed initial state.
    experiments : tuple of BatchExperiment
        The experiments to run: the designed profile, stretched to the designed
        duration; with a designed sampling, the candidates of weight > ½ (the
        rounded selection is exactly the experiment whose information is
        reported; relaxed weights are an approximate design, whose information
        is the weighted one).
    criterion : str
    value : float
        The criterion at the checked information (the cost, least costly).
    relaxed_value : float or None
        The criterion of the relaxed sample weights, when they were rounded.
    information : numpy.ndarray
        P_θ⁻¹ of all experiments plus prior, from the independent check.
    standard_deviations : numpy.ndarray
        √diag P_θ per parameter.
    margin : float or None
        The requirement's margin (least costly designs).
    solver : SolverRecord
    names : tuple of str
        Design variable names of one experiment.
    vector : numpy.ndarray
        The design vectors of every experiment, stacked.
    """

    points: tuple[DesignPoint, ...]
    models: tuple[ODEModel, ...]
    experiments: tuple[BatchExperiment, ...]
    criterion: str
    value: float
    relaxed_value: float | None
    information: np.ndarray
    standard_deviations: np.ndarray
    margin: float | None
    solver: SolverRecord
    names: tuple[str, ...]
    vector: np.ndarray

    @property
    def point(self) -> DesignPoint:
        """The first (or only) experiment's design."""
        return self.points[0]

    @property
    def experiment(self) -> BatchExperiment:
        """The first (or only) experiment to run."""
        return self.experiments[0]


def _theta_samples(model: ODEModel, theta: Any, samples: Any) -> np.ndarray:
    if samples is None:
        return model.check_theta(theta)[None, :]
    if theta is not None:
        raise InputError("give theta or samples (robust design), not both")
    samples = as_float_array(samples, "samples", ndim=2)
    if samples.shape[1] != model.n_params or samples.shape[0] < 1:
        raise InputError(
            f"samples must be (n, {model.n_params}) parameter vectors, got {samples.shape}"
        )
    return samples


class DesignNLP:
    """The design NLP of N experiments of one layout, built once and solved from any start.

    Parameters follow :func:`optimal_design`; ``reference`` is a start vector
    whose (non-singular) information scales the criterion.
    """

    def __init__(
        self,
        model: ODEModel,
        layout: DesignLayout,
        criterion: DesignCriterion,
        *,
        n_experiments: int,
        thetas: np.ndarray,
        prior: np.ndarray,
        cost: ExperimentCost | None,
        order: int,
        settings: DoESettings,
    ) -> None:
        self.model, self.layout, self.criterion = model, layout, criterion
        self.n, self.thetas, self.prior, self.order = n_experiments, thetas, prior, order
        self.cost, self.settings = cost, settings
        self.function = information_function(model, layout)
        self.solver: ca.Function | None = None

    # -- numbers -----------------------------------------------------------------------------
    def blocks(self, vector: np.ndarray) -> list[np.ndarray]:
        """The design vector of each experiment."""
        return list(np.reshape(vector, (self.n, self.layout.size)))

    def information(self, vector: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Σ_j P_θ⁻¹(z_j) + prior at θ (from the design integrator)."""
        total = self.prior.copy()
        for block in self.blocks(vector):
            total = total + np.asarray(self.function(block, theta))
        return total

    @property
    def centre(self) -> np.ndarray:
        """Where the design is checked: θ, or the mean of the robust design's samples."""
        return np.mean(self.thetas, axis=0)

    def singular(self, vector: np.ndarray) -> tuple[str, np.ndarray] | None:
        """Why the information at ``vector`` is singular (at some θ sample) and the
        unidentifiable directions, or None."""
        for theta in self.thetas:
            reason = self.singular_information(self.information(vector, theta))
            if reason is not None:
                return reason
        return None

    def singular_information(self, information: np.ndarray) -> tuple[str, np.ndarray] | None:
        """Why ``information`` is singular and its null directions, or None."""
        if not np.all(np.isfinite(information)):
            return "the information is not finite", np.eye(self.model.n_params)
        report = identifiability(
            information, self.model.parameter_names, self.settings.singular_tolerance
        )
        if report.identifiable:
            return None
        combinations = "; ".join(report.combinations)
        return f"rank {report.rank} of {report.n_params}: {combinations}", report.directions

    def ordered(self, vector: np.ndarray) -> np.ndarray:
        """The experiments sorted by the symmetry-breaking variable."""
        blocks = self.blocks(vector)
        blocks.sort(key=lambda block: block[self.order])
        return np.concatenate(blocks)

    def check_entering(self, vector: np.ndarray) -> None:
        """Raise InputError naming design variables no information depends on."""
        key = ("entering", id(self.function))
        cache = self.model._function_cache
        if key not in cache:
            cache[key] = self.function.factory("entering", ["z", "theta"], ["jac:M:z"])
        theta = self.thetas[0]

        def jacobian(point: np.ndarray) -> np.ndarray:
            return np.asarray(cache[key](point, theta))

        rng = np.random.default_rng(0)
        lower, upper = self.layout.lower, self.layout.upper
        inside = lower + rng.uniform(0.2, 0.8, lower.size) * (upper - lower)
        # The interior point is the same for every start of this layout and θ: its
        # Jacobian is computed once (designs from many starts re-check only the start).
        inner = ("entering inside", id(self.function), inside.tobytes(), theta.tobytes())
        if inner not in cache:
            cache[inner] = np.linalg.norm(jacobian(inside), axis=0)
        norms = np.linalg.norm(jacobian(self.blocks(vector)[0]), axis=0) + cache[inner]
        dead = [self.layout.names[i] for i in np.flatnonzero(norms <= 1e-14 * norms.max())]
        if dead:
            raise InputError(
                f"design variable(s) {dead} do not enter the information of {self.model.name} "
                "(no measured output depends on them): remove them from the design space "
                "(a sample weight of a time where nothing is informative, an input after "
                "the last sample, ...)"
            )

    # -- the NLP ---------------------------------------------------------------------------------
    def unit_map(self) -> tuple[np.ndarray, np.ndarray]:
        """z = offset + span · ξ with ξ ∈ [0, 1] where the bounds are finite.

        IPOPT's limited-memory Hessian starts from the identity: on variables of
        one range (temperatures in hundreds of kelvin next to concentrations of
        a few mol/L) it converges in a fraction of the iterations.
        """
        lower, upper = np.tile(self.layout.lower, self.n), np.tile(self.layout.upper, self.n)
        finite = np.isfinite(lower) & np.isfinite(upper) & (upper > lower)
        scale = self.settings.scale_variables
        finite &= (not self.criterion.smooth) if scale is None else scale
        offset = np.where(finite, lower, 0.0)
        span = np.where(finite, upper - lower, 1.0)
        return offset, span

    def build(self, reference: np.ndarray) -> None:
        """Build the NLP with the criterion scaled at ``reference``'s information."""
        size = self.layout.size
        offset, span = self.unit_map()
        unit = ca.MX.sym("unit", size * self.n)
        z = ca.DM(offset) + ca.DM(span) * unit
        blocks = [z[j * size : (j + 1) * size] for j in range(self.n)]
        if len(self.thetas) > 1 and not self.criterion.smooth:
            raise InputError(
                f"a robust design averages a smooth criterion (D, A, pseudo-A), not "
                f"{self.criterion.name!r}"
            )
        cost = None
        if self.cost is not None:
            cost = sum((self.cost.expression(self.layout, b) for b in blocks), ca.MX(0))
            reference_cost = sum(
                self.cost.expression(self.layout, b) for b in self.blocks(reference)
            )
            cost = cost / max(abs(float(reference_cost)), 1e-12)
        objective, slacks, constraints = 0, [], []
        self.formulations = []
        for theta in self.thetas:
            information = ca.DM(self.prior) + sum(
                (self.function(b, theta) for b in blocks), ca.MX(0)
            )
            start = self.information(reference, theta)
            formulation = self.criterion.formulate(information, start, cost)
            self.formulations.append(formulation)
            objective = objective + formulation.objective / len(self.thetas)
            slacks.append(formulation.variables)
            constraints.extend(formulation.constraints)
        sampling = self.layout.space.sampling
        if sampling is not None:
            for block in blocks:
                _, _, _, weights = self.layout.split(block)
                budget = np.array([float(sampling.budget)])
                constraints.append(("sample budget", ca.sum1(weights), -np.inf * budget, budget))
        for j in range(self.n - 1):
            step = blocks[j][self.order] - blocks[j + 1][self.order]
            constraints.append(("experiment order", step, np.array([-np.inf]), np.zeros(1)))
        self.constraints = constraints
        nlp = {
            "x": ca.vertcat(unit, *slacks),
            "f": objective,
            "g": ca.vertcat(*[c[1] for c in constraints]) if constraints else ca.MX(0, 1),
        }
        self.solver = ca.nlpsol(
            f"{self.model.name}_doe",
            "ipopt",
            nlp,
            {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.sb": "yes",
                "ipopt.hessian_approximation": "limited-memory",
                "ipopt.max_iter": self.settings.max_iterations,
                "ipopt.tol": self.settings.tolerance,
                # The criteria are flat along the bounds (L-BFGS creeps there): stop when
                # the objective no longer moves in its 9th digit for five iterations.
                "ipopt.acceptable_tol": 1e3 * self.settings.tolerance,
                "ipopt.acceptable_iter": 5,
                "ipopt.acceptable_obj_change_tol": self.settings.acceptable_change,
                "calc_lam_p": False,
                "show_eval_warnings": False,
            },
        )

    def solve(self, start: np.ndarray) -> tuple[np.ndarray, SolverRecord]:
        """Solve from ``start`` (a non-singular, ordered design vector)."""
        if self.solver is None:
            self.build(start)
        slack_start = [
            f.initial(self.information(start, theta))
            for f, theta in zip(self.formulations, self.thetas, strict=True)
        ]
        offset, span = self.unit_map()
        lower = np.concatenate(
            [(np.tile(self.layout.lower, self.n) - offset) / span]
            + [f.lower for f in self.formulations]
        )
        upper = np.concatenate(
            [(np.tile(self.layout.upper, self.n) - offset) / span]
            + [f.upper for f in self.formulations]
        )
        groups = self.constraints
        clock = time.process_time()
        try:
            result = self.solver(
                x0=np.concatenate([(start - offset) / span, *slack_start]),
                lbx=lower,
                ubx=upper,
                lbg=np.concatenate([g[2] for g in groups]) if groups else np.zeros(0),
                ubg=np.concatenate([g[3] for g in groups]) if groups else np.zeros(0),
            )
        except RuntimeError as error:
            raise SolverError(
                f"IPOPT could not evaluate the {self.criterion.name} design NLP of "
                f"{self.model.name}: {str(error).splitlines()[0] if str(error) else error!r}",
                solver="ipopt",
                status="evaluation_error",
            ) from error
        seconds = time.process_time() - clock
        stats = self.solver.stats()
        record = SolverRecord(
            str(stats["return_status"]),
            int(stats.get("iter_count", 0)),
            seconds,
            bool(stats["success"]),
        )
        solution = offset + span * np.asarray(result["x"]).ravel()[: start.size]
        if not record.success:
            self._failure(np.asarray(result["g"]).ravel(), record)
        return np.clip(
            solution, np.tile(self.layout.lower, self.n), np.tile(self.layout.upper, self.n)
        ), record

    def _failure(self, values: np.ndarray, record: SolverRecord) -> None:
        violation, offset, worst = 0.0, 0, "none"
        for name, expression, low, high in self.constraints:
            size = expression.numel()
            part = values[offset : offset + size]
            excess = float(np.max(np.concatenate([low - part, part - high, [0.0]])))
            if excess > violation:
                violation, worst = excess, name
            offset += size
        if violation > 1e-6:
            raise InfeasibleDesignError(
                f"the {self.criterion.name} design of {self.model.name} cannot meet its "
                f"constraints: '{worst}' is violated by {violation:.3g} at IPOPT's last point "
                f"(status {record.status}); relax it or widen the design space's bounds",
                constraint=worst,
            )
        raise SolverError(
            f"IPOPT did not solve the {self.criterion.name} design of {self.model.name}: "
            f"{record.status} after {record.iterations} iterations",
            solver="ipopt",
            status=record.status,
        )
