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

The local optima of a bound-constrained design differ mostly in which design
variables sit on a bound: on Pyomo.DoE's reactor, in which of the eight holds
keeps a temperature pulse while the others stay at 300 K, and the pulse of the
best one is reached from a few per cent of the starts only. *Bound moves* make
the multi-start find it: from each of the best few distinct local optima, a
variable strictly inside its bounds is put on one of them (a pulse removed, as
an exchange algorithm removes a support point), the candidates are re-solved
best criterion first, and a move is kept if its local optimum is better, until
no move improves or ``max_moves`` re-solves are spent (a descent over the
active set of bounds). The accepted moves are reported.
"""

from __future__ import annotations

import dataclasses
import uuid
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import qmc

from ..checks import as_float_array, check_fields, count, flag, known_fields, optional
from ..errors import InputError, SolverError
from ..montecarlo import run_monte_carlo
from .arguments import as_optional
from .doe import DesignNLP, DesignResult, DoESettings, SolverRecord
from .fisher import BatchExperiment
from .ode import ODEModel
from .optimal import checked_result, design_problem, start_vector
from .optimality import LeastCost
from .space import DesignLayout, DesignSpace

__all__ = [
    "BoundMove",
    "MultiStartResult",
    "MultiStartSettings",
    "latin_hypercube_starts",
    "multistart_design",
]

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
    bound_moves : int
        The best this many distinct local optima are improved by bound moves
        (serially, in this process, after the starts); 0: none.
    max_moves : int
        Re-solves of the bound moves per local optimum, at most.
    max_iterations : int or None
        Caps :attr:`DoESettings.max_iterations` in every solve (a start that has
        not converged by then counts as failed; the reactor's D-optimal starts
        converge in 20-40 iterations, its E and modified-E designs need
        hundreds). None: the settings' own limit.
    """

    n_starts: int = 20
    seed: int = 0
    n_jobs: int = 1
    max_reseeds: int = 10
    progress: bool = False
    scale_variables: bool = True
    screen: int = 0
    bound_moves: int = 3
    max_moves: int = 6
    max_iterations: int | None = None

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
                "bound_moves": count(0),
                "max_moves": count(1),
                "max_iterations": optional(count(1)),
            },
        )


