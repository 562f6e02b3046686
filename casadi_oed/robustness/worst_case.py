"""Controller validation over the identified uncertainty region (Bombois (2013) §6.2–6.3).

Given the ellipsoid U = {θ : (θ − θ̂)ᵀ P_θ⁻¹ (θ − θ̂) ≤ χ} (6.8), a structure and a
controller C, this module computes

* the exact worst-case performance J_WC(ω) = sup_{θ∈U} J(G(θ), C, ω) (6.13) at every
  frequency, for any measure of :mod:`casadi_oed.measures` (6.10)–(6.12), by two
  independent paths: the default ``method="exact"``, a Dinkelbach iteration over
  batched trust-region subproblems vectorised over all frequencies
  (:mod:`casadi_oed.trust_region`), and the reference ``method="lmi"``, the
  S-lemma LMI (6.15)–(6.17) per frequency in cvxpy (Clarabel);
* robust stability: whether C stabilises every plant of D (6.9), with the
  stability margin (the largest scaling of U for which it still holds);
* the Taylor worst case (6.18) of a user cost from its CasADi Hessian
  (:mod:`casadi_oed.taylor`, re-exported here);
* the validation report of Bombois (2013) §6.2.2 (:func:`validate_controller`).

Both worst-case paths work in whitened coordinates θ = θ̂ + L x, L Lᵀ = χ P_θ,
where U is the unit ball (docs/conventions.rst, "Numerics": scale before solving). Because
J(θ)² = Σ|a_i θ̃|² / |b θ̃|² (θ̃ = [θ; 1]) with b θ̃ the closed-loop characteristic
polynomial P(e^{jω}, θ) = A F C_den + B C_num, the worst case is infinite exactly at
the frequencies where P(e^{jω}, θ) = 0 for some θ ∈ U; both paths detect those
first with the closed-form minimum-norm solution of the two real equations
Re P = Im P = 0, affine in θ, and return ``inf`` there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import as_float_array
from ..errors import DimensionError, InputError, InputTypeError
from ..measures import FourBlock, Measure, QuadraticRatio
from ..polynomials import polynomial_on_circle, tf_to_polynomials
from ..structures import PolynomialStructure
from ..uncertainty import UncertaintyRegion, Whitening
from .stability import (
    RobustStability,
    check_nominal_stability,
    check_region,
    finite_or_none,
    is_robustly_stable,
    min_norm_root,
    two_equations,
)
from .trust_region import maximize_quadratic_on_ball, maximize_ratio_on_ball

__all__ = [
    "ValidationReport",
    "WorstCaseFunction",
    "WorstCasePerformance",
    "measure_ratio",
    "validate_controller",
    "worst_case_performance",
]

_METHODS = ("exact", "lmi")


# -- worst-case performance ---------------------------------------------------------
@dataclass(frozen=True)
class WorstCasePerformance:
    """J_WC(ω) = sup_{θ∈U} J(G(θ), C, ω) (6.13), with the maximising θ per frequency.

    Attributes
    ----------
    omega : numpy.ndarray, shape (n,)
    value : numpy.ndarray, shape (n,)
        J_WC(ω); ``inf`` where some θ ∈ U puts a closed-loop pole at e^{jω}
        (or, for :class:`~casadi_oed.measures.RelativeModelError`, makes G = 0).
    theta : numpy.ndarray, shape (n, k)
        A maximiser in U at each ω (on the boundary of U), or the θ ∈ U where the
        measure's denominator vanishes when ``value`` is ``inf``.
    nominal : numpy.ndarray, shape (n,)
        J(G(θ̂), C, ω).
    method : str
        ``"exact"`` or ``"lmi"``.
    measure : Measure
    upper : numpy.ndarray, shape (n,)
        Exact path: a certified upper bound of J_WC (``value`` ≤ J_WC ≤ ``upper``,
        relative gap ≤ 1e-12 up to rounding; see
        :func:`~casadi_oed.trust_region.maximize_ratio_on_ball`). LMI path: the
        solver's optimal value, i.e. ``value``.
    """

    omega: np.ndarray
    value: np.ndarray
    theta: np.ndarray
    nominal: np.ndarray
    method: str
    measure: Measure = field(repr=False)
    upper: np.ndarray | None = None

    @property
    def peak(self) -> float:
        """max_ω J_WC(ω), the worst case over the grid."""
        return float(np.max(self.value))

    @property
    def peak_frequency(self) -> float:
        """The grid frequency of :attr:`peak`."""
        return float(self.omega[int(np.argmax(self.value))])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``inf`` values as ``None``)."""
        return {
            "omega": self.omega.tolist(),
            "value": [finite_or_none(v) for v in self.value],
            "theta": self.theta.tolist(),
            "nominal": [finite_or_none(v) for v in self.nominal],
            "method": self.method,
            "measure": self.measure.to_dict(),
            "upper": None if self.upper is None else [finite_or_none(v) for v in self.upper],
        }


