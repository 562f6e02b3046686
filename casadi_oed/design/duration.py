"""The experiment length N as a design variable (Bombois (2013) §7.2, Remark 1).

N and Φ_r enter (6.6) as a product, so the least costly design is solved for a
set of N values (:func:`cost_versus_duration`); the optimal cost decreases with
N. Only without the noise part of (6.6) (open loop) would P⁻¹ depend on N·Φ_r
alone and the optimal spectrum of constraints on P⁻¹ scale exactly as 1/N; in
closed loop N I_v breaks this, so every N is solved (each re-solving the
compiled problem, started from the frequencies active at the previous N).
With an informative enough controller C_id the noise alone, N ∫ F_v F_vᴴ,
eventually satisfies every constraint: beyond :func:`costless_duration` no
excitation is needed at all ("costless identification", J.07, J.12).
:func:`duration_to_match` finds the N a given spectrum parametrisation needs to
reach a target cost (e.g. how long a flat spectrum must run to be as cheap as a
shaped one, Figure 7.2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_sequence
from ..errors import InfeasibleDesignError, InputError
from ..experiment import Experiment
from ..identification import uninformative_directions
from ..information import check_experiment
from ..spectra import MASpectrum, Spectrum
from .constraints import DesignConstraint, ExcitationCost
from .problem import (
    CompiledDesign,
    Design,
    DesignContext,
    SolverState,
    information_terms,
)

__all__ = ["DurationStudy", "cost_versus_duration", "costless_duration", "duration_to_match"]


@dataclass(frozen=True)
class DurationStudy:
    """Optimal cost per experiment length, with the costless length when it exists."""

    N: np.ndarray
    cost: np.ndarray
    designs: list[Design]
    costless_N: int | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"N": self.N.tolist(), "cost": self.cost.tolist(), "costless_N": self.costless_N}

    def plot(self, ax: Any = None) -> Any:
        """Optimal cost versus N (log–log), with the costless length marked."""
        import matplotlib.pyplot as plt

        axis = ax if ax is not None else plt.subplots(figsize=(6, 4))[1]
        positive = self.cost > 0
        axis.loglog(self.N[positive], self.cost[positive], "o-", label="optimal cost J_r(N)")
        if not positive.all():
            # Cost 0 has no place on a log axis: mark those lengths on the bottom edge.
            axis.plot(
                self.N[~positive], np.zeros((~positive).sum()), "v", color="C2", ms=9,
                clip_on=False, transform=axis.get_xaxis_transform(),
                label="J_r = 0: no excitation needed",
            )  # fmt: skip
        if self.costless_N is not None:
            axis.axvline(
                self.costless_N, color="C3", ls="--", label=f"costless for N ≥ {self.costless_N}"
            )
        from matplotlib.ticker import NullFormatter, ScalarFormatter

        axis.set_xticks(self.N)
        axis.xaxis.set_major_formatter(ScalarFormatter())
        axis.xaxis.set_minor_formatter(NullFormatter())
        axis.set_xlabel("experiment length N [samples]")
        axis.set_ylabel("least cost J_r")
        axis.set_title("Least costly experiment: cost versus duration")
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize="small")
        return axis


def _noise_only_passes(
    state: SolverState,
    constraints: list[DesignConstraint],
    noise_information: np.ndarray,
    candidates: list[Any] | None = None,
) -> bool:
    """Does r = 0 meet every constraint at the state's N (P⁻¹ = N · I_v)?

    ``candidates`` (one entry per constraint, updated in place) carries, for a
    constraint that reports its failing dense frequencies
    (``dense_failures``), the frequencies that failed at the largest N found
    failing so far: a larger N shrinks the ellipsoid, so only those can fail
    again, and only they are evaluated (the bisection of
    :func:`costless_duration` only ever tries N above the last failing one).
    """
    state.solution = np.zeros(state.spectrum.n_coefficients)
    information = state.n_samples * noise_information

    def passes(position: int, constraint: DesignConstraint) -> bool:
        failures = getattr(constraint, "dense_failures", None)
        if failures is not None and candidates is not None:
            failed = failures(state, information, candidates[position])
            if failed.size:
                candidates[position] = failed
            return bool(failed.size == 0)
        # Pass or fail is all the bisection needs: a constraint that can tell it
        # without locating its violated peaks says so through ``holds``.
        holds = getattr(constraint, "holds", None)
        if holds is not None:
            return bool(holds(state, information))
        return constraint.check(state, information).passed

    return all(passes(i, c) for i, c in enumerate(constraints))


def _duration_experiment(experiment: Any) -> Experiment:
    """``experiment`` checked; its N is not used (the duration functions vary it)."""
    return check_experiment(experiment)


def costless_duration(
    experiment: Experiment,
    constraints: DesignConstraint | list[DesignConstraint],
    *,
    n_samples_max: int = 10**7,
) -> int | None:
    """Smallest N for which Φ_r = 0 satisfies every constraint (costless identification).

    With r = 0, P⁻¹ = N · I_v, I_v = (1/2π)∫ F_v F_vᴴ, grows linearly in N, and
    each constraint is monotone in P⁻¹, so the smallest N is found by bisection
    on the constraints' own exact checks.

    ``experiment`` gives the structure, θ_init, σ_e², C_id and the setting (its
    ``n_samples`` is not used: N is what is searched).

    Returns
    -------
    int or None
        None when no N ≤ ``n_samples_max`` works; in particular when I_v is
        singular (the controller is too simple for r = 0 to be informative, J.12).
    """
    if (
        isinstance(n_samples_max, bool)
        or not isinstance(n_samples_max, int | np.integer)
        or n_samples_max < 2
    ):
        raise InputError(f"n_samples_max must be an integer >= 2, got {n_samples_max!r}")
    experiment = _duration_experiment(experiment)
    structure = experiment.structure
    context = DesignContext.from_experiment(experiment, MASpectrum(1), n_samples=1)
    checked = as_sequence(
        [] if constraints is None else constraints, "constraints", DesignConstraint
    )
    noise_information, _ = information_terms(context)
    if uninformative_directions(noise_information, 1e-10).shape[1]:
        return None
    state = SolverState(context, np.eye(structure.n_params))
    candidates: list[Any] = [None] * len(checked)

    def passes(n: int) -> bool:
        state.context = context.with_samples(n)
        return _noise_only_passes(state, checked, noise_information, candidates)

    if not passes(n_samples_max):
        return None
    low, high = 1, n_samples_max
    if passes(low):
        return low
    while high - low > 1:
        middle = (low + high) // 2
        low, high = (low, middle) if passes(middle) else (middle, high)
    return high


def cost_versus_duration(
    experiment: Experiment,
    n_samples_values: Any,
    constraints: DesignConstraint | list[DesignConstraint],
    spectrum: Spectrum | None = None,
    cost: ExcitationCost | None = None,
    *,
    n_samples_max: int = 10**7,
) -> DurationStudy:
    """Least costly designs for each N in ``n_samples_values`` and the costless length.

    Lengths at or beyond the costless one get cost 0 without solving.
    ``experiment`` gives the structure, θ_init, σ_e², C_id and the setting (its
    ``n_samples`` is not used); ``spectrum`` and ``cost`` are those of
    :func:`~casadi_oed.least_costly_design`.
    """
    experiment = _duration_experiment(experiment)
    if n_samples_values is None:
        raise InputError("n_samples_values is required: the experiment lengths to design for")
    lengths = np.asarray(n_samples_values, dtype=int)
    if lengths.ndim != 1 or lengths.size == 0 or np.any(lengths < 1):
        raise InputError(
            f"n_samples_values must be a non-empty list of positive integers, "
            f"got {n_samples_values}"
        )
    costless = None
    if experiment.controller_id is not None or experiment.setting == "stealth":
        costless = costless_duration(experiment, constraints, n_samples_max=n_samples_max)
    checked = as_sequence(
        [] if constraints is None else constraints, "constraints", DesignConstraint
    )
    # One compiled problem for every N: N enters as Parameter values.
    compiled = CompiledDesign.shared(spectrum, cost, experiment.structure, checked)
    designs, costs = [], []
    for n in lengths:
        if costless is not None and n >= costless:
            costs.append(0.0)
            continue
        design = compiled.design(experiment.with_samples(int(n)), checked)
        designs.append(design)
        costs.append(design.cost)
    return DurationStudy(lengths, np.array(costs), designs, costless)


def duration_to_match(
    target_cost: float,
    experiment: Experiment,
    constraints: DesignConstraint | list[DesignConstraint],
    spectrum: Spectrum | None = None,
    cost: ExcitationCost | None = None,
    *,
    n_samples_start: int,
    n_samples_max: int = 10**6,
    rtol: float = 1e-6,
) -> tuple[int, Design]:
    """Smallest N ≥ ``n_samples_start`` whose least costly design with ``spectrum`` costs
    ≤ target.

    The optimal cost decreases with N (more samples, same spectrum, more
    information), so N is found by doubling then bisection. ``experiment``
    gives the structure, θ_init, σ_e², C_id and the setting (its ``n_samples``
    is not used; the search starts at ``n_samples_start``).

    Raises
    ------
    InfeasibleDesignError
        If even ``n_samples_max`` samples do not reach the target.
    """
    if not (np.isfinite(target_cost) and target_cost >= 0):
        raise InputError(f"target_cost must be finite and >= 0, got {target_cost}")
    experiment = _duration_experiment(experiment)
    checked = as_sequence(
        [] if constraints is None else constraints, "constraints", DesignConstraint
    )
    # One compiled problem for every N tried: N enters as Parameter values.
    compiled = CompiledDesign.shared(spectrum, cost, experiment.structure, checked)

    def solve(n: int) -> Design:
        return compiled.design(experiment.with_samples(int(n)), checked)

    target = target_cost * (1.0 + rtol)
    low, high = n_samples_start, n_samples_start
    design = solve(high)
    while design.cost > target:
        low, high = high, 2 * high
        if high > n_samples_max:
            raise InfeasibleDesignError(
                f"no N <= n_samples_max={n_samples_max} brings the cost of {spectrum!r} down "
                f"to {target_cost:.6g}",
                constraint="target cost",
            )
        design = solve(high)
    best = design
    while high - low > 1:
        middle = (low + high) // 2
        candidate = solve(middle)
        if candidate.cost <= target:
            high, best = middle, candidate
        else:
            low = middle
    return high, best
