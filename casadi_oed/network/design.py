"""Least costly excitation of a network for the estimate of one module.

Bombois (2013) §11.3 and the open challenge of its conclusions (experiment
design in networks), with the least costly design of chapter 7: the decision
variables are the spectra Φ_k of the available excitations r_k (the
network's excited nodes, independent of each other and of the noise), each in
a linear parametrisation of :mod:`casadi_oed.spectra` (an MA spectrum by
default), so that

    min_Φ  J = Σ_k β_k P_{r_k} + Σ_l α_l P_{w_l,r}          (powers, linear in Φ)
    s.t.   Φ_k ≥ 0                                           (exact, per node)
           M(Φ) = M_v + Σ_k M_k(Φ_k)                         (affine, :mod:`.information`)
           a variance or application bound on the target module only

is a semidefinite program (cvxpy + Clarabel). P_{w_l,r} = (1/2π)∫ Σ_k |T_lk|² Φ_k
is the power the excitation induces in node l. The bounds:

* :class:`ModuleVarianceBound` — Var Ĝ_ji(e^{jω}) = Λᴴ M⁻¹ Λ ≤ σ²(ω) on a grid,
  Λ = ∂G_ji/∂θ (zero off the module's parameters), as the LMI
  [[Z, Vᵀ], [V, M]] ⪰ 0, tr Z ≤ σ², V = [Re Λ, Im Λ]; checked on a grid ten
  times denser and refined where it fails;
* :class:`ModuleApplicationBound` — V(θ) ≈ ½ δ_Gᵀ V'' δ_G ≤ γ on the ellipsoid
  δᵀ M δ ≤ χ²_α(k), δ_G the module's parameters: M ⪰ χ²_α(k)/(2γ) Eᵀ V'' E,
  which is equivalent to E M⁻¹ Eᵀ ⪯ 2γ/χ²_α(k) V''⁻¹ (a condition on the
  module's block of P_θ only).

The design reports which nodes it excites (power above
:data:`EXCITED_FRACTION` of the total). :func:`single_node_designs` solves the
same problem with one node excited at a time (the brute force over the
location) and :func:`white_excitation_design` the reference that excites every
candidate with white noise of one common variance.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import as_count, as_flag, known_fields
from ..design.base import ConstraintCheck
from ..design.context import reference_coefficients
from ..design.solvers import ACCEPTED, nonnegative_solution, solve_with_clarabel
from ..errors import (
    InfeasibleDesignError,
    InputError,
    InputTypeError,
    NotInformativeError,
    SolverError,
)
from ..multivariable import check_channels_informative
from ..spectra import DesignedSpectrum, MASpectrum, Spectrum, WhiteSpectrum
from .bounds import BOUNDS, NetworkCost, module_parameters
from .information import (
    InformationTerms,
    ModuleExperiment,
    _node_spectra,
    _sources,
    candidate_nodes,
    module_information_terms,
)
from .simulation import _rng

__all__ = [
    "EXCITED_FRACTION",
    "NetworkDesign",
    "SingleNodeDesigns",
    "induced_node_powers",
    "least_costly_network_design",
    "single_node_designs",
    "white_excitation_design",
]

#: A node counts as excited when its excitation power exceeds this fraction of the total.
EXCITED_FRACTION = 1e-4


@dataclass(frozen=True, eq=False)
class NetworkDesign:
    """A least costly excitation of the network for one module.

    Attributes
    ----------
    experiment : ModuleExperiment
    candidates : tuple of str
        The nodes whose excitation was designed.
    spectra : mapping node → DesignedSpectrum
        Φ_k of every candidate as solved (those below :data:`EXCITED_FRACTION`
        hold solver round-off and get no signal in :meth:`excitation`).
    powers : mapping node → float
        (1/2π)∫ Φ_k, the excitation power of each candidate.
    excited : tuple of str
        The candidates with power above :data:`EXCITED_FRACTION` of the total.
    cost : float
        J of :class:`NetworkCost`.
    information : numpy.ndarray, shape (k, k)
        M of the design (the module's P_θ⁻¹ is its inverse's block).
    checks : list of ConstraintCheck
        The a-posteriori checks (dense grid) of every bound.
    solver : dict
        Status and the frequencies refinement added.
    """

    experiment: ModuleExperiment
    candidates: tuple[str, ...]
    spectra: Mapping[str, DesignedSpectrum]
    powers: Mapping[str, float]
    excited: tuple[str, ...]
    cost: float
    information: np.ndarray
    checks: list[ConstraintCheck]
    solver: dict[str, Any] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """True when every bound holds on the dense check grid."""
        return all(check.passed for check in self.checks)

    @property
    def module_covariance(self) -> np.ndarray:
        """The block of P_θ = M⁻¹ of the module's b and f coefficients."""
        index = module_parameters(self.experiment)
        return np.linalg.inv(self.information)[np.ix_(index, index)]

    def module_variance(self, omega: Any) -> np.ndarray:
        """Var Ĝ(e^{jω}) = Λᴴ M⁻¹ Λ predicted by the design, (F,)."""
        gradient = self.experiment.module_gradient(np.atleast_1d(omega))
        covariance = np.linalg.inv(self.information)
        return np.einsum("kf,kl,lf->f", gradient.conj(), covariance, gradient).real

    def excitation(self, n_samples: int, rng: Any = None, *, periodic: bool = False) -> np.ndarray:
        """r (N, number of excited nodes of the network) for :func:`simulate_network`.

        One independent realisation per excited candidate (zero on the others),
        in the order of ``Network.excited``. ``periodic=True`` (MA spectra only)
        draws one period of a random-phase multisine whose periodogram is Φ_k
        at the DFT frequencies, so the excitation's part of the sample
        information is M's without the scatter of a filtered-noise record's
        sample spectrum (that scatter raises the mean of P_θ, by Jensen's
        inequality, but by less than the Monte Carlo resolves at N = 1000 in
        benchmarks/bench_network_design.py).
        """
        n_samples = as_count(n_samples, "n_samples", 1)
        periodic = as_flag(periodic, "periodic")
        generator = _rng(rng)
        network = self.experiment.network
        signal = np.zeros((n_samples, len(network.excited)))
        for column, node in enumerate(network.excited):
            if node not in self.excited:
                continue
            spectrum = self.spectra[node]
            if periodic and not isinstance(spectrum.parametrization, MASpectrum):
                raise InputError(
                    f"periodic=True needs MA spectra; node {node!r} has "
                    f"{type(spectrum.parametrization).__name__}"
                )
            options = {"periodic": True} if periodic else {}
            signal[:, column] = spectrum.realize(n_samples, generator, **options)
        return signal


