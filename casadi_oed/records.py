"""Prediction errors of one or several experiments, and the Gauss–Newton search of (6.4).

Several experiments (a merged :class:`~casadi_oed.experiment.Dataset`, what
MATLAB's ``merge`` of ``iddata`` gives) are one criterion: the sum of the
squared prediction errors of each record, each predictor started at rest at the
record's first sample, so that no error is computed across the seam between
two records. Their gradients ψ(t, θ) stack the same way, and the information
Σ ψψᵀ/σ² (6.7) is the sum of the records' informations.

The search filters all records at once: they are the rows of one array, each
record right-aligned behind zeros up to the longest one (:attr:`Records.padded`).
A predictor at rest fed with zeros stays at rest, so each record's ε and ψ are
those of the record alone and the padding contributes exact zeros to every sum.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .errors import SolverError
from .experiment import Dataset
from .structures import PolynomialStructure, filter_errors, predictor_radius

__all__ = ["Records", "gauss_newton", "regularised_criterion"]


@dataclass(frozen=True)
class Records:
    """The (u, y) records of one or more experiments, for a model structure.

    Parameters
    ----------
    structure : PolynomialStructure
    inputs, outputs : tuple of numpy.ndarray
        u and y of each record (already scaled by the caller if need be).
    """

    structure: PolynomialStructure
    inputs: tuple[np.ndarray, ...]
    outputs: tuple[np.ndarray, ...]

    @classmethod
    def from_dataset(cls, structure: PolynomialStructure, data: Dataset) -> Records:
        """One record per experiment of ``data`` (:meth:`Dataset.experiments`)."""
        parts = data.experiments()
        return cls(structure, tuple(p.u for p in parts), tuple(p.y for p in parts))

    def scaled(self, input_scale: float, output_scale: float) -> Records:
        """Records of u / input_scale, y / output_scale (the same arrays for scales of 1)."""
        if input_scale == 1.0 and output_scale == 1.0:
            return self
        return Records(
            self.structure,
            tuple(u / input_scale for u in self.inputs),
            tuple(y / output_scale for y in self.outputs),
        )

    @property
    def n_samples(self) -> int:
        """Total number of samples."""
        return int(sum(u.size for u in self.inputs))

    @property
    def u(self) -> np.ndarray:
        """All inputs end to end."""
        return self.inputs[0] if len(self.inputs) == 1 else np.concatenate(self.inputs)

    @property
    def y(self) -> np.ndarray:
        """All outputs end to end."""
        return self.outputs[0] if len(self.outputs) == 1 else np.concatenate(self.outputs)

    @cached_property
    def padded(self) -> tuple[np.ndarray, np.ndarray]:
        """u and y with one record per row, right-aligned behind zeros (1-D for one record)."""
        if len(self.inputs) == 1:
            return self.inputs[0], self.outputs[0]
        length = max(u.size for u in self.inputs)
        u = np.zeros((len(self.inputs), length))
        y = np.zeros_like(u)
        for row, (u_part, y_part) in enumerate(zip(self.inputs, self.outputs, strict=True)):
            u[row, length - u_part.size :] = u_part
            y[row, length - y_part.size :] = y_part
        return u, y

    def padded_errors(
        self, polys: dict[str, np.ndarray], gradient: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """ε (shape (M,)) and ψ as rows (shape (k, M)) on :attr:`padded`, M ≥ N.

        ``polys`` are the structure's checked polynomials at θ. The padding gives
        zero entries of ε and zero columns of ψ, so sums over them are the sums
        over the records.
        """
        u, y = self.padded
        eps, psi = filter_errors(self.structure, polys, u, y, gradient)
        if psi is None:
            return eps.reshape(-1), None
        return eps.reshape(-1), psi.reshape(psi.shape[0], -1)

    def _compact(self, values: np.ndarray) -> np.ndarray:
        """The entries (last axis) of a padded array that belong to the records, end to end."""
        if len(self.inputs) == 1:
            return values
        length = self.padded[0].shape[-1]
        rows = values.reshape(*values.shape[:-1], len(self.inputs), length)
        return np.concatenate(
            [rows[..., i, length - u.size :] for i, u in enumerate(self.inputs)], axis=-1
        )

    def errors(self, theta: np.ndarray) -> np.ndarray:
        """ε(t, θ) of every record, end to end."""
        polys = self.structure.polynomials(theta)
        return self._compact(self.padded_errors(polys, gradient=False)[0])

    def errors_and_gradients(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ε and ψ = −∂ε/∂θ (shape (N, k)) of every record, stacked."""
        eps, psi = self.padded_errors(self.structure.polynomials(theta))
        return self._compact(eps), self._compact(psi).T

    def steady_gram(self, psi: np.ndarray, start: int) -> tuple[np.ndarray, int]:
        """Σ ψψᵀ over the samples t ≥ ``start`` of each record, and their number.

        ``psi`` is the (k, M) array of :meth:`padded_errors`.
        """
        if len(self.inputs) == 1:
            steady = psi[:, start:]
            return steady @ steady.T, steady.shape[1]
        length = self.padded[0].shape[-1]
        rows = psi.reshape(psi.shape[0], len(self.inputs), length)
        gram, count = np.zeros((psi.shape[0], psi.shape[0])), 0
        for i, u in enumerate(self.inputs):
            steady = rows[:, i, length - u.size + min(start, u.size) :]
            gram += steady @ steady.T
            count += steady.shape[1]
        return gram, count


