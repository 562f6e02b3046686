"""What a network design minimises and the bounds it meets on the target module.

Bombois (2013) §11.3 with the constraints of chapter 7 (§7.4): the cost
:class:`NetworkCost` (weighted excitation powers and the node powers the
excitation induces) and the two bounds on the target module only,
:class:`ModuleVarianceBound` (frequency-wise variance of Ĝ_ji) and
:class:`ModuleApplicationBound` (an application cost of the module's
parameters on the confidence ellipsoid); :mod:`.design` explains the LMIs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import (
    as_float_array,
    as_number,
    check_keys,
    check_positive_semidefinite,
    known_fields,
)
from ..design.base import ConstraintCheck
from ..design.grid import dense_grid, failing_peaks, local_peak
from ..errors import DimensionError, InputError
from ..spectra import Spectrum
from ..uncertainty import chi2_quantile
from .information import ModuleExperiment, _sources

__all__ = [
    "BACKOFF",
    "BOUNDS",
    "ModuleApplicationBound",
    "ModuleVarianceBound",
    "NetworkCost",
    "module_parameters",
]

#: The variance bound is imposed on its grid at (1 − BACKOFF) σ²: between grid points the
#: variance of the optimum bulges above its grid values by O(h²), and this margin keeps that
#: bulge under σ² once refinement has put a point near each peak (it costs ~BACKOFF in J).
BACKOFF = 1e-3


@known_fields
@dataclass(frozen=True, eq=False)
class ModuleVarianceBound:
    """Var Ĝ_target,source(e^{jω}) = E|Ĝ − G|² ≤ ``variance`` at the frequencies ``omega``.

    Parameters
    ----------
    variance : float or callable
        σ²(ω) > 0: a number, or a function of ω (rad/sample) returning (F,).
    omega : array_like
        Frequencies in (0, π] where the bound is imposed; the check looks on a
        grid ten times denser between their extremes.
    """

    variance: Any
    omega: Any

    def __post_init__(self) -> None:
        omega = as_float_array(np.atleast_1d(self.omega), "omega")
        if omega.size == 0 or np.any(omega < 0) or np.any(omega > np.pi):
            raise InputError(f"omega must hold frequencies in [0, pi], got {omega}")
        object.__setattr__(self, "omega", np.unique(omega))
        if not callable(self.variance):
            variance = as_number(self.variance, "variance", lower=0.0, lower_open=True)
            object.__setattr__(self, "variance", variance)
        self.bound(self.omega)

    @property
    def name(self) -> str:
        """For messages."""
        return "module variance bound"

    def bound(self, omega: np.ndarray) -> np.ndarray:
        """σ²(ω) on a grid (checked finite and positive)."""
        if not callable(self.variance):
            return np.full(omega.size, self.variance)
        try:
            values = np.broadcast_to(np.asarray(self.variance(omega), dtype=float), omega.shape)
        except (TypeError, ValueError):
            raise DimensionError(
                f"variance(omega) must return {omega.size} numbers (one per frequency) or one"
            ) from None
        values = as_float_array(values, "variance(omega)")
        if np.any(values <= 0):
            raise InputError(f"variance(omega) must be > 0, got {values.min():g}")
        return values

    def blocks(self, experiment: ModuleExperiment, whitening: np.ndarray) -> list[np.ndarray]:
        """Tᵀ V / σ per frequency, (k, 2) each: the LMI blocks on the scale of one."""
        gradient = experiment.module_gradient(self.omega)
        roots = np.sqrt((1.0 - BACKOFF) * self.bound(self.omega))
        return [
            whitening.T @ np.column_stack([gradient[:, f].real, gradient[:, f].imag]) / roots[f]
            for f in range(self.omega.size)
        ]

    def build(
        self, experiment: ModuleExperiment, whitening: np.ndarray, information: cp.Expression
    ) -> list[cp.Constraint]:
        """The LMIs on the whitened information X̃ = Tᵀ M T."""
        constraints = []
        for block in self.blocks(experiment, whitening):
            slack = cp.Variable((2, 2), symmetric=True)
            lmi = cp.bmat([[slack, block.T], [block, information]])
            constraints += [0.5 * (lmi + lmi.T) >> 0, cp.trace(slack) <= 1.0]
        return constraints

    def ratio(self, experiment: ModuleExperiment, information: np.ndarray, omega: Any) -> Any:
        """Var Ĝ(e^{jω}) / σ²(ω) for a given information M."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        gradient = experiment.module_gradient(omega)
        covariance = np.linalg.inv(information)
        variance = np.einsum("kf,kl,lf->f", gradient.conj(), covariance, gradient).real
        return variance / self.bound(omega)

    def check(self, experiment: ModuleExperiment, information: np.ndarray) -> ConstraintCheck:
        """The largest ratio on the dense grid (peaks located between its points)."""
        dense = dense_grid(self.omega)

        def ratio_at(grid: np.ndarray) -> np.ndarray:
            return self.ratio(experiment, information, grid)

        ratio = ratio_at(dense)
        step = dense[1] - dense[0] if dense.size > 1 else 0.0
        candidates = np.unique(np.append(failing_peaks(dense, ratio), dense[np.argmax(ratio)]))
        located = np.array([local_peak(ratio_at, w, step, dense[0], dense[-1]) for w in candidates])
        peaks = ratio_at(located)
        worst = float(max(ratio.max(), peaks.max()))
        failing = located[peaks > 1.0 + 1e-6]
        return ConstraintCheck(self.name, worst, failing.size == 0, failing)

    def refined(self, omega: np.ndarray) -> ModuleVarianceBound:
        """The same bound with ``omega`` added to its grid."""
        return ModuleVarianceBound(self.variance, np.concatenate([self.omega, omega]))


