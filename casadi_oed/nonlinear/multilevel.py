"""Multilevel excitation for nonlinear models (Forgione, Bombois, Van den Hof, Hjalmarsson 2014).

The input takes one of m levels and is held for a time T (a "hold"). It is
modelled as a stationary Markov chain of order n − 1 over the levels, so the
design variables are the probabilities p(s) of the mⁿ length-n level
subsequences s, constrained to a stationary distribution:

    p(s) ≥ 0,   Σ_s p(s) = 1,   Σ_l p(r, l) = Σ_l p(l, r)  for every (n − 1)-prefix r.

For a model whose memory is (about) n holds, a hold preceded by the levels s
contributes the information I(s) — the information of the samples in the last
hold of a simulation of s from the model's initial state — and N holds carry
N Σ_s p(s) I(s). This is linear in p, so maximising log det of it over the
polytope above is a convex problem, solved here with cvxpy and Clarabel (in
coordinates whitened by the information of the uniform distribution, i.e. an
independent random multilevel sequence, to keep the cone program well scaled).
The design is realised as an input sequence by drawing the chain: the next
level given the last n − 1 ones has probability p(r, l) / Σ_l' p(r, l').

A batch is not stationary: it starts from one state and its holds are not
interchangeable. :func:`batch_multilevel_design` is the finite-batch form:
the subsequence length equals the batch, so s is a whole batch's level
sequence, the candidates are whichever whole-batch experiments the caller
admits (e.g. only those meeting a path constraint), I(s) is the information of
the whole batch, and the stationarity constraints are void (there is no
(n − 1)-prefix shared by two holds of a chain). What remains is the convex
D-optimal design over a finite set of candidate experiments (Bombois (2013), chapter 6,
(6.7) for the information of each, summed over batches as in (9.2)).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import as_count, as_flag, as_float_array, as_number
from ..errors import InputError, InputTypeError, SolverError
from ..experiment import Experiment
from ..identification import Estimate
from .fisher import BatchExperiment, fisher_information
from .ode import ODEModel
from .profiles import PiecewiseConstant

__all__ = [
    "BatchMultilevelDesign",
    "MultilevelDesign",
    "batch_multilevel_design",
    "multilevel_design",
    "subsequence_information",
]


def _subsequences(n_levels: int, order: int) -> np.ndarray:
    return np.array(list(itertools.product(range(n_levels), repeat=order)), dtype=int)


def _stationarity(m: int, n: int) -> Any:
    def constraints(probability: cp.Variable) -> list[Any]:
        # The first n − 1 levels and the last n − 1 are equally distributed.
        joint = cp.reshape(probability, (m ** (n - 1), m), order="C")
        last = cp.reshape(probability, (m, m ** (n - 1)), order="C")
        return [cp.sum(joint, axis=1) == cp.sum(last, axis=0)]

    return constraints


def _d_optimal_probabilities(informations: np.ndarray, extra: Any, what: str) -> np.ndarray:
    """argmax log det Σ p(s) I(s) over the simplex (and ``extra(p)`` constraints)."""
    uniform = informations.mean(axis=0)
    values, vectors = np.linalg.eigh(0.5 * (uniform + uniform.T))
    if values.min() <= 1e-12 * values.max():
        raise InputError(
            "the candidates do not excite every parameter even at random (the uniform "
            "distribution's information is singular); add levels or lengthen the hold"
        )
    # Whitened by the uniform design's information: the cone program is then
    # well scaled whatever the units of θ (the optimum p is unchanged).
    whitening = vectors / np.sqrt(values)
    whitened = np.einsum("ji,sjk,kl->sil", whitening, informations, whitening)
    probability = cp.Variable(informations.shape[0], nonneg=True)
    constraints = [cp.sum(probability) == 1]
    if extra is not None:
        constraints.extend(extra(probability))
    information = sum(probability[i] * whitened[i] for i in range(informations.shape[0]))
    problem = cp.Problem(cp.Maximize(cp.log_det(0.5 * (information + information.T))), constraints)
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.SolverError as error:
        raise SolverError(f"Clarabel failed on {what}: {error}", "clarabel", "error") from error
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or probability.value is None:
        raise SolverError(
            f"Clarabel did not solve {what}: {problem.status}", "clarabel", str(problem.status)
        )
    p = np.clip(probability.value, 0.0, None)
    return p / p.sum()


def subsequence_information(
    model: ODEModel,
    levels: Any,
    order: int,
    hold: float,
    sampling_interval: float,
    noise_variance: Any,
    *,
    outputs: Sequence[str] | None = None,
    theta: Any = None,
) -> tuple[np.ndarray, np.ndarray]:
    """I(s) for every length-``order`` subsequence s of the levels.

    Each subsequence is simulated from the model's initial state, one hold per
    level; I(s) is the information of the samples (every ``sampling_interval``)
    inside the last hold.

    Returns
    -------
    subsequences : numpy.ndarray of int, shape (mⁿ, n)
        Level indices, in lexicographic order.
    informations : numpy.ndarray, shape (mⁿ, k, k)
    """
    if not isinstance(model, ODEModel):
        raise InputTypeError(f"model must be an ODEModel, got {type(model).__name__}")
    levels = as_float_array(levels, "levels")
    order = as_count(order, "order", 1)
    if levels.size < 2:
        raise InputError("a multilevel design needs at least 2 levels and order >= 1")
    if np.unique(levels).size != levels.size:
        raise InputError(f"levels must be distinct, got {levels.tolist()}")
    hold = as_number(hold, "hold", lower=0, lower_open=True)
    sampling_interval = as_number(
        sampling_interval, "sampling_interval", lower=0, upper=hold, lower_open=True
    )
    subsequences = _subsequences(levels.size, order)
    edges = np.arange(order + 1) * float(hold)
    samples = np.arange(edges[-2] + sampling_interval, edges[-1] + 1e-9 * hold, sampling_interval)
    informations = []
    for sequence in subsequences:
        profile = PiecewiseConstant(edges, levels[sequence])
        experiment = BatchExperiment(profile, samples, noise_variance, outputs)
        informations.append(fisher_information(model, experiment, theta).information)
    return subsequences, np.array(informations)


@dataclass(frozen=True)
class MultilevelDesign:
    """The optimal stationary distribution of level subsequences and how to realise it.

    Attributes
    ----------
    levels : numpy.ndarray, shape (m,)
    order : int
        n, the subsequence length (Markov chain of order n − 1).
    hold : float
        T, how long each level is held.
    subsequences : numpy.ndarray of int, shape (mⁿ, n)
    probabilities : numpy.ndarray, shape (mⁿ,)
        p(s).
    information_per_hold : numpy.ndarray, shape (k, k)
        Σ_s p(s) I(s).
    uniform_information_per_hold : numpy.ndarray, shape (k, k)
        The same for the uniform distribution (an i.i.d. random multilevel
        sequence), for comparison.
    """

    levels: np.ndarray
    order: int
    hold: float
    subsequences: np.ndarray
    probabilities: np.ndarray
    information_per_hold: np.ndarray
    uniform_information_per_hold: np.ndarray

    def transition_probabilities(self) -> np.ndarray:
        """P(next level | last n − 1 levels), shape (m^(n−1), m), rows in lexicographic order.

        Prefixes the chain never visits get the uniform row.
        """
        m = self.levels.size
        joint = self.probabilities.reshape(m ** (self.order - 1), m)
        totals = joint.sum(axis=1, keepdims=True)
        uniform = np.full_like(joint, 1.0 / m)
        with np.errstate(invalid="ignore", divide="ignore"):
            rows = np.where(totals > 1e-12, joint / np.where(totals > 0, totals, 1.0), uniform)
        return rows / rows.sum(axis=1, keepdims=True)

    def realize(
        self, n_holds: int, *, rng: np.random.Generator, start: float = 0.0
    ) -> PiecewiseConstant:
        """A piecewise constant input of ``n_holds`` holds drawn from the designed chain."""
        if not isinstance(rng, np.random.Generator):
            raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        n_holds = as_count(n_holds, "n_holds", 1)
        start = as_number(start, "start")
        if n_holds < self.order:
            raise InputError(f"n_holds must be >= order = {self.order}, got {n_holds}")
        m, n = self.levels.size, self.order
        indices = list(self.subsequences[rng.choice(self.probabilities.size, p=self.probabilities)])
        transitions = self.transition_probabilities()
        while len(indices) < n_holds:
            prefix = 0
            for level in indices[len(indices) - (n - 1) :] if n > 1 else []:
                prefix = prefix * m + level
            indices.append(int(rng.choice(m, p=transitions[prefix])))
        edges = start + np.arange(n_holds + 1) * self.hold
        return PiecewiseConstant(edges, self.levels[np.array(indices)])


def multilevel_design(
    model: ODEModel,
    levels: Any,
    order: int,
    hold: float,
    sampling_interval: float,
    noise_variance: Any,
    *,
    outputs: Sequence[str] | None = None,
    theta: Any = None,
) -> MultilevelDesign:
    """The D-optimal stationary distribution of length-``order`` level subsequences.

    Parameters
    ----------
    model : ODEModel
        Its initial state should be the operating point the excitation starts
        from; its memory should be about ``order`` holds.
    levels : array_like
        The m input levels.
    order : int
        n: subsequences of n holds (a Markov chain of order n − 1).
    hold : float
        T, the hold length (model time units).
    sampling_interval : float
        Time between samples.
    noise_variance : float or array_like
        Of the measured outputs.
    outputs : sequence of str, optional
        Measured outputs (all by default).
    theta : array_like, optional
        Nominal θ.

    Raises
    ------
    SolverError
        Clarabel did not solve the convex program.
    """
    levels = as_float_array(levels, "levels")
    order = as_count(order, "order", 1)
    subsequences, informations = subsequence_information(
        model, levels, order, hold, sampling_interval, noise_variance, outputs=outputs, theta=theta
    )
    m, n = levels.size, order
    p = _d_optimal_probabilities(
        informations, _stationarity(m, n) if n > 1 else None, "the multilevel design"
    )
    uniform = informations.mean(axis=0)
    return MultilevelDesign(
        levels=levels,
        order=int(order),
        hold=float(hold),
        subsequences=subsequences,
        probabilities=p,
        information_per_hold=np.einsum("s,sjk->jk", p, informations),
        uniform_information_per_hold=uniform,
    )


@dataclass(frozen=True)
class BatchMultilevelDesign:
    """The D-optimal probabilities of whole-batch candidate experiments.

    Attributes
    ----------
    experiments : tuple of BatchExperiment
        The candidates s (e.g. the admissible level sequences of a batch).
    informations : numpy.ndarray, shape (S, k, k)
        I(s), the information (6.7) of one batch run with candidate s.
    probabilities : numpy.ndarray, shape (S,)
        p(s).
    information : numpy.ndarray, shape (k, k)
        M(p) = Σ_s p(s) I(s), the expected information of one batch; N batches
        drawn from p carry about N M(p).
    uniform_information : numpy.ndarray, shape (k, k)
        M of the uniform p: a random sequence of the same levels and length,
        drawn uniformly from the same candidates.
    """

    experiments: tuple[BatchExperiment, ...]
    informations: np.ndarray
    probabilities: np.ndarray
    information: np.ndarray
    uniform_information: np.ndarray

    def sensitivities(self) -> np.ndarray:
        """tr(M(p)⁻¹ I(s)) per candidate: ≤ k, with equality on the support, at the optimum.

        The Kiefer–Wolfowitz condition of D-optimality (the directional
        derivative of log det M towards candidate s is tr(M⁻¹ I(s)) − k ≤ 0).
        """
        return np.einsum("jk,skj->s", np.linalg.inv(self.information), self.informations)

    def draw(self, rng: np.random.Generator, *, uniform: bool = False) -> int:
        """The index of one candidate drawn from p (or uniformly, for the random sequence)."""
        if not isinstance(rng, np.random.Generator):
            raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        uniform = as_flag(uniform, "uniform")
        size = self.probabilities.size
        return int(rng.integers(size) if uniform else rng.choice(size, p=self.probabilities))


def _model_and_theta(experiment: Any) -> tuple[ODEModel, Any]:
    """The ODE model and θ of an Experiment, an Estimate or the model itself (nominal θ)."""
    if isinstance(experiment, Experiment):
        model, theta = experiment.model, experiment.theta
    elif isinstance(experiment, Estimate):
        model, theta = experiment.structure, experiment.theta
    else:
        model, theta = experiment, None
    if not isinstance(model, ODEModel):
        raise InputTypeError(
            f"experiment must be an Experiment or Estimate of an ODEModel, or an ODEModel, "
            f"got {type(model).__name__}"
        )
    return model, theta


def batch_multilevel_design(
    experiment: Experiment | Estimate | ODEModel, candidates: Sequence[BatchExperiment]
) -> BatchMultilevelDesign:
    """The finite-batch multilevel design: D-optimal p over whole-batch candidates.

    Forgione et al.'s convex design (Bombois (2013), reference CS.03) with the
    subsequence length equal to the batch (see the module): maximise
    log det Σ_s p(s) I(s) over p ≥ 0, Σ p = 1, with no stationarity
    constraint (it is void for a single batch). The optimum satisfies the
    Kiefer–Wolfowitz condition (:meth:`BatchMultilevelDesign.sensitivities`);
    it may put all its mass on one candidate, the best single batch.

    Parameters
    ----------
    experiment : Experiment, Estimate or ODEModel
        The model and the θ designed for: an :class:`~casadi_oed.Experiment` of
        an ODE model (its θ), an :class:`~casadi_oed.Estimate` of one (θ̂) or
        the model itself (its nominal θ). Each candidate batch carries its own
        sampling times and noise variance, so those of an Experiment are not used.
    candidates : sequence of BatchExperiment
        The candidate batches (their profiles the level sequences), already
        restricted to those the process admits.

    Raises
    ------
    InputTypeError
        ``experiment`` does not hold an ODEModel.
    InputError
        ``candidates`` is empty, or the candidates' uniform mixture leaves a
        parameter unexcited.
    SolverError
        Clarabel did not solve the convex program.
    """
    model, theta = _model_and_theta(experiment)
    if isinstance(candidates, str | bytes) or not hasattr(candidates, "__iter__"):
        raise InputTypeError(
            f"candidates must be a list of BatchExperiment, got {type(candidates).__name__}"
        )
    experiments = tuple(candidates)
    if not experiments:
        raise InputError("candidates must hold at least one candidate BatchExperiment")
    for candidate in experiments:
        if not isinstance(candidate, BatchExperiment):
            raise InputTypeError(
                f"candidates must hold BatchExperiment, got {type(candidate).__name__}"
            )
    informations = np.array(
        [fisher_information(model, candidate, theta).information for candidate in experiments]
    )
    p = _d_optimal_probabilities(informations, None, "the batch multilevel design")
    return BatchMultilevelDesign(
        experiments=experiments,
        informations=informations,
        probabilities=p,
        information=np.einsum("s,sjk->jk", p, informations),
        uniform_information=informations.mean(axis=0),
    )
