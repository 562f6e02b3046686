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

Compilation by cvxpy costs several times the solve, so a problem is compiled
once per spectrum family, cost, structure and constraint family
(:class:`CompiledDesign`): N, θ_init, σ_e², C_id and the constraints' grids and
bounds are Parameter values, and the frequencies refinement adds go into spare
slots that are left out of the solver's data while unused
(:mod:`~casadi_oed.design.compiled`). Every round, every N of the duration
studies and every later call of the same kind re-solve that compiled problem.
A robust-performance constraint on a large grid loads only a working set of its
frequencies into the slots — the LMIs that bind, found by constraint generation
on the exact worst case (:mod:`~casadi_oed.design.working_set`) — so the solver
handles a dozen LMIs where the grid has a hundred, for the same optimum.
"""

from __future__ import annotations

import copy
import time
import warnings
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import as_count, as_sequence
from ..errors import InfeasibleDesignError, InputError, InputTypeError, SolverError
from ..experiment import Experiment
from ..information import check_experiment
from ..spectra import DesignedSpectrum, MASpectrum, Spectrum, check_spectrum
from ..structures import PolynomialStructure
from .base import fingerprint
from .compiled import FrequencySlots, SlotLayoutError, solve_without_slots
from .constraints import DesignConstraint, ExcitationCost
from .context import (
    DesignContext,
    SolverState,
    information_terms,
    prepared_terms,
    reference_coefficients,
    unit_information_terms,
)
from .grid import MAX_PEAKS, added_frequencies, representatives
from .result import Design
from .robust_performance import MAX_BESIDE
from .solvers import ACCEPTED, nonnegative_solution
from .working_set import WorkingMemory, solve_on_working_sets, uses_working_set

__all__ = [
    "CompiledDesign",
    "Design",
    "DesignContext",
    "LeastCostlyProblem",
    "SolverState",
    "information_terms",
    "least_costly_design",
]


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
    spare_frequencies : int
        Frequency slots each gridded constraint keeps beyond its grid, so that
        :meth:`retarget` can take refined constraints without recompiling
        (parametric problems only; unused slots are left out of the solver's data).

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
        spare_frequencies: int = 0,
    ) -> None:
        experiment = check_experiment(experiment)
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
        self._families = [constraint.family() for constraint in constraints]
        self._structure_key = fingerprint(experiment.structure)
        # The solver objects live on private copies: a user's constraint may sit in
        # several problems at once (the demo's shaped and white designs share theirs).
        self._templates = [copy.copy(constraint) for constraint in constraints]
        self.cost = cost
        context = DesignContext.from_experiment(experiment, spectrum)
        self._unit, self._cost_linear_cached = unit_information_terms(context), None
        noise_part, basis, transform = prepared_terms(context, self._unit)
        self.state = SolverState(
            context,
            transform,
            parametric=parametric,
            spare_frequencies=as_count(spare_frequencies, "spare_frequencies", minimum=0)
            if parametric
            else 0,
        )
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
        self._blocks = []
        for template in self._templates:
            built = template.build(state)
            self._blocks.append(built)
            constraints += built
        self._base = constraints[: len(constraints) - sum(len(b) for b in self._blocks)]
        self.problem = cp.Problem(cp.Minimize(self._cost @ coefficients), constraints)
        self._fallback: cp.Problem | None = None
        self._coefficients = coefficients
        # The small problems of a working set (a few LMIs of a large grid) mostly stop
        # Clarabel with a numerical error unless regularised: those try it first.
        self.regularised_first = False

    def _whiten(self, noise_part: np.ndarray, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        transform = self.state.transform
        noise_white = transform.T @ noise_part @ transform
        basis_white = np.einsum("ji,mjk,kl->mil", transform, basis, transform)
        return (
            0.5 * (noise_white + noise_white.T),
            0.5 * (basis_white + basis_white.transpose(0, 2, 1)),
        )

    def _cost_vector(self) -> np.ndarray:
        if self._cost_linear_cached is None:
            self._cost_linear_cached = self.cost.linear(self.context)
        linear = self._cost_linear_cached
        if self._cost_scale is None:
            reference = float(linear @ reference_coefficients(self.context.spectrum))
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
        self._unit, self._cost_linear_cached = unit_information_terms(state.context), None
        self._refresh(information_terms(state.context, self._unit))

    def _refresh(self, terms: tuple[np.ndarray, np.ndarray]) -> None:
        """Every Parameter value from the information terms, the state and the constraints."""
        state = self.state
        noise_part, basis = terms
        self._information = (noise_part, basis)
        noise_white, basis_white = self._whiten(noise_part, basis)
        n, k = state.spectrum.n_coefficients, state.structure.n_params
        self._noise.value = noise_white
        self._basis.value = basis_white.reshape(n, k * k).T
        self._cost.value = self._cost_vector() / self._cost_scale
        for template, current in zip(self._templates, self.constraints, strict=True):
            if getattr(template, "slots", None) is not None:
                template.load_grid(state, current)
            else:
                template.update(state)

    def accepts(self, experiment: Experiment, constraints: list[DesignConstraint]) -> bool:
        """Can :meth:`retarget` take ``experiment`` and ``constraints`` without a rebuild?

        θ_init, σ_e², N, C_id and the setting enter only as Parameter values; the
        structure must be the same, and each constraint of the same
        :meth:`~DesignConstraint.family` as the one built in its place, on a grid
        that fits its frequency slots.
        """
        if not (
            self.state.parametric
            and len(constraints) == len(self._templates)
            and fingerprint(experiment.structure) == self._structure_key
        ):
            return False
        for template, key, current in zip(
            self._templates, self._families, constraints, strict=True
        ):
            if current.family() != key or type(current) is not type(template):
                return False
            slots = getattr(template, "slots", None)
            if slots is not None and np.size(current.omega) > slots.capacity:
                return False
        return True

    def retarget(self, experiment: Experiment, constraints: list[DesignConstraint]) -> None:
        """The same problem for another experiment and constraints, without recompiling.

        Every number is computed as a fresh build for ``experiment`` would
        compute it (the whitening T included) and written into the Parameters.
        Call only when :meth:`accepts` holds.
        """
        state = self.state
        self.constraints = list(constraints)
        previous = state.context
        state.context = context = DesignContext.from_experiment(
            check_experiment(experiment), previous.spectrum
        )
        # A new N or σ_e² only rescales the quadratures of (6.6) and leaves the cost's.
        same = (
            np.array_equal(context.theta, previous.theta)
            and context.controller_id is previous.controller_id
            and context.setting == previous.setting
        )
        if not same:
            self._unit, self._cost_linear_cached = unit_information_terms(context), None
        noise_part, basis, state.transform = prepared_terms(context, self._unit)
        self._cost_scale = None
        self._refresh((noise_part, basis))

    def _active(self) -> list[cp.Constraint]:
        """The constraints of the current grids (the slots in use)."""
        active = list(self._base)
        for template, built in zip(self._templates, self._blocks, strict=True):
            slots = getattr(template, "slots", None)
            if slots is None:
                active += built
            else:
                per_slot = len(built) // slots.capacity
                active += built[: slots.active * per_slot]
        return active

    def _slots(self) -> list[FrequencySlots]:
        return [t.slots for t in self._templates if getattr(t, "slots", None) is not None]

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
        coefficients, lift = nonnegative_solution(
            context.spectrum, self._coefficients.value, solver
        )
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
            solver={
                "solver": solver,
                "status": status,
                "solve_time": elapsed,
                "positivity_lift": lift,
            },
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
        slots = self._slots()
        spare = any(group.active < group.capacity for group in slots)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "Solution may be inaccurate", UserWarning)
            attempts_in_order = (
                ("CLARABEL", {}),
                ("CLARABEL (regularised)", {"static_regularization_constant": 1e-7}),
            )
            if self.regularised_first:
                attempts_in_order = attempts_in_order[::-1]
            for label, options in attempts_in_order:
                try:
                    status = self._clarabel(slots if spare else [], options)
                except cp.error.SolverError:
                    status = "solver_error"
                if status in ACCEPTED or status.startswith("infeasible"):
                    return status, label
                attempts.append(f"{label}: {status}")
            if self._fallback is None:
                self._fallback = cp.Problem(self.problem.objective, self.problem.constraints)
            try:
                status = self._scs(slots if spare else [])
            except cp.error.SolverError:
                return "; ".join([*attempts, "SCS: solver_error"]), "CLARABEL/SCS"
            # The two Problem objects share their Variables: the values land where
            # solve() reads them.
            return status, "SCS"

    def _scs(self, slots: list[FrequencySlots]) -> str:
        """The SCS fallback on its own Problem object (Clarabel's compilation stays)."""
        options = {"eps": 1e-8, "max_iters": 50_000}
        fallback = self._fallback
        if slots:
            try:
                solve_without_slots(fallback, slots, options, cp.SCS)
                return str(fallback.status)
            except SlotLayoutError:
                fallback = cp.Problem(self.problem.objective, self._active())
        fallback.solve(solver=cp.SCS, **options)
        return str(fallback.status)

    def _clarabel(self, slots: list[FrequencySlots], options: dict[str, Any]) -> str:
        """One Clarabel solve of the compiled problem, the unused slots left out."""
        if not slots:
            self.problem.solve(solver=cp.CLARABEL, **options)
            return str(self.problem.status)
        try:
            solve_without_slots(self.problem, slots, options)
            return str(self.problem.status)
        except SlotLayoutError:
            # An unexpected conic layout: solve the current grids as compiled afresh.
            exact = cp.Problem(self.problem.objective, self._active())
            exact.solve(solver=cp.CLARABEL, **options)
            return str(exact.status)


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
        ``design.solver["refinements"]`` lists the frequencies added per round
        (the located peaks and the failing points beside them).

    Raises
    ------
    InfeasibleDesignError, NotInformativeError, SolverError
    """
    experiment = check_experiment(experiment)
    experiment.require_samples("least_costly_design")
    constraints = as_sequence(
        [] if constraints is None else constraints, "constraints", DesignConstraint
    )
    compiled = CompiledDesign.shared(spectrum, cost, experiment.structure, constraints)
    return compiled.design(experiment, constraints, max_refinements=max_refinements)


#: Frequency slots a compiled problem keeps beyond its grid for refinement: one
#: round adds at most :data:`~casadi_oed.design.grid.MAX_PEAKS` peaks and, for a
#: robust-performance constraint, two frequencies bracketing each
#: (:func:`~casadi_oed.design.robust_performance.bracketing`) and at most
#: :data:`~casadi_oed.design.robust_performance.MAX_BESIDE` failing points beside them.
SPARE_FREQUENCIES = 3 * MAX_PEAKS + MAX_BESIDE
#: How many compiled problems :meth:`CompiledDesign.shared` keeps (least recently used dropped).
SHARED_PROBLEMS = 4
_SHARED: dict[Any, CompiledDesign] = {}


class CompiledDesign:
    """Least costly designs of one spectrum family and cost, compiled once.

    :meth:`design` is :func:`least_costly_design`; the problem compiled for
    the first call is re-solved, with new Parameter values, for every
    refinement round and every later call that differs only in numbers (N,
    θ_init, σ_e², C_id, the setting, or a gridded constraint's bound and
    frequencies), and rebuilt only when refinement outgrows its spare
    frequency slots or the structure or a constraint's constants change
    (:meth:`LeastCostlyProblem.accepts`).
    """

    def __init__(
        self, spectrum: Spectrum | None = None, cost: ExcitationCost | None = None
    ) -> None:
        self.spectrum = MASpectrum(20) if spectrum is None else spectrum
        self.cost = ExcitationCost() if cost is None else cost
        self.problem: LeastCostlyProblem | None = None
        self.builds = 0
        self._memory = WorkingMemory()

    @classmethod
    def shared(
        cls,
        spectrum: Spectrum | None,
        cost: ExcitationCost | None,
        structure: PolynomialStructure,
        constraints: list[DesignConstraint],
    ) -> CompiledDesign:
        """The compiled designs of this spectrum, cost, structure and constraint families
        kept from earlier calls (the last :data:`SHARED_PROBLEMS` kinds), or new ones."""
        spectrum = MASpectrum(20) if spectrum is None else spectrum
        cost = ExcitationCost() if cost is None else cost
        key = (
            fingerprint(spectrum),
            fingerprint(cost),
            fingerprint(structure),
            tuple(constraint.family() for constraint in constraints),
        )
        try:
            compiled = _SHARED.pop(key, None)
        except TypeError:  # a family that cannot be hashed: nothing is shared
            return cls(spectrum, cost)
        compiled = cls(spectrum, cost) if compiled is None else compiled
        _SHARED[key] = compiled  # the most recently used last
        while len(_SHARED) > SHARED_PROBLEMS:
            _SHARED.pop(next(iter(_SHARED)))
        return compiled

    @staticmethod
    def forget() -> None:
        """Drop every compiled problem kept by :meth:`shared`."""
        _SHARED.clear()

    def solve(self, experiment: Experiment, constraints: list[DesignConstraint]) -> Design:
        """One solve (no refinement) of the design for ``experiment`` and ``constraints``.

        A robust-performance constraint on a large grid is solved on a working set
        of its frequencies (:mod:`~casadi_oed.design.working_set`): the same optimum,
        with only the LMIs that bind handed to the solver.
        """
        constraints = list(constraints)
        if not any(uses_working_set(c) for c in constraints):
            return self._problem_for(experiment, constraints).solve()
        context = DesignContext.from_experiment(experiment, self.spectrum)
        return solve_on_working_sets(
            self._problem_for, context, self._memory, experiment, constraints
        )

    def _problem_for(
        self, experiment: Experiment, constraints: list[DesignConstraint]
    ) -> LeastCostlyProblem:
        """The compiled problem retargeted to ``experiment`` and ``constraints``, or a new build."""
        problem = self.problem
        if problem is not None and problem.accepts(experiment, constraints):
            problem.retarget(experiment, constraints)
            return problem
        # Built on the current (possibly refined) grids, with room for more.
        problem = LeastCostlyProblem(
            experiment,
            constraints,
            self.spectrum,
            self.cost,
            spare_frequencies=SPARE_FREQUENCIES,
        )
        self.problem, self.builds = problem, self.builds + 1
        return problem

    def design(
        self,
        experiment: Experiment,
        constraints: list[DesignConstraint],
        *,
        max_refinements: int = 10,
    ) -> Design:
        """The verified and refined design, as :func:`least_costly_design` returns it."""
        history: list[list[float]] = []
        for _ in range(max_refinements + 1):
            design = self.solve(experiment, constraints)
            failing = [check.failing_omega for check in design.checks if not check.passed]
            if not failing:
                design.solver["refinements"] = history
                return design
            added = representatives(np.concatenate(failing))
            refined = [
                c.refined(added, check) for c, check in zip(constraints, design.checks, strict=True)
            ]
            history.append(added_frequencies(constraints, refined, added).tolist())
            constraints = refined
        design.solver["refinements"] = history
        raise SolverError(
            f"the design still violates {[c.name for c in design.checks if not c.passed]} on "
            f"the dense check grid after max_refinements={max_refinements} refinements",
            solver="refinement",
            status="not_converged",
        )
