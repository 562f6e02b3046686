"""Least costly experiment design (seed chapter 7): min J_r(Φ_r) s.t. the constraints.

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
from dataclasses import dataclass, field
from pathlib import Path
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
from ..experiment import Experiment, resolve_experiment
from ..files import file_fields, read_json, required, save_json
from ..identification import describe_direction, uninformative_directions
from ..information import excitation_responses, periodic_mean
from ..polynomials import controller_from_dict, controller_to_dict
from ..spectra import (
    DesignedSpectrum,
    MASpectrum,
    Spectrum,
    check_spectrum,
    spectrum_from_dict,
    spectrum_to_dict,
)
from ..structures import PolynomialStructure, structure_from_dict
from ..uncertainty import Ellipsoid, chi2_quantile
from .constraints import ConstraintCheck, DesignConstraint, ExcitationCost
from .solvers import ACCEPTED

__all__ = ["Design", "LeastCostlyProblem", "least_costly_design"]


@dataclass
class DesignContext:
    """Numbers shared by the cost and the constraints of one design problem."""

    structure: PolynomialStructure
    theta: np.ndarray
    noise_variance: float
    N: int
    controller_id: Any
    setting: str
    spectrum: Spectrum
    transform: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    information: Any = None
    coefficients: Any = None
    solution: np.ndarray | None = None
    parametric: bool = True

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


def information_terms(context: DesignContext) -> tuple[np.ndarray, np.ndarray]:
    """(I_v, [I_m]): P⁻¹(c) = I_v + Σ_m c_m I_m for the context's spectrum, (6.6)."""
    structure, theta = context.structure, context.theta

    def excitation(omega: np.ndarray) -> np.ndarray:
        f = excitation_responses(structure, theta, context.controller_id, omega, context.setting)
        f = f["excitation"]
        return np.einsum("wi,wj->wij", f, f.conj())

    def noise(omega: np.ndarray) -> np.ndarray:
        f = excitation_responses(structure, theta, context.controller_id, omega, context.setting)
        return np.einsum("wi,wj->wij", f["noise"], f["noise"].conj())

    scale = context.N / context.noise_variance
    basis = scale * context.spectrum.linear_map(excitation)
    noise_part = context.N * periodic_mean(noise)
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

    Parameters are those of :func:`least_costly_design` (``cost`` and ``spectrum``
    required), plus ``parametric``. The whitening transform
    T (θ = θ_init + T δ with Tᵀ I_ref T = I, I_ref the information of a unit
    reference spectrum) and the cost normalisation are computed from the θ_init
    given here and kept for later solves, so only Parameter values change.
    ``parametric=False`` builds with constants instead: it compiles several
    times faster but cannot be updated (what :func:`least_costly_design` uses).
    """

    def __init__(
        self,
        structure: PolynomialStructure | None = None,
        theta_init: Any = None,
        noise_variance: float | None = None,
        N: int | None = None,
        constraints: list[DesignConstraint] | None = None,
        spectrum: Spectrum | None = None,
        cost: ExcitationCost | None = None,
        controller_id: Any = None,
        setting: str | None = None,
        *,
        experiment: Experiment | None = None,
        parametric: bool = True,
    ) -> None:
        experiment = resolve_experiment(
            experiment, structure, theta_init, noise_variance, N, controller_id, setting
        )
        structure, setting = experiment.structure, experiment.setting
        spectrum = check_spectrum(spectrum)
        if not isinstance(cost, ExcitationCost):
            raise InputTypeError(f"cost must be an ExcitationCost, got {type(cost).__name__}")
        # One constraint is accepted as a list of one (issue 9, item 11).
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
        self.context = DesignContext(
            structure,
            experiment.theta,
            experiment.noise_variance,
            int(experiment.n_samples),
            experiment.controller_id,
            setting,
            spectrum,
        )
        self.context.parametric = parametric
        noise_part, basis = information_terms(self.context)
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
        self.context.transform = np.linalg.inv(np.linalg.cholesky(reference)).T
        self._build(noise_part, basis)

    def _build(self, noise_part: np.ndarray, basis: np.ndarray) -> None:
        context = self.context
        n, k = context.spectrum.n_coefficients, context.structure.n_params
        coefficients = cp.Variable(n)
        context.coefficients = coefficients
        noise_white, basis_white = self._whiten(noise_part, basis)
        self._information = (noise_part, basis)
        # One affine map c ↦ vec(X̃) keeps the expression tree small for cvxpy.
        self._noise = context.data(noise_white, symmetric=True)
        self._basis = context.data(basis_white.reshape(n, k * k).T)
        stacked = cp.reshape(self._basis @ coefficients, (k, k), order="F")
        context.information = self._noise + 0.5 * (stacked + stacked.T)
        self._cost_scale = None
        linear = self._cost_vector()
        self._cost = context.data(linear / self._cost_scale)
        constraints = list(context.spectrum.positivity(coefficients))
        for constraint in self.constraints:
            constraints += constraint.build(context)
        self.problem = cp.Problem(cp.Minimize(self._cost @ coefficients), constraints)
        self._fallback: cp.Problem | None = None
        self._coefficients = coefficients

    def _whiten(self, noise_part: np.ndarray, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        transform = self.context.transform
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
        context = self.context
        if not context.parametric:
            raise InputError("this problem was built with parametric=False and cannot be updated")
        experiment = resolve_experiment(
            None,
            context.structure,
            theta_init,
            context.noise_variance,
            context.N,
            context.controller_id,
            context.setting,
        )
        context.theta = experiment.theta
        noise_part, basis = information_terms(context)
        self._information = (noise_part, basis)
        noise_white, basis_white = self._whiten(noise_part, basis)
        n, k = context.spectrum.n_coefficients, context.structure.n_params
        self._noise.value = noise_white
        self._basis.value = basis_white.reshape(n, k * k).T
        self._cost.value = self._cost_vector() / self._cost_scale
        for constraint in self.constraints:
            constraint.update(context)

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
        if status in ("infeasible", "infeasible_inaccurate"):
            names = ", ".join(c.name for c in self.constraints)
            raise InfeasibleDesignError(
                f"no spectrum of {self.context.spectrum!r} meets the constraints together "
                f"({names}) for N={self.context.N}",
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
        self.context.solution = coefficients
        checks = [c.check(self.context, information) for c in self.constraints] if check else []
        return Design(
            structure=self.context.structure,
            theta_init=self.context.theta.copy(),
            noise_variance=self.context.noise_variance,
            N=self.context.N,
            setting=self.context.setting,
            controller_id=self.context.controller_id,
            spectrum=DesignedSpectrum(self.context.spectrum, coefficients),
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


@dataclass
class Design:
    """A least costly experiment: the spectrum, its cost and what it guarantees.

    Attributes
    ----------
    spectrum : DesignedSpectrum
        The optimal spectrum: ``design.spectrum(omega)`` is Φ_r(ω),
        ``design.spectrum.parametrization`` its family (MA, multisine, white),
        ``design.coefficients`` its coefficients.
    cost : float
        J_r at the optimum (in the units of :class:`ExcitationCost`).
    information : numpy.ndarray
        P⁻¹ the experiment yields at θ_init, (6.6).
    checks : list of ConstraintCheck
        A-posteriori verification of every constraint on a grid 10× denser.
    solver : dict
        Solver name, status, time, and the refinement history.
    """

    structure: PolynomialStructure
    theta_init: np.ndarray
    noise_variance: float
    N: int
    setting: str
    controller_id: Any
    spectrum: DesignedSpectrum
    cost: float
    information: np.ndarray
    checks: list[ConstraintCheck]
    solver: dict[str, Any]

    @property
    def passed(self) -> bool:
        """Every constraint holds on the dense check grid."""
        return all(check.passed for check in self.checks)

    @property
    def ratios(self) -> dict[str, float]:
        """Value over bound per constraint on the dense check grid (≤ 1 is satisfied)."""
        return {check.name: check.ratio for check in self.checks}

    @property
    def coefficients(self) -> np.ndarray:
        """The optimal coefficients c of :attr:`spectrum`."""
        return self.spectrum.coefficients

    @property
    def power(self) -> float:
        """Power of r."""
        return self.spectrum.power

    def ellipsoid(self, alpha: float = 0.95) -> Ellipsoid:
        """The ellipsoid the design guarantees, centred at θ_init."""
        k = self.structure.n_params
        return Ellipsoid(self.theta_init, self.information, chi2_quantile(alpha, k), alpha)

    def realize(
        self, N: int | None = None, rng: np.random.Generator | int | None = None, **options: Any
    ) -> np.ndarray:
        """An excitation r(t) of length N (default the design's N) with this spectrum."""
        return self.spectrum.realize(N or self.N, rng, **options)

    def induced_power(self, signal: str = "y") -> float:
        """Power of the excitation-induced y_r or u_r ((7.2) with one β)."""
        if signal not in ("y", "u"):
            raise InputError(f"signal must be 'y' or 'u', got {signal!r}")
        key = f"{signal}_r"
        context = DesignContext(
            self.structure,
            self.theta_init,
            self.noise_variance,
            self.N,
            self.controller_id,
            self.setting,
            self.spectrum.parametrization,
        )

        def weight(omega: np.ndarray) -> np.ndarray:
            responses = excitation_responses(
                context.structure, context.theta, context.controller_id, omega, context.setting
            )
            return np.abs(responses[key]) ** 2

        return float(self.spectrum.parametrization.linear_map(weight) @ self.coefficients)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description; spectrum and controller keep their type and settings."""
        return {
            "kind": "casadi_oed.Design",
            "version": 2,
            "structure": self.structure.to_dict(),
            "theta_init": self.theta_init.tolist(),
            "noise_variance": self.noise_variance,
            "N": self.N,
            "setting": self.setting,
            "controller_id": controller_to_dict(self.controller_id),
            "spectrum": spectrum_to_dict(self.spectrum.parametrization),
            "coefficients": self.coefficients.tolist(),
            "cost": self.cost,
            "information": self.information.tolist(),
            "checks": [check.to_dict() for check in self.checks],
            "solver": self.solver,
        }

    def save(self, path: str | Path) -> Path:
        """Write to JSON (lossless for every number; the atomic replace of
        :meth:`casadi_oed.Dataset.save`)."""
        return save_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> Design:
        """Read a file written by :meth:`save` (checks are restored as recorded).

        Raises
        ------
        InputError
            If the file is not a Design, is truncated or lacks a field (names the file).
        """
        kind, source = "casadi_oed.Design", f"path {str(path)!r}"
        content = read_json(path, kind)

        def get(key: str) -> Any:
            return required(content, key, path, kind)

        # Files written before the field was called "ratio" say "margin".
        recorded = ("name", "ratio", "margin", "passed", "failing_omega")
        with file_fields(source, kind):
            checks = [
                ConstraintCheck(
                    c["name"],
                    c["ratio"] if "ratio" in c else c["margin"],
                    c["passed"],
                    np.asarray(c["failing_omega"], dtype=float),
                    {k: v for k, v in c.items() if k not in recorded},
                )
                for c in get("checks")
            ]
            spectrum = spectrum_from_dict(get("spectrum"))
            return cls(
                structure=structure_from_dict(get("structure")),
                theta_init=np.asarray(get("theta_init"), dtype=float),
                noise_variance=get("noise_variance"),
                N=get("N"),
                setting=get("setting"),
                controller_id=controller_from_dict(get("controller_id")),
                spectrum=DesignedSpectrum(spectrum, np.asarray(get("coefficients"), dtype=float)),
                cost=get("cost"),
                information=np.asarray(get("information"), dtype=float),
                checks=checks,
                solver=get("solver"),
            )


def least_costly_design(
    structure: PolynomialStructure | None = None,
    theta_init: Any = None,
    noise_variance: float | None = None,
    N: int | None = None,
    constraints: list[DesignConstraint] | None = None,
    spectrum: Spectrum | None = None,
    cost: ExcitationCost | None = None,
    controller_id: Any = None,
    setting: str | None = None,
    *,
    experiment: Experiment | None = None,
    max_refinements: int = 10,
) -> Design:
    """The least costly experiment (7.4)–(7.5), verified and refined on a dense grid.

    Parameters
    ----------
    structure : PolynomialStructure
    theta_init : array_like
        Initial estimate standing in for θ0 and θ̂_N.
    noise_variance : float
        σ_e² (an estimate).
    N : int
        Experiment length.
    constraints : list of DesignConstraint
        ``RobustPerformanceConstraint``, ``ApplicationConstraint``,
        ``WeightedVarianceConstraint``, ``PowerBound``.
    spectrum : Spectrum, optional
        Default ``MASpectrum(20)``.
    cost : ExcitationCost, optional
        Default ``ExcitationCost(beta_y=1, beta_u=0)`` (7.3).
    controller_id : control.TransferFunction, (num, den) or number, optional
        C_id of the identification loop.
    setting : {"closed", "open", "stealth"}
    experiment : Experiment, optional
        Structure, θ_init, σ_e², N, C_id and setting in one value
        (:meth:`Experiment.from_estimate` builds it around an identified model),
        instead of the loose arguments.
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
    experiment = resolve_experiment(
        experiment, structure, theta_init, noise_variance, N, controller_id, setting
    )
    spectrum = MASpectrum(20) if spectrum is None else spectrum
    cost = ExcitationCost() if cost is None else cost
    constraints = as_sequence(
        [] if constraints is None else constraints, "constraints", DesignConstraint
    )
    history: list[list[float]] = []
    for _ in range(max_refinements + 1):
        problem = LeastCostlyProblem(
            constraints=constraints, spectrum=spectrum, cost=cost, experiment=experiment
        )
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
