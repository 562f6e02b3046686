"""The two-scenario initialisation of the diagnosis design (Bombois (2013) §8.3, footnote 7).

Before the diagnosis experiment, both hypotheses get an a-priori estimate of θ0
from *routine* closed-loop data (r = 0), each with part of the model fixed:

* θ_H0: G fixed to the commissioning plant G(θ_com), H re-estimated;
* θ_H1: H fixed to H(θ_com), G re-estimated.

With one part fixed the routine data suffice (footnote 7): with H known, the
predictor ε = H⁻¹(1 + G C) y distinguishes every G as soon as C ≠ 0. This needs
G and H parametrised independently, i.e. a Box–Jenkins structure (ARX and
ARMAX share A between G and H). Each estimate minimises the criterion (6.4) over
its free parameters by Gauss–Newton with step halving inside the stable-
predictor region, and reports P = σ̂² (ψ_fᵀ ψ_f)⁻¹ of the free part (6.7).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_count, as_number
from ..errors import InputError, InputTypeError, NotInformativeError, SolverError
from ..experiment import Dataset
from ..structures import BJ, PolynomialStructure

__all__ = ["PartialEstimate", "TwoScenarios", "fixed_part_estimate", "two_scenario_initialisation"]


@dataclass(frozen=True)
class PartialEstimate:
    """A prediction-error estimate with some parameters held fixed.

    Attributes
    ----------
    theta : numpy.ndarray, shape (k,)
        Fixed entries as given, free entries estimated.
    free : numpy.ndarray of bool, shape (k,)
    covariance : numpy.ndarray, shape (n_free, n_free)
        P of the free entries, (6.7).
    noise_variance : float
        σ̂_e² = (1/N) Σ ε².
    iterations : int
    """

    theta: np.ndarray
    free: np.ndarray
    covariance: np.ndarray
    noise_variance: float
    iterations: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "theta": self.theta.tolist(),
            "free": self.free.tolist(),
            "covariance": self.covariance.tolist(),
            "noise_variance": self.noise_variance,
            "iterations": self.iterations,
        }


def fixed_part_estimate(
    structure: PolynomialStructure,
    data: Dataset,
    theta_fixed: Any,
    free: Any,
    *,
    max_iterations: int = 100,
    tolerance: float = 1e-12,
) -> PartialEstimate:
    """Minimise Σ ε²(t, θ) (6.4) over the entries ``free`` of θ, the others at ``theta_fixed``.

    Parameters
    ----------
    structure : PolynomialStructure
    data : Dataset
        Open- or closed-loop data (only u and y are used).
    theta_fixed : array_like, shape (k,)
        Values of the fixed entries, and the start of the free ones.
    free : array_like of bool, shape (k,)
    max_iterations, tolerance : int, float
        Gauss–Newton limits (relative predicted decrease).

    Raises
    ------
    NotInformativeError
        If the free parameters are not identifiable from the data.
    SolverError
        If the iteration does not converge (status attached).
    """
    if not isinstance(structure, PolynomialStructure):
        raise InputTypeError(
            f"structure must be a PolynomialStructure, got {type(structure).__name__}"
        )
    if not isinstance(data, Dataset):
        raise InputTypeError(f"data must be a Dataset, got {type(data).__name__}")
    data.require_single_channel("the scenario estimate")
    max_iterations = as_count(max_iterations, "max_iterations", 1)
    tolerance = as_number(tolerance, "tolerance", lower=0.0, upper=1.0, lower_open=True)
    theta = structure.check_theta(theta_fixed, "theta_fixed").copy()
    mask = np.asarray(free)
    if mask.dtype != bool:
        raise InputTypeError(f"free must be a boolean mask of {theta.size} entries, got {free!r}")
    free = mask
    if free.shape != theta.shape or not free.any():
        raise InputError(
            f"free must be a boolean mask of {theta.size} entries with at least one True, "
            f"got {free.tolist()}"
        )
    if not structure.predictor_is_stable(theta):
        raise InputError("theta_fixed gives an unstable predictor (roots of C or F outside)")
    u, y = data.u, data.y
    for iteration in range(1, max_iterations + 1):
        eps, psi = structure.prediction_error_and_gradient(theta, u, y)
        psi = psi[:, free]
        cost = float(eps @ eps)
        gram, gradient = psi.T @ psi, psi.T @ eps
        values = np.linalg.eigvalsh(gram)
        if values.min() <= 1e-10 * values.max():
            raise NotInformativeError(
                "the data do not identify the free parameters "
                f"{[structure.parameter_names[i] for i in np.flatnonzero(free)]}",
                directions=np.linalg.eigh(gram)[1][:, :1],
                parameter_names=[structure.parameter_names[i] for i in np.flatnonzero(free)],
                theta=theta,
            )
        step = np.linalg.solve(gram, gradient)
        predicted = float(gradient @ step)
        if predicted <= tolerance * cost:
            sigma2 = cost / eps.size
            return PartialEstimate(theta, free, sigma2 * np.linalg.inv(gram), sigma2, iteration)
        length = 1.0
        for _ in range(50):
            candidate = theta.copy()
            candidate[free] += length * step
            if structure.predictor_is_stable(candidate):
                new = structure.prediction_error(candidate, u, y)
                if float(new @ new) < cost:
                    break
            length *= 0.5
        else:
            sigma2 = cost / eps.size
            if predicted <= 1e-8 * cost:
                return PartialEstimate(theta, free, sigma2 * np.linalg.inv(gram), sigma2, iteration)
            raise SolverError(
                f"Gauss–Newton on the free parameters found no decrease at iteration {iteration}",
                solver="gauss-newton",
                status="line_search_failed",
            )
        theta = candidate
    raise SolverError(
        f"Gauss–Newton on the free parameters did not converge in {max_iterations} iterations",
        solver="gauss-newton",
        status="max_iterations",
    )


@dataclass(frozen=True)
class TwoScenarios:
    """θ_H0 and θ_H1 of footnote 7 (Bombois (2013) §8.3), from the same routine data.

    Attributes
    ----------
    h0 : PartialEstimate
        G = G(θ_com) fixed, H re-estimated: θ_0,H0^init.
    h1 : PartialEstimate
        H = H(θ_com) fixed, G re-estimated: θ_0,H1^init.
    """

    h0: PartialEstimate
    h1: PartialEstimate

    @property
    def theta_h0(self) -> np.ndarray:
        """θ_0,H0^init."""
        return self.h0.theta

    @property
    def theta_h1(self) -> np.ndarray:
        """θ_0,H1^init."""
        return self.h1.theta

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"h0": self.h0.to_dict(), "h1": self.h1.to_dict()}


def plant_mask(structure: PolynomialStructure) -> np.ndarray:
    """True for the entries of θ that parametrise G (b and f of a Box–Jenkins model)."""
    offsets = structure._offsets()
    mask = np.zeros(structure.n_params, dtype=bool)
    for letter in ("b", "f"):
        start = offsets[letter]
        mask[start : start + getattr(structure, f"n{letter}")] = True
    return mask


def two_scenario_initialisation(
    structure: PolynomialStructure, routine_data: Dataset, theta_com: Any
) -> TwoScenarios:
    """θ_H0 (G fixed, H re-estimated) and θ_H1 (H fixed, G re-estimated), footnote 7.

    Parameters
    ----------
    structure : BJ
        A Box–Jenkins structure (G = B/F and H = C/D parametrised independently).
    routine_data : Dataset
        Closed-loop data without excitation (or with any r), collected between
        the detected performance drop and the diagnosis.
    theta_com : array_like
        θ_com, the commissioning model.

    Returns
    -------
    TwoScenarios

    Raises
    ------
    InputTypeError
        If ``structure`` is not a Box–Jenkins structure with a noise model.
    """
    if not isinstance(structure, BJ) or structure.nc + structure.nd == 0:
        raise InputTypeError(
            f"the two-scenario initialisation fixes G or H separately and needs a Box–Jenkins "
            f"structure with a noise model (nc + nd >= 1), got {structure!r}"
        )
    if not isinstance(routine_data, Dataset):
        raise InputTypeError(f"routine_data must be a Dataset, got {type(routine_data).__name__}")
    theta_com = structure.check_theta(theta_com, "theta_com")
    mask = plant_mask(structure)
    h0 = fixed_part_estimate(structure, routine_data, theta_com, ~mask)
    h1 = fixed_part_estimate(structure, routine_data, theta_com, mask)
    return TwoScenarios(h0, h1)