@known_fields
@dataclass(frozen=True, eq=False)
class _Channel:
    """A block of decision variables: its information and cost maps, its positivity."""

    nodes: tuple[str, ...]
    spectrum: Spectrum
    basis: np.ndarray  # (n, k, k)
    cost: np.ndarray  # (n,)


def _constraints(constraints: Any) -> list[Any]:
    items = [constraints] if isinstance(constraints, BOUNDS) else constraints
    if isinstance(items, str) or not isinstance(items, Iterable):
        raise InputTypeError(
            "constraints must be a ModuleVarianceBound, a ModuleApplicationBound or a list of "
            f"them, got {type(constraints).__name__}"
        )
    items = list(items)
    if not items:
        raise InputError("constraints must name at least one bound on the module, got none")
    for item in items:
        if not isinstance(item, BOUNDS):
            raise InputTypeError(
                "constraints entries must be ModuleVarianceBound or ModuleApplicationBound, "
                f"got {type(item).__name__}"
            )
    return items


def _require_informative(experiment: ModuleExperiment, information: np.ndarray) -> None:
    """NotInformativeError naming the predictor inputs that lack excitation."""
    check_channels_informative(
        experiment.structure,
        experiment.theta,
        information,
        input_names=list(experiment.predictor_inputs),
    )