def _checked_measure(measure: Measure | None) -> Measure:
    measure = FourBlock() if measure is None else measure
    if not isinstance(measure, Measure):
        raise InputTypeError(
            f"measure must be a casadi_oed Measure (FourBlock, Sensitivity, ...), got "
            f"{type(measure).__name__}"
        )
    return measure


def _checked_omega(omega: Any) -> np.ndarray:
    omega = as_float_array(np.atleast_1d(omega), "omega")
    if np.any(omega < 0) or np.any(omega > np.pi):
        raise InputError(
            f"omega must lie in [0, π] rad/sample, got range [{omega.min()}, {omega.max()}]"
        )
    return omega


def _ratio_on(
    structure: PolynomialStructure,
    center: np.ndarray,
    controller: tuple[np.ndarray, np.ndarray],
    omega: np.ndarray,
    measure: Measure,
) -> QuadraticRatio:
    """The ratio on ``omega``; ``controller`` as its polynomials (``tf_to_polynomials``),
    evaluated as :func:`~casadi_oed.polynomials.controller_response` does."""
    fraction = structure.plant_fraction(omega)
    nominal = (fraction[0] @ center) / (1.0 + fraction[1] @ center)
    response = tuple(polynomial_on_circle(part, omega) for part in controller)
    return measure.ratio(omega, response, fraction, nominal)


def measure_ratio(
    region: UncertaintyRegion,
    controller: Any,
    omega: Any,
    measure: Measure | None = None,
) -> QuadraticRatio:
    """The measure's quadratic ratio (∗) in θ̃ = [θ; 1] coordinates on ``omega``.

    Checks the inputs as :func:`worst_case_performance` does (without the
    stability check); used by it and by the experiment-design constraint (7.6).
    """
    U, structure = check_region(region, controller)
    measure = _checked_measure(measure)
    omega = _checked_omega(omega)
    polynomials = tf_to_polynomials(controller, "controller")
    return _ratio_on(structure, U.center, polynomials, omega, measure)