@dataclass(frozen=True)
class BoundMove:
    """An accepted bound move: ``variable`` put on its ``bound`` ("lower" or "upper").

    Attributes
    ----------
    variable : str
        The design variable (``name#j`` for experiment j of several).
    bound : str
    before, after : float
        The criterion of the local optimum moved from and of the one reached.
    """

    variable: str
    bound: str
    before: float
    after: float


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
    moves : tuple of BoundMove
        The accepted bound moves, in the order they were made.
    """

    best: DesignResult
    values: np.ndarray
    reseeds: np.ndarray
    starts: np.ndarray
    optima: np.ndarray
    failures: dict[int, str]
    moves: tuple[BoundMove, ...] = ()

    @property
    def spread(self) -> tuple[float, float, float]:
        """(worst, median, best) criterion over the local optima of the starts and the moves."""
        values = np.concatenate([self.values, [move.after for move in self.moves]])
        finite = values[np.isfinite(values)]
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
        "settings": dataclasses.replace(
            settings,
            scale_variables=multistart.scale_variables,
            max_iterations=min(
                settings.max_iterations, multistart.max_iterations or settings.max_iterations
            ),
        ),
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
    return _collect(nlp, runs, len(starts), multistart)


def _scored(nlp: DesignNLP, vector: np.ndarray) -> tuple[float, float] | None:
    """(loss, criterion) of a design vector at the centre, None if its information is singular."""
    information = nlp.information(vector, nlp.centre)
    if nlp.singular_information(information) is not None:
        return None
    return nlp.criterion.loss(information), nlp.criterion.value(information)


def _candidates(nlp: DesignNLP, vector: np.ndarray) -> list[tuple[float, str, str, np.ndarray]]:
    """Every variable strictly inside its bounds put on each bound: (loss, name, bound, start),
    best first; singular candidates and those over a sample budget left out."""
    lower, upper = np.tile(nlp.layout.lower, nlp.n), np.tile(nlp.layout.upper, nlp.n)
    margin = 1e-3 * (upper - lower)  # closer than this to a bound counts as on it
    inside = np.flatnonzero((vector > lower + margin) & (vector < upper - margin))
    sampling = nlp.layout.space.sampling
    candidates = []
    for i in inside:
        for bound, word in ((lower[i], "lower"), (upper[i], "upper")):
            start = vector.copy()
            start[i] = bound
            if sampling is not None and any(
                np.sum(nlp.layout.split(block)[3]) > sampling.budget + 1e-9
                for block in nlp.blocks(start)
            ):
                continue
            scored = _scored(nlp, start)
            if scored is not None:
                name = nlp.layout.names[i % nlp.layout.size]
                name = f"{name}#{i // nlp.layout.size}" if nlp.n > 1 else name
                candidates.append((scored[0], name, word, nlp.ordered(start)))
    candidates.sort(key=lambda candidate: candidate[0])
    return candidates


def _descend(
    nlp: DesignNLP, best: dict[str, Any], limit: int
) -> tuple[dict[str, Any], list[BoundMove]]:
    """Bound moves from one local optimum while they improve it (at most ``limit`` solves).

    Every candidate is re-solved, best criterion first: the pulse removed from a
    two-pulse optimum is worse than the optimum before the remaining pulse is re-solved.
    """
    moves: list[BoundMove] = []
    solves = 0
    improved = True
    while improved and solves < limit:
        improved = False
        for _, name, word, start in _candidates(nlp, best["optimum"])[: limit - solves]:
            solves += 1
            try:
                solution, record = nlp.solve(start)
            except SolverError:
                continue
            scored = _scored(nlp, solution)
            if scored is None or scored[0] >= best["loss"] - 1e-9 * abs(best["loss"]):
                continue
            moves.append(BoundMove(name, word, float(best["value"]), float(scored[1])))
            best = {"loss": scored[0], "value": scored[1], "optimum": solution, "record": record}
            improved = True
            break
    return best, moves


def _distinct(optima: list[dict[str, Any]], count_: int) -> list[dict[str, Any]]:
    """The ``count_`` best local optima whose losses differ by more than 1e-6 (relative)."""
    kept: list[dict[str, Any]] = []
    for optimum in sorted(optima, key=lambda o: o["loss"]):
        if kept and abs(optimum["loss"] - kept[-1]["loss"]) <= 1e-6 * (1 + abs(optimum["loss"])):
            continue
        kept.append(optimum)
        if len(kept) == count_:
            break
    return kept


def _record(run: dict[str, Any]) -> SolverRecord:
    code = int(run["status"])
    return SolverRecord(
        _STATUSES[code] if code >= 0 else "unknown",
        int(run["iterations"]),
        float(run["seconds"]),
        True,
    )


def _collect(
    nlp: DesignNLP, runs: Any, n_starts: int, multistart: MultiStartSettings
) -> MultiStartResult:
    size = nlp.layout.size * nlp.n
    values = np.full(n_starts, np.nan)
    reseeds = np.zeros(n_starts, dtype=int)
    starts, optima = np.full((n_starts, size), np.nan), np.full((n_starts, size), np.nan)
    failures = {int(i): text.strip().splitlines()[-1] for i, text in runs.failures.items()}
    found = []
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
        found.append({**run, "loss": float(run["loss"]), "record": _record(run)})
    if not found:
        raise SolverError(
            f"no start of the {nlp.criterion.name} multi-start reached a local optimum: "
            + "; ".join(f"start {i}: {why}" for i, why in sorted(failures.items())),
            solver="ipopt",
            status="all starts failed",
        )
    best = min(found, key=lambda run: run["loss"])
    moves: list[BoundMove] = []
    if not isinstance(nlp.criterion, LeastCost):  # a cost's optimum is not a criterion's
        for optimum in _distinct(found, multistart.bound_moves):
            moved, accepted = _descend(nlp, optimum, multistart.max_moves)
            moves.extend(accepted)
            if moved["loss"] < best["loss"]:
                best = moved
    result = checked_result(nlp, np.asarray(best["optimum"]), best["record"], nlp.centre)
    return MultiStartResult(
        result, values, reseeds, starts, optima, dict(sorted(failures.items())), tuple(moves)
    )
