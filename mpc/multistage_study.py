"""Constraint satisfaction of process MPCs over many plants drawn from the ellipsoid U.

:func:`compare_over_plants` runs the closed loop of each controller on each
plant (parameter vectors, e.g. draws from N(θ̂, P) inside U, Bombois (2013)
(6.8)), interleaved plant by plant (nominal, multi-stage, nominal, ...) so that
their solve times are measured under the same load, and records for one bounded
state its trace at the sampling instants, the excess over the bound per plant and
the CPU time per step. :func:`plot_bound_traces` draws the traces of each
controller with the bound.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from casadi_oed.checks import as_count, as_float_array, as_number
from casadi_oed.criteria import Criterion
from casadi_oed.errors import DimensionError, InputError, InputTypeError

from .process_controller import ProcessMPC
from .process_model import ProcessModel
from .process_simulation import ProcessSimulator, run_process_loop

__all__ = ["BoundStudy", "compare_over_plants", "plot_bound_traces"]


@dataclass(frozen=True)
class BoundStudy:
    """One controller's closed loops over M plants, seen through one upper bound.

    Attributes
    ----------
    label : str
    traces : numpy.ndarray, shape (M, T + 1)
        The bounded state at t = 0..T (T steps; the last is the state after the loop).
    upper : float
        The bound.
    excess : numpy.ndarray, shape (M,)
        max_t (trace − upper)⁺ per plant.
    cpu_time : numpy.ndarray, shape (M, T)
        CPU time of every solve (s).
    failed : int
        Solves that did not succeed (recorded, their input applied).
    tolerance : float
        An excess above it counts as a violation.
    """

    label: str
    traces: np.ndarray
    upper: float
    excess: np.ndarray
    cpu_time: np.ndarray
    failed: int
    tolerance: float

    @property
    def violations(self) -> int:
        """Plants whose excess exceeds the tolerance."""
        return int(np.sum(self.excess > self.tolerance))

    def summary(self) -> list[Criterion]:
        """Violations, largest excess and median solve time (measurements)."""
        n = len(self.excess)
        return [
            Criterion(f"{self.label}: violations", None, f"{self.violations} of {n} plants"),
            Criterion(f"{self.label}: max excess", None, f"{self.excess.max():.4g}"),
            Criterion(
                f"{self.label}: median CPU per step", None, f"{np.median(self.cpu_time):.4g} s"
            ),
        ]


def compare_over_plants(
    controllers: Mapping[str, ProcessMPC],
    model: ProcessModel,
    plants: Any,
    steps: int,
    *,
    x0: Any,
    t_step: float,
    state: int,
    upper: float,
    tolerance: float = 1e-6,
) -> dict[str, BoundStudy]:
    """Closed loops of every controller on every plant; the bound on ``state`` judged.

    Parameters
    ----------
    controllers : dict of str to ProcessMPC
        Run in this order on each plant (interleaved timing).
    model : ProcessModel
        The plant model; each plant is it with one row of ``plants`` as parameters.
    plants : array_like, shape (M, n_p)
    steps : int
        T, the steps of each loop.
    x0 : array_like
    t_step : float
    state : int
        Index of the bounded state (the CSTR's T_R: 2).
    upper : float
        Its upper bound.
    tolerance : float
        Excess counted as a violation (≥ 0).

    Returns
    -------
    dict of str to BoundStudy
    """
    if not isinstance(controllers, Mapping) or not controllers:
        raise InputTypeError(f"controllers must be a non-empty dict, got {controllers!r}")
    for label, controller in controllers.items():
        if not isinstance(controller, ProcessMPC):
            raise InputTypeError(
                f"controllers[{label!r}] must be a ProcessMPC, got {type(controller).__name__}"
            )
    if not isinstance(model, ProcessModel):
        raise InputTypeError(f"model must be a ProcessModel, got {type(model).__name__}")
    plants = as_float_array(plants, "plants", ndim=2)
    if plants.shape[1] != model.n_parameters:
        raise DimensionError(
            f"plants has shape {plants.shape} but the model has {model.n_parameters} "
            f"parameters: expected (M, {model.n_parameters})"
        )
    steps = as_count(steps, "steps", 1)
    if not isinstance(state, int | np.integer) or not 0 <= state < model.n_states:
        raise InputError(f"state must be a state index in 0..{model.n_states - 1}, got {state!r}")
    upper = as_number(upper, "upper")
    tolerance = as_number(tolerance, "tolerance", lower=0.0)
    simulator = ProcessSimulator(model, t_step, p=plants[0])
    traces = {label: np.zeros((len(plants), steps + 1)) for label in controllers}
    times = {label: np.zeros((len(plants), steps)) for label in controllers}
    failed = dict.fromkeys(controllers, 0)
    for row, parameters in enumerate(plants):
        simulator.p = parameters.copy()
        for label, controller in controllers.items():
            controller.reset()
            log = run_process_loop(controller, simulator, steps, x0=x0)
            traces[label][row] = np.append(log.x[:, state], simulator.x[state])
            times[label][row] = log.cpu_time
            failed[label] += int(np.sum(~log.success))
    return {
        label: BoundStudy(
            label,
            traces[label],
            upper,
            np.maximum(traces[label] - upper, 0.0).max(axis=1),
            times[label],
            failed[label],
            tolerance,
        )
        for label in controllers
    }


def plot_bound_traces(
    studies: Mapping[str, BoundStudy], *, t_step: float, name: str = "T_R", unit: str = ""
):
    """One panel per controller: every plant's trace, violators in red, the bound dashed.

    ``name`` labels the axis, ``unit`` (e.g. ``" °C"``) follows the excess in the titles.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if not isinstance(studies, Mapping) or not studies:
        raise InputTypeError(f"studies must be a non-empty dict of BoundStudy, got {studies!r}")
    figure, axes = plt.subplots(
        1, len(studies), figsize=(5.0 * len(studies), 3.8), sharey=True, squeeze=False
    )
    for axis, (label, study) in zip(axes[0], studies.items(), strict=True):
        time = t_step * np.arange(study.traces.shape[1])
        bad = study.excess > study.tolerance
        for trace, violates in zip(study.traces, bad, strict=True):
            axis.plot(time, trace, color="tab:red" if violates else "tab:blue", lw=0.7, alpha=0.5)
        axis.axhline(study.upper, color="k", ls="--", lw=1.2, label=f"bound {study.upper:g}")
        axis.set_title(
            f"{label}: {study.violations}/{len(study.excess)} plants violate, "
            f"max excess {study.excess.max():.3g}{unit}",
            fontsize=9,
        )
        axis.set_xlabel("time [h]")
        axis.grid(alpha=0.3)
        axis.legend(loc="lower right", fontsize=8)
    axes[0][0].set_ylabel(name)
    figure.tight_layout()
    return figure
