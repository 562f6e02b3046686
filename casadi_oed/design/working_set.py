"""Frequency working sets: a large robust-performance grid solved on the frequencies that bind.

At the optimum of the least costly problem only a few LMIs (7.6) of a
frequency grid are tight — on the demo's problem 3 of 100 — yet every one of
them costs the interior-point solver a PSD block per iteration. A gridded
robust-performance constraint of :data:`MIN_GRID` or more frequencies is
therefore solved on a working set of its grid (constraint generation):

1. solve with the LMIs of the working set only (the compiled problem, its
   frequencies loaded into the slots);
2. evaluate the exact ratio J_WC(ω)/γ(ω) (Bombois (2013) §6.3, the tool of the
   a-posteriori check) at every frequency of the grid for the solution;
3. add every frequency where it exceeds 1 + :data:`TOLERANCE` and solve again;
   stop when none does.

By the S-lemma the LMI (7.6) at ω holds exactly when J_WC(ω) ≤ γ(ω), so the
last solution satisfies every LMI of the grid (to the tolerance): the reduced
problem is a relaxation of the full one whose optimum is feasible for it, hence
the full problem's optimum, to the solver's accuracy. The frequencies where the
ratio is within :data:`ACTIVE_MARGIN` of 1 are remembered
(:class:`WorkingMemory`) and start the next solve of the same compiled problem:
the next refinement round (with the frequencies it added), the next N of a
duration study, the next call.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import known_fields
from .robust_performance import RobustPerformanceConstraint

__all__ = [
    "ACTIVE_MARGIN",
    "COARSE_STRIDE",
    "HIGHEST_MAXIMA",
    "MIN_GRID",
    "REMEMBERED",
    "TOLERANCE",
    "WorkingMemory",
    "initial_selection",
    "restricted",
    "solve_on_working_sets",
    "uses_working_set",
    "violated",
]

#: Grids smaller than this are solved whole (a working set would gain nothing).
MIN_GRID = 64
#: A frequency whose exact ratio exceeds 1 + TOLERANCE joins the working set.
TOLERANCE = 1e-7
#: Frequencies with ratio ≥ 1 − ACTIVE_MARGIN at a solution start the next solve.
ACTIVE_MARGIN = 1e-2
#: How many solves' active frequencies :class:`WorkingMemory` keeps.
REMEMBERED = 12
#: Without memory, every COARSE_STRIDE-th frequency starts the working set, with
#: the HIGHEST_MAXIMA highest local maxima of J(θ_init)/γ.
COARSE_STRIDE = 10
HIGHEST_MAXIMA = 5


def uses_working_set(constraint: Any) -> bool:
    """Is ``constraint`` solved on a working set of its grid?"""
    return isinstance(constraint, RobustPerformanceConstraint) and constraint.omega.size >= MIN_GRID


def restricted(
    constraint: RobustPerformanceConstraint, indices: np.ndarray
) -> RobustPerformanceConstraint:
    """``constraint`` on ``omega[indices]``: the same LMIs there (γ keeps its grid)."""
    values_omega = constraint.omega if constraint.values_omega is None else constraint.values_omega
    return RobustPerformanceConstraint(
        constraint.measure,
        constraint.controller,
        constraint.gamma,
        constraint.omega[np.sort(indices)],
        constraint.alpha,
        constraint.radius_factor,
        constraint.name,
        values_omega,
    )


@known_fields
@dataclass
class WorkingMemory:
    """What the last solves leave for the next: per constraint, the last grid and the
    active frequencies of the last :data:`REMEMBERED` solves (a new call starts on
    the user's grid again, where the first round's active frequencies bind, not
    those of the refined grid of the last round)."""

    grids: list[np.ndarray | None] = field(default_factory=list)
    active: list[list[np.ndarray]] = field(default_factory=list)

    def recall(self, position: int) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(grid, active frequencies) remembered for the constraint at ``position``."""
        if position < len(self.grids) and self.grids[position] is not None:
            return self.grids[position], np.concatenate(self.active[position])
        return None, None

    def remember(self, grids: list[np.ndarray | None], active: list[np.ndarray | None]) -> None:
        """Record the grids and active frequencies of one solve."""
        if len(self.grids) != len(grids):
            self.grids, self.active = [None] * len(grids), [[] for _ in grids]
        for position, (grid, frequencies) in enumerate(zip(grids, active, strict=True)):
            self.grids[position] = grid
            if frequencies is not None:
                self.active[position] = [*self.active[position], frequencies][-REMEMBERED:]


