"""The SPS region against the asymptotic ellipsoid, for two parameters."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..checks import as_count, as_float_array
from ..errors import DimensionError, InputTypeError
from ..uncertainty import Ellipsoid
from .sps import SPSRegion

__all__ = ["plot_sps_region"]


def _ellipse(ellipsoid: Ellipsoid, n_points: int = 200) -> np.ndarray:
    """Boundary points of a 2-D ellipsoid, shape (2, n_points)."""
    values, vectors = np.linalg.eigh(ellipsoid.chi2 * ellipsoid.covariance)
    angle = np.linspace(0.0, 2.0 * np.pi, n_points)
    circle = np.stack([np.cos(angle), np.sin(angle)])
    return ellipsoid.center[:, None] + vectors @ (np.sqrt(values)[:, None] * circle)


def _limits(region: SPSRegion, ellipsoid: Ellipsoid | None, limits: Any) -> np.ndarray:
    if limits is not None:
        limits = as_float_array(limits, "limits", ndim=2)
        if limits.shape != (2, 2) or np.any(limits[:, 1] <= limits[:, 0]):
            raise DimensionError(
                f"limits must be [[x_min, x_max], [y_min, y_max]] with min < max, got {limits}"
            )
        return limits
    if region.structure.na == 0:
        low, high = region.bounding_box()
    elif ellipsoid is not None:
        half = 2.0 * np.sqrt(ellipsoid.chi2 * np.diag(ellipsoid.covariance))
        low, high = ellipsoid.center - half, ellipsoid.center + half
    else:
        raise InputTypeError("an ARX region needs limits= or an ellipsoid to size the plot")
    margin = 0.1 * (high - low)
    return np.stack([low - margin, high + margin], axis=1)


def plot_sps_region(
    region: SPSRegion,
    *,
    ellipsoid: Ellipsoid | None = None,
    true_theta: Any = None,
    limits: Any = None,
    grid_points: int = 160,
    ax: Any = None,
) -> Any:
    """The SPS region (membership on a grid), its bounding ellipsoid and the asymptotic one.

    Parameters
    ----------
    region : SPSRegion
        Of a two-parameter ARX or FIR model.
    ellipsoid : Ellipsoid, optional
        The asymptotic confidence ellipsoid (6.8) to compare with.
    true_theta : array_like, shape (2,), optional
        θ0, drawn as a star.
    limits : array_like, shape (2, 2), optional
        [[θ1_min, θ1_max], [θ2_min, θ2_max]]; by default the bounding box (FIR) or
        twice the ellipsoid's box (ARX).
    grid_points : int
        Grid points per axis (the membership test is vectorised over the grid).
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    if not isinstance(region, SPSRegion):
        raise InputTypeError(f"region must be an SPSRegion, got {type(region).__name__}")
    if region.structure.n_params != 2:
        raise DimensionError(
            f"region must have 2 parameters to be drawn, got {region.structure.n_params}"
        )
    if ellipsoid is not None and not isinstance(ellipsoid, Ellipsoid):
        raise InputTypeError(f"ellipsoid must be an Ellipsoid, got {type(ellipsoid).__name__}")
    grid_points = as_count(grid_points, "grid_points", 10)
    box = _limits(region, ellipsoid, limits)
    axis = ax if ax is not None else plt.subplots(figsize=(5.5, 5))[1]
    x, y = (np.linspace(*box[i], grid_points) for i in range(2))
    mesh = np.stack(np.meshgrid(x, y), axis=-1).reshape(-1, 2)
    inside = region.contains(mesh).reshape(grid_points, grid_points)
    axis.contourf(x, y, inside.astype(float), levels=[0.5, 1.5], colors=["C1"], alpha=0.35)
    axis.contour(x, y, inside.astype(float), levels=[0.5], colors=["C1"], linewidths=1.2)
    axis.plot([], [], color="C1", lw=6, alpha=0.5, label=f"SPS region ({region.confidence:.0%})")
    if region.structure.na == 0:
        outer = _ellipse(region.bounding_ellipsoid())
        axis.plot(*outer, "--", color="C1", lw=1, label="SPS bounding ellipsoid")
    if ellipsoid is not None:
        level = "" if ellipsoid.alpha is None else f" ({ellipsoid.alpha:.0%})"
        axis.plot(*_ellipse(ellipsoid), color="C0", lw=1.5, label=f"asymptotic ellipsoid{level}")
    axis.plot(*region.theta_ls, "o", color="k", ms=4, label="least squares")
    if true_theta is not None:
        theta = as_float_array(true_theta, "true_theta")
        axis.plot(*theta[:2], "k*", ms=11, label="θ0")
    names = region.structure.parameter_names
    axis.set_xlabel(names[0])
    axis.set_ylabel(names[1])
    axis.set_xlim(*box[0])
    axis.set_ylim(*box[1])
    axis.legend(loc="upper right", fontsize="small", framealpha=0.8)
    axis.set_title(f"{type(region.structure).__name__}, N = {region.n_samples}")
    axis.grid(True, alpha=0.3)
    return axis
