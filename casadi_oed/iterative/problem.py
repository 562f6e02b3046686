"""The n-interval experiment design of Bombois (2013) §9.4, problem (9.12).

    min_{Φ_ri, γ_i, t_i}  Σ_{i=1}^{n} γ_i + J_ri                                    (9.12)
    s.t.  P_i⁻¹ ⪰ (χ²_α(k)/2) t_i V''(θ̂_1)              i = 1..n   ((9.9), t_i ≥ 1/γ_i)
          γ_i + J_ri ≤ T_max,i                                   i = 1..n
          [[t_i, 1], [1, γ_i]] ⪰ 0                               i = 1..n
          P_{i+1}⁻¹ = P_i⁻¹ + I(θ̂_1, Φ_ri)                                          (9.2)

The unknowns θ0 (in I and J_r) and θ̂_i (in V'') are replaced by θ̂_1, and every
interval's loop by [C(M_1) G] (the chicken-and-egg of 9.4; the receding-horizon
redesign of :func:`~casadi_oed.iterative.run_iterative` refreshes them). I is the
closed-loop information (6.6) of one N-sample interval, noise part included; J_r
the excitation cost (7.3) (β_y = 1, β_u = 0 is (9.6)). The convention is the
book's (9.8)–(9.9): V < γ on U ⇔ P⁻¹ ⪰ χ²_α/(2γ) V''.

``updates="once"`` is the baseline "identify once, then control": the model and
the controller are updated after interval 1 only, so Φ_ri = 0 and V_i = γ_2 for
i ≥ 2 (one identification experiment, then a fixed controller, on the same
horizon and T_max). Every (9.12) solution is feasible for the iterative problem,
so its optimum is never above the baseline's.

``objective="expected"`` (not in Bombois (2013)) keeps the constraints and replaces γ_i in
the objective by the expected modelling error E V_i ≈ ½ tr(V'' P_i) (the mean of
the quadratic form (9.8) when θ̂_i ~ N(θ0, P_i)), through X_i ⪰ Lᵀ P_i L,
V'' = L Lᵀ (a Schur-complement LMI, convex in Φ_ri): γ_i is an α-quantile bound,
χ²_α(k) λ_max(P_i V'')/tr(P_i V'') times E V_i (≈ 7 on the first-order plant of
the tests), so (9.12) prices modelling error, and hence what excitation buys,
that many times above its mean; the expected objective prices it at its mean
while T_max still holds at probability α.

Scaling (lightly damped plants make raw LMIs fail): θ is whitened with P_1⁻¹
(P_1⁻¹ ↦ I), the costs are divided by γ_1* = χ²/2 λ_max(P_1 V''), the smallest
modelling-error bound of interval 1, and the spectrum coefficients so that a unit
reference spectrum costs γ_1*.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import as_float_array, check_positive_definite, known_fields
from ..design import ExcitationCost
from ..design.problem import DesignContext, information_terms
from ..design.solvers import ACCEPTED, nonnegative_solution, solve_with_clarabel
from ..errors import (
    DimensionError,
    InfeasibleDesignError,
    InputError,
    InputTypeError,
    SolverError,
)
from ..spectra import DesignedSpectrum, MASpectrum, Spectrum, check_spectrum
from ..structures import PolynomialStructure
from ..uncertainty import chi2_quantile
from .rules import check_integer, check_positive, check_structure

__all__ = ["IterativePlan", "IterativeSettings", "iterative_design", "smallest_gamma"]

_UPDATES = ("every", "once")
_OBJECTIVES = ("bound", "expected")


@known_fields
@dataclass(frozen=True)
class IterativeSettings:
    """Settings of the n-interval problem (9.12).

    Parameters
    ----------
    n_intervals : int
        n.
    n_samples : int
        N, the length of every interval.
    t_max : float or tuple of float
        T_max,i, the largest acceptable cost of an interval (one value for all
        or one per interval), in the units of V and J_r (output power).
    alpha : float
        Probability level of U_i (χ²_α(k) in (9.9)).
    spectrum : Spectrum
        Family of every Φ_ri.
    cost : ExcitationCost
        J_r, (7.3); the default β_y = 1 is (9.6).
    objective : {"bound", "expected"}
        Σ γ_i + J_ri, the book's (9.12) (default), or Σ ½ tr(V'' P_i) + J_ri
        (module docstring); the constraints are the same.
    """

    n_intervals: int
    n_samples: int
    t_max: float | tuple[float, ...]
    alpha: float = 0.95
    spectrum: Spectrum = field(default_factory=lambda: MASpectrum(5))
    cost: ExcitationCost = field(default_factory=ExcitationCost)
    objective: str = "bound"

    def __post_init__(self) -> None:
        for name in ("n_intervals", "n_samples"):
            object.__setattr__(self, name, check_integer(getattr(self, name), name))
        if any(isinstance(v, bool | np.bool_) for v in np.ravel(np.array(self.t_max, object))):
            raise InputTypeError(f"t_max must be numbers (costs), got {self.t_max!r}")
        values = np.atleast_1d(as_float_array(self.t_max, "t_max", ndim=None)).ravel()
        if values.size not in (1, self.n_intervals):
            raise InputError(
                f"t_max must be one value or one per interval ({self.n_intervals}), "
                f"got {values.size} values"
            )
        if np.any(values <= 0):
            raise InputError(f"t_max must be > 0, got {self.t_max!r}")
        object.__setattr__(
            self, "t_max", float(values[0]) if values.size == 1 else tuple(values.tolist())
        )
        chi2_quantile(self.alpha, 1)
        check_spectrum(self.spectrum)
        if not isinstance(self.cost, ExcitationCost):
            raise InputTypeError(f"cost must be an ExcitationCost, got {type(self.cost).__name__}")
        if self.objective not in _OBJECTIVES:
            raise InputError(f"objective must be one of {_OBJECTIVES}, got {self.objective!r}")

    @property
    def t_max_values(self) -> np.ndarray:
        """T_max,i for i = 1..n."""
        return np.broadcast_to(np.asarray(self.t_max, dtype=float), (self.n_intervals,)).copy()

    def tail(self, start: int) -> IterativeSettings:
        """The settings of intervals start+1..n (the receding-horizon redesign)."""
        start = check_integer(start, "start", 0)
        if not 0 <= start < self.n_intervals:
            raise InputError(f"start must be in [0, {self.n_intervals}), got {start!r}")
        values = self.t_max_values[start:]
        t_max: float | tuple[float, ...] = (
            float(values[0]) if np.ndim(self.t_max) == 0 else tuple(values.tolist())
        )
        return IterativeSettings(
            self.n_intervals - start,
            self.n_samples,
            t_max,
            self.alpha,
            self.spectrum,
            self.cost,
            self.objective,
        )


@dataclass(frozen=True)
class IterativePlan:
    """A solution of (9.12) (or of its "identify once" baseline).

    Attributes
    ----------
    spectra : tuple of DesignedSpectrum
        Φ_r1, ..., Φ_rn.
    gamma : numpy.ndarray
        γ_i, the modelling-error bounds (V_i < γ_i with probability α).
    excitation_cost : numpy.ndarray
        J_ri at θ̂_1.
    t_max : numpy.ndarray
    information : numpy.ndarray, shape (n, k, k)
        The predicted P_i⁻¹ of every interval (P_1⁻¹ first), (9.2).
    smallest_gamma : numpy.ndarray
        χ²/2 λ_max(P_i V''): the smallest γ_i that (9.9) allows for the designed
        P_i⁻¹ (the a-posteriori check: ≤ γ_i).
    updates : str
        "every" (9.12) or "once" (the baseline).
    solver : dict
    expected_error : numpy.ndarray
        ½ tr(P_i V''), the expected V_i for the designed P_i (module docstring).
    objective : str
        "bound" or "expected".
    """

    spectra: tuple[DesignedSpectrum, ...]
    gamma: np.ndarray
    excitation_cost: np.ndarray
    t_max: np.ndarray
    information: np.ndarray
    smallest_gamma: np.ndarray
    updates: str
    solver: dict[str, Any]
    expected_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    objective: str = "bound"

    @property
    def interval_cost(self) -> np.ndarray:
        """T_i = γ_i + J_ri."""
        return self.gamma + self.excitation_cost

    @property
    def total_cost(self) -> float:
        """Σ T_i = Σ γ_i + J_ri, the objective of (9.12)."""
        return float(self.interval_cost.sum())

    @property
    def expected_cost(self) -> float:
        """Σ ½ tr(P_i V'') + J_ri, the objective of ``objective="expected"``."""
        return float((self.expected_error + self.excitation_cost).sum())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "updates": self.updates,
            "total_cost": self.total_cost,
            "interval_cost": self.interval_cost.tolist(),
            "gamma": self.gamma.tolist(),
            "excitation_cost": self.excitation_cost.tolist(),
            "smallest_gamma": self.smallest_gamma.tolist(),
            "objective": self.objective,
            "expected_cost": self.expected_cost,
            "expected_error": self.expected_error.tolist(),
            "t_max": self.t_max.tolist(),
            "excitation_power": [s.power for s in self.spectra],
            "coefficients": [s.coefficients.tolist() for s in self.spectra],
            "solver": self.solver,
        }


def smallest_gamma(information: np.ndarray, hessian: np.ndarray, alpha: float) -> float:
    """χ²_α(k)/2 · λ_max(P V''): the smallest γ with P⁻¹ ⪰ χ²_α/(2γ) V'', (9.9)."""
    information = check_positive_definite(information, "information")
    hessian = as_float_array(hessian, "hessian", ndim=2)
    k = information.shape[0]
    if hessian.shape != (k, k):
        raise DimensionError(f"hessian must be {k}x{k} like information, got {hessian.shape}")
    quantile = chi2_quantile(alpha, k)
    root = np.linalg.cholesky(information)
    scaled = np.linalg.solve(root, np.linalg.solve(root, hessian).T)
    largest = float(np.linalg.eigvalsh(0.5 * (scaled + scaled.T)).max())
    return 0.5 * quantile * max(largest, 0.0)


def _check_matrix(value: Any, name: str, k: int, definite: bool) -> np.ndarray:
    matrix = as_float_array(value, name, ndim=2)
    if matrix.shape != (k, k):
        raise InputError(f"{name} must be {k}x{k} for this structure, got shape {matrix.shape}")
    matrix = 0.5 * (matrix + matrix.T)
    smallest = float(np.linalg.eigvalsh(matrix).min())
    scale = max(1.0, float(np.abs(matrix).max()))
    if definite and smallest <= 0:
        raise InputError(f"{name} must be positive definite, smallest eigenvalue {smallest:.3g}")
    if not definite and smallest < -1e-9 * scale:
        raise InputError(
            f"{name} must be positive semidefinite, smallest eigenvalue {smallest:.3g}"
        )
    return matrix


def iterative_design(
    structure: PolynomialStructure,
    theta: Any,
    information: Any,
    noise_variance: float,
    controller: Any,
    hessian: Any,
    settings: IterativeSettings,
    *,
    updates: str = "every",
) -> IterativePlan:
    """Solve (9.12) around the current model θ̂_1 with covariance P_1 = (``information``)⁻¹.

    Parameters
    ----------
    structure : PolynomialStructure
    theta : array_like
        θ̂_1 (stands in for θ0 and every θ̂_i).
    information : array_like, shape (k, k)
        P_1⁻¹ of the current model (positive definite).
    noise_variance : float
        σ_e² (an estimate).
    controller : control.TransferFunction or (num, den)
        C(M_1), the controller of the loop in which the intervals run.
    hessian : array_like, shape (k, k)
        V''(θ̂_1) of (9.8) (:attr:`ModellingErrorCost.hessian`), not zero.
    settings : IterativeSettings
    updates : {"every", "once"}
        "every": (9.12); "once": the baseline (see the module docstring).

    Returns
    -------
    IterativePlan

    Raises
    ------
    InfeasibleDesignError
        If T_max is too small: ``best_gamma`` is the smallest feasible T_max
        (the given T_max,i scaled by a common factor).
    SolverError
        If Clarabel fails, or the solution fails its a-posteriori check.
    """
    structure = check_structure(structure)
    theta = structure.check_theta(theta)
    if not isinstance(settings, IterativeSettings):
        raise InputTypeError(f"settings must be IterativeSettings, got {type(settings).__name__}")
    if updates not in _UPDATES:
        raise InputError(f"updates must be one of {_UPDATES}, got {updates!r}")
    k = structure.n_params
    prior = _check_matrix(information, "information", k, definite=True)
    hessian = _check_matrix(hessian, "hessian", k, definite=False)
    noise_variance = check_positive(noise_variance, "noise_variance")
    context = DesignContext(
        structure,
        theta,
        float(noise_variance),
        settings.n_samples,
        controller,
        "closed",
        settings.spectrum,
    )
    scaled = _Scaled.of(context, prior, hessian, settings)
    problem = _Problem(scaled, settings, updates)
    status = solve_with_clarabel(problem.problem)
    if status.startswith("infeasible"):
        raise _infeasible(problem, settings)
    if status not in ACCEPTED:
        raise SolverError(
            f"(9.12) was not solved: CLARABEL returned {status!r}",
            solver="CLARABEL",
            status=status,
        )
    plan = _plan(problem, settings, updates, status)
    _check(plan)
    return plan


@dataclass(frozen=True)
class _Scaled:
    """The data of (9.12) in whitened coordinates and units of γ_1* (module docstring)."""

    k: int
    prior: np.ndarray
    hessian: np.ndarray
    white_hessian: np.ndarray
    gamma_1: float
    kappa: float
    requirement: np.ndarray
    noise_part: np.ndarray
    noise_white: np.ndarray
    basis: np.ndarray
    flat: np.ndarray
    cost_vector: np.ndarray
    cost_white: np.ndarray
    bounds: np.ndarray

    @classmethod
    def of(
        cls,
        context: DesignContext,
        prior: np.ndarray,
        hessian: np.ndarray,
        settings: IterativeSettings,
    ) -> _Scaled:
        """Whiten θ with P_1⁻¹, divide the costs by γ_1*, scale the spectrum coefficients."""
        k, spectrum = prior.shape[0], settings.spectrum
        chi2 = chi2_quantile(settings.alpha, k)
        noise_part, basis = information_terms(context)
        cost_vector = settings.cost.linear(context)
        transform = np.linalg.inv(np.linalg.cholesky(prior)).T
        white_hessian = transform.T @ hessian @ transform
        gamma_1 = (
            0.5 * chi2 * float(np.linalg.eigvalsh(0.5 * (white_hessian + white_hessian.T))[-1])
        )
        if not gamma_1 > 0:
            raise InputError("hessian must not be zero: the design rule ignores every parameter")
        reference = np.zeros(spectrum.n_coefficients)
        reference[0] = 1.0
        if not isinstance(spectrum, MASpectrum):
            reference[:] = 1.0 / spectrum.n_coefficients
        unit_cost = float(cost_vector @ reference)
        kappa = gamma_1 / unit_cost if unit_cost > 0 else 1.0
        requirement = chi2 / (2.0 * gamma_1) * white_hessian
        noise_white = transform.T @ noise_part @ transform
        basis_white = kappa * np.einsum("ji,mjk,kl->mil", transform, basis, transform)
        flat = 0.5 * (basis_white + basis_white.transpose(0, 2, 1)).reshape(-1, k * k).T
        return cls(
            k=k,
            prior=prior,
            hessian=hessian,
            white_hessian=white_hessian,
            gamma_1=gamma_1,
            kappa=kappa,
            requirement=0.5 * (requirement + requirement.T),
            noise_part=noise_part,
            noise_white=0.5 * (noise_white + noise_white.T),
            basis=basis,
            flat=flat,
            cost_vector=cost_vector,
            cost_white=kappa * cost_vector / gamma_1,
            bounds=settings.t_max_values / gamma_1,
        )


class _Problem:
    """(9.12), or its "identify once" baseline, as a cvxpy problem on :class:`_Scaled` data.

    ``excited`` intervals have a spectrum variable, ``levels`` a γ variable (the
    baseline: one excited interval, γ_2 for every later one).
    """

    def __init__(self, scaled: _Scaled, settings: IterativeSettings, updates: str) -> None:
        k, n, spectrum = scaled.k, settings.n_intervals, settings.spectrum
        self.scaled, self.n = scaled, n
        self.excited = n if updates == "every" else 1
        self.levels = n if updates == "every" else min(n, 2)
        self.coefficients = [cp.Variable(spectrum.n_coefficients) for _ in range(self.excited)]
        self.gamma = cp.Variable(self.levels)
        slack = cp.Variable(self.levels)
        constraints: list[cp.Constraint] = []
        for c in self.coefficients:
            constraints += spectrum.positivity(c)
        informations: list[Any] = [np.eye(k)]
        for i in range(self.levels - 1):
            stacked = cp.reshape(scaled.flat @ self.coefficients[i], (k, k), order="F")
            informations.append(informations[-1] + scaled.noise_white + stacked)
        for i in range(self.levels):
            constraints.append(informations[i] - slack[i] * scaled.requirement >> 0)
            constraints.append(cp.bmat([[slack[i], 1.0], [1.0, self.gamma[i]]]) >> 0)
        self.excitation = [scaled.cost_white @ c for c in self.coefficients]
        self.totals = [self.interval_cost(i, self.gamma) for i in range(n)]
        objective = self.totals
        if settings.objective == "expected":
            expected = self._expected(informations, constraints)
            objective = [self.interval_cost(i, expected) for i in range(n)]
        self.constraints = constraints
        self.problem = cp.Problem(
            cp.Minimize(cp.sum(cp.hstack(objective))),
            constraints + [self.totals[i] <= scaled.bounds[i] for i in range(n)],
        )

    def interval_cost(self, i: int, level: Any) -> Any:
        """Interval i's cost with the level (γ or E V) of ``level``."""
        if i < self.excited:
            return level[min(i, self.levels - 1)] + self.excitation[i]
        return level[self.levels - 1]

    def _expected(self, informations: list[Any], constraints: list[Any]) -> list[Any]:
        """E V_i / γ_1* = ½ tr(Lᵀ P_i L) ≤ ½ tr X_i, [[X_i, Lᵀ], [L, P_i⁻¹]] ⪰ 0."""
        white = self.scaled.white_hessian
        values_h, vectors_h = np.linalg.eigh(0.5 * (white + white.T) / self.scaled.gamma_1)
        keep = values_h > 1e-12 * values_h.max()
        root = vectors_h[:, keep] * np.sqrt(values_h[keep])
        rank = root.shape[1]
        expected = []
        for i in range(self.levels):
            x = cp.Variable((rank, rank), symmetric=True)
            constraints.append(cp.bmat([[x, root.T], [root, informations[i]]]) >> 0)
            expected.append(0.5 * cp.trace(x))
        return expected