class WorstCaseFunction:
    """ω ↦ J_WC(ω) (6.13) over one region, for one controller and measure (SISO).

    :func:`worst_case_performance` as a function of the frequencies only: the
    inputs, the nominal stability of the loop and the whitening of U are checked
    and computed once, so that evaluating it many times on a few frequencies
    (a peak search) costs only the per-frequency work; the values are those of
    :func:`worst_case_performance` on the same frequencies, to the last digit.
    Each frequency is solved on its own (the batched iterations drop converged
    frequencies), so a value depends on which other frequencies share the call
    only through the rounding of the batched linear algebra (relative 1e-15).

    Parameters
    ----------
    region, controller, measure, method
        As for :func:`worst_case_performance`.

    Raises
    ------
    UnstableModelError
        If C does not stabilise G(θ̂).
    """

    def __init__(
        self,
        region: UncertaintyRegion,
        controller: Any,
        measure: Measure | None = None,
        method: str = "exact",
    ) -> None:
        if method not in _METHODS:
            raise InputError(f"method must be one of {_METHODS}, got {method!r}")
        self.ellipsoid, self.structure = check_region(region, controller)
        self.measure = _checked_measure(measure)
        self.controller, self.method = controller, method
        self._controller = tf_to_polynomials(controller, "controller")
        check_nominal_stability(self.structure, controller, self.ellipsoid.center)
        self._whitening = self.ellipsoid.whitening()

    @property
    def whitening(self) -> Whitening:
        """θ = θ̂ + L x, the map of the unit ball onto U (the maximisers' coordinates)."""
        return self._whitening

    def __call__(self, omega: Any) -> WorstCasePerformance:
        """J_WC on ``omega`` (array_like, shape (n,), in [0, π] rad/sample)."""
        return self.evaluate(omega)[0]

    def evaluate(
        self, omega: Any, start: np.ndarray | None = None
    ) -> tuple[WorstCasePerformance, np.ndarray]:
        """J_WC on ``omega`` and its maximisers in whitened coordinates.

        θ = θ̂ + L x maps U onto the ball ‖x‖ ≤ 1. Passed back as ``start``
        (shape (n, k)) at nearby frequencies — the steps of a peak search — the
        maximisers warm-start the exact method's Dinkelbach iteration
        (:func:`~casadi_oed.robustness.trust_region.maximize_ratio_on_ball`): fewer
        steps, the same maximum to its certified tolerance (relative 1e-12).
        """
        U, measure = self.ellipsoid, self.measure
        omega = _checked_omega(omega)
        ratio = _ratio_on(self.structure, U.center, self._controller, omega, measure)
        whitening = self._whitening
        nominal = ratio.evaluate(U.center)
        white = ratio.congruence(whitening.transform)
        scale = np.linalg.norm(white.denominator, axis=1)
        if np.any(scale == 0.0):
            raise InputError(
                f"the measure {type(measure).__name__} is undefined (zero denominator for every "
                f"θ) at omega = {ratio.omega[scale == 0.0][0]}"
            )
        white = QuadraticRatio(
            white.omega, white.numerator / scale[:, None, None], white.denominator / scale[:, None]
        )
        system = two_equations(white.denominator)
        rho2, x_root, _ = min_norm_root(white.denominator, system)
        unbounded = rho2 <= 1.0
        value = np.full(ratio.omega.size, np.inf)
        upper = np.full(ratio.omega.size, np.inf)
        x = np.where(unbounded[:, None], x_root, 0.0)
        bounded = np.flatnonzero(~unbounded)
        if bounded.size:
            part = QuadraticRatio(
                white.omega[bounded], white.numerator[bounded], white.denominator[bounded]
            )
            if self.method == "exact":
                floor = _denominator_floor(tuple(piece[bounded] for piece in system))
                first = None if start is None else np.asarray(start, dtype=float)[bounded]
                zeta, x_part, zeta_upper = _exact_worst_case(part, floor, first)
            else:
                zeta, x_part, zeta_upper = _lmi_worst_case(part)
            value[bounded] = np.sqrt(zeta)
            upper[bounded] = np.sqrt(zeta_upper)
            x[bounded] = x_part
        result = WorstCasePerformance(
            ratio.omega, value, whitening.theta(x), nominal, self.method, measure, upper
        )
        return result, x


def worst_case_performance(
    region: UncertaintyRegion,
    controller: Any,
    omega: Any,
    measure: Measure | None = None,
    method: str = "exact",
) -> WorstCasePerformance:
    """Exact worst-case performance J_WC(ω) over D (6.13), per frequency (SISO).

    J(θ)² is a ratio of quadratic forms in θ̃ = [θ; 1] (:mod:`casadi_oed.measures`),
    so the constraint J² < ζ on U (6.16) is, by the S-lemma, *equivalent* to the
    LMI (6.17) ∃ τ ≥ 0 : A(ζ) − τ B ⪯ 0 and J_WC = sqrt(ζ_opt) of (6.15).
    Evaluated many times for one region (a peak search), :class:`WorstCaseFunction`
    gives the same values without repeating the checks.

    Parameters
    ----------
    region : UncertaintyRegion
        D: the uncertainty ellipsoid U (6.8) and the model structure of G(z, θ)
        (na = 0 or nf = 0).
    controller : control.TransferFunction (dt=True), (num, den) in z⁻¹, or number
    omega : array_like, shape (n,)
        Frequencies in [0, π] rad/sample.
    measure : Measure, optional
        J(G, C, ω); default :class:`~casadi_oed.measures.FourBlock` with unit weights.
    method : {"exact", "lmi"}
        ``"exact"`` (default): Dinkelbach iteration on batched trust-region
        subproblems, all frequencies at once, every iterate attained by a θ ∈ U.
        ``"lmi"``: the LMI (6.17) solved per frequency with cvxpy/Clarabel (SCS as
        a fallback), the maximiser recovered from the dual by a rank-one
        decomposition. The reference path; about two orders of magnitude slower.

    Returns
    -------
    WorstCasePerformance
        ``.value`` (n,), ``.theta`` (n, k), ``.nominal`` (n,).

    Raises
    ------
    UnstableModelError
        If C does not stabilise G(θ̂).
    DimensionError
        If U does not match the structure or a weight has the wrong length.
    SolverError
        If a solver fails (with its status).
    """
    if method not in _METHODS:
        raise InputError(f"method must be one of {_METHODS}, got {method!r}")
    # The input errors in the order of measure_ratio, before the stability check.
    check_region(region, controller)
    _checked_measure(measure)
    _checked_omega(omega)
    return WorstCaseFunction(region, controller, measure, method)(omega)


