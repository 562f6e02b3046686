"""Global starts for nonlinear experiment design: a Latin hypercube of local optima.

The design NLP of :func:`~casadi_oed.nonlinear.optimal.optimal_design` is not
convex: IPOPT finds the local optimum nearest its start. :func:`multistart_design`
starts it from a Latin hypercube of the design space (``scipy.stats.qmc``,
scaled to the bounds; sample weights scaled to the budget), in parallel through
:func:`casadi_oed.montecarlo.run_monte_carlo` (start i is run i, so serial and
parallel runs agree), and returns the best local optimum with the spread of
all of them. A start whose information is singular (a stationary point of every
criterion, where IPOPT stops at once) is re-seeded, uniformly in the bounds,
up to ``max_reseeds`` times, and the re-seeds are reported; a start that stays
singular is a failed start, never a design.
"""

from __future__ import annotations

import dataclasses
import uuid
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import qmc

from ..checks import as_float_array, check_fields, count, flag, known_fields
from ..errors import InputError, SolverError
from ..montecarlo import run_monte_carlo
from .arguments import as_optional
from .doe import DesignNLP, DesignResult, DoESettings, SolverRecord
from .fisher import BatchExperiment
from .ode import ODEModel
from .optimal import checked_result, design_problem, start_vector
from .optimality import LeastCost
from .space import DesignLayout, DesignSpace

__all__ = ["MultiStartResult", "MultiStartSettings", "latin_hypercube_starts", "multistart_design"]

#: IPOPT statuses a local optimum may have (their index is what a run returns).
_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@known_fields
@dataclass(frozen=True)
class MultiStartSettings:
    """How many starts, from which seed, on how many processes.

    Parameters
    ----------
    n_starts : int
    seed : int
        Seed of the Latin hypercube and of the re-seeds.
    n_jobs : int
        Processes (1: serially in this process, re-using one NLP).
    max_reseeds : int
        Re-seeds of a singular start before it counts as failed.
    progress : bool
        Show the Monte Carlo engine's progress bar.
    screen : int
        If larger than ``n_starts``: evaluate the criterion at this many Latin
        hypercube points (one integration each, no optimisation) and start from
        the ``n_starts`` best of them; singular points rank last. 0: the
        ``n_starts`` points of the hypercube themselves.
    scale_variables : bool
        Replaces :attr:`DoESettings.scale_variables` in every start: from starts
        spread over the whole space, IPOPT on the unit cube fails to converge
        less often.
    """

    n_starts: int = 20
    seed: int = 0
    n_jobs: int = 1
    max_reseeds: int = 10
    progress: bool = False
    scale_variables: bool = True
    screen: int = 0

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "n_starts": count(1),
                "seed": count(0),
                "n_jobs": count(1),
                "max_reseeds": count(0),
                "progress": flag(),
                "scale_variables": flag(),
                "screen": count(0),
            },
        )


@dataclass(frozen=True)
class MultiStartResult:
    """The best local optimum and the spread of all of them.

    Attributes
    ----------
    best : DesignResult
        The best local optimum, checked.
    values : numpy.ndarray, shape (n_starts,)
        The criterion of each start's local optimum (NaN for a failed start),
        from the design integrator.
    reseeds : numpy.ndarray of int, shape (n_starts,)
        Re-seeds of each start (its first points were singular).
    starts, optima : numpy.ndarray, shape (n_starts, n_variables)
        The accepted start and the local optimum of each start (NaN if failed).
    failures : dict of int to str
        Start index to why it failed.
    """

    best: DesignResult
    values: np.ndarray
    reseeds: np.ndarray
    starts: np.ndarray
    optima: np.ndarray
    failures: dict[int, str]

    @property
    def spread(self) -> tuple[float, float, float]:
        """(worst, median, best) criterion over the local optima found."""
        finite = self.values[np.isfinite(self.values)]
        if self.best.criterion in ("D", "E", "pseudo-A"):  # maximised; the others minimised
            return float(finite.min()), float(np.median(finite)), float(finite.max())
        return float(finite.max()), float(np.median(finite)), float(finite.min())


def _finite_bounds(layout: DesignLayout) -> None:
    infinite = [
        n
        for n, lo, hi in zip(layout.names, layout.lower, layout.upper, strict=True)
        if not (np.isfinite(lo) and np.isfinite(hi))
    ]
    if infinite:
        raise InputError(
            f"a multi-start needs finite bounds on every design variable; {infinite} have "
            "none (give DesignSpace(input_bounds=...) or model input bounds)"
        )


