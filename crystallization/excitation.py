"""Designed estimation experiments for the C6b kinetics: least costly vs D-optimal vs binary.

The least costly excitation (Bombois (2013), chapter 7, (7.4)–(7.7), for a nonlinear
model) of the cooling profile: the smallest deviation from the recipe,
J = ∫ (T − T_recipe)² dt, whose batch divides the variance of every growth
parameter by ``variance_divisor`` while keeping the solution supersaturated
(S ≥ ``min_supersaturation`` g/L; the kinetics use |S|). It is compared with
the D-optimal profile at ``budget_factor`` times that cost and with a random
binary sequence of ±``binary_amplitude`` K around the recipe, each scaled
(u_recipe + s (u − u_recipe), s up to the input bounds) to meet the same
requirement when it can (:func:`~casadi_oed.nonlinear.scaled_to_requirement`).

:func:`multilevel_excitation` is the finite-batch multilevel design
(:func:`~casadi_oed.nonlinear.batch_multilevel_design`) of the same recipe:
one offset level per hold, the candidates the level sequences that keep S ≥
``min_supersaturation`` (:func:`admissible_level_sequences`), p D-optimal over
them; :func:`multilevel_monte_carlo` compares its draws with a random sequence
of the same levels and length (uniform over the same admissible set, i.e. an
i.i.d. random sequence with the inadmissible draws rejected) by refitting the
kinetics on noisy batches.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from casadi_oed.checks import as_number
from casadi_oed.criteria import Criterion
from casadi_oed.errors import (
    InfeasibleDesignError,
    InputError,
    InputTypeError,
    NotInformativeError,
    SolverError,
)
from casadi_oed.nonlinear import (
    BatchExperiment,
    BatchMultilevelDesign,
    Estimator,
    ExperimentDesign,
    IntegrationError,
    ODEModel,
    PathConstraints,
    PiecewiseConstant,
    ProfileCost,
    RequiredInformation,
    batch_multilevel_design,
    design_experiment,
    excitation_cost,
    fisher_information,
    least_costly_experiment,
    scaled_to_requirement,
)
from casadi_oed.nonlinear.arguments import as_instance

from .estimation import c6b_experiment

__all__ = [
    "CleanBatch",
    "ExcitationStudy",
    "MultilevelComparison",
    "MultilevelExcitation",
    "admissible_level_sequences",
    "admissible_sequences",
    "excitation_study",
    "multilevel_criteria",
    "multilevel_excitation",
    "multilevel_monte_carlo",
]


@dataclass(frozen=True)
class ExcitationStudy:
    """The three excitations of one requirement.

    Attributes
    ----------
    required : RequiredInformation
    least_costly : ExperimentDesign
    d_optimal : ExperimentDesign
        At ``budget_factor`` × the least costly cost.
    d_optimal_scaled_cost : float or None
        Cost of the D-optimal profile scaled to just meet the requirement
        (None: no scaling within the input bounds meets it).
    binary_cost : float
        Cost of the binary sequence as drawn.
    binary_scaled_cost : float or None
        The same after scaling to the requirement (None: cannot meet it within
        the input bounds, or the scaled profile undersaturates and the
        integration fails).
    binary_profile : PiecewiseConstant or None
        The binary sequence as drawn.
    """

    required: RequiredInformation
    least_costly: ExperimentDesign
    d_optimal: ExperimentDesign
    d_optimal_scaled_cost: float | None
    binary_cost: float
    binary_scaled_cost: float | None
    binary_profile: PiecewiseConstant | None = None


def excitation_study(
    model: ODEModel,
    recipe: PiecewiseConstant,
    *,
    rng: np.random.Generator,
    variance_divisor: float = 2.0,
    start_amplitude: float = 2.0,
    binary_amplitude: float = 10.0,
    budget_factor: float = 2.0,
    min_supersaturation: float = 0.5,
) -> ExcitationStudy:
    """Least costly, D-optimal and binary excitations of a C6b recipe (see the module).

    Parameters
    ----------
    model : ODEModel
        A C6b model (:func:`crystallization.c6b_model`) with the kinetics to
        estimate free, e.g. ``fixed=["ka", "kb", "kc", "kd", "k1", "kg"]``.
    recipe : PiecewiseConstant
        The nominal temperature holds (°C); the designs keep its knots.
    rng : numpy.random.Generator
        Draws the binary start of the designs (±``start_amplitude``) and the
        binary sequence.
    """
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    as_instance(model, "model", ODEModel)
    as_instance(recipe, "recipe", PiecewiseConstant)
    variance_divisor = as_number(variance_divisor, "variance_divisor", lower=1, lower_open=True)
    budget_factor = as_number(budget_factor, "budget_factor", lower=0, lower_open=True)
    start_amplitude = as_number(start_amplitude, "start_amplitude", lower=0)
    binary_amplitude = as_number(binary_amplitude, "binary_amplitude", lower=0)
    min_supersaturation = as_number(min_supersaturation, "min_supersaturation")
    nominal = fisher_information(model, c6b_experiment(recipe)).information
    required = RequiredInformation(variances=np.diag(np.linalg.inv(nominal)) / variance_divisor)
    cost = ProfileCost(recipe)
    constraints = PathConstraints(output_bounds={"S": (min_supersaturation, np.inf)})
    signs = rng.choice([-1.0, 1.0], recipe.values.shape)
    start = c6b_experiment(recipe.with_values(recipe.values + start_amplitude * signs))
    least_costly = least_costly_experiment(model, start, required, cost, constraints=constraints)
    d_optimal = design_experiment(
        model,
        start,
        criterion="D",
        cost=cost,
        budget=budget_factor * least_costly.cost,
        constraints=constraints,
    )
    binary = recipe.with_values(
        recipe.values + binary_amplitude * rng.choice([-1.0, 1.0], recipe.values.shape)
    )

    def scaled_cost(experiment_profile: PiecewiseConstant) -> float | None:
        try:
            profile, _ = scaled_to_requirement(
                model, start.with_profile(experiment_profile), recipe, required
            )
        except (InfeasibleDesignError, IntegrationError):
            # Not within the input bounds (or the scaled profile dissolves the crystals).
            return None
        return excitation_cost(model, start.with_profile(profile), cost)

    return ExcitationStudy(
        required=required,
        least_costly=least_costly,
        d_optimal=d_optimal,
        d_optimal_scaled_cost=scaled_cost(d_optimal.profile),
        binary_cost=excitation_cost(model, start.with_profile(binary), cost),
        binary_scaled_cost=scaled_cost(binary),
        binary_profile=binary,
    )


def admissible_level_sequences(
    model: ODEModel,
    recipe: PiecewiseConstant,
    levels: Any,
    *,
    min_supersaturation: float = 0.5,
) -> np.ndarray:
    """The level sequences recipe + (one level per hold) that keep S ≥ S_min.

    One of the mⁿ sequences (m levels, n holds of the recipe) is admissible
    when it stays within the input bounds, integrates, and keeps S ≥
    ``min_supersaturation`` at every minute (the path constraint of the least
    costly design). The sequences are simulated as a tree of their prefixes:
    the integrator restarts at every hold (as :meth:`ODEModel.simulate` does
    for a piecewise constant input), so the sequences that share their first
    holds share those integrations, and a prefix that fails ends its subtree.

    Returns
    -------
    numpy.ndarray, shape (admissible, n)
        The offsets of the admissible sequences, in lexicographic order of the
        level indices.
    """
    levels = np.asarray(levels, dtype=float).ravel()
    if levels.size < 2 or not np.all(np.isfinite(levels)):
        raise InputError(f"levels must hold at least 2 finite values, got {levels}")
    times = np.arange(1.0, recipe.times[-1] + 1e-9, 1.0)
    holds = [
        _hold_supersaturation(model, recipe, index, times) for index in range(len(recipe.values))
    ]
    lower, upper = model.input_bounds
    admissible: list[tuple[float, ...]] = []

    def extend(prefix: tuple[float, ...], state: np.ndarray) -> None:
        if len(prefix) == len(holds):
            admissible.append(prefix)
            return
        for level in levels:
            value = recipe.values[len(prefix)] + level
            if np.any((value < lower) | (value > upper)):
                continue  # outside the input bounds (simulate's InputError)
            reached = holds[len(prefix)](state, value)
            if reached is not None and reached[1].min(initial=np.inf) >= min_supersaturation:
                extend((*prefix, float(level)), reached[0])

    extend((), np.asarray(model.initial_function(model.nominal_theta)[0]).ravel())
    return np.array(admissible, dtype=float).reshape(-1, recipe.values.shape[0])


def _hold_supersaturation(
    model: ODEModel, recipe: PiecewiseConstant, index: int, times: np.ndarray
) -> Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray] | None]:
    """(z at the hold's start, its value) ↦ (z at its end, S at the samples inside), or None.

    The model's own integrator of the hold (:meth:`ODEModel.trajectory_function`
    on the one-hold profile, samples in (start, end] as output times) at the
    nominal θ; None when it fails or does not stay finite (the |S| kinetics
    past saturation blow up), without locating the failure as simulate does.
    """
    piece = recipe.piece(index, index + 1)
    inside = times[(times > piece.times[0]) & (times <= piece.times[-1])]
    grid = np.union1d(piece.times, inside)
    positions = np.searchsorted(grid, inside)
    trajectory = model.trajectory_function(piece, grid)
    theta = model.nominal_theta
    outputs = model.output_function.map(max(inside.size, 1))
    no_sensitivities = np.zeros((model.n_states * model.n_params, max(inside.size, 1)))
    row = list(model.output_names).index("S")
    steps = grid.size - 1

    def step(state: np.ndarray, value: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        held = np.tile(np.reshape(value, (-1, 1)), (1, steps))
        try:
            columns = np.asarray(trajectory(state, theta, held, held))
        except RuntimeError:
            return None
        if not np.all(np.isfinite(columns)):
            return None
        if inside.size == 0:
            return columns[:, -1], np.zeros(0)
        sampled = np.column_stack([state, columns])[:, positions]
        inputs = np.tile(np.reshape(value, (-1, 1)), (1, inside.size))
        y = np.asarray(outputs(sampled, no_sensitivities, inputs, theta)[0])
        return columns[:, -1], y[row]

    return step


def admissible_sequences(
    model: ODEModel,
    recipe: PiecewiseConstant,
    levels: Any,
    *,
    min_supersaturation: float = 0.5,
) -> tuple[int, int]:
    """How many of the level sequences recipe + (one level per hold) keep S ≥ S_min.

    The count of :func:`admissible_level_sequences`. This is the test a
    stationary multilevel excitation (Forgione et al. 2014) or a random
    sequence of these levels would have to pass: their realisations are drawn
    without any path constraint.

    Returns
    -------
    admissible, total : int
    """
    sequences = admissible_level_sequences(
        model, recipe, levels, min_supersaturation=min_supersaturation
    )
    levels = np.asarray(levels, dtype=float).ravel()
    return int(sequences.shape[0]), int(levels.size ** recipe.values.shape[0])


@dataclass(frozen=True)
class MultilevelExcitation:
    """The finite-batch multilevel design of a C6b recipe.

    Attributes
    ----------
    recipe : PiecewiseConstant
    levels : numpy.ndarray, shape (m,)
        The offsets (K) one hold may take around the recipe.
    offsets : numpy.ndarray, shape (S, n)
        The admissible sequences (S ≥ S_min along the batch), one row each.
    design : BatchMultilevelDesign
        p over those rows; ``design.experiments[i]`` is the batch of row i.
    """

    recipe: PiecewiseConstant
    levels: np.ndarray
    offsets: np.ndarray
    design: BatchMultilevelDesign

    def profile(self, index: int) -> PiecewiseConstant:
        """The temperature holds of candidate ``index``: recipe + its offsets."""
        return self.recipe.with_values(self.recipe.values + self.offsets[index][:, None])


def multilevel_excitation(
    model: ODEModel,
    recipe: PiecewiseConstant,
    levels: Any,
    *,
    min_supersaturation: float = 0.5,
) -> MultilevelExcitation:
    """D-optimal probabilities over the admissible level sequences of a C6b recipe.

    Parameters
    ----------
    model : ODEModel
        A C6b model with the kinetics to estimate free (as for
        :func:`excitation_study`).
    recipe : PiecewiseConstant
        The nominal temperature holds (°C).
    levels : array_like
        The offsets (K) of each hold around the recipe, e.g. (−2, 2).
    min_supersaturation : float
        S_min (g/L) of the path constraint the candidates must keep.

    Raises
    ------
    InfeasibleDesignError
        No sequence of these levels keeps S ≥ ``min_supersaturation``
        (``constraint="min_supersaturation"``).
    """
    offsets = admissible_level_sequences(
        model, recipe, levels, min_supersaturation=min_supersaturation
    )
    if offsets.shape[0] == 0:
        raise InfeasibleDesignError(
            f"no sequence of the levels {np.ravel(levels)} around the recipe keeps "
            f"S >= min_supersaturation = {min_supersaturation} g/L",
            "min_supersaturation",
        )
    experiments = [
        c6b_experiment(recipe.with_values(recipe.values + row[:, None])) for row in offsets
    ]
    return MultilevelExcitation(
        recipe=recipe,
        levels=np.asarray(levels, dtype=float).ravel(),
        offsets=offsets,
        design=batch_multilevel_design(model, experiments),
    )


@dataclass(frozen=True)
class MultilevelComparison:
    """Monte Carlo of the designed draws against the random sequence (one batch per run).

    Attributes
    ----------
    designed_estimates, random_estimates : numpy.ndarray, shape (runs, k)
        θ̂ − θ_true of the converged refits.
    designed_indices, random_indices : numpy.ndarray of int
        The candidate drawn in each run.
    designed_covariance, random_covariance : numpy.ndarray, shape (k, k)
        Sample covariances of the estimates.
    designed_prediction, random_prediction : numpy.ndarray, shape (k, k)
        Σ_s p(s) I(s)⁻¹: the asymptotic covariance of one batch drawn from p
        (resp. uniformly), the mixture of the candidates' covariances.
    designed_information_bound, random_information_bound : numpy.ndarray
        M(p)⁻¹ (resp. the uniform mean information's inverse): the per-batch
        covariance of many batches drawn from p, the criterion of the design;
        below the mixture by Jensen's inequality.
    failures : int
        Refits that did not converge (left out).
    """

    designed_estimates: np.ndarray
    random_estimates: np.ndarray
    designed_indices: np.ndarray
    random_indices: np.ndarray
    designed_covariance: np.ndarray
    random_covariance: np.ndarray
    designed_prediction: np.ndarray
    random_prediction: np.ndarray
    designed_information_bound: np.ndarray
    random_information_bound: np.ndarray
    failures: int

    def log_det_standard_error(self) -> float:
        """≈ SE of log det of a k×k sample covariance from the runs: sqrt(2k / (N − 1))."""
        runs = min(self.designed_estimates.shape[0], self.random_estimates.shape[0])
        return float(np.sqrt(2 * self.designed_estimates.shape[1] / (runs - 1)))


class CleanBatch:
    """The noise-free measurements of one experiment at θ, simulated once, noised per draw.

    :meth:`noisy` is :func:`~casadi_oed.nonlinear.simulate_batch`'s measurements
    (the same draws of ``rng``) without simulating the model again: a Monte
    Carlo that draws the same candidate many times integrates it once.

    Parameters
    ----------
    model : ODEModel
    experiment : BatchExperiment
    theta : array_like, optional
        θ of the model (nominal by default).
    """

    def __init__(self, model: ODEModel, experiment: BatchExperiment, theta: Any = None) -> None:
        as_instance(model, "model", ODEModel)
        as_instance(experiment, "experiment", BatchExperiment)
        indices, variance = experiment.measured(model)
        trajectory = model.simulate(experiment.profile, experiment.sampling_times, theta)
        self.clean = trajectory.outputs[:, indices]
        self.deviation = np.sqrt(variance)[None, :]

    def noisy(self, rng: np.random.Generator) -> np.ndarray:
        """Clean measurements plus one draw of the Gaussian noise (rows: samples)."""
        if not isinstance(rng, np.random.Generator):
            raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        return self.clean + rng.standard_normal(self.clean.shape) * self.deviation


def multilevel_monte_carlo(
    model: ODEModel,
    excitation: MultilevelExcitation,
    runs: int,
    *,
    rng: np.random.Generator,
    theta: Any = None,
) -> MultilevelComparison:
    """Refit the kinetics on ``runs`` noisy batches drawn from p and ``runs`` drawn uniformly.

    Each run draws one admissible sequence (from the design's p, resp.
    uniformly: a random sequence of the same levels and length with the
    inadmissible draws rejected), simulates its batch on the model at θ with
    the C6b measurement noise (:data:`~crystallization.estimation.C6B_NOISE_VARIANCE`)
    and refits the free kinetics by maximum likelihood
    (:class:`~casadi_oed.nonlinear.Estimator`, the NLP of
    :func:`~casadi_oed.nonlinear.estimate`, built once per candidate).
    """
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if not isinstance(runs, int | np.integer) or runs < 5:
        raise InputError(f"runs must be an integer >= 5, got {runs}")
    design = excitation.design
    truth = model.check_theta(theta)
    estimators: dict[int, Estimator] = {}
    batches: dict[int, CleanBatch] = {}
    failures = 0

    def refits(uniform: bool) -> tuple[np.ndarray, np.ndarray]:
        nonlocal failures
        errors, indices = [], []
        for _ in range(runs):
            index = design.draw(rng, uniform=uniform)
            experiment = design.experiments[index]
            if index not in estimators:
                estimators[index] = Estimator(model, [experiment])
                batches[index] = CleanBatch(model, experiment, truth)
            measurements = batches[index].noisy(rng)
            try:
                fit = estimators[index].fit([measurements], theta_init=truth)
            except (SolverError, NotInformativeError):
                # A refit IPOPT does not finish is left out and counted, not retried.
                failures += 1
                continue
            errors.append(fit.theta - truth)
            indices.append(index)
        return np.array(errors), np.array(indices, dtype=int)

    designed, designed_indices = refits(uniform=False)
    random, random_indices = refits(uniform=True)
    inverses = np.linalg.inv(design.informations)
    return MultilevelComparison(
        designed_estimates=designed,
        random_estimates=random,
        designed_indices=designed_indices,
        random_indices=random_indices,
        designed_covariance=np.cov(designed.T),
        random_covariance=np.cov(random.T),
        designed_prediction=np.einsum("s,sjk->jk", design.probabilities, inverses),
        random_prediction=inverses.mean(axis=0),
        designed_information_bound=np.linalg.inv(design.information),
        random_information_bound=np.linalg.inv(design.uniform_information),
        failures=failures,
    )


def _log_det(matrix: np.ndarray) -> float:
    return float(np.linalg.slogdet(matrix)[1])


def multilevel_criteria(
    multilevel: MultilevelExcitation,
    comparison: MultilevelComparison,
    admissible: dict[float, tuple[int, int]],
    amplitude: float,
) -> list[Criterion]:
    """The finite-batch multilevel design against the random sequence, judged and measured.

    Parameters
    ----------
    multilevel : MultilevelExcitation
        The design of :func:`multilevel_excitation` with levels recipe ± ``amplitude``.
    comparison : MultilevelComparison
        Its Monte Carlo refits (:func:`multilevel_monte_carlo`).
    admissible : dict of float to (int, int)
        Per δ [K], the admissible sequences of recipe ± δ and their number.
    amplitude : float
        δ [K] of the design's levels.

    Returns
    -------
    list of Criterion
        D-optimality (Kiefer–Wolfowitz), the Monte Carlo det against the random
        sequence's, the agreement with the predicted covariances, then the
        design's support as a measurement.
    """
    design = multilevel.design
    k = design.information.shape[0]
    error = comparison.log_det_standard_error()
    designed, random = comparison.designed_covariance, comparison.random_covariance
    det_ratio = np.exp(_log_det(designed) - _log_det(random))
    trace_ratio = np.trace(designed) / np.trace(random)
    mixture = np.exp(
        _log_det(comparison.designed_prediction) - _log_det(comparison.random_prediction)
    )
    bound = np.exp(
        _log_det(comparison.designed_information_bound)
        - _log_det(comparison.random_information_bound)
    )
    sensitivities = design.sensitivities()
    agree = [
        abs(_log_det(sample) - _log_det(predicted)) < 3 * error
        for sample, predicted in (
            (designed, comparison.designed_prediction),
            (random, comparison.random_prediction),
        )
    ]
    runs = comparison.designed_estimates.shape[0], comparison.random_estimates.shape[0]
    support = np.flatnonzero(design.probabilities > 1e-3)
    return [
        Criterion(
            "multilevel design is D-optimal over the admissible sequences "
            f"(Kiefer–Wolfowitz: max tr(M⁻¹ I(s)) ≤ k = {k})",
            bool(sensitivities.max() <= k * (1 + 1e-5)),
            f"max {sensitivities.max():.6f} over {sensitivities.size} admissible sequences "
            f"(recipe ± {amplitude:g} K per hold; "
            + ", ".join(f"{a}/{t} for δ = {d:g} K" for d, (a, t) in admissible.items())
            + " keep S ≥ 0.5 g/L)",
        ),
        Criterion(
            "multilevel design: Monte Carlo det of the covariance below the random sequence's",
            bool(det_ratio < 1),
            f"{runs[0]} / {runs[1]} refits: det {np.linalg.det(designed):.2e} vs "
            f"{np.linalg.det(random):.2e} (× {det_ratio:.2f}, reduction "
            f"{100 * (1 - det_ratio):.0f} %, SE of each log det {error:.2f}); trace "
            f"{np.trace(designed):.2e} vs {np.trace(random):.2e} (× {trace_ratio:.2f}, "
            f"reduction {100 * (1 - trace_ratio):.0f} %); predicted det × "
            f"{mixture:.2f} (Σ p I⁻¹), × {bound:.2f}"
            " (M(p)⁻¹ vs the uniform mean information's inverse)",
        ),
        Criterion(
            "multilevel Monte Carlo covariances match the prediction Σ p I(s)⁻¹ "
            "(log det within 3 SE)",
            all(agree),
            f"log det designed {_log_det(designed):.2f} vs "
            f"{_log_det(comparison.designed_prediction):.2f}, random {_log_det(random):.2f} vs "
            f"{_log_det(comparison.random_prediction):.2f} "
            f"(3 SE = {3 * error:.2f})",
        ),
        Criterion(
            "multilevel design's support",
            None,
            ", ".join(
                f"recipe + ({', '.join(f'{o:+g}' for o in multilevel.offsets[i])}) K "
                f"p = {design.probabilities[i]:.3f}"
                for i in support
            )
            + f"; refits that failed {comparison.failures}",
        ),
    ]
