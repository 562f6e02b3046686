"""Weighted least-squares estimation of ODE model parameters by IPOPT (Bombois (2013) §9.2,
(9.1)–(9.2)).

Several batches (experiments with their measurements) are fitted at once by

    θ̂ = argmin  ½ Σ_batches Σ_i Σ_j (y_ij − y_j(t_i, θ))² / σ_j²  +  ½ ‖θ − θ_p‖²_{P_p⁻¹},

the criterion (9.1) with the noise variances written out and an optional
Gaussian prior θ ~ N(θ_p, P_p) from earlier batches. The covariance is (9.2):
P = (I(θ̂) + P_p⁻¹)⁻¹ with I the Fisher information of the batches
(:func:`~casadi_oed.nonlinear.fisher.fisher_information`).

The NLP is solved by IPOPT in *single shooting* (the decision variables are
the parameters; the model is simulated by the cached CVODES integrators) or in
*multiple shooting* (the scaled states at nodes on the profile's knots are
decision variables too, matched by continuity constraints). Its Hessian is the
Gauss–Newton JᵀJ from the exact forward sensitivities, and the parameters are
scaled δ = D⁻¹ (θ − θ_init) with D = diag(I(θ_init))^-½, so that the Hessian
starts near unit diagonal. The NLP is built once per :class:`Estimator` (the
measurements, scaling and prior are NLP parameters) and re-solved for each data
set — a Monte Carlo of estimates re-uses it.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..checks import as_float_array, check_fields, count, known_fields
from ..checks import number as number_rule
from ..errors import DimensionError, InputError, InputTypeError, SolverError
from ..identification import Estimate, Prior
from .arguments import as_optional
from .fisher import BatchExperiment, check_identifiable, fisher_information
from .integration import IntegratorSettings
from .ode import ODEModel
from .space import settings_variant

__all__ = ["Batch", "EstimationSettings", "Estimator", "batch_list", "estimate", "simulate_batch"]


@known_fields
@dataclass(frozen=True)
class Batch:
    """An experiment and its measurements, one row per sampling time, one column per output."""

    experiment: BatchExperiment
    measurements: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.experiment, BatchExperiment):
            raise InputTypeError(
                f"experiment must be a BatchExperiment, got {type(self.experiment).__name__}"
            )
        measurements = as_float_array(self.measurements, "measurements", ndim=None)
        if measurements.ndim == 1:
            measurements = measurements[:, None]
        if measurements.ndim != 2 or measurements.shape[0] != self.experiment.sampling_times.size:
            raise DimensionError(
                f"measurements must have one row per sampling time "
                f"({self.experiment.sampling_times.size}), got shape {np.shape(self.measurements)}"
            )
        object.__setattr__(self, "measurements", measurements)


def simulate_batch(
    model: ODEModel, experiment: BatchExperiment, theta: Any = None, *, rng: np.random.Generator
) -> Batch:
    """Measurements of ``experiment`` on the model at θ with Gaussian noise of its variances."""
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    indices, variance = experiment.measured(model)
    clean = model.simulate(experiment.profile, experiment.sampling_times, theta).outputs[:, indices]
    noise = rng.standard_normal(clean.shape) * np.sqrt(variance)[None, :]
    return Batch(experiment, clean + noise)


@known_fields
@dataclass(frozen=True)
class EstimationSettings:
    """Settings of :class:`Estimator`.

    Parameters
    ----------
    shooting : {"single", "multiple"}
        Single shooting (decision variables θ only, exact sensitivities of the
        model) or multiple shooting (also the scaled states at nodes on the
        profile's knots, with continuity constraints; more robust from a poor
        start, at the price of a larger NLP).
    knots_per_segment : int
        Multiple shooting: profile intervals per shooting segment.
    max_iterations : int
        IPOPT iteration limit.
    tolerance : float
        IPOPT convergence tolerance on the scaled problem, where one unit of δ
        is about one standard deviation: 1e-6 is far below the statistical
        error and above the integration noise of the criterion's gradient.
        IPOPT also stops at an "acceptable" point (100 × tolerance for three
        iterations) that the integration noise keeps from improving.
    identifiability_tolerance : float
        Relative eigenvalue threshold of :func:`~casadi_oed.nonlinear.fisher.identifiability`.
    integrator : IntegratorSettings
        Integrator used while estimating (tighter than a simulation needs: the
        criterion is only as smooth in θ as the integration is accurate, and a
        criterion noisier than its decrease near the optimum stalls the line
        search).
    """

    shooting: str = "single"
    knots_per_segment: int = 1
    max_iterations: int = 200
    tolerance: float = 1e-6
    identifiability_tolerance: float = 1e-10
    integrator: IntegratorSettings = field(
        default_factory=lambda: IntegratorSettings(abstol=1e-11, reltol=1e-11)
    )

    def __post_init__(self) -> None:
        if not isinstance(self.integrator, IntegratorSettings):
            raise InputTypeError("integrator must be an IntegratorSettings")
        if self.shooting not in ("single", "multiple"):
            raise InputError(f"shooting must be 'single' or 'multiple', got {self.shooting!r}")
        fraction = number_rule(lower=0, upper=1, lower_open=True, upper_open=True)
        check_fields(
            self,
            {
                "knots_per_segment": count(1),
                "max_iterations": count(1),
                "tolerance": fraction,
                "identifiability_tolerance": fraction,
            },
        )


class Estimator:
    """The estimation NLP of a model and a set of experiments, built once, solved per data set.

    Parameters
    ----------
    model : ODEModel
    experiments : sequence of BatchExperiment
        The batches' experiments (profiles, sampling, noise), in the order the
        measurements will be given to :meth:`fit`.
    settings : EstimationSettings, optional
    """

    def __init__(
        self,
        model: ODEModel,
        experiments: Sequence[BatchExperiment],
        settings: EstimationSettings | None = None,
    ) -> None:
        if not isinstance(model, ODEModel):
            raise InputTypeError(f"model must be an ODEModel, got {type(model).__name__}")
        experiments = (
            [experiments] if isinstance(experiments, BatchExperiment) else list(experiments)
        )
        if not experiments:
            raise InputError("experiments must contain at least one BatchExperiment")
        for index, experiment in enumerate(experiments):
            if not isinstance(experiment, BatchExperiment):
                raise InputTypeError(
                    f"experiments[{index}] must be a BatchExperiment, got "
                    f"{type(experiment).__name__}"
                )
        self.model = model
        self.experiments = experiments
        self.settings = as_optional(settings, "settings", EstimationSettings, EstimationSettings)
        self._model = settings_variant(model, self.settings.integrator)
        self._measured = [experiment.measured(model) for experiment in experiments]
        self._initial: dict[tuple[bytes, ...], Any] = {}
        self.n_data = sum(
            e.sampling_times.size * m[0].size
            for e, m in zip(experiments, self._measured, strict=True)
        )
        self._build()

    def _build(self) -> None:
        model, k = self._model, self.model.n_params
        delta = ca.MX.sym("delta", k)
        center, scale = ca.MX.sym("center", k), ca.MX.sym("scale", k)
        prior_theta, prior_root = ca.MX.sym("prior_theta", k), ca.MX.sym("prior_root", k, k)
        theta = center + scale * delta
        data, residuals, jacobians, nodes, gaps = [], [], [], [], []
        self._node_times: list[np.ndarray] = []
        for experiment, (indices, variance) in zip(self.experiments, self._measured, strict=True):
            weight = ca.DM(1.0 / np.sqrt(variance))
            measured = ca.MX.sym("y", indices.size, experiment.sampling_times.size)
            data.append(measured)
            picked = [int(i) for i in indices]
            times = experiment.sampling_times
            weights = ca.repmat(weight, 1, times.size)
            if self.settings.shooting == "multiple":
                y, experiment_nodes, experiment_gaps = self._shooting(experiment, theta)
                nodes.extend(experiment_nodes)
                gaps.extend(experiment_gaps)
                residuals.append(ca.vec((measured - y[picked, :]) * weights))
                continue
            # Objective, gradient and Gauss–Newton Hessian all come from the one
            # sensitivity simulation: exact derivatives, no adjoint, and a criterion
            # consistent with its gradient to the last digit (a separate plain
            # simulation differs by the integration error and stalls IPOPT's line
            # search near the optimum).
            y, dy = model.symbolic_samples(experiment.profile, times, theta, sensitivities=True)
            residuals.append(ca.vec((measured - y[picked, :]) * weights))
            sens = ca.reshape(dy, model.n_outputs, -1)  # rows: outputs; columns: (sample, θ_j)
            for sample in range(times.size):
                block = sens[picked, sample * k : (sample + 1) * k]
                jacobians.append(-ca.diag(weight) @ block)
        prior_residual = prior_root @ (theta - prior_theta)
        residual = ca.vertcat(*residuals, prior_residual)
        variables = ca.vertcat(delta, *nodes)
        constraints = ca.vertcat(*gaps) if gaps else ca.MX(0, 1)
        if self.settings.shooting == "multiple":
            # Derivatives through CasADi's forward sensitivities of the integrators
            # (with respect to θ and the node states alike).
            jacobian = ca.jacobian(residual, variables)
        else:
            jacobian = ca.vertcat(*jacobians, prior_root) @ ca.diag(scale)
        parameters = ca.vertcat(
            *[ca.vec(d) for d in data], center, scale, prior_theta, ca.vec(prior_root)
        )
        objective = 0.5 * ca.sumsqr(residual)
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", constraints.numel())
        gradient = ca.Function(
            "nlp_grad_f",
            [variables, parameters],
            [objective, jacobian.T @ residual],
            ["x", "p"],
            ["f", "grad_f_x"],
        )
        # Gauss–Newton: JᵀJ of the residuals; the continuity constraints'
        # curvature is left out (their linearisation carries the coupling).
        hessian = ca.Function(
            "nlp_hess_l",
            [variables, parameters, lam_f, lam_g],
            [ca.triu(lam_f * (jacobian.T @ jacobian))],
            ["x", "p", "lam_f", "lam_g"],
            ["triu_hess_gamma_x_x"],
        )
        options = {
            "hess_lag": hessian,
            "grad_f": gradient,
            # The multipliers of the parameters (the data) would need an adjoint
            # integration that nothing uses.
            "calc_lam_p": False,
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": self.settings.max_iterations,
            "ipopt.tol": self.settings.tolerance,
            "ipopt.acceptable_tol": 100 * self.settings.tolerance,
            "ipopt.acceptable_iter": 3,
        }
        problem = {"x": variables, "p": parameters, "f": objective, "g": constraints}
        self._solver = ca.nlpsol(f"{model.name}_estimation", "ipopt", problem, options)
        self._n_constraints = constraints.numel()

    def _shooting(self, experiment: BatchExperiment, theta: ca.MX) -> tuple[ca.MX, list, list]:
        """Outputs at the samples, node variables and continuity gaps of one batch.

        Nodes sit at every ``knots_per_segment``-th knot of the profile; each
        segment is integrated from its node's (scaled) state.
        """
        model, profile = self._model, experiment.profile
        knots = list(range(0, profile.times.size - 1, self.settings.knots_per_segment))
        knots.append(profile.times.size - 1)
        times = experiment.sampling_times
        self._node_times.append(profile.times[knots[1:-1]])
        z0, _ = model.initial_function(theta)
        state, outputs, nodes, gaps = z0, [], [], []
        at_start = times <= profile.times[0]
        if np.any(at_start):
            y0, _ = model.output_function(
                z0, ca.MX.zeros(model.n_states * model.n_params), ca.DM(profile.values[0]), theta
            )
            outputs.append(ca.repmat(y0, 1, int(at_start.sum())))
        for number, (first, last) in enumerate(itertools.pairwise(knots)):
            piece = profile.piece(first, last)
            inside = (times > piece.start) & (times <= piece.end)
            y, end = model.symbolic_segment(piece, times[inside], theta, state)
            outputs.append(y)
            if number < len(knots) - 2:
                node = ca.MX.sym(f"node_{number + 1}", model.n_states)
                nodes.append(node)
                gaps.append(end - node)
                state = node
        return ca.horzcat(*outputs), nodes, gaps

    def _initial_information(self, theta_init: np.ndarray, prior: Prior | None) -> Any:
        """The (identifiable) information at θ_init with the prior, which sets the scaling.

        Computed once per θ_init and prior: a Monte Carlo of fits from one start
        re-uses it (the same numbers; a start that is not identifiable raises each time).
        """
        key = (theta_init.tobytes(),)
        if prior is not None:
            key += (np.asarray(prior.theta).tobytes(), np.asarray(prior.information).tobytes())
        if key not in self._initial:
            model = self._model
            initial = fisher_information(model, self.experiments, theta_init, prior)
            check_identifiable(
                initial, model.parameter_names, self.settings.identifiability_tolerance, theta_init
            )
            if len(self._initial) >= 8:  # sequential rounds move θ_init: keep the cache small
                self._initial.pop(next(iter(self._initial)))
            self._initial[key] = initial
        return self._initial[key]

    def fit(
        self,
        measurements: Sequence[Any],
        theta_init: Any = None,
        prior: Prior | Estimate | None = None,
    ) -> Estimate:
        """Estimate θ from one measurement matrix per experiment.

        Parameters
        ----------
        measurements : sequence of array_like
            Rows per sampling time, columns per measured output, in the order
            of the experiments.
        theta_init : array_like, optional
            Starting point (the model's nominal θ by default).
        prior : Prior or Estimate, optional
            Gaussian prior (9.1), e.g. the previous batches' estimate.

        Returns
        -------
        Estimate
            θ̂, the covariance (9.2), the information; ``noise_variance`` is the
            weighted residual mean square (≈ 1 when the stated σ² are right).

        Raises
        ------
        NotInformativeError
            Before solving (at θ_init) or after (at θ̂), naming the parameter
            combinations the batches cannot separate.
        SolverError
            IPOPT did not succeed (its status is attached).
        IntegrationError
            The model cannot be integrated at θ_init.
        """
        model, k = self._model, self.model.n_params
        if len(measurements) != len(self.experiments):
            raise DimensionError(
                f"{len(measurements)} measurement sets for {len(self.experiments)} experiments"
            )
        data = []
        for experiment, values, (indices, _) in zip(
            self.experiments, measurements, self._measured, strict=True
        ):
            values = Batch(experiment, values).measurements
            if values.shape[1] != indices.size:
                raise DimensionError(
                    f"measurements have {values.shape[1]} columns, the experiment measures "
                    f"{indices.size} outputs"
                )
            data.append(values.T.ravel(order="F"))
        if isinstance(prior, Estimate):
            prior = Prior(prior.theta, prior.information)
        if prior is not None and not isinstance(prior, Prior):
            raise InputTypeError(f"prior must be a Prior or an Estimate, got {type(prior)}")
        theta_init = model.check_theta(theta_init, "theta_init")
        initial = self._initial_information(theta_init, prior)
        tolerance = self.settings.identifiability_tolerance
        scale = 1.0 / np.sqrt(np.diag(initial.information))
        prior_theta = np.zeros(k) if prior is None else prior.theta
        prior_root = np.zeros((k, k))
        if prior is not None:
            values, vectors = np.linalg.eigh(prior.information)
            prior_root = (vectors * np.sqrt(np.clip(values, 0.0, None))).T
        parameters = np.concatenate(
            [*data, theta_init, scale, prior_theta, prior_root.ravel(order="F")]
        )
        start = [np.zeros(k)]
        if self.settings.shooting == "multiple":
            # Nodes start on the simulation at θ_init (scaled states).
            for experiment, node_times in zip(self.experiments, self._node_times, strict=True):
                if node_times.size:
                    states = model.simulate(experiment.profile, node_times, theta_init).states
                    start.append((states / model.state_scale).ravel())
        zeros = np.zeros(self._n_constraints)
        try:
            result = self._solver(x0=np.concatenate(start), p=parameters, lbg=zeros, ubg=zeros)
        except RuntimeError as error:
            raise SolverError(
                f"IPOPT could not evaluate the estimation NLP of {model.name}: "
                f"{str(error).splitlines()[0] if str(error) else error!r}",
                solver="ipopt",
                status="evaluation_error",
            ) from error
        stats = self._solver.stats()
        if not stats["success"]:
            raise SolverError(
                f"IPOPT did not converge estimating {model.parameter_names} of {model.name}: "
                f"{stats['return_status']} after {stats.get('iter_count', '?')} iterations",
                solver="ipopt",
                status=str(stats["return_status"]),
            )
        delta = np.asarray(result["x"]).ravel()[:k]
        theta = theta_init + scale * delta
        information = fisher_information(model, self.experiments, theta, prior)
        check_identifiable(information, model.parameter_names, tolerance, theta)
        criterion = float(result["f"])
        data_criterion = criterion
        if prior is not None:
            offset = prior_root @ (theta - prior_theta)
            data_criterion -= 0.5 * float(offset @ offset)
        return Estimate(
            structure=self.model,
            theta=theta,
            covariance=information.covariance,
            noise_variance=2.0 * data_criterion / self.n_data,
            n_samples=self.n_data,
            iterations=int(stats.get("iter_count", 0)),
            information=information.information,
            metadata={
                "criterion": criterion,
                "solver_status": str(stats["return_status"]),
                "shooting": self.settings.shooting,
                "prior": prior is not None,
                "parameter_names": model.parameter_names,
            },
        )


def batch_list(batches: Any) -> list[Batch]:
    """``batches`` as a non-empty list of :class:`Batch` (one Batch is a list of one)."""
    if isinstance(batches, Batch):
        return [batches]
    if isinstance(batches, str | bytes) or not hasattr(batches, "__iter__"):
        raise InputTypeError(
            f"batches must be a Batch or a list of them, got {type(batches).__name__}"
        )
    batches = list(batches)
    if not batches:
        raise InputError("batches must hold at least one Batch, got none")
    if not all(isinstance(b, Batch) for b in batches):
        raise InputTypeError("batches must be Batch objects")
    return batches


def estimate(
    model: ODEModel,
    batches: Batch | Sequence[Batch],
    *,
    theta_init: Any = None,
    prior: Prior | Estimate | None = None,
    settings: EstimationSettings | None = None,
) -> Estimate:
    """Estimate θ from one or several batches at once (see :class:`Estimator`)."""
    batches = batch_list(batches)
    estimator = Estimator(model, [b.experiment for b in batches], settings)
    return estimator.fit([b.measurements for b in batches], theta_init=theta_init, prior=prior)
