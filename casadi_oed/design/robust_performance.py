"""The robust-performance constraint of least costly design, (7.5)–(7.6).

Its own module because it carries the most machinery: the S-lemma LMI per
frequency, γ(ω) given as values, a system or a function, the exact worst case
of Bombois (2013) §6.3 for the a-posteriori check, and the designed ellipsoid's radius.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import as_float_array, as_number
from ..errors import InfeasibleDesignError, InputError, InputTypeError
from ..measures import Measure
from ..polynomials import controller_response as controller_pair
from ..uncertainty import Ellipsoid, UncertaintyRegion, chi2_quantile
from .base import ConstraintCheck, DesignConstraint
from .compiled import FrequencySlots, assign
from .grid import FAILING_TOLERANCE, FrequencyBound, dense_grid, failing_peaks, local_peak

__all__ = [
    "MAX_BESIDE",
    "CheckMemory",
    "RobustPerformanceConstraint",
    "beside_peaks",
    "bracketing",
]


@dataclass
class RobustPerformanceConstraint(DesignConstraint):
    """J(G(θ), C, ω) ≤ γ(ω) for all θ in the designed U, at each ω of ``omega`` (7.5).

    Through the S-lemma this is exactly the LMI (7.6) per frequency:
    ∃ ξ_ω ≥ 0 : ξ_ω (N_ω − γ² D_ω) − E(P⁻¹) ⪯ 0, with J² = θ̃ᵀNθ̃/θ̃ᵀDθ̃
    (:class:`~casadi_oed.measures.QuadraticRatio`) and E the ellipsoid's form
    blockdiag(P⁻¹, −χ_α) in coordinates centred at θ_init.

    Parameters
    ----------
    measure : Measure
        J(G, C, ω), e.g. ``FourBlock``, ``Sensitivity``, ``RelativeModelError``.
    controller : control.TransferFunction, (num, den) or number
        The controller C to be validated (designed from θ_init).
    gamma : float, array_like, control.TransferFunction or callable
        The bound γ(ω): a scalar, one value per ω of ``values_omega``, or a
        function evaluated exactly wherever the check and the refinement look
        (|Γ(e^{jω})| of a system, or ``gamma(omega) -> values``). Values are
        interpolated between grid points relative to the nominal J(θ_init, ω)
        (:mod:`~casadi_oed.design.grid`).
    omega : array_like
        Frequency grid in [0, π] (rad/sample).
    alpha : float
        Probability level of U.
    radius_factor : float
        Design for the ellipsoid of radius ``radius_factor`` · √χ_α around
        θ_init (default 2). With 2, validation on the *identified* ellipsoid
        U(θ̂) passes whenever θ0 ∈ U(θ̂) (probability α) and the estimated P_θ
        matches the design: every θ ∈ U(θ̂) then satisfies
        ‖θ − θ0‖ ≤ ‖θ − θ̂‖ + ‖θ̂ − θ0‖ ≤ 2√χ in the P⁻¹-norm (triangle
        inequality). 1 is Bombois (2013)'s (7.5)
        (:data:`~casadi_oed.design.constraints.SEED_RADIUS_FACTOR`), which
        validates on U(θ̂) only about half of the time (case C3: 140/300 against
        296/300 with 2); 2 costs about 4× the excitation (radius squared).
    name : str
    values_omega : array_like, optional
        The grid on which array values of ``gamma`` are given (default ``omega``;
        refinement keeps the user's grid here while ``omega`` grows).
    """

    measure: Measure
    controller: Any
    gamma: Any
    omega: Any
    alpha: float = 0.95
    radius_factor: float = 2.0
    name: str = "robust performance"
    values_omega: Any = None

    def __post_init__(self) -> None:
        if not isinstance(self.measure, Measure):
            raise InputTypeError(
                f"measure must be a casadi_oed Measure, got {type(self.measure).__name__}"
            )
        self.omega = as_float_array(np.atleast_1d(self.omega), "omega")
        if np.any(self.omega < 0) or np.any(self.omega > np.pi):
            raise InputError("omega must lie in [0, π] rad/sample")
        bound = self._bound()
        if bound.kind in ("constant", "values"):
            self.gamma = bound.value
        chi2_quantile(self.alpha, 1)  # validates alpha
        self.radius_factor = as_number(self.radius_factor, "radius_factor", lower=1.0)

    def chi2(self, k: int) -> float:
        """Squared radius of the ellipsoid designed for: radius_factor² χ²_α(k)."""
        return self.radius_factor**2 * chi2_quantile(self.alpha, k)

    def _ratio(self, context: Any, omega: np.ndarray) -> Any:
        fraction = context.structure.plant_fraction(omega)
        nominal = (fraction[0] @ context.theta) / (1.0 + fraction[1] @ context.theta)
        ratio = self.measure.ratio(
            omega, controller_pair(self.controller, omega), fraction, nominal
        )
        return ratio, nominal

    def _bound(self) -> FrequencyBound:
        """γ(ω) as given: values live on ``values_omega`` (the current ``omega`` by default)."""
        grid = self.omega if self.values_omega is None else self.values_omega
        return FrequencyBound(self.gamma, grid, "gamma")

    def nominal(self, context: Any, omega: np.ndarray) -> np.ndarray:
        """J(G(θ_init), C, ω) on ``omega``."""
        ratio, _ = self._ratio(context, np.asarray(omega, dtype=float))
        return ratio.evaluate(context.theta)

    def bound(self, context: Any, omega: np.ndarray) -> np.ndarray:
        """γ(ω) on ``omega``, exact or interpolated relative to the nominal."""
        return self._bound().on(omega, lambda grid: self.nominal(context, grid))

    def require_above_nominal(self, context: Any) -> None:
        """Raise :class:`InfeasibleDesignError` if γ(ω) ≤ J(θ_init, ω) somewhere on the grid."""
        ratio, _ = self._ratio(context, self.omega)
        nominal_value = ratio.evaluate(context.theta)
        gamma = self.bound(context, self.omega)
        if np.any(nominal_value >= gamma):
            self._raise_below_nominal(nominal_value, gamma)

    def _forms(self, context: Any) -> np.ndarray:
        """Whitened, normalised N − γ² D per frequency, shape (n, k+1, k+1)."""
        ratio, _ = self._ratio(context, self.omega)
        nominal_value = ratio.evaluate(context.theta)
        gamma = self.bound(context, self.omega)
        if np.any(nominal_value >= gamma):
            self._raise_below_nominal(nominal_value, gamma)
        k = context.structure.n_params
        shift = np.zeros((k + 1, k + 1))
        shift[:k, :k] = context.transform
        shift[:k, k] = context.theta
        shift[k, k] = 1.0
        white = ratio.congruence(shift)
        numerator, denominator = white.forms()
        forms = numerator - gamma[:, None, None] ** 2 * denominator
        return forms / np.linalg.norm(forms, axis=(1, 2))[:, None, None]

    def _raise_below_nominal(self, nominal: np.ndarray, gamma: np.ndarray) -> None:
        index = int(np.argmax(nominal / gamma))
        omega = float(self.omega[index])
        given = self.omega if self.values_omega is None else np.asarray(self.values_omega)
        where = (
            "a frequency of the given grid"
            if np.any(np.isclose(given, omega, rtol=0, atol=1e-12))
            else "a frequency the a-posteriori check added between grid points"
        )
        scalar = self._bound().kind == "constant"
        needed = (
            f"smallest feasible gamma: > {nominal.max():.6g}"
            if scalar
            else f"gamma(omega) > {nominal[index]:.6g} is needed there (a scalar gamma, "
            f"the smallest feasible gamma, would need > {nominal.max():.6g})"
        )
        raise InfeasibleDesignError(
            f"gamma must exceed the nominal performance J(θ_init) = {nominal[index]:.6g} at "
            f"omega = {omega:.6g} ({where}), got gamma = {gamma[index]:.6g}; no experiment "
            f"can do better than the nominal model ({needed})",
            constraint=self.name,
            best_gamma=float(nominal.max()),
        )

    def build(self, context: Any) -> list[cp.Constraint]:
        k = context.structure.n_params
        chi2 = self.chi2(k)
        forms = self._forms(context)
        used = forms.shape[0]
        count = used + context.spare_frequencies
        # Spare slots hold a copy of the first form until refinement fills them.
        values = [forms[i] if i < used else forms[0] for i in range(count)]
        self._parameters = [context.data(0.5 * (form + form.T)) for form in values]
        multipliers = cp.Variable(count, nonneg=True)
        self.slots = FrequencySlots([[(multipliers, i)] for i in range(count)], used)
        ellipsoid_form = cp.bmat(
            [[context.information, np.zeros((k, 1))], [np.zeros((1, k)), -chi2 * np.ones((1, 1))]]
        )
        return [multipliers[i] * self._parameters[i] - ellipsoid_form << 0 for i in range(count)]

    def update(self, context: Any) -> None:
        self.load_grid(context, self)

    def family(self) -> Any:
        """Only the ellipsoid's radius is a constant of the built LMIs; the measure,
        controller, γ and grid enter as Parameter values (:meth:`load_grid`)."""
        return (type(self).__qualname__, self.alpha, self.radius_factor)

    def load_grid(self, context: Any, constraint: RobustPerformanceConstraint) -> None:
        """Write the forms of ``constraint`` (this one on a refined grid) into the slots."""
        forms = constraint._forms(context)
        if forms.shape[0] > len(self._parameters):
            raise InputError(
                f"{forms.shape[0]} frequencies do not fit the {len(self._parameters)} slots"
            )
        for i, parameter in enumerate(self._parameters):
            value = forms[i] if i < forms.shape[0] else forms[0]
            assign(parameter, 0.5 * (value + value.T))
        self.slots.active = forms.shape[0]

    def _ratio_function(self, context: Any, information: np.ndarray) -> PreparedRatio:
        """ω ↦ J_WC(ω)/γ(ω) for the ellipsoid of ``information``.

        The region, its checks and γ's description are prepared once: the check
        and its peak searches evaluate the same ellipsoid many times.
        """
        from ..robustness.worst_case import WorstCaseFunction

        ellipsoid = Ellipsoid(context.theta, information, self.chi2(len(information)))
        worst_case = WorstCaseFunction(
            UncertaintyRegion(ellipsoid, context.structure), self.controller, self.measure
        )
        bound = self._bound()
        reference: list[np.ndarray] = []  # J(θ_init) on γ's own grid, computed once

        def nominal(at: np.ndarray) -> np.ndarray:
            if at is not bound.omega:
                return self.nominal(context, at)
            if not reference:
                reference.append(self.nominal(context, at))
            return reference[0]

        return PreparedRatio(worst_case, lambda grid: bound.on(grid, nominal))

    def holds(self, context: Any, information: np.ndarray) -> bool:
        """``check(context, information).passed`` without locating the violated peaks
        (it fails exactly when a point of the dense grid does)."""
        dense = self.check_grid()
        ratio = self._ratio_function(context, information)(dense)
        return bool(failing_peaks(dense, ratio).size == 0)

    def dense_failures(
        self, context: Any, information: np.ndarray, candidates: np.ndarray | None = None
    ) -> np.ndarray:
        """Indices of the dense check grid where J_WC/γ > 1 + 1e-6 (the check fails
        exactly when there is one), looking only at ``candidates`` when given."""
        dense = self.check_grid()
        at = np.arange(dense.size) if candidates is None else np.asarray(candidates, dtype=int)
        if at.size == 0:
            return at
        ratio = self._ratio_function(context, information)(dense[at])
        return at[ratio > 1.0 + FAILING_TOLERANCE]

    def check_grid(self) -> np.ndarray:
        """The dense grid of the a-posteriori check: :data:`CHECK_DENSITY` times the
        user's grid, the same for every refinement of it (a grid that grew with the
        refined ``omega`` moved its points every round, and each round's check then
        found new failing points beside the peaks the round before had fixed)."""
        points = self.__dict__.get(_CHECK_POINTS)
        if points is None or self.omega.size == 1:
            return dense_grid(self.omega)
        return np.linspace(self.omega.min(), self.omega.max(), points)

    def check(self, context: Any, information: np.ndarray) -> ConstraintCheck:
        dense = self.check_grid()
        ratio_at = self._ratio_function(context, information)
        # A refined constraint's check starts its iterations from the worst-case plants
        # of the round before (same values to 1e-12, fewer steps). Nothing is kept on
        # the constraint itself: one call gives the same digits every time.
        memory = self.__dict__.get(_MEMORY)
        ratio, maximisers = ratio_at.with_maximisers(
            dense, None if memory is None else ratio_at.start(dense, memory.grid, memory.theta)
        )
        peaks = np.searchsorted(dense, failing_peaks(dense, ratio))
        # Resonant peaks are narrow: locate each violated peak between dense points,
        # so that the refinement adds the maximiser itself and converges in few rounds.
        step = dense[1] - dense[0] if dense.size > 1 else 0.0
        # One bounded scalar search per peak: a search batched over the peaks (a
        # sampled bracket per pass) picks other maximisers where a bracket holds
        # two, and the refinements built on these checks (the joint diagnosis of
        # 8.16 among them) then disagree between problems that should agree.
        failing = np.array(
            [
                ratio_at.peak(dense[i], (step, dense[0], dense[-1]), ratio[i], maximisers[i])
                for i in peaks
            ]
        )
        index = int(np.argmax(ratio))
        return ConstraintCheck(
            self.name,
            float(ratio.max()),
            bool(failing.size == 0),
            failing,
            {"worst_omega": float(dense[index]), "grid_points": int(dense.size)},
            memory=CheckMemory(
                dense, ratio_at.theta(maximisers), beside_peaks(dense, ratio, failing)
            ),
        )

    def refined(self, omega: np.ndarray, check: ConstraintCheck) -> RobustPerformanceConstraint:
        """:meth:`add_frequencies` of ``omega``, of the frequencies bracketing the peaks
        of ``check`` among them (:func:`bracketing`) and of the failing dense points
        beside them (:func:`beside_peaks`), remembering its worst-case plants."""
        memory = check.memory
        beside = memory.beside if isinstance(memory, CheckMemory) else np.zeros(0)
        dense = self.check_grid()
        peaks = np.asarray(omega, dtype=float)
        peaks = peaks[np.isin(peaks, check.failing_omega)]
        refined = self.add_frequencies(np.concatenate([omega, bracketing(peaks, dense), beside]))
        refined.__dict__[_MEMORY] = memory
        refined.__dict__[_CHECK_POINTS] = dense.size
        return refined

    def add_frequencies(self, omega: np.ndarray) -> RobustPerformanceConstraint:
        grid = np.unique(np.concatenate([self.omega, omega]))
        # γ keeps its original form (and array values their grid), so the refined
        # problem evaluates it where the check looked, not a re-interpolation of it.
        values_omega = self.omega if self.values_omega is None else self.values_omega
        return RobustPerformanceConstraint(
            self.measure,
            self.controller,
            self.gamma,
            grid,
            self.alpha,
            self.radius_factor,
            self.name,
            values_omega,
        )


#: Where a refined constraint keeps the worst-case plants of the check before it
#: (a private attribute: not a field, not part of its fingerprint).
_MEMORY = "_worst_plants_memory"


@dataclass(frozen=True)
class CheckMemory:
    """What a robust-performance check leaves for the refinement after it: its dense
    ``grid``, the worst-case ``theta`` there (one row per frequency) and the failing
    dense points the refinement adds ``beside`` the peaks."""

    grid: np.ndarray
    theta: np.ndarray
    beside: np.ndarray


def beside_peaks(dense: np.ndarray, ratio: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """Failing points of the check grid ``dense`` (ratio > 1 + FAILING_TOLERANCE) that
    a refinement adds with the located ``peaks``: every other one, none within 1.5
    grid steps of a peak or of each other.

    With the peak alone the next design holds at the peak and its maximum moves a
    few grid steps aside, still failing (the demo's design took four refinement
    rounds so); fixing the failing points of the interval too converges in one or
    two. At most :data:`MAX_BESIDE` are added, spread over them. Spacing them keeps
    the refined problem free of nearly duplicate LMIs.
    """
    failing = dense[ratio > 1.0 + FAILING_TOLERANCE]
    if failing.size == 0 or dense.size < 2:
        return np.zeros(0)
    spacing = 1.5 * (dense[1] - dense[0])
    if peaks.size:
        failing = failing[np.min(np.abs(failing[:, None] - peaks[None, :]), axis=1) >= spacing]
    chosen: list[float] = []
    for omega in failing:  # ascending: the last one chosen is the nearest
        if not chosen or omega - chosen[-1] >= spacing:
            chosen.append(float(omega))
    beside = np.array(chosen)
    if beside.size > MAX_BESIDE:  # a whole band failing: spread over it, as peaks are
        beside = beside[np.linspace(0, beside.size - 1, MAX_BESIDE).round().astype(int)]
    return beside


#: At most this many failing points join a refinement beside its peaks.
MAX_BESIDE = 20


def bracketing(peaks: np.ndarray, dense: np.ndarray) -> np.ndarray:
    """ω* ± ½ step of the check grid ``dense`` around every located peak ω*
    (within the grid's range).

    The LMI at ω* alone holds the ratio there, but the next design's maximum
    moves to the shoulder of the peak, a fraction of a step aside, and still
    fails the check: the demo's N = 500 design needed a third solve for 0.67744
    beside the peak at 0.67846 (step 0.0031). The two LMIs half a step either
    side hold the shoulders too, and that design passes after one refinement
    (two solves instead of three). The failing points :func:`beside_peaks` adds
    keep 1.5 steps from the peaks, so at least one step from these: no two added
    LMIs nearly coincide.
    """
    if peaks.size == 0 or dense.size < 2:
        return np.zeros(0)
    half = 0.5 * (dense[1] - dense[0])
    return np.clip(np.concatenate([peaks - half, peaks + half]), dense[0], dense[-1])


#: Where a refined constraint keeps the size of the check grid of the user's grid.
_CHECK_POINTS = "_check_grid_points"


class PreparedRatio:
    """ω ↦ J_WC(ω)/γ(ω) over one ellipsoid, prepared once for many evaluations.

    Parameters
    ----------
    worst_case : casadi_oed.robustness.WorstCaseFunction
        J_WC over the region (or any object with its ``evaluate(omega, start)``).
    bound : callable
        ω ↦ γ(ω).
    """

    def __init__(self, worst_case: Any, bound: Any) -> None:
        self.worst_case, self.bound = worst_case, bound

    def __call__(self, grid: np.ndarray) -> np.ndarray:
        """J_WC/γ on ``grid``."""
        return self.with_maximisers(grid)[0]

    def theta(self, maximisers: np.ndarray) -> np.ndarray:
        """θ of maximisers in whitened coordinates."""
        return self.worst_case.whitening.theta(maximisers)

    def start(self, grid: np.ndarray, omega: np.ndarray, theta: np.ndarray) -> np.ndarray | None:
        """Whitened starts on ``grid`` from the worst-case ``theta`` (one row per
        frequency of ``omega``) of an earlier check: the θ of the nearest remembered
        frequency (None if θ differs in size)."""
        whitening = self.worst_case.whitening
        if theta.shape[1] != whitening.center.size:
            return None
        nearest = np.zeros(grid.size, dtype=int)
        if omega.size > 1:
            right = np.clip(np.searchsorted(omega, grid), 1, omega.size - 1)
            nearer_left = grid - omega[right - 1] < omega[right] - grid
            nearest = np.where(nearer_left, right - 1, right)
        return whitening.coordinates(theta[nearest])

    def with_maximisers(
        self, grid: np.ndarray, start: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """J_WC/γ on ``grid`` and the maximisers (whitened coordinates, see
        :meth:`~casadi_oed.robustness.WorstCaseFunction.evaluate`)."""
        result, maximisers = self.worst_case.evaluate(grid, start)
        return result.value / self.bound(grid), maximisers

    def peak(
        self, omega: float, span: tuple[float, float, float], value: float, start: np.ndarray
    ) -> float:
        """The maximiser of J_WC/γ within one grid step of ``omega`` (:func:`local_peak`).

        ``span`` is (grid step, lowest, highest frequency), ``value`` the ratio at
        ``omega`` and ``start`` its maximiser: every step of the search starts its
        Dinkelbach iteration from the maximiser of the step before (same values
        to the iteration's certified 1e-12, in about half the iterations).
        """
        memory = [np.atleast_2d(start)]

        def at(grid: np.ndarray) -> np.ndarray:
            ratio, memory[0] = self.with_maximisers(grid, memory[0])
            return ratio

        return local_peak(at, omega, *span, value=value)
