"""Robust (expected) design over the parameter uncertainty, and designs evaluated at other θ.

A local design is optimal at the θ it was computed at; the true θ lies
somewhere in the current uncertainty ellipsoid {θ : (θ − θ̂)ᵀ P⁻¹ (θ − θ̂) ≤ χ²}
(Bombois (2013) §9.2). The robust design maximises the criterion averaged
over parameter samples of that ellipsoid's Gaussian, E_θ[φ(M(z, θ))]
(Pronzato and Walter, Math. Biosci. 75:103, 1985: "ED-optimal" for D):

* :func:`sigma_points` — the 2k points θ̂ ± √k · L e_i (L Lᵀ = P), equal
  weights, which integrate quadratics in θ exactly (the cubature rule of
  Arasaratnam and Haykin, IEEE TAC 54(6):1254, 2009);
* :func:`ellipsoid_samples` — Gaussian draws N(θ̂, P);
* :func:`robust_design` — :func:`~casadi_oed.nonlinear.optimal.optimal_design`
  with the criterion averaged over the samples (D, A, pseudo-A);
* :func:`criterion_at` — a design's criterion at many θ (worst case, median).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..checks import as_count, as_float_array, check_positive_definite
from ..errors import DimensionError, InputError, InputTypeError
from .doe import DesignResult
from .fisher import BatchExperiment
from .ode import ODEModel
from .optimal import design_problem, optimal_design
from .space import DesignSpace

__all__ = ["criterion_at", "ellipsoid_samples", "robust_design", "sigma_points"]


def _centre_and_root(theta: Any, covariance: Any) -> tuple[np.ndarray, np.ndarray]:
    theta = as_float_array(theta, "theta")
    covariance = as_float_array(covariance, "covariance", ndim=2)
    if covariance.shape != (theta.size, theta.size):
        raise DimensionError(
            f"covariance must be {theta.size}x{theta.size} (theta's size), got {covariance.shape}"
        )
    check_positive_definite(covariance, "covariance")
    return theta, np.linalg.cholesky(0.5 * (covariance + covariance.T))


def sigma_points(theta: Any, covariance: Any) -> np.ndarray:
    """The 2k cubature points θ ± √k · L e_i of N(θ, P), shape (2k, k)."""
    theta, root = _centre_and_root(theta, covariance)
    k = theta.size
    offsets = np.sqrt(k) * root.T
    return np.vstack([theta + offsets, theta - offsets])


def ellipsoid_samples(
    theta: Any, covariance: Any, n: int, *, rng: np.random.Generator
) -> np.ndarray:
    """``n`` draws of N(θ, P), shape (n, k)."""
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    theta, root = _centre_and_root(theta, covariance)
    n = as_count(n, "n", 1)
    return theta + rng.standard_normal((n, theta.size)) @ root.T


def robust_design(
    model: ODEModel,
    template: BatchExperiment,
    space: DesignSpace | None = None,
    criterion: Any = "D",
    *,
    theta: Any,
    covariance: Any,
    n_samples: int | None = None,
    rng: np.random.Generator | None = None,
    **options: Any,
) -> DesignResult:
    """The design maximising the criterion averaged over the ellipsoid N(θ, P).

    Parameters
    ----------
    model, template, space, criterion
        As for :func:`~casadi_oed.nonlinear.optimal.optimal_design` (D, A or pseudo-A).
    theta, covariance : array_like
        The current estimate and its covariance.
    n_samples : int, optional
        Gaussian draws (with ``rng``); the 2k :func:`sigma_points` by default.
    rng : numpy.random.Generator, optional
    **options
        Further keywords of :func:`optimal_design` (not ``theta``/``samples``).
    """
    for word in ("samples",):
        if word in options:
            raise InputError(f"robust_design draws its own {word}: do not pass {word}=")
    if n_samples is None:
        samples = sigma_points(theta, covariance)
    else:
        if rng is None:
            raise InputError("n_samples draws need rng=numpy.random.default_rng(seed)")
        samples = ellipsoid_samples(theta, covariance, n_samples, rng=rng)
    return optimal_design(model, template, space, criterion, samples=samples, **options)


def criterion_at(
    model: ODEModel,
    template: BatchExperiment,
    space: DesignSpace | None,
    design: DesignResult,
    thetas: Any,
    *,
    criterion: Any = None,
    prior_information: Any = None,
) -> np.ndarray:
    """The criterion of ``design`` (its design vectors) at every θ of ``thetas``, shape (n,).

    Evaluated with the design integrator (the model's settings).
    """
    if not isinstance(design, DesignResult):
        raise InputTypeError(f"design must be a DesignResult, got {type(design).__name__}")
    thetas = as_float_array(thetas, "thetas", ndim=2)
    if thetas.shape[1] != model.n_params:
        raise DimensionError(f"thetas must have {model.n_params} columns, got {thetas.shape}")
    options = {"n_experiments": len(design.points), "prior_information": prior_information}
    nlp = design_problem(model, template, space, criterion or design.criterion, options)
    if nlp.layout.names != design.names:
        raise InputError("design was made over another design space than space")
    return np.array(
        [nlp.criterion.value(nlp.information(design.vector, theta)) for theta in thetas]
    )