def _matches(omega: np.ndarray, frequencies: np.ndarray | None) -> np.ndarray:
    """Indices of ``omega`` equal (to 1e-12) to one of ``frequencies``."""
    if frequencies is None or frequencies.size == 0:
        return np.zeros(0, dtype=int)
    close = np.isclose(omega[:, None], frequencies[None, :], rtol=0.0, atol=1e-12)
    return np.flatnonzero(close.any(axis=1))


def initial_selection(
    constraint: RobustPerformanceConstraint,
    context: Any,
    memory: tuple[np.ndarray | None, np.ndarray | None],
) -> np.ndarray:
    """The first working set: the remembered active frequencies and the ones new to
    the grid (a refinement's), or, without memory that matches, the highest local
    maxima of the nominal J(θ_init)/γ and every :data:`COARSE_STRIDE`-th frequency."""
    omega = constraint.omega
    grid, active = memory
    if grid is not None:
        new = np.setdiff1d(np.arange(omega.size), _matches(omega, grid))
        chosen = np.union1d(_matches(omega, active), new)
        if chosen.size:
            return chosen.astype(int)
    ratio = constraint.nominal(context, omega) / constraint.bound(context, omega)
    padded = np.concatenate([[-np.inf], ratio, [-np.inf]])
    maxima = np.flatnonzero((ratio >= padded[:-2]) & (ratio >= padded[2:]))
    # A flat J/γ (γ a constant margin over the nominal) makes every point a maximum.
    highest = maxima[np.argsort(ratio[maxima])[::-1][:HIGHEST_MAXIMA]]
    coarse = np.arange(0, omega.size, COARSE_STRIDE)
    return np.union1d(highest, coarse).astype(int)


def violated(
    constraint: RobustPerformanceConstraint,
    state: Any,
    information: np.ndarray,
    selection: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(indices outside ``selection`` whose exact ratio exceeds 1 + TOLERANCE, the
    ratio J_WC/γ on the whole grid) for the designed ``information``."""
    ratio = constraint._ratio_function(state, information)(constraint.omega)
    outside = np.ones(constraint.omega.size, dtype=bool)
    outside[selection] = False
    return np.flatnonzero(outside & (ratio > 1.0 + TOLERANCE)), ratio


def solve_on_working_sets(
    problem_for: Callable[[Any, list[Any]], Any],
    context: Any,
    memory: WorkingMemory,
    experiment: Any,
    constraints: list[Any],
) -> Any:
    """Constraint generation over the grids' frequencies until none is violated.

    ``problem_for(experiment, constraints)`` returns the compiled
    :class:`~casadi_oed.design.problem.LeastCostlyProblem` for the reduced
    constraints; ``context`` is the design context of ``experiment`` (the
    nominal check); ``memory`` holds the frequencies that bound in earlier
    solves and receives this solve's. Returns the
    :class:`~casadi_oed.design.result.Design`, checked on the full grids.
    """
    selections: list[np.ndarray | None] = []
    for position, constraint in enumerate(constraints):
        if not uses_working_set(constraint):
            selections.append(None)
            continue
        # γ ≤ J(θ_init) anywhere on the grid is reported as the whole grid reports it.
        constraint.require_above_nominal(context)
        selections.append(initial_selection(constraint, context, memory.recall(position)))
    sizes: list[list[int]] = []
    elapsed = 0.0
    while True:
        reduced = [
            c if s is None else restricted(c, s)
            for c, s in zip(constraints, selections, strict=True)
        ]
        problem = problem_for(experiment, reduced)
        problem.regularised_first = True
        try:
            design = problem.solve(check=False)
        finally:
            problem.regularised_first = False
        elapsed += design.solver["solve_time"]
        sizes.append([int(s.size) for s in selections if s is not None])
        grown, ratios = False, []
        for position, (constraint, selection) in enumerate(
            zip(constraints, selections, strict=True)
        ):
            if selection is None:
                ratios.append(None)
                continue
            extra, ratio = violated(constraint, problem.state, design.information, selection)
            ratios.append(ratio)
            if extra.size:
                selections[position], grown = np.union1d(selection, extra), True
        if not grown:
            break
    memory.remember(
        [None if r is None else c.omega for c, r in zip(constraints, ratios, strict=True)],
        [
            None if r is None else c.omega[r >= 1.0 - ACTIVE_MARGIN]
            for c, r in zip(constraints, ratios, strict=True)
        ],
    )
    design.checks = [c.check(problem.state, design.information) for c in constraints]
    design.solver |= {"solve_time": elapsed, "working_sets": sizes}
    return design