def regularised_criterion(eps: np.ndarray, theta: np.ndarray, prior: Any, variance: float) -> float:
    """Σ ε²/σ² + (θ − θ_prior)ᵀ P_prior⁻¹ (θ − θ_prior) (the criterion of (8.6)/(9.1))."""
    return _criterion(float(eps @ eps), theta, prior, variance)


def _criterion(squares: float, theta: np.ndarray, prior: Any, variance: float) -> float:
    """:func:`regularised_criterion` from Σ ε² = ``squares``."""
    value = squares / variance
    if prior is not None:
        offset = theta - prior.theta
        value += float(offset @ prior.information @ offset)
    return value


def gauss_newton(
    records: Records,
    theta: np.ndarray,
    prior: Any,
    noise_variance: float | None,
    settings: Any,
) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
    """Damped Gauss–Newton with step halving inside the stable-predictor region.

    Every record is filtered in the same call (:meth:`Records.padded_errors`);
    the arguments are trusted (:func:`~casadi_oed.identify` checks them once).

    Parameters
    ----------
    records : Records
    theta : numpy.ndarray
        Starting point (its predictor must be stable).
    prior : Prior or None
    noise_variance : float or None
        σ_e² weighing the data against the prior (re-estimated when None).
    settings : IdentificationSettings
        ``max_iterations`` and ``tolerance``.

    Returns
    -------
    tuple
        θ, the iterations used, and ε (shape (M,)), ψ (shape (k, M)) at θ in the
        padded layout of :meth:`Records.padded_errors` (reused for the covariance).
    """
    structure, n = records.structure, records.n_samples
    y_power = float(sum(y @ y for y in records.outputs))
    floor = 1e-30 * max(y_power, 1e-300)
    polys = structure._split(theta)
    for iteration in range(1, settings.max_iterations + 1):
        eps, psi = records.padded_errors(polys)
        squares = float(eps @ eps)
        variance = noise_variance or (max(squares / n, 1e-300) if prior else 1.0)
        cost = _criterion(squares, theta, prior, variance)
        gradient = psi @ eps / variance
        hessian = psi @ psi.T / variance
        if prior is not None:
            gradient -= prior.information @ (theta - prior.theta)
            hessian += prior.information
        scale = np.sqrt(np.diag(hessian))
        scale[scale == 0.0] = 1.0
        step = np.linalg.lstsq(hessian / np.outer(scale, scale), gradient / scale, rcond=1e-14)[0]
        step /= scale
        predicted = float(gradient @ step)
        if squares <= floor or predicted <= settings.tolerance * cost:
            return theta, iteration, eps, psi

        def decreases(
            candidate: dict[str, np.ndarray],
            theta: np.ndarray,
            bound: float = cost,
            variance: float = variance,
        ) -> bool:
            if predictor_radius(candidate) >= 1.0:
                return False
            errors = records.padded_errors(candidate, gradient=False)[0]
            return _criterion(float(errors @ errors), theta, prior, variance) < bound

        found = _line_search(structure, theta, step, decreases)
        if found is None:
            # No decrease along the Gauss–Newton direction: we are at the minimum
            # to within rounding (typical of zero-residual, noise-free data), or the
            # minimum lies on the boundary of the stable-predictor region.
            if predicted <= 1e-8 * cost or squares <= 1e6 * floor:
                return theta, iteration, eps, psi
            raise SolverError(
                f"Gauss–Newton found no decrease of the criterion at iteration {iteration} "
                f"(predicted relative decrease {predicted / cost:.3g}); the minimum may lie on "
                "the stability boundary of the predictor (a root of C or F on the unit circle)",
                solver="gauss-newton",
                status="line_search_failed",
            )
        theta, polys = found
    raise SolverError(
        f"Gauss–Newton did not converge in max_iterations={settings.max_iterations}",
        solver="gauss-newton",
        status="max_iterations",
    )


def _line_search(
    structure: PolynomialStructure, theta: np.ndarray, step: np.ndarray, decreases: Any
) -> tuple[np.ndarray, dict[str, np.ndarray]] | None:
    """Halve the step until ``decreases(polynomials, candidate)``; the θ and its polynomials."""
    length = 1.0
    for _ in range(50):
        candidate = theta + length * step
        polys = structure._split(candidate)
        if decreases(polys, candidate):
            return candidate, polys
        length *= 0.5
    return None