@known_fields
@dataclass(frozen=True, eq=False)
class ModuleApplicationBound:
    """½ δ_Gᵀ V'' δ_G ≤ γ for θ in the α-ellipsoid of M, δ_G the module's parameters.

    Parameters
    ----------
    hessian : array_like, shape (s, s)
        V'' with respect to the module's parameters (its b and f coefficients,
        in θ order), symmetric positive semidefinite.
    gamma : float
        Allowed degradation γ > 0.
    alpha : float
        Probability level of the ellipsoid (χ²_α with k = every parameter).
    """

    hessian: Any
    gamma: float
    alpha: float = 0.95

    def __post_init__(self) -> None:
        hessian = check_positive_semidefinite(self.hessian, "hessian")
        object.__setattr__(self, "hessian", hessian)
        object.__setattr__(
            self, "gamma", as_number(self.gamma, "gamma", lower=0.0, lower_open=True)
        )
        chi2_quantile(self.alpha, 1)

    @property
    def name(self) -> str:
        """For messages."""
        return "module application bound"

    def requirement(self, experiment: ModuleExperiment) -> np.ndarray:
        """R = χ²_α(k)/(2γ) Eᵀ V'' E (k × k): the bound is M ⪰ R."""
        index = module_parameters(experiment)
        if self.hessian.shape != (index.size, index.size):
            raise InputError(
                f"hessian must be {index.size} x {index.size} (the module's parameters "
                f"{[experiment.structure.parameter_names[i] for i in index]}), got "
                f"{self.hessian.shape}"
            )
        k = experiment.structure.n_params
        full = np.zeros((k, k))
        full[np.ix_(index, index)] = self.hessian
        return chi2_quantile(self.alpha, k) / (2.0 * self.gamma) * full

    def build(
        self, experiment: ModuleExperiment, whitening: np.ndarray, information: cp.Expression
    ) -> list[cp.Constraint]:
        """X̃ ⪰ Tᵀ R T."""
        required = whitening.T @ self.requirement(experiment) @ whitening
        difference = information - 0.5 * (required + required.T)
        return [0.5 * (difference + difference.T) >> 0]

    def check(self, experiment: ModuleExperiment, information: np.ndarray) -> ConstraintCheck:
        """λ_max(L⁻¹ R L⁻ᵀ) with M = L Lᵀ: ≤ 1 when the bound holds."""
        root = np.linalg.cholesky(information)
        scaled = np.linalg.solve(root, np.linalg.solve(root, self.requirement(experiment)).T)
        largest = float(np.linalg.eigvalsh(0.5 * (scaled + scaled.T)).max())
        return ConstraintCheck(self.name, largest, largest <= 1.0 + 1e-6)

    def refined(self, omega: np.ndarray) -> ModuleApplicationBound:
        """Not gridded: itself."""
        return self


BOUNDS = (ModuleVarianceBound, ModuleApplicationBound)


def module_parameters(experiment: ModuleExperiment) -> np.ndarray:
    owner = experiment.structure.input_of_parameter()
    return np.array([k for k, o in enumerate(owner) if o == experiment.module_index], dtype=int)


@known_fields
@dataclass(frozen=True)
class NetworkCost:
    """J = Σ_k β_k P_{r_k} + Σ_l α_l P_{w_l,r}: weighted excitation and induced node powers.

    Parameters
    ----------
    excitation : mapping node → float, optional
        β_k ≥ 0 per excited node; default 1 for every candidate when ``nodes``
        is not given, 0 otherwise. A candidate left out has β_k = 0.
    nodes : mapping node → float, optional
        α_l ≥ 0 per node of the network: the power r induces in w_l.
    """

    excitation: Mapping[str, float] | None = None
    nodes: Mapping[str, float] | None = None

    def weights(self, network: Any, candidates: tuple[str, ...]) -> tuple[dict, dict]:
        """(β over the candidates, α over the nodes), checked.

        β may name any excited node of the network (a design over fewer
        candidates, as the single-node brute force, uses the ones it needs).
        """
        beta_given = {} if self.excitation is None else self.excitation
        beta_given = check_keys(beta_given, "cost.excitation", network.excited)
        alpha = check_keys({} if self.nodes is None else self.nodes, "cost.nodes", network.nodes)
        default = 1.0 if self.excitation is None and self.nodes is None else 0.0
        beta = {
            k: as_number(beta_given.get(k, default), f"cost.excitation[{k!r}]", lower=0.0)
            for k in candidates
        }
        alpha = {
            node: as_number(value, f"cost.nodes[{node!r}]", lower=0.0)
            for node, value in alpha.items()
        }
        return beta, alpha

    def linear(
        self, network: Any, candidates: tuple[str, ...], spectra: Mapping[str, Spectrum]
    ) -> dict[str, np.ndarray]:
        """The cost per unit of each spectrum coefficient, node by node."""
        beta, alpha = self.weights(network, candidates)
        rows = [network.index(node) for node in alpha]
        gains = np.array(list(alpha.values()))

        def weight(node: str):
            column = network.index(node)

            def integrand(omega: np.ndarray) -> np.ndarray:
                transfer, _ = _sources(network, omega)
                induced = np.abs(transfer[:, rows, column]) ** 2 @ gains if rows else 0.0
                return beta[node] + induced + np.zeros(omega.size)

            return integrand

        return {node: spectra[node].linear_map(weight(node)) for node in candidates}