def _infeasible(problem: _Problem, settings: IterativeSettings) -> InfeasibleDesignError:
    """The error of an infeasible T_max, with the smallest feasible one (a common factor)."""
    scale = cp.Variable(nonneg=True)
    bounds, gamma_1 = problem.scaled.bounds, problem.scaled.gamma_1
    feasibility = [problem.totals[i] <= scale * bounds[i] for i in range(problem.n)]
    smallest = cp.Problem(cp.Minimize(scale), problem.constraints + feasibility)
    found = solve_with_clarabel(smallest)
    best = float(scale.value) * settings.t_max_values if found in ACCEPTED else None
    detail = (
        f"; the smallest feasible T_max is {np.round(best, 6).tolist()} "
        f"(interval 1 alone costs at least γ_1* = {gamma_1:.6g})"
        if best is not None
        else ""
    )
    return InfeasibleDesignError(
        f"t_max={settings.t_max!r} is infeasible for (9.12) with n={problem.n} intervals of "
        f"N={settings.n_samples}: T_max,i must allow the modelling-error cost of the "
        f"current model{detail}",
        constraint="T_max (9.12)",
        best_gamma=None if best is None else float(best.max()),
    )


def _plan(
    problem: _Problem, settings: IterativeSettings, updates: str, status: str
) -> IterativePlan:
    """The solved problem in the units of the data, P_i⁻¹ recomputed (9.2)."""
    scaled, n, levels = problem.scaled, problem.n, problem.levels
    spectrum = settings.spectrum
    values = [
        scaled.kappa * nonnegative_solution(spectrum, c.value, "CLARABEL")[0]
        for c in problem.coefficients
    ]
    values += [np.zeros(spectrum.n_coefficients)] * (n - problem.excited)
    gammas = scaled.gamma_1 * np.asarray(problem.gamma.value, float)
    gammas = np.concatenate([gammas, np.full(n - levels, gammas[-1])])
    costs = np.array([float(scaled.cost_vector @ c) for c in values])
    infos = [scaled.prior]
    for i in range(n - 1):
        if i < levels - 1:
            step = scaled.noise_part + np.tensordot(values[i], scaled.basis, axes=1)
            infos.append(infos[-1] + 0.5 * (step + step.T))
        else:
            infos.append(infos[-1])
    hessian = scaled.hessian
    bounds_gamma = np.array([smallest_gamma(p, hessian, settings.alpha) for p in infos])
    means = np.array([0.5 * float(np.trace(np.linalg.solve(p, hessian))) for p in infos])
    if settings.objective == "expected":  # γ_i is free below T_max: report the tightest one
        gammas = bounds_gamma.copy()
    return IterativePlan(
        spectra=tuple(DesignedSpectrum(spectrum, np.asarray(c)) for c in values),
        gamma=gammas,
        excitation_cost=costs,
        t_max=settings.t_max_values,
        information=np.array(infos),
        smallest_gamma=bounds_gamma,
        updates=updates,
        solver={"solver": "CLARABEL", "status": status, "gamma_1_star": scaled.gamma_1},
        expected_error=means,
        objective=settings.objective,
    )


def _check(plan: IterativePlan, tolerance: float = 1e-5) -> None:
    """A-posteriori: (9.9) holds for the recomputed P_i⁻¹ and T_i ≤ T_max,i."""
    scale = float(plan.t_max.max())
    too_small = plan.smallest_gamma - plan.gamma > tolerance * scale
    too_costly = plan.interval_cost - plan.t_max > tolerance * scale
    if np.any(too_small) or np.any(too_costly):
        raise SolverError(
            f"the (9.12) solution fails its check: γ_i below χ²/2 λ_max(P_i V'') at intervals "
            f"{np.flatnonzero(too_small).tolist()}, T_i above T_max at "
            f"{np.flatnonzero(too_costly).tolist()}",
            solver="CLARABEL",
            status="check_failed",
        )
