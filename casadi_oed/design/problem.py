"""Least costly experiment design (Bombois (2013), chapter 7): min J_r(Φ_r) s.t. the constraints.

    min_c  J_r(c)                     (7.4), linear in the spectrum coefficients c
    s.t.   Φ_r(c) ≥ 0                 (exact, :mod:`casadi_oed.spectra`)
           P⁻¹(c) = I_v + Σ c_m I_m   (6.6), affine in c
           constraints on P⁻¹(c)      (7.6), (7.7), variance and power bounds

θ_init stands in for θ0 (in P⁻¹ and J_r) and for θ̂_N (the centre of U and the
controller) — the chicken-and-egg of 7.2. The problem is built once with cvxpy
``Parameter`` objects (:class:`LeastCostlyProblem`) and re-solved for a new
θ_init by updating numbers only. Every solution is checked a posteriori with the
exact validation tool on a grid ten times denser; where a gridded constraint
fails, its frequencies are added and the problem is solved again
(:func:`least_costly_design`).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import as_sequence
from ..errors import (
    InfeasibleDesignError,
    InputError,
    InputTypeError,
    NotInformativeError,
    SolverError,
)
from ..experiment import Experiment
from ..identification import describe_direction, uninformative_directions
from ..information import check_experiment, excitation_responses, periodic_mean
from ..spectra import (
    DesignedSpectrum,
    MASpectrum,
    Spectrum,
    check_spectrum,
)
from ..structures import PolynomialStructure
from .constraints import DesignConstraint, ExcitationCost
from .result import Design
from .solvers import ACCEPTED

__all__ = ["Design", "DesignContext", "LeastCostlyProblem", "SolverState", "least_costly_design"]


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
    and whether θ_init-dependent numbers are cvxpy Parameters (``parametric``).
    """

    def __init__(
        self,
        context: DesignContext,
        transform: np.ndarray,
        *,
        parametric: bool = True,
        information: Any = None,
        coefficients: Any = None,
    ) -> None:
        self.context = context
        self.transform = transform
        self.parametric = parametric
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


def information_terms(context: DesignContext | SolverState) -> tuple[np.ndarray, np.ndarray]:
    """(I_v, [I_m]): P⁻¹(c) = I_v + Σ_m c_m I_m for the context's spectrum, (6.6)."""
    structure, theta = context.structure, context.theta

    def excitation(omega: np.ndarray) -> np.ndarray:
        f = excitation_responses(structure, theta, context.controller_id, omega, context.setting)
        f = f["excitation"]
        return np.einsum("wi,wj->wij", f, f.conj())

    def noise(omega: np.ndarray) -> np.ndarray:
        f = excitation_responses(structure, theta, context.controller_id, omega, context.setting)
        return np.einsum("wi,wj->wij", f["noise"], f["noise"].conj())

    scale = context.n_samples / context.noise_variance
    basis = scale * context.spectrum.linear_map(excitation)
    noise_part = context.n_samples * periodic_mean(noise)
    symmetric = 0.5 * (basis + basis.transpose(0, 2, 1))
    return 0.5 * (noise_part + noise_part.T), symmetric


def _reference_coefficients(spectrum: Spectrum) -> np.ndarray:
    """A spectrum of unit power exciting everything: white noise / equal lines."""
    if isinstance(spectrum, MASpectrum):
        reference = np.zeros(spectrum.n_coefficients)
        reference[0] = 1.0
        return reference
    return np.full(spectrum.n_coefficients, 1.0 / spectrum.n_coefficients)


