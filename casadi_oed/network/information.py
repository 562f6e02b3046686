"""The information of the direct MISO estimate of one module, affine in the excitation spectra.

Bombois (2013) §11.3 with the information (6.6) of chapter 6. The node signals
are w = T (r + v), T = (I − G)⁻¹, v_l = H_l e_l, and the direct method regresses
y = w_j − r_j on the predictor inputs u = w_D with a MISO structure
(G(q, θ), H(q, θ)):

    ε(t, θ) = H⁻¹ (y − G u),      ψ = −∂ε/∂θ = H⁻¹ (∂G/∂θ u + ∂H/∂θ ε).

Every external source s (an excitation r_k or a white noise e_l) reaches ψ_p
through one transfer function

    A_{p,s} = H⁻¹ [∂G/∂θ_p · T_{D,s} + ∂H/∂θ_p · H⁻¹ (T_{y,s} − G T_{D,s})],

with T_{·,r_k} = T_{·,k} (minus 1 at the target for r_j, which y leaves out)
and T_{·,e_l} = T_{·,l} H_l. The excitations r_k are taken independent of each
other and of the noise (Φ_r diagonal — the natural assumption when each node
gets its own generator), so the information of N samples is

    M = N/λ_ε · (1/2π)∫ [Σ_l λ_l Re A_{e_l} A_{e_l}ᴴ + Σ_k Re A_{r_k} A_{r_k}ᴴ Φ_k(ω)] dω,

affine in the spectra Φ_k: a noise part plus one linear map per excitable node
(:func:`module_information_terms`). λ_ε is the variance of ε at θ (λ_j when θ
is the true module and noise model, ε then being e_j), so M is the expected
Σ_t ψ_t ψ_tᵀ / λ_ε of :func:`casadi_oed.multivariable.multivariable_information_from_data`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import as_count, known_fields
from ..errors import DimensionError, InputError, InputTypeError
from ..information import periodic_mean
from ..multivariable import MISOPolynomial
from ..spectra import DesignedSpectrum, Spectrum
from .estimation import _check_noise_model
from .model import Network, _known_node
from .selection import Method, check_predictor_inputs, target_and_inputs

__all__ = ["InformationTerms", "ModuleExperiment", "module_information", "module_information_terms"]


@known_fields
@dataclass(frozen=True, eq=False)
class ModuleExperiment:
    """The direct-method estimate of one module that an experiment is designed for.

    Parameters
    ----------
    network : Network
        Topology, modules and disturbances (θ0 of the network); its ``excited``
        nodes are those that can carry an excitation r_k.
    structure : MISOPolynomial
        One input per predictor input, in the network's node order.
    theta : array_like
        θ of ``structure`` standing in for θ0 (the true module, or an earlier
        estimate), at which the information is evaluated.
    source, target : str
        The target module source → target.
    predictor_inputs : collection of str
        The predictor inputs D; they must satisfy the direct method's conditions.
    n_samples : int
        N ≥ 1.

    Attributes
    ----------
    noise_variance : float
        λ_ε, the variance of the prediction error at θ (computed; λ_target
        when θ is the true module and noise model).

    Raises
    ------
    InputError, InputTypeError, DimensionError
        A bad argument (named), failing consistency conditions, a noise model
        that is not full order or a noise-free target.
    """

    network: Network
    structure: MISOPolynomial
    theta: Any
    source: str
    target: str
    predictor_inputs: Iterable[str]
    n_samples: int
    noise_variance: float = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.network, Network):
            raise InputTypeError(f"network must be a Network, got {type(self.network).__name__}")
        source, target, inputs = target_and_inputs(
            self.network, self.source, self.target, self.predictor_inputs
        )
        if not isinstance(self.structure, MISOPolynomial) or self.structure.n_inputs != len(inputs):
            raise InputTypeError(
                f"structure must be a MISO structure with {len(inputs)} inputs (one per "
                f"predictor input {list(inputs)}), got {self.structure!r}"
            )
        check_predictor_inputs(self.network, source, target, inputs, method=Method.DIRECT)
        _check_noise_model(self.network, target, inputs, self.structure)
        theta = self.structure.check_theta(self.theta)
        if not self.structure.predictor_is_stable(theta):
            raise InputError("theta must give a stable predictor (H⁻¹ and H⁻¹G stable)")
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "source", source)
        object.__setattr__(self, "target", target)
        object.__setattr__(self, "predictor_inputs", inputs)
        object.__setattr__(self, "n_samples", as_count(self.n_samples, "n_samples", 1))
        variance = _residual_variance(self)
        if variance <= 0.0:
            raise InputError(
                f"the prediction error of {target} is noise-free at theta: the target needs "
                "a disturbance (noise_variances) for a finite-variance design"
            )
        object.__setattr__(self, "noise_variance", variance)

    @property
    def module_index(self) -> int:
        """Column of the source in the structure's inputs."""
        return self.predictor_inputs.index(self.source)  # type: ignore[attr-defined]

    def module_gradient(self, omega: Any) -> np.ndarray:
        """∂G_target,source(e^{jω}, θ)/∂θ, (k, F) complex (zero off the module's parameters)."""
        gradient, _ = self.structure.gradients(self.theta, np.atleast_1d(omega))
        return gradient[:, :, 0, self.module_index]


