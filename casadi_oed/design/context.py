"""The facts of one design problem and what its solver builds against them.

:class:`DesignContext` holds the facts (structure, θ_init, σ_e², N, C_id,
setting, spectrum family), :class:`SolverState` the solver objects the
constraints are built against, :func:`information_terms` the affine map
P⁻¹(c) = I_v + Σ c_m I_m of Bombois (2013) (6.6).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import NotInformativeError
from ..experiment import Experiment
from ..identification import describe_direction, uninformative_directions
from ..information import excitation_responses, periodic_mean
from ..spectra import MASpectrum, Spectrum
from ..structures import PolynomialStructure

__all__ = [
    "DesignContext",
    "SolverState",
    "information_terms",
    "prepared_terms",
    "reference_coefficients",
    "unit_information_terms",
]


@dataclass(frozen=True)
class DesignContext:
    """The facts shared by the cost and the constraints of one design problem.

    Structure, θ_init, σ_e², N, C_id, setting and the spectrum family — what
    an :class:`~casadi_oed.Experiment` carries, plus the parametrisation of
    Φ_r. Frozen: a new θ_init is a new context (:meth:`with_theta`); what a
    solver builds lives in :class:`SolverState`.
    """

    structure: PolynomialStructure
    theta: np.ndarray
    noise_variance: float
    n_samples: int
    controller_id: Any
    setting: str
    spectrum: Spectrum

    @classmethod
    def from_experiment(
        cls, experiment: Experiment, spectrum: Spectrum, n_samples: int | None = None
    ) -> DesignContext:
        """The context of ``experiment`` (N = ``n_samples`` when given) with ``spectrum``."""
        length = experiment.require_samples("the design") if n_samples is None else n_samples
        return cls(
            experiment.structure,
            experiment.theta,
            experiment.noise_variance,
            int(length),
            experiment.controller_id,
            experiment.setting,
            spectrum,
        )

    def with_theta(self, theta: Any) -> DesignContext:
        """The same problem at another θ_init (checked against the structure)."""
        return replace(self, theta=self.structure.check_theta(theta, "theta_init"))

    def with_samples(self, n_samples: int) -> DesignContext:
        """The same problem for another N."""
        return replace(self, n_samples=int(n_samples))


class SolverState:
    """What the constraints of one design are built against: facts and solver objects.

    Holds the frozen :class:`DesignContext` (its facts are read through as
    ``state.structure``, ``state.theta``, ...), the whitening transform T
    (θ = θ_init + T δ), the cvxpy spectrum coefficients and the whitened
    information X̃ = Tᵀ P⁻¹ T (a cvxpy expression), the solution once solved,
    and whether θ_init-dependent numbers are cvxpy Parameters (``parametric``);
    ``spare_frequencies`` is how many frequency slots beyond its grid a gridded
    constraint allocates for refinement (:mod:`~casadi_oed.design.compiled`).
    """

    def __init__(
        self,
        context: DesignContext,
        transform: np.ndarray,
        *,
        parametric: bool = True,
        information: Any = None,
        coefficients: Any = None,
        spare_frequencies: int = 0,
    ) -> None:
        self.context = context
        self.transform = transform
        self.parametric = parametric
        self.spare_frequencies = spare_frequencies
        self.information = information
        self.coefficients = coefficients
        self.solution: np.ndarray | None = None

    def data(self, value: np.ndarray, symmetric: bool = False) -> Any:
        """θ_init-dependent numbers of a constraint: a cvxpy Parameter holding ``value``
        when the problem is to be re-solved (:meth:`LeastCostlyProblem.update`),
        otherwise a constant (compiles several times faster)."""
        value = 0.5 * (value + value.T) if symmetric else np.asarray(value)
        if not self.parametric:
            return cp.Constant(value)
        parameter = cp.Parameter(value.shape, symmetric=symmetric)
        parameter.value = value
        return parameter

    @property
    def structure(self) -> PolynomialStructure:
        """The context's model structure."""
        return self.context.structure

    @property
    def theta(self) -> np.ndarray:
        """The context's θ_init."""
        return self.context.theta

    @property
    def noise_variance(self) -> float:
        """The context's σ_e²."""
        return self.context.noise_variance

    @property
    def n_samples(self) -> int:
        """The context's N."""
        return self.context.n_samples

    @property
    def controller_id(self) -> Any:
        """The context's C_id."""
        return self.context.controller_id

    @property
    def setting(self) -> str:
        """The context's setting."""
        return self.context.setting

    @property
    def spectrum(self) -> Spectrum:
        """The context's spectrum family."""
        return self.context.spectrum