def _exact_worst_case(
    ratio: QuadraticRatio, floor: np.ndarray, start: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    numerator, denominator = ratio.forms()

    def parts_at(x: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        part = QuadraticRatio(ratio.omega[index], ratio.numerator[index], ratio.denominator[index])
        return part.squared_parts(x)

    zeta, x, upper, _ = maximize_ratio_on_ball(numerator, denominator, parts_at, floor, start=start)
    return zeta, x, upper


def _denominator_floor(system: tuple[np.ndarray, ...]) -> np.ndarray:
    """min over ‖x‖ ≤ 1 of |r x̃|² = ‖b + A x‖², a TRS in the ≤ 2-D row space of A.

    With A = U Σ Vᵀ and y = Vᵀ x it is min_{‖y‖≤1} ‖Uᵀ b + Σ y‖² plus the part of b
    outside the range of U (``system`` from ``two_equations``). Slightly lowered
    (1e-12 relative) so that it stays a lower bound after rounding.
    """
    offset, u, sigma, _ = system
    c = np.einsum("nji,nj->ni", u, offset)
    outside = np.maximum(np.sum(offset**2, axis=1) - np.sum(c**2, axis=1), 0.0)
    quadratic = -np.einsum("ni,ij->nij", sigma**2, np.eye(sigma.shape[1]))
    _, value, _ = maximize_quadratic_on_ball(quadratic, -sigma * c, -np.sum(c**2, axis=1))
    return (outside - value) * (1.0 - 1e-12) - 1e-300


def _lmi_worst_case(ratio: QuadraticRatio) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from .lmi import WorstCaseLMI

    numerator, denominator = ratio.forms()
    solver = WorstCaseLMI(ratio.n_params)
    zeta = np.empty(ratio.omega.size)
    x = np.empty((ratio.omega.size, ratio.n_params))
    for i in range(ratio.omega.size):
        zeta[i], x[i] = solver.solve(numerator[i], denominator[i], ratio.omega[i])
    return zeta, x, zeta.copy()


# -- validation report (Bombois (2013) §6.2.2) -------------------------------------------------
@dataclass(frozen=True)
class ValidationReport:
    """Controller validation for stability and performance over D (Bombois (2013) §6.2.2).

    Attributes
    ----------
    omega : numpy.ndarray, shape (n,)
    gamma : numpy.ndarray, shape (n,)
        The performance threshold γ(ω).
    nominal : numpy.ndarray, shape (n,)
        J(G(θ̂), C, ω).
    worst_case : numpy.ndarray, shape (n,)
        J_WC(ω) (6.13).
    worst_theta : numpy.ndarray, shape (n, k)
        The maximising θ ∈ U at each ω.
    stability : RobustStability
    performance_ok : bool
        J_WC(ω) < γ(ω) on the whole grid.
    worst_frequency : float
        The ω maximising J_WC(ω)/γ(ω).
    worst_plant : numpy.ndarray, shape (k,)
        The θ of the worst plant at ``worst_frequency``.
    worst_ratio : float
        max_ω J_WC(ω)/γ(ω) (< 1 means validated for performance).
    measure : str
        The measure's label.
    method : str
    structure : PolynomialStructure
    """

    omega: np.ndarray
    gamma: np.ndarray
    nominal: np.ndarray
    worst_case: np.ndarray
    worst_theta: np.ndarray
    stability: RobustStability
    performance_ok: bool
    worst_frequency: float
    worst_plant: np.ndarray
    worst_ratio: float
    measure: str
    method: str
    structure: PolynomialStructure = field(repr=False)

    @property
    def stable(self) -> bool:
        """C stabilises every plant of D."""
        return self.stability.stable

    @property
    def passed(self) -> bool:
        """Validated for stability and for performance."""
        return self.stable and self.performance_ok

    def __bool__(self) -> bool:
        return self.passed

    def worst_plant_tf(self) -> Any:
        """The worst plant G(z, θ) at ``worst_frequency`` as a ``control.TransferFunction``."""
        return self.structure.transfer_functions(self.worst_plant)[0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (non-finite values as ``None``)."""
        return {
            "kind": "casadi_oed.ValidationReport",
            "passed": self.passed,
            "stable": self.stable,
            "performance_ok": self.performance_ok,
            "stability": self.stability.to_dict(),
            "worst_frequency": self.worst_frequency,
            "worst_ratio": finite_or_none(self.worst_ratio),
            "worst_plant": self.worst_plant.tolist(),
            "measure": self.measure,
            "method": self.method,
            "structure": self.structure.to_dict(),
            "omega": self.omega.tolist(),
            "gamma": self.gamma.tolist(),
            "nominal": [finite_or_none(v) for v in self.nominal],
            "worst_case": [finite_or_none(v) for v in self.worst_case],
        }

    def plot(self, ax: Any = None, *, sampling_time: float | None = None) -> Any:
        """Nominal J, worst case J_WC and γ against frequency (log-log); returns the axes.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw on (a new figure otherwise).
        sampling_time : float, optional
            Frequency axis in Hz instead of rad/sample.
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(7.0, 4.0), layout="constrained")
        x = self.omega / (2 * np.pi * sampling_time) if sampling_time else self.omega
        ax.loglog(x, self.nominal, label=f"nominal {self.measure} at $\\hat\\theta$")
        ax.loglog(x, self.worst_case, label=f"worst case {self.measure} over U")
        ax.loglog(x, self.gamma, "k--", label="bound γ")
        worst = (
            self.worst_frequency / (2 * np.pi * sampling_time)
            if sampling_time
            else (self.worst_frequency)
        )
        ax.axvline(worst, color="0.6", linewidth=0.8, label="largest J_WC/γ")
        verdict = "validated" if self.passed else "NOT validated"
        ax.set_title(
            f"{verdict}: max J_WC/γ = {self.worst_ratio:.3g} (≤ 1 passes); robustly stable: "
            f"{self.stable} (stability radius factor {self.stability.margin:.3g}, > 1 passes)",
            fontsize=9,
        )
        ax.set_xlabel("frequency [Hz]" if sampling_time else "ω [rad/sample]")
        ax.set_ylabel(self.measure)
        ax.legend(fontsize="small")
        return ax


def validate_controller(
    region: UncertaintyRegion,
    controller: Any,
    omega: Any,
    gamma: Any,
    measure: Measure | None = None,
    method: str = "exact",
    n_grid: int = 4096,
) -> ValidationReport:
    """Validate C for stability and performance over D = {G(θ) : θ ∈ U} (Bombois (2013) §6.2.2).

    Performance is validated when J_WC(ω) < γ(ω) at each ω of the grid (6.13);
    stability when C stabilises every plant of D (:func:`is_robustly_stable`).

    Parameters
    ----------
    region : UncertaintyRegion
        D: the ellipsoid U and the model structure.
    controller : control.TransferFunction (dt=True), (num, den) in z⁻¹, or number
    omega : array_like, shape (n,)
        Frequencies in [0, π] rad/sample.
    gamma : float or array_like, shape (n,)
        The threshold γ, a scalar or one value per frequency (positive).
    measure : Measure, optional
        Default :class:`~casadi_oed.measures.FourBlock` with unit weights.
    method : {"exact", "lmi"}
        Path of :func:`worst_case_performance`.
    n_grid : int
        Frequency grid of :func:`is_robustly_stable`.

    Returns
    -------
    ValidationReport
        With ``plot(ax=None)`` and ``to_dict()``.
    """
    result = worst_case_performance(region, controller, omega, measure, method)
    gamma = as_float_array(np.atleast_1d(gamma), "gamma")
    if gamma.size == 1:
        gamma = np.full(result.omega.shape, gamma[0])
    if gamma.shape != result.omega.shape:
        raise DimensionError(
            f"gamma must be a scalar or have one value per frequency ({result.omega.size}), "
            f"got shape {gamma.shape}"
        )
    if np.any(gamma <= 0):
        raise InputError(f"gamma must be > 0, got minimum {gamma.min()}")
    stability = is_robustly_stable(region, controller, n_grid=n_grid)
    ratios = result.value / gamma
    worst = int(np.argmax(ratios))
    return ValidationReport(
        omega=result.omega,
        gamma=gamma,
        nominal=result.nominal,
        worst_case=result.value,
        worst_theta=result.theta,
        stability=stability,
        performance_ok=bool(np.all(ratios < 1.0)),
        worst_frequency=float(result.omega[worst]),
        worst_plant=result.theta[worst],
        worst_ratio=float(ratios[worst]),
        measure=result.measure.label,
        method=method,
        structure=region.structure,
    )
