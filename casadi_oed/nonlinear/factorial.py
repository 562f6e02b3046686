"""A full-factorial map of a design criterion over two design variables, and its heatmap.

Every other design variable is held at a given design point (the template's
values by default); the criterion is evaluated at each grid node with the
design integrator (:mod:`~casadi_oed.nonlinear.design_information`), the
information plus the prior. What Pyomo.DoE's ``compute_FIM_full_factorial``
and its figure give, for any criterion of :mod:`~casadi_oed.nonlinear.optimality`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_float_array, check_keys
from ..errors import DimensionError, InputError, InputTypeError
from .fisher import BatchExperiment
from .ode import ODEModel
from .optimal import design_problem, start_vector
from .space import DesignPoint, DesignSpace

__all__ = ["FactorialMap", "factorial_figure", "factorial_map"]


@dataclass(frozen=True)
class FactorialMap:
    """The criterion on a grid of two design variables.

    Attributes
    ----------
    names : tuple of str
        (x, y) design variable names.
    x, y : numpy.ndarray
        Grid values of each.
    values : numpy.ndarray, shape (len(y), len(x))
        The criterion at (x[j], y[i]) in ``values[i, j]``.
    criterion : str
    informations : numpy.ndarray, shape (len(y), len(x), k, k)
        The information at each node.
    """

    names: tuple[str, str]
    x: np.ndarray
    y: np.ndarray
    values: np.ndarray
    criterion: str
    informations: np.ndarray

    def best(self) -> tuple[float, float, float]:
        """(x, y, criterion) of the best node."""
        finite = np.where(np.isfinite(self.values), self.values, np.nan)
        maximise = self.criterion in ("D", "E", "pseudo-A")
        index = np.nanargmax(finite) if maximise else np.nanargmin(finite)
        i, j = np.unravel_index(index, self.values.shape)
        return float(self.x[j]), float(self.y[i]), float(self.values[i, j])


def factorial_map(
    model: ODEModel,
    template: BatchExperiment,
    space: DesignSpace | None,
    axes: Mapping[str, Any],
    *,
    criterion: Any = "D",
    point: DesignPoint | None = None,
    prior_information: Any = None,
    theta: Any = None,
) -> FactorialMap:
    """The criterion over the grid ``axes`` = {x name: values, y name: values}.

    A node whose information is singular gets −inf (a maximised criterion) or
    inf (a minimised one).

    Parameters
    ----------
    model, template, space
        As for :func:`~casadi_oed.nonlinear.optimal.optimal_design`.
    axes : mapping of two design variable names to their grid values
        Values inside the variables' bounds.
    criterion : str or DesignCriterion
    point : DesignPoint, optional
        The other design variables' values (the template's by default).
    prior_information, theta
        As for :func:`optimal_design`.
    """
    options = {"prior_information": prior_information, "theta": theta}
    nlp = design_problem(model, template, space, criterion, options)
    layout = nlp.layout
    if not isinstance(axes, Mapping):
        raise InputTypeError(f"axes must be a mapping of two design variables, got {axes!r}")
    axes = check_keys(axes, "axes", layout.names)
    if len(axes) != 2:
        raise InputError(f"axes must name exactly two design variables, got {list(axes)}")
    names = tuple(axes)
    grids = []
    for name in names:
        grid = np.atleast_1d(as_float_array(axes[name], f"axes[{name!r}]", ndim=None)).ravel()
        index = layout.names.index(name)
        low, high = layout.lower[index], layout.upper[index]
        if grid.size < 1 or np.any(grid < low) or np.any(grid > high):
            raise InputError(
                f"axes[{name!r}] must hold values in its bounds [{low:g}, {high:g}], got "
                f"{grid.tolist()}"
            )
        grids.append(grid)
    base = start_vector(layout, point, 1)
    k = model.n_params
    values = np.empty((grids[1].size, grids[0].size))
    informations = np.empty((grids[1].size, grids[0].size, k, k))
    first, second = (layout.names.index(n) for n in names)
    for i, y in enumerate(grids[1]):
        for j, x in enumerate(grids[0]):
            vector = base.copy()
            vector[first], vector[second] = x, y
            informations[i, j] = nlp.information(vector, nlp.centre)
            # Round-off makes a singular information's criterion a finite number.
            singular = nlp.singular_information(informations[i, j]) is not None
            worst = -np.inf if nlp.criterion.maximise else np.inf
            values[i, j] = worst if singular else nlp.criterion.value(informations[i, j])
    return FactorialMap(names, grids[0], grids[1], values, nlp.criterion.name, informations)


def factorial_figure(
    result: FactorialMap, *, title: str | None = None, labels: tuple[str, str] | None = None
) -> Any:
    """A heatmap of a :class:`FactorialMap` (matplotlib Figure; save it with
    :func:`casadi_oed.plotting.save_figure`).

    Parameters
    ----------
    result : FactorialMap
    title : str, optional
    labels : (str, str), optional
        Axis labels (the design variable names by default).
    """
    import matplotlib.pyplot as plt

    if not isinstance(result, FactorialMap):
        raise InputTypeError(f"result must be a FactorialMap, got {type(result).__name__}")
    if labels is not None and (isinstance(labels, str) or len(labels) != 2):
        raise DimensionError(f"labels must be two texts (x, y), got {labels!r}")
    figure, axis = plt.subplots(figsize=(6.4, 4.8))
    shown = {
        "D": "log10 det M",
        "A": "tr M⁻¹",
        "E": "λ_min(M)",
        "ME": "cond M",
        "pseudo-A": "tr M",
    }.get(result.criterion, result.criterion)
    # A singular node (log det = −inf) is left blank and marked rather than coloured.
    shown_values = np.ma.masked_invalid(np.where(np.isfinite(result.values), result.values, np.nan))
    mesh = axis.pcolormesh(result.x, result.y, shown_values, shading="nearest", cmap="viridis")
    figure.colorbar(mesh, ax=axis, label=shown)
    if result.values.size <= 100:
        for i, y in enumerate(result.y):
            for j, x in enumerate(result.x):
                value = result.values[i, j]
                text = f"{value:.3g}" if np.isfinite(value) else "singular"
                # Dark text on the bright end of viridis, white on the dark end.
                bright = np.isfinite(value) and mesh.norm(value) > 0.6
                colour = "white" if np.isfinite(value) and not bright else "black"
                axis.text(x, y, text, ha="center", va="center", fontsize=7, color=colour)
    best = result.best()
    axis.plot(best[0], best[1], marker="*", color="red", markersize=14, markeredgecolor="white")
    axis.set_xlabel(labels[0] if labels else result.names[0])
    axis.set_ylabel(labels[1] if labels else result.names[1])
    heading = title or f"{result.criterion}-criterion over {result.names[0]} and {result.names[1]}"
    axis.set_title(f"{heading}\nbest node (red star): {best[2]:.4g} at ({best[0]:g}, {best[1]:g})")
    return figure
