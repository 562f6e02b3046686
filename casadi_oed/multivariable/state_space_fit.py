"""Subspace start, order selection and prediction-error refinement of a state-space model.

The chain of :func:`identify_state_space`:

1. the order n, unless given, is read off the singular values of the subspace
   projection (:func:`select_state_order`, the largest gap of
   :func:`casadi_oed.subspace_identify`);
2. the PO-MOESP subspace estimate of that order is brought into the observable
   canonical form by a similarity transform
   (:meth:`StateSpaceStructure.initial_theta`);
3. the prediction-error method refines it: Gauss–Newton on log det Λ̂(θ)
   (:func:`casadi_oed.multivariable.identify_multivariable`) with the exact
   gradients ψ of :meth:`StateSpaceStructure.prediction_error_and_gradient`;
4. the estimate carries P_θ = (Σ ψ Λ̂⁻¹ ψᵀ)⁻¹ (Bombois (2013) (6.7) with the
   noise covariance matrix), the ellipsoid U (6.8) and the per-channel
   frequency-response uncertainty.

The full parametrisation is not identifiable (n² directions of similarity leave
G and H unchanged), so the prediction-error method, whose P_θ must be an
inverse, runs on the observable canonical form; the covariance of a full θ on
its identifiable subspace is :func:`identifiable_covariance`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..checks import as_count
from ..dataset import Dataset
from ..errors import DimensionError, InputTypeError, NotInformativeError
from ..subspace import SubspaceOptions, subspace_identify
from ..subspace_model import as_signal_matrix
from .estimate import MultivariableEstimate
from .pem import MultivariableSettings, identify_multivariable
from .state_space import StateSpaceParametrisation, StateSpaceStructure

__all__ = ["identifiable_covariance", "identify_state_space", "select_state_order"]


def select_state_order(
    u: Any, y: Any, *, max_order: int = 10, future_horizon: int | None = None
) -> int:
    """The order with the largest gap log σ_n − log σ_{n+1} of the subspace singular values.

    Parameters
    ----------
    u, y : array_like
        (N, m) inputs and (N, p) outputs.
    max_order : int
        Largest order considered.
    future_horizon : int or None
        Block rows of the subspace projection (``None``: ⌈max_order/p⌉ + 2, enough
        for every order up to ``max_order``).

    Raises
    ------
    InputError
        If the data are too short for the horizons ``max_order`` needs (an
        order the data cannot carry).
    """
    max_order = as_count(max_order, "max_order", 1)
    y = as_signal_matrix(y, "y")
    if future_horizon is None:
        future_horizon = int(np.ceil(max_order / y.shape[1])) + 2
    options = SubspaceOptions(future_horizon=future_horizon, max_order=max_order)
    return subspace_identify(u, y, None, options=options).order


def identify_state_space(
    data: Dataset,
    n_states: int | None = None,
    *,
    max_order: int = 10,
    feedthrough: bool = False,
    noise_model: bool = True,
    observability_indices: Any = None,
    settings: MultivariableSettings | None = None,
) -> MultivariableEstimate:
    """Subspace start and prediction-error refinement of an innovations state-space model.

    Parameters
    ----------
    data : Dataset
        u of shape (N, m), y of shape (N, p), open loop for the subspace start
        (which reads merged experiments as one record; the refinement filters
        each experiment from rest).
    n_states : int or None
        n; ``None`` selects it with :func:`select_state_order` (up to ``max_order``).
    max_order : int
        Largest order of the automatic selection.
    feedthrough, noise_model, observability_indices
        As in :class:`StateSpaceStructure` (observable canonical form).
    settings : MultivariableSettings, optional
        Gauss–Newton settings.

    Returns
    -------
    MultivariableEstimate
        θ̂ in the observable canonical form, P_θ, Λ̂; ``metadata["subspace_theta"]``
        is the subspace start and ``metadata["subspace_fit_percent"]`` its
        one-step fit per output (the refined one is ``metadata["fit_percent"]``).

    Raises
    ------
    InputTypeError
        If ``data`` is not a Dataset.
    InputError
        If the data cannot carry the order (too short for its horizons).
    NotInformativeError
        If the realisation is not observable through the observability
        indices (the output channel is named) or the data do not excite every
        direction (the input channel is named).
    """
    if not isinstance(data, Dataset):
        raise InputTypeError(f"data must be a Dataset, got {type(data).__name__}")
    u, y = _matrix(data.u), _matrix(data.y)
    if n_states is None:
        n_states = select_state_order(u, y, max_order=max_order)
    structure = StateSpaceStructure(
        n_states,
        u.shape[1],
        y.shape[1],
        observability_indices=observability_indices,
        feedthrough=feedthrough,
        noise_model=noise_model,
    )
    start = structure.initial_theta(u, y)
    estimate = identify_multivariable(structure, data, theta_init=start, settings=settings)
    errors = structure.prediction_error(start, u, y)
    metadata = dict(
        estimate.metadata,
        subspace_theta=start.tolist(),
        subspace_fit_percent=_fit(y, errors),
        order=n_states,
    )
    return MultivariableEstimate(
        structure=estimate.structure,
        theta=estimate.theta,
        covariance=estimate.covariance,
        noise_covariance=estimate.noise_covariance,
        n_samples=estimate.n_samples,
        information=estimate.information,
        iterations=estimate.iterations,
        metadata=metadata,
        sampling_time=estimate.sampling_time,
    )


def _matrix(values: Any) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    return array[:, None] if array.ndim == 1 else array


def _fit(y: np.ndarray, eps: np.ndarray) -> list[float | None]:
    spread = np.linalg.norm(y - y.mean(axis=0), axis=0)
    miss = np.linalg.norm(eps, axis=0)
    return [
        None if s == 0 else float(100.0 * (1.0 - e / s)) for s, e in zip(spread, miss, strict=True)
    ]


def identifiable_covariance(
    structure: StateSpaceStructure, theta: Any, information: Any
) -> np.ndarray:
    """P_θ on the identifiable subspace: the pseudo-inverse of the information off the orbit.

    For ``FULL``, θ and every similar realisation T·θ give the same G and H;
    the tangent of that orbit at θ is spanned by (XA − AX, XB, −CX, XK, 0) for
    the n² matrices X = E_rs. With Q an orthonormal basis of its orthogonal
    complement (the data-driven local coordinates), P_θ = Q (Qᵀ M Q)⁻¹ Qᵀ with
    M = Σ ψ Λ⁻¹ ψᵀ. For ``OBSERVABLE`` there is no orbit: P_θ = M⁻¹.

    Raises
    ------
    NotInformativeError
        If M is singular also on the identifiable subspace.
    """
    theta = structure.check_theta(theta)
    information = np.asarray(information, dtype=float)
    k = structure.n_params
    if information.shape != (k, k):
        raise DimensionError(f"information must be {k}x{k}, got shape {information.shape}")
    basis = np.eye(k)
    if structure.parametrisation is StateSpaceParametrisation.FULL:
        basis = _orbit_complement(structure, theta)
    reduced = basis.T @ information @ basis
    values = np.linalg.eigvalsh(0.5 * (reduced + reduced.T))
    if values[0] <= 1e-12 * max(values[-1], 1e-300):
        raise NotInformativeError(
            f"the information matrix is singular on the identifiable subspace "
            f"(eigenvalues {values[0]:.3g} to {values[-1]:.3g}): the data do not determine "
            f"every parameter of {structure!r}",
            basis @ np.linalg.eigh(reduced)[1][:, :1],
            structure.parameter_names,
        )
    return basis @ np.linalg.solve(reduced, basis.T)


def _orbit_complement(structure: StateSpaceStructure, theta: np.ndarray) -> np.ndarray:
    mats = structure.matrices(theta)
    n = structure.n_states
    tangent = []
    for r in range(n):
        for s in range(n):
            x = np.zeros((n, n))
            x[r, s] = 1.0
            moved = {
                "A": x @ mats["A"] - mats["A"] @ x,
                "B": x @ mats["B"],
                "C": -mats["C"] @ x,
                "D": np.zeros_like(mats["D"]),
                "K": x @ mats["K"],
            }
            tangent.append([moved[key][row, col] for key, row, col in structure._free_entries()])
    left, values, _ = np.linalg.svd(np.array(tangent).T, full_matrices=True)
    rank = int(np.sum(values > 1e-10 * max(values[0], 1e-300)))
    return left[:, rank:]