@dataclass(frozen=True, eq=False)
class InformationTerms:
    """M(Φ) = ``noise`` + Σ_k Σ_m c_{k,m} ``excitation[k][m]`` (module docstring).

    Attributes
    ----------
    noise : numpy.ndarray, shape (k, k)
        The information the disturbances alone give.
    excitation : mapping node → numpy.ndarray, shape (n_coefficients, k, k)
        The information per unit of each spectrum coefficient of r_node.
    spectra : mapping node → Spectrum
        The parametrisation of each node's spectrum.
    """

    noise: np.ndarray
    excitation: Mapping[str, np.ndarray]
    spectra: Mapping[str, Spectrum]

    def information(self, coefficients: Mapping[str, Any]) -> np.ndarray:
        """M for the coefficients of some nodes (the others not excited)."""
        total = self.noise.copy()
        for node, values in coefficients.items():
            total = total + np.tensordot(np.asarray(values, dtype=float), self.excitation[node], 1)
        return 0.5 * (total + total.T)


def _sources(network: Network, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """T = (I − G)⁻¹ (F, L, L) and T diag(H) (F, L, L) on a grid."""
    response = network.frequency_response(omega)
    transfer = np.linalg.inv(np.eye(len(network.nodes)) - response)
    return transfer, transfer * network.noise_response(omega)[:, None, :]


def _gradient_transfer(
    experiment: ModuleExperiment, omega: np.ndarray, transfer: np.ndarray, own: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A (k, F, S) from ψ and the transfer of ε (F, S) for the sources of ``transfer`` (F, L, S).

    ``own`` (S,) is 1 for the source r_target, which y = w_j − r_j leaves out.
    """
    network, structure = experiment.network, experiment.structure
    inputs = [network.index(node) for node in experiment.predictor_inputs]  # type: ignore[attr-defined]
    j = network.index(experiment.target)
    plant, noise = structure.freqresp(experiment.theta, omega)
    d_plant, d_noise = structure.gradients(experiment.theta, omega)
    u = transfer[:, inputs, :]  # (F, m, S)
    y = transfer[:, j, :] - own[None, :]
    eps = (y - np.einsum("fm,fms->fs", plant[:, 0, :], u)) / noise[:, 0, :]
    psi = np.einsum("kfm,fms->kfs", d_plant[:, :, 0, :], u) + d_noise[:, :, 0, :] * eps[None]
    return psi / noise[None, :, 0, :], eps


def _residual_variance(experiment: ModuleExperiment) -> float:
    """λ_ε = (1/2π)∫ Σ_l λ_l |ε_{e_l}|² dω, the noise-driven variance of ε at θ."""
    network = experiment.network
    weights = np.array([network.noise_variances[node] for node in network.nodes])

    def integrand(omega: np.ndarray) -> np.ndarray:
        _, noisy = _sources(network, omega)
        _, eps = _gradient_transfer(experiment, omega, noisy, np.zeros(len(network.nodes)))
        return (np.abs(eps) ** 2) @ weights

    return float(periodic_mean(integrand, 1e-10, "the prediction-error variance"))


def _gram(psi: np.ndarray) -> np.ndarray:
    """Re A Aᴴ per frequency: (k, F) → (F, k, k)."""
    return np.einsum("kf,lf->fkl", psi, psi.conj()).real


def _node_spectra(
    spectrum: Spectrum | Mapping[str, Spectrum], nodes: Sequence[str]
) -> dict[str, Spectrum]:
    if isinstance(spectrum, Spectrum):
        return dict.fromkeys(nodes, spectrum)
    if not isinstance(spectrum, Mapping):
        raise InputTypeError(
            "spectrum must be a Spectrum (MASpectrum(M), WhiteSpectrum(), MultisineSpectrum) "
            f"or a dict node → Spectrum, got {type(spectrum).__name__}"
        )
    missing = [node for node in nodes if node not in spectrum]
    extra = [node for node in spectrum if node not in nodes]
    if missing or extra:
        raise InputError(
            f"spectrum must give one Spectrum per candidate node {list(nodes)}; missing "
            f"{missing}, not candidates {extra}"
        )
    for node, value in spectrum.items():
        if not isinstance(value, Spectrum):
            raise InputTypeError(
                f"spectrum[{node!r}] must be a Spectrum, got {type(value).__name__}"
            )
    return {node: spectrum[node] for node in nodes}


def candidate_nodes(network: Network, candidates: Iterable[str] | None) -> tuple[str, ...]:
    """The checked excitation candidates (default every excited node), in node order."""
    if candidates is None:
        chosen = tuple(network.excited)
    else:
        if isinstance(candidates, str) or not isinstance(candidates, Iterable):
            raise InputTypeError(
                f"candidates must be a collection of node names, got {candidates!r}"
            )
        named = {_known_node(node, "candidates entry", network.nodes) for node in candidates}
        outside = sorted(named - set(network.excited))
        if outside:
            raise InputError(
                f"candidates {outside} carry no excitation r in the network; allowed: the "
                f"excited nodes {list(network.excited)}"
            )
        chosen = tuple(node for node in network.nodes if node in named)
    if not chosen:
        raise InputError(
            "candidates must name at least one excited node; the network has excited = "
            f"{list(network.excited)}"
        )
    return chosen


def module_information_terms(
    experiment: ModuleExperiment,
    spectrum: Spectrum | Mapping[str, Spectrum],
    candidates: Iterable[str] | None = None,
) -> InformationTerms:
    """The affine map Φ ↦ M of the module docstring, for independent r_k on the candidates.

    Parameters
    ----------
    experiment : ModuleExperiment
    spectrum : Spectrum or mapping node → Spectrum
        The parametrisation of each Φ_k (one for all, or one per candidate).
    candidates : collection of str, optional
        The nodes whose r_k may be designed (default every excited node).
    """
    if not isinstance(experiment, ModuleExperiment):
        raise InputTypeError(
            f"experiment must be a ModuleExperiment, got {type(experiment).__name__}"
        )
    network = experiment.network
    nodes = candidate_nodes(network, candidates)
    spectra = _node_spectra(spectrum, nodes)
    scale = experiment.n_samples / experiment.noise_variance
    variances = np.array([network.noise_variances[node] for node in network.nodes])
    columns = [network.index(node) for node in nodes]
    own = np.array([float(node == experiment.target) for node in nodes])

    def noise_integrand(omega: np.ndarray) -> np.ndarray:
        _, noisy = _sources(network, omega)
        psi, _ = _gradient_transfer(experiment, omega, noisy, np.zeros(len(network.nodes)))
        return np.einsum("kfs,lfs,s->fkl", psi, psi.conj(), variances).real

    def excitation_integrand(position: int):
        def integrand(omega: np.ndarray) -> np.ndarray:
            transfer, _ = _sources(network, omega)
            chosen = transfer[:, :, [columns[position]]]
            psi, _ = _gradient_transfer(experiment, omega, chosen, own[[position]])
            return _gram(psi[:, :, 0])

        return integrand

    noise = scale * periodic_mean(noise_integrand, 1e-11, "the noise information")
    excitation = {
        node: scale * spectra[node].linear_map(excitation_integrand(position))
        for position, node in enumerate(nodes)
    }
    return InformationTerms(0.5 * (noise + noise.T), excitation, spectra)


def module_information(
    experiment: ModuleExperiment, spectra: Mapping[str, DesignedSpectrum]
) -> np.ndarray:
    """P_θ⁻¹ of the module's direct estimate for given spectra of some excited nodes.

    Parameters
    ----------
    experiment : ModuleExperiment
    spectra : mapping node → DesignedSpectrum
        Φ_k of each excited node used (the others carry no excitation).
    """
    if not isinstance(spectra, Mapping):
        raise InputTypeError(
            f"spectra must be a dict node → DesignedSpectrum, got {type(spectra).__name__}"
        )
    for node, value in spectra.items():
        if not isinstance(value, DesignedSpectrum):
            raise InputTypeError(
                f"spectra[{node!r}] must be a DesignedSpectrum, got {type(value).__name__}"
            )
    if not spectra:
        raise DimensionError("spectra must name at least one excited node")
    terms = module_information_terms(
        experiment, {node: s.parametrization for node, s in spectra.items()}, list(spectra)
    )
    return terms.information({node: s.coefficients for node, s in spectra.items()})