class LeastCostlyProblem:
    """The design problem compiled once; :meth:`solve` re-solves it for any θ_init.

    Parameters
    ----------
    experiment : Experiment
        Structure, θ_init, σ_e², N, C_id and setting.
    constraints : DesignConstraint or list of DesignConstraint
    spectrum : Spectrum
    cost : ExcitationCost
    parametric : bool
        ``False`` builds with constants instead of cvxpy Parameters: it
        compiles several times faster but cannot be updated.

    The whitening transform T (θ = θ_init + T δ with Tᵀ I_ref T = I, I_ref the
    information of a unit reference spectrum) and the cost normalisation are
    computed from the θ_init given here and kept for later solves, so only
    Parameter values change. The solver state (T, the cvxpy variables, the
    information expression) is :attr:`state`; the facts are :attr:`context`.
    """

    def __init__(
        self,
        experiment: Experiment,
        constraints: DesignConstraint | list[DesignConstraint],
        spectrum: Spectrum,
        cost: ExcitationCost,
        *,
        parametric: bool = True,
    ) -> None:
        experiment = check_experiment(experiment)
        structure, setting = experiment.structure, experiment.setting
        spectrum = check_spectrum(spectrum)
        if not isinstance(cost, ExcitationCost):
            raise InputTypeError(f"cost must be an ExcitationCost, got {type(cost).__name__}")
        # One constraint is accepted as a list of one.
        constraints = as_sequence(
            [] if constraints is None else constraints, "constraints", DesignConstraint
        )
        if not constraints:
            raise InputError(
                "constraints must be a non-empty list of design constraints "
                "(RobustPerformanceConstraint, ApplicationConstraint, ...), got none"
            )
        self.constraints = constraints
        self.cost = cost
        context = DesignContext.from_experiment(experiment, spectrum)
        noise_part, basis = information_terms(context)
        reference = noise_part + np.tensordot(_reference_coefficients(spectrum), basis, axes=1)
        directions = uninformative_directions(reference, 1e-10)
        if directions.shape[1]:
            names = structure.parameter_names
            raise NotInformativeError(
                f"the spectrum {spectrum!r} cannot make P⁻¹ nonsingular for {structure!r} in "
                f"the {setting} setting: {directions.shape[1]} direction(s) stay unidentifiable "
                f"(e.g. {describe_direction(directions[:, 0], names)}); use more lines/lags",
                directions=directions,
                parameter_names=names,
            )
        transform = np.linalg.inv(np.linalg.cholesky(reference)).T
        self.state = SolverState(context, transform, parametric=parametric)
        self._build(noise_part, basis)

    @property
    def context(self) -> DesignContext:
        """The facts of the problem at the current θ_init."""
        return self.state.context

    def _build(self, noise_part: np.ndarray, basis: np.ndarray) -> None:
        state = self.state
        n, k = state.spectrum.n_coefficients, state.structure.n_params
        coefficients = cp.Variable(n)
        state.coefficients = coefficients
        noise_white, basis_white = self._whiten(noise_part, basis)
        self._information = (noise_part, basis)
        # One affine map c ↦ vec(X̃) keeps the expression tree small for cvxpy.
        self._noise = state.data(noise_white, symmetric=True)
        self._basis = state.data(basis_white.reshape(n, k * k).T)
        stacked = cp.reshape(self._basis @ coefficients, (k, k), order="F")
        state.information = self._noise + 0.5 * (stacked + stacked.T)
        self._cost_scale = None
        linear = self._cost_vector()
        self._cost = state.data(linear / self._cost_scale)
        constraints = list(state.spectrum.positivity(coefficients))
        for constraint in self.constraints:
            constraints += constraint.build(state)
        self.problem = cp.Problem(cp.Minimize(self._cost @ coefficients), constraints)
        self._fallback: cp.Problem | None = None
        self._coefficients = coefficients

    def _whiten(self, noise_part: np.ndarray, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        transform = self.state.transform
        noise_white = transform.T @ noise_part @ transform
        basis_white = np.einsum("ji,mjk,kl->mil", transform, basis, transform)
        return (
            0.5 * (noise_white + noise_white.T),
            0.5 * (basis_white + basis_white.transpose(0, 2, 1)),
        )

    def _cost_vector(self) -> np.ndarray:
        linear = self.cost.linear(self.context)
        if self._cost_scale is None:
            reference = float(linear @ _reference_coefficients(self.context.spectrum))
            self._cost_scale = reference if reference > 0 else 1.0
        self._cost_linear = linear
        return linear

    def update(self, theta_init: Any) -> None:
        """Refresh every θ_init-dependent number (no recompilation).

        Raises
        ------
        InputError
            If the problem was built with ``parametric=False``.
        """
        state = self.state
        if not state.parametric:
            raise InputError("this problem was built with parametric=False and cannot be updated")
        state.context = state.context.with_theta(theta_init)
        noise_part, basis = information_terms(state.context)
        self._information = (noise_part, basis)
        noise_white, basis_white = self._whiten(noise_part, basis)
        n, k = state.spectrum.n_coefficients, state.structure.n_params
        self._noise.value = noise_white
        self._basis.value = basis_white.reshape(n, k * k).T
        self._cost.value = self._cost_vector() / self._cost_scale
        for constraint in self.constraints:
            constraint.update(state)

    def solve(self, theta_init: Any = None, *, check: bool = True) -> Design:
        """Solve (after :meth:`update` if ``theta_init`` is given) and return the Design.

        The design is checked on the dense grid (``design.passed``) but not
        refined: a re-solve for a new θ_init can miss the bound between grid
        points by a little; :func:`least_costly_design` adds those frequencies
        and solves again until the check passes.

        Raises
        ------
        InfeasibleDesignError
            If the solver proves the constraints incompatible.
        SolverError
            If the solver fails otherwise (its status is attached).
        """
        if theta_init is not None:
            self.update(theta_init)
        start = time.perf_counter()
        status, solver = self._solve_with_fallback()
        elapsed = time.perf_counter() - start
        context = self.context
        if status in ("infeasible", "infeasible_inaccurate"):
            names = ", ".join(c.name for c in self.constraints)
            raise InfeasibleDesignError(
                f"no spectrum of {context.spectrum!r} meets the constraints together "
                f"({names}) for N={context.n_samples}",
                constraint=names,
            )
        if status not in ACCEPTED:
            raise SolverError(
                f"the design problem was not solved: {solver} returned {status!r}",
                solver=solver,
                status=str(status),
            )
        coefficients = np.asarray(self._coefficients.value, dtype=float)
        noise_part, basis = self._information
        information = noise_part + np.tensordot(coefficients, basis, axes=1)
        information = 0.5 * (information + information.T)
        self.state.solution = coefficients
        checks = [c.check(self.state, information) for c in self.constraints] if check else []
        return Design(
            structure=context.structure,
            theta_init=context.theta.copy(),
            noise_variance=context.noise_variance,
            n_samples=context.n_samples,
            setting=context.setting,
            controller_id=context.controller_id,
            spectrum=DesignedSpectrum(context.spectrum, coefficients),
            cost=float(self._cost_linear @ coefficients),
            information=information,
            checks=checks,
            solver={"solver": solver, "status": status, "solve_time": elapsed},
        )

    def _solve_with_fallback(self) -> tuple[str, str]:
        """Clarabel, then Clarabel with static regularisation, then SCS.

        Near-zero-excitation optima (costs ~1e-4 of the reference) sometimes stop
        Clarabel with a numerical error; a small static regularisation solves them
        in about a second, where SCS needed 10⁴–10⁵ iterations (benchmarks/bench_design.py).
        "optimal_inaccurate" is accepted and recorded in Design.solver["status"]:
        the a-posteriori check, not the solver's tolerance, decides whether a
        design holds. SCS gets its own Problem object so that falling back does
        not throw away Clarabel's compiled problem.
        """
        attempts: list[str] = []
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "Solution may be inaccurate", UserWarning)
            for label, options in (
                ("CLARABEL", {}),
                ("CLARABEL (regularised)", {"static_regularization_constant": 1e-7}),
            ):
                try:
                    self.problem.solve(solver=cp.CLARABEL, **options)
                    status = self.problem.status
                except cp.error.SolverError:
                    status = "solver_error"
                if status in ACCEPTED or status.startswith("infeasible"):
                    return status, label
                attempts.append(f"{label}: {status}")
            if self._fallback is None:
                self._fallback = cp.Problem(self.problem.objective, self.problem.constraints)
            try:
                self._fallback.solve(solver=cp.SCS, eps=1e-8, max_iters=50_000)
            except cp.error.SolverError:
                return "; ".join([*attempts, "SCS: solver_error"]), "CLARABEL/SCS"
            # The two Problem objects share their Variables: the values land where
            # solve() reads them.
            return self._fallback.status, "SCS"