def _scaled(layout: DesignLayout, unit: np.ndarray, n: int) -> np.ndarray:
    """Points of the unit cube (rows, n experiments side by side) in the design bounds."""
    lower, upper = np.tile(layout.lower, n), np.tile(layout.upper, n)
    points = lower + unit * (upper - lower)
    sampling = layout.space.sampling
    if sampling is not None:
        m = layout.template.sampling_times.size
        for j in range(n):
            columns = slice((j + 1) * layout.size - m, (j + 1) * layout.size)
            weights = points[:, columns]
            total = np.maximum(weights.sum(axis=1, keepdims=True), 1e-300)
            points[:, columns] = weights * np.minimum(1.0, sampling.budget / total)
    return points


def latin_hypercube_starts(
    layout: DesignLayout, n_starts: int, *, n_experiments: int = 1, seed: int = 0
) -> np.ndarray:
    """``n_starts`` design vectors from a Latin hypercube of the bounds (scipy.stats.qmc)."""
    _finite_bounds(layout)
    sampler = qmc.LatinHypercube(d=layout.size * n_experiments, seed=seed)
    return _scaled(layout, sampler.random(n_starts), n_experiments)


def _screened(nlp: DesignNLP, multistart: MultiStartSettings) -> np.ndarray:
    """The Latin hypercube starts, or the best ``n_starts`` of a screened larger one."""
    size = max(multistart.screen, multistart.n_starts)
    points = latin_hypercube_starts(nlp.layout, size, n_experiments=nlp.n, seed=multistart.seed)
    if size == multistart.n_starts:
        return points
    losses = np.empty(size)
    for index, point in enumerate(points):
        vector = nlp.ordered(point)
        information = nlp.information(vector, nlp.centre)
        singular = nlp.singular_information(information) is not None
        losses[index] = np.inf if singular else nlp.criterion.loss(information)
    return points[np.argsort(losses, kind="stable")[: multistart.n_starts]]


#: The design NLP of each multi-start, per worker process (a start re-uses it).
_PROBLEMS: dict[str, DesignNLP] = {}


class _Trial:
    """One start: re-seed while singular, then solve (picklable; rebuilds the NLP in a worker)."""

    def __init__(self, spec: dict[str, Any], starts: np.ndarray, nlp: DesignNLP | None) -> None:
        self.spec, self.starts, self.nlp = spec, starts, nlp

    def __getstate__(self) -> dict[str, Any]:
        return {"spec": self.spec, "starts": self.starts, "nlp": None}

    def problem(self) -> DesignNLP:
        if self.nlp is None:
            spec = self.spec
            if spec["token"] not in _PROBLEMS:
                _PROBLEMS.clear()  # one multi-start at a time per process
                model = ODEModel.from_dict(spec["model"])
                _PROBLEMS[spec["token"]] = design_problem(
                    model, spec["template"], spec["space"], spec["criterion"], spec["options"]
                )
            self.nlp = _PROBLEMS[spec["token"]]
        return self.nlp

    def __call__(self, rng: np.random.Generator, index: int) -> dict[str, Any]:
        nlp = self.problem()
        vector = nlp.ordered(self.starts[index])
        reseeds = 0
        while nlp.singular(vector) is not None:
            if reseeds == self.spec["max_reseeds"]:
                return self._failed(vector, reseeds, singular=1.0)
            reseeds += 1
            unit = rng.uniform(size=vector.size)[None, :]
            vector = nlp.ordered(_scaled(nlp.layout, unit, nlp.n)[0])
        try:
            solution, record = nlp.solve(vector)
        except SolverError:
            return self._failed(vector, reseeds, singular=0.0)
        information = nlp.information(solution, nlp.centre)
        if nlp.singular_information(information) is not None:
            return self._failed(vector, reseeds, singular=1.0)
        value = nlp.criterion.value(information)
        loss = nlp.criterion.loss(information)
        if isinstance(nlp.criterion, LeastCost):  # ranked by the cost, not the margin
            value = loss = float(
                sum(nlp.cost.expression(nlp.layout, block) for block in nlp.blocks(solution))
            )
        return {
            "success": 1.0,
            "singular": 0.0,
            "loss": loss,
            "value": value,
            "start": vector,
            "optimum": solution,
            "reseeds": float(reseeds),
            "iterations": float(record.iterations),
            "seconds": record.seconds,
            "status": float(_STATUSES.index(record.status)) if record.status in _STATUSES else -1.0,
        }

    @staticmethod
    def _failed(vector: np.ndarray, reseeds: int, singular: float) -> dict[str, Any]:
        return {
            "success": 0.0,
            "singular": singular,
            "loss": np.inf,
            "value": np.nan,
            "start": vector,
            "optimum": np.full(vector.size, np.nan),
            "reseeds": float(reseeds),
            "iterations": 0.0,
            "seconds": 0.0,
            "status": -1.0,
        }