def _whitening(
    experiment: ModuleExperiment, noise: np.ndarray, channels: list[_Channel]
) -> np.ndarray:
    """T with Tᵀ M_ref T = I, M_ref the information of unit reference spectra on every channel.

    Raises NotInformativeError (naming the predictor inputs) when even M_ref is singular.
    """
    reference = noise + sum(
        np.tensordot(reference_coefficients(c.spectrum), c.basis, 1) for c in channels
    )
    reference = 0.5 * (reference + reference.T)
    _require_informative(experiment, reference)
    try:
        lower = np.linalg.cholesky(reference)
    except np.linalg.LinAlgError:
        raise NotInformativeError(
            "the excitation of the candidate nodes and the noise do not identify every "
            f"parameter of {experiment.structure!r} (the information is singular)",
            directions=np.linalg.eigh(reference)[1][:, :1],
            parameter_names=experiment.structure.parameter_names,
            theta=experiment.theta,
        ) from None
    return np.linalg.inv(lower).T


def _solve_once(
    experiment: ModuleExperiment, noise: np.ndarray, channels: list[_Channel], bounds: list[Any]
) -> tuple[list[np.ndarray], str]:
    """One SDP: the coefficients of every channel and the solver status."""
    whitening = _whitening(experiment, noise, channels)
    k = noise.shape[0]

    def white(matrix: np.ndarray) -> np.ndarray:
        value = whitening.T @ matrix @ whitening
        return 0.5 * (value + value.T)

    variables = [cp.Variable(c.spectrum.n_coefficients) for c in channels]
    information = cp.Constant(white(noise))
    constraints: list[cp.Constraint] = []
    scale = sum(float(c.cost @ reference_coefficients(c.spectrum)) for c in channels)
    objective = 0
    for channel, variable in zip(channels, variables, strict=True):
        basis = np.stack([white(b) for b in channel.basis])
        stacked = basis.reshape(basis.shape[0], k * k).T @ variable
        information = information + cp.reshape(stacked, (k, k), order="F")
        constraints += channel.spectrum.positivity(variable)
        objective = objective + (channel.cost / scale) @ variable
    information = 0.5 * (information + information.T)
    for bound in bounds:
        constraints += bound.build(experiment, whitening, information)
    problem = cp.Problem(cp.Minimize(objective), constraints)
    status = solve_with_clarabel(problem)
    if status.startswith("infeasible"):
        raise InfeasibleDesignError(
            f"no excitation of {sorted({n for c in channels for n in c.nodes})} meets "
            f"{[b.name for b in bounds]} for N = {experiment.n_samples}",
            constraint=", ".join(b.name for b in bounds),
        )
    if status not in ACCEPTED:
        raise SolverError(
            f"the network design problem was not solved: Clarabel returned {status!r}",
            solver="CLARABEL",
            status=status,
        )
    solved = [
        nonnegative_solution(c.spectrum, v.value, "CLARABEL")[0]
        for c, v in zip(channels, variables, strict=True)
    ]
    return solved, status


def _solve(
    experiment: ModuleExperiment,
    noise: np.ndarray,
    channels: list[_Channel],
    bounds: list[Any],
    max_refinements: int,
) -> tuple[list[np.ndarray], np.ndarray, list[ConstraintCheck], dict[str, Any]]:
    """Solve, check on the dense grid, add the failing frequencies and solve again."""
    history: list[list[float]] = []
    for _ in range(max_refinements + 1):
        coefficients, status = _solve_once(experiment, noise, channels, bounds)
        information = noise + sum(
            np.tensordot(c, channel.basis, 1)
            for c, channel in zip(coefficients, channels, strict=True)
        )
        information = 0.5 * (information + information.T)
        checks = [bound.check(experiment, information) for bound in bounds]
        failing = [check.failing_omega for check in checks if not check.passed]
        solver = {"solver": "CLARABEL", "status": status, "refinements": history}
        if not failing:
            return coefficients, information, checks, solver
        added = np.unique(np.concatenate(failing))
        history.append(added.tolist())
        bounds = [bound.refined(added) for bound in bounds]
    raise SolverError(
        f"the network design still violates {[c.name for c in checks if not c.passed]} on the "
        f"dense check grid after max_refinements={max_refinements} refinements",
        solver="refinement",
        status="not_converged",
    )