def unit_information_terms(context: DesignContext | SolverState) -> tuple[np.ndarray, np.ndarray]:
    """(∫ F_v F_vᴴ, [∫ F_r F_rᴴ basis_m]): the quadratures of (6.6) before N and σ_e²
    scale them; they depend on θ_init, C_id, the setting and the spectrum only."""
    structure, theta = context.structure, context.theta

    def excitation(omega: np.ndarray) -> np.ndarray:
        f = excitation_responses(structure, theta, context.controller_id, omega, context.setting)
        f = f["excitation"]
        return np.einsum("wi,wj->wij", f, f.conj())

    def noise(omega: np.ndarray) -> np.ndarray:
        f = excitation_responses(structure, theta, context.controller_id, omega, context.setting)
        return np.einsum("wi,wj->wij", f["noise"], f["noise"].conj())

    return periodic_mean(noise), context.spectrum.linear_map(excitation)


def information_terms(
    context: DesignContext | SolverState, unit: tuple[np.ndarray, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(I_v, [I_m]): P⁻¹(c) = I_v + Σ_m c_m I_m for the context's spectrum, (6.6).

    ``unit`` is :func:`unit_information_terms` of the context when already known
    (a new N or σ_e² only rescales it).
    """
    noise_mean, excitation_map = unit_information_terms(context) if unit is None else unit
    scale = context.n_samples / context.noise_variance
    basis = scale * excitation_map
    noise_part = context.n_samples * noise_mean
    symmetric = 0.5 * (basis + basis.transpose(0, 2, 1))
    return 0.5 * (noise_part + noise_part.T), symmetric


def reference_coefficients(spectrum: Spectrum) -> np.ndarray:
    """A spectrum of unit power exciting everything: white noise / equal lines."""
    if isinstance(spectrum, MASpectrum):
        reference = np.zeros(spectrum.n_coefficients)
        reference[0] = 1.0
        return reference
    return np.full(spectrum.n_coefficients, 1.0 / spectrum.n_coefficients)


def prepared_terms(
    context: DesignContext, unit: tuple[np.ndarray, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(I_v, [I_m], T): the information terms and the whitening θ = θ_init + T δ,
    Tᵀ I_ref T = I for the unit reference spectrum.

    Raises
    ------
    NotInformativeError
        If no spectrum of the family makes P⁻¹ nonsingular.
    """
    structure, spectrum = context.structure, context.spectrum
    noise_part, basis = information_terms(context, unit)
    reference = noise_part + np.tensordot(reference_coefficients(spectrum), basis, axes=1)
    directions = uninformative_directions(reference, 1e-10)
    if directions.shape[1]:
        names = structure.parameter_names
        raise NotInformativeError(
            f"the spectrum {spectrum!r} cannot make P⁻¹ nonsingular for {structure!r} in "
            f"the {context.setting} setting: {directions.shape[1]} direction(s) stay "
            f"unidentifiable (e.g. {describe_direction(directions[:, 0], names)}); use more "
            "lines/lags",
            directions=directions,
            parameter_names=names,
        )
    return noise_part, basis, np.linalg.inv(np.linalg.cholesky(reference)).T