def multistart_design(
    model: ODEModel,
    template: BatchExperiment,
    space: DesignSpace | None = None,
    criterion: Any = "D",
    *,
    multistart: MultiStartSettings | None = None,
    starts: Any = None,
    **options: Any,
) -> MultiStartResult:
    """The best of the local optima of :func:`optimal_design` from a Latin hypercube of starts.

    Parameters
    ----------
    model, template, space, criterion
        As for :func:`~casadi_oed.nonlinear.optimal.optimal_design`.
    multistart : MultiStartSettings, optional
    starts : array_like, shape (m, n_variables), optional
        Starts tried before the ``n_starts`` Latin hypercube points (e.g. a
        design from experience); each inside the bounds.
    **options
        The keywords of :func:`optimal_design` (``n_experiments``,
        ``prior_information``, ``theta``, ``samples``, ``cost``, ``order_by``,
        ``settings``), not ``start``.

    Raises
    ------
    SolverError
        No start reached a non-singular local optimum (the failures are named).
    """
    multistart = as_optional(multistart, "multistart", MultiStartSettings, MultiStartSettings)
    allowed = {
        "n_experiments",
        "prior_information",
        "theta",
        "samples",
        "cost",
        "order_by",
        "settings",
    }
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise InputError(
            f"multistart_design got unknown keywords {unknown}; allowed: {sorted(allowed)}"
        )
    settings = as_optional(options.get("settings"), "settings", DoESettings, DoESettings)
    options = {
        **options,
        "settings": dataclasses.replace(settings, scale_variables=multistart.scale_variables),
    }
    nlp = design_problem(model, template, space, criterion, options)
    hypercube = _screened(nlp, multistart)
    if starts is not None:
        given = as_float_array(starts, "starts", ndim=None)
        given = np.atleast_2d(given)
        rows = [start_vector(nlp.layout, row, nlp.n) for row in given]
        hypercube = np.vstack([np.array(rows), hypercube])
    starts = hypercube
    nlp.check_entering(nlp.layout.start)
    spec = {
        "model": model.to_dict(),
        "template": template,
        "space": space,
        "criterion": nlp.criterion,
        "options": options,
        "max_reseeds": multistart.max_reseeds,
        "token": uuid.uuid4().hex,
    }
    runs = run_monte_carlo(
        _Trial(spec, starts, nlp if multistart.n_jobs == 1 else None),
        len(starts),
        seed=multistart.seed,
        n_jobs=multistart.n_jobs,
        progress=multistart.progress,
        retries=0,
    )
    return _collect(nlp, runs, len(starts))


def _collect(nlp: DesignNLP, runs: Any, n_starts: int) -> MultiStartResult:
    size = nlp.layout.size * nlp.n
    values = np.full(n_starts, np.nan)
    reseeds = np.zeros(n_starts, dtype=int)
    starts, optima = np.full((n_starts, size), np.nan), np.full((n_starts, size), np.nan)
    failures = {int(i): text.strip().splitlines()[-1] for i, text in runs.failures.items()}
    best, best_loss = None, np.inf
    for index, run in zip(runs.indices, runs.runs, strict=True):
        i = int(index)
        reseeds[i] = int(run["reseeds"])
        starts[i] = run["start"]
        if run["success"] < 0.5:
            failures[i] = (
                f"singular information after {reseeds[i]} re-seeds"
                if run["singular"] > 0.5
                else "IPOPT did not converge"
            )
            continue
        values[i], optima[i] = float(run["value"]), run["optimum"]
        if float(run["loss"]) < best_loss:
            best, best_loss = run, float(run["loss"])
    if best is None:
        raise SolverError(
            f"no start of the {nlp.criterion.name} multi-start reached a local optimum: "
            + "; ".join(f"start {i}: {why}" for i, why in sorted(failures.items())),
            solver="ipopt",
            status="all starts failed",
        )
    code = int(best["status"])
    record = SolverRecord(
        _STATUSES[code] if code >= 0 else "unknown",
        int(best["iterations"]),
        float(best["seconds"]),
        True,
    )
    result = checked_result(nlp, np.asarray(best["optimum"]), record, nlp.centre)
    return MultiStartResult(result, values, reseeds, starts, optima, dict(sorted(failures.items())))