def _channels(
    experiment: ModuleExperiment, terms: InformationTerms, cost: NetworkCost
) -> list[_Channel]:
    """One channel per candidate node, its cost map checked positive."""
    nodes = tuple(terms.excitation)
    costs = cost.linear(experiment.network, nodes, terms.spectra)
    free = [node for node in nodes if not np.any(costs[node] > 0)]
    if free:
        raise InputError(
            f"cost gives the excitation of {free} no weight (β = 0 and no weighted node power "
            "it reaches): its power would be free and unbounded; give it a positive weight or "
            "leave it out of candidates"
        )
    return [
        _Channel((node,), terms.spectra[node], terms.excitation[node], costs[node])
        for node in nodes
    ]


def _result(
    experiment: ModuleExperiment,
    channels: list[_Channel],
    solution: tuple[list[np.ndarray], np.ndarray, list[ConstraintCheck], dict[str, Any]],
) -> NetworkDesign:
    coefficients, information, checks, solver = solution
    spectra: dict[str, DesignedSpectrum] = {}
    cost = 0.0
    for channel, values in zip(channels, coefficients, strict=True):
        cost += float(channel.cost @ values)
        for node in channel.nodes:
            spectra[node] = DesignedSpectrum(channel.spectrum, values)
    candidates = tuple(n for n in experiment.network.nodes if n in spectra)
    powers = {node: max(spectra[node].power, 0.0) for node in candidates}
    total = sum(powers.values())
    excited = tuple(n for n in candidates if total > 0 and powers[n] > EXCITED_FRACTION * total)
    return NetworkDesign(
        experiment, candidates, spectra, powers, excited, cost, information, checks, solver
    )


def _prepare(
    experiment: Any, constraints: Any, spectrum: Any, candidates: Any
) -> tuple[list[Any], InformationTerms]:
    if not isinstance(experiment, ModuleExperiment):
        raise InputTypeError(
            f"experiment must be a ModuleExperiment, got {type(experiment).__name__}"
        )
    bounds = _constraints(constraints)
    spectrum = MASpectrum(10) if spectrum is None else spectrum
    return bounds, module_information_terms(experiment, spectrum, candidates)


def _cost(cost: Any) -> NetworkCost:
    if cost is None:
        return NetworkCost()
    if not isinstance(cost, NetworkCost):
        raise InputTypeError(f"cost must be a NetworkCost, got {type(cost).__name__}")
    return cost


def least_costly_network_design(
    experiment: ModuleExperiment,
    constraints: Any,
    spectrum: Spectrum | Mapping[str, Spectrum] | None = None,
    cost: NetworkCost | None = None,
    *,
    candidates: Iterable[str] | None = None,
    max_refinements: int = 10,
) -> NetworkDesign:
    """The cheapest independent excitations r_k that meet the bounds on the target module.

    Parameters
    ----------
    experiment : ModuleExperiment
        Network, MISO structure and θ, target module, predictor inputs, N.
    constraints : ModuleVarianceBound, ModuleApplicationBound or a list of them
    spectrum : Spectrum or mapping node → Spectrum, optional
        The parametrisation of every Φ_k (default ``MASpectrum(10)`` for all).
    cost : NetworkCost, optional
        Default: the sum of the excitation powers.
    candidates : collection of str, optional
        The nodes whose excitation may be used (default every excited node).
    max_refinements : int
        How many times the failing frequencies of the dense check may be added.

    Returns
    -------
    NetworkDesign
        ``design.excited`` names the nodes the optimum excites.

    Raises
    ------
    NotInformativeError
        Even unit excitation of every candidate leaves a parameter unidentified
        (the message names the predictor inputs that lack excitation).
    InfeasibleDesignError
        No excitation of the candidates meets the bounds.
    InputError, InputTypeError
        A bad argument (named).
    """
    bounds, terms = _prepare(experiment, constraints, spectrum, candidates)
    max_refinements = as_count(max_refinements, "max_refinements", 0)
    channels = _channels(experiment, terms, _cost(cost))
    solution = _solve(experiment, terms.noise, channels, bounds, max_refinements)
    return _result(experiment, channels, solution)