def least_costly_design(
    experiment: Experiment,
    constraints: DesignConstraint | list[DesignConstraint],
    spectrum: Spectrum | None = None,
    cost: ExcitationCost | None = None,
    *,
    max_refinements: int = 10,
) -> Design:
    """The least costly experiment (7.4)–(7.5), verified and refined on a dense grid.

    Parameters
    ----------
    experiment : Experiment
        Structure, θ_init (standing in for θ0 and θ̂_N), σ_e² (an estimate), N,
        C_id of the identification loop and the setting
        (:meth:`Experiment.from_estimate` builds it around an identified model).
    constraints : DesignConstraint or list of DesignConstraint
        ``RobustPerformanceConstraint``, ``ApplicationConstraint``,
        ``WeightedVarianceConstraint``, ``PowerBound``.
    spectrum : Spectrum, optional
        Default ``MASpectrum(20)``.
    cost : ExcitationCost, optional
        Default ``ExcitationCost(beta_y=1, beta_u=0)`` (7.3).
    max_refinements : int
        How many times failing frequencies of the dense check may be added.

    Returns
    -------
    Design
        ``design.solver["refinements"]`` lists the frequencies added per round.

    Raises
    ------
    InfeasibleDesignError, NotInformativeError, SolverError
    """
    experiment = check_experiment(experiment)
    experiment.require_samples("least_costly_design")
    spectrum = MASpectrum(20) if spectrum is None else spectrum
    cost = ExcitationCost() if cost is None else cost
    constraints = as_sequence(
        [] if constraints is None else constraints, "constraints", DesignConstraint
    )
    history: list[list[float]] = []
    for _ in range(max_refinements + 1):
        problem = LeastCostlyProblem(experiment, constraints, spectrum, cost)
        design = problem.solve()
        failing = [check.failing_omega for check in design.checks if not check.passed]
        if not failing:
            design.solver["refinements"] = history
            return design
        added = _representatives(np.concatenate(failing))
        history.append(added.tolist())
        constraints = [c.add_frequencies(added) for c in constraints]
    design.solver["refinements"] = history
    raise SolverError(
        f"the design still violates {[c.name for c in design.checks if not c.passed]} on the "
        f"dense check grid after max_refinements={max_refinements} refinements",
        solver="refinement",
        status="not_converged",
    )


def _representatives(omega: np.ndarray) -> np.ndarray:
    """Failing dense-grid frequencies, thinned to at most ~20 spread over their range."""
    omega = np.unique(omega)
    if omega.size <= 20:
        return omega
    return omega[np.linspace(0, omega.size - 1, 20).round().astype(int)]