def white_excitation_design(
    experiment: ModuleExperiment,
    constraints: Any,
    cost: NetworkCost | None = None,
    *,
    candidates: Iterable[str] | None = None,
    max_refinements: int = 10,
) -> NetworkDesign:
    """The reference: white noise of one common variance on every candidate, the least that
    meets the bounds (same cost, bounds and checks as :func:`least_costly_network_design`)."""
    bounds, terms = _prepare(experiment, constraints, WhiteSpectrum(), candidates)
    max_refinements = as_count(max_refinements, "max_refinements", 0)
    per_node = _channels(experiment, terms, _cost(cost))
    shared = _Channel(
        tuple(node for c in per_node for node in c.nodes),
        WhiteSpectrum(),
        sum(c.basis for c in per_node),
        sum(c.cost for c in per_node),
    )
    solution = _solve(experiment, terms.noise, [shared], bounds, max_refinements)
    return _result(experiment, [shared], solution)


@dataclass(frozen=True, eq=False)
class SingleNodeDesigns:
    """The brute force over the excitation location: one design per candidate node alone.

    Attributes
    ----------
    designs : mapping node → NetworkDesign
        The least costly design with only that node excited (feasible ones).
    failures : mapping node → str
        Why the others have none (not informative, or infeasible).
    """

    designs: Mapping[str, NetworkDesign]
    failures: Mapping[str, str]

    @property
    def best(self) -> str:
        """The cheapest single node."""
        if not self.designs:
            raise InfeasibleDesignError(
                f"no single node meets the bounds: {dict(self.failures)}", constraint="all"
            )
        return min(self.designs, key=lambda node: self.designs[node].cost)


def single_node_designs(
    experiment: ModuleExperiment,
    constraints: Any,
    spectrum: Spectrum | Mapping[str, Spectrum] | None = None,
    cost: NetworkCost | None = None,
    *,
    candidates: Iterable[str] | None = None,
) -> SingleNodeDesigns:
    """:func:`least_costly_network_design` with one candidate at a time (the brute force).

    A node whose excitation alone is not informative, or cannot meet the
    bounds, is listed in ``failures`` with the reason.
    """
    if not isinstance(experiment, ModuleExperiment):
        raise InputTypeError(
            f"experiment must be a ModuleExperiment, got {type(experiment).__name__}"
        )
    nodes = candidate_nodes(experiment.network, candidates)
    spectra = _node_spectra(MASpectrum(10) if spectrum is None else spectrum, nodes)
    designs, failures = {}, {}
    for node in nodes:
        try:
            designs[node] = least_costly_network_design(
                experiment, constraints, spectra[node], cost, candidates=[node]
            )
        except (NotInformativeError, InfeasibleDesignError) as error:
            failures[node] = f"{type(error).__name__}: {error}"
    return SingleNodeDesigns(designs, failures)


def induced_node_powers(design: NetworkDesign) -> dict[str, float]:
    """P_{w_l,r} = (1/2π)∫ Σ_k |T_lk|² Φ_k: the power the designed excitation puts in each node."""
    if not isinstance(design, NetworkDesign):
        raise InputTypeError(f"design must be a NetworkDesign, got {type(design).__name__}")
    network = design.experiment.network
    total = np.zeros(len(network.nodes))
    for node in design.candidates:
        column = network.index(node)

        def gain(omega: np.ndarray, column: int = column) -> np.ndarray:
            return np.abs(_sources(network, omega)[0][:, :, column]) ** 2

        spectrum = design.spectra[node]
        total += spectrum.coefficients @ spectrum.parametrization.linear_map(gain)
    return dict(zip(network.nodes, map(float, total), strict=True))
