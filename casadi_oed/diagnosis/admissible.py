"""The admissible set D_adm(C) of Definition 1 (Bombois (2013) §8.2.1) and the reliability of a
decision.

D_adm(C) is the set of plants G that C stabilises with nominal performance
J(G, C) = sup_ω J(G, C, ω) < 1 (8.1), J the four-block measure (6.11)–(6.12)
by default. The diagnosis rule (8.3) chooses H0 when the identified Ĝ lies in
D_adm(C(θ_com)) and H1 otherwise.

The reliability of one decision, a posteriori (Bombois (2013) §8.2.2), is measured two
ways: by sampling θ ~ N(θ̂, P_θ) and counting the samples on the side of θ̂,
and by the largest ellipsoid {(θ − θ̂)ᵀ P_θ⁻¹ (θ − θ̂) ≤ r²} lying on one side,
whose probability χ²_k-cdf(r²) is a guaranteed lower bound of the former.
Conventions (docs/conventions.rst): ω in rad/sample, the loop u = r − C y, θ in the
order of the structure.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize, stats

from ..checks import (
    as_count,
    as_float_array,
    as_number,
    check_positive_definite,
    inverse_of_positive_definite,
    known_fields,
)
from ..errors import DimensionError, InputError, InputTypeError
from ..measures import FourBlock, Measure, QuadraticRatio, weight_response
from ..polynomials import characteristic_polynomial, controller_response, tf_to_polynomials
from ..robustness import is_robustly_stable, worst_case_performance
from ..robustness.trust_region import maximize_ratio_on_ball
from ..structures import PolynomialStructure
from ..uncertainty import Ellipsoid, UncertaintyRegion

__all__ = [
    "AdmissibleSet",
    "DecisionReliability",
    "EmptyAdmissibleSetError",
    "best_case_performance",
]

#: Default frequency grid size on (0, π]: dense enough for the |p| = 0.986 resonance
#: of the Landau plant (half-power width ≈ 2(1 − |p|) = 0.028 rad/sample ≈ 9 points).
DEFAULT_GRID = 1000


class EmptyAdmissibleSetError(InputError):
    """D_adm(C) is empty: no plant reaches J(G, C) < 1 with this controller and measure."""


def _default_grid() -> np.ndarray:
    return np.linspace(1e-3, np.pi, DEFAULT_GRID)


@dataclass(frozen=True)
class DecisionReliability:
    """How reliable a decision of (8.3) is, given the estimate's uncertainty.

    Attributes
    ----------
    hypothesis : str
        ``"H0"`` (Ĝ ∈ D_adm) or ``"H1"``.
    sampled : float
        Fraction of θ ~ N(θ̂, P_θ) with the same decision as θ̂.
    n_samples : int
        Samples behind ``sampled``.
    radius : float
        Largest r with the ellipsoid of squared radius r² around θ̂ on the side of θ̂.
    guaranteed : float
        χ²_k-cdf(r²): the probability of that ellipsoid, a lower bound of ``sampled``.
    """

    hypothesis: str
    sampled: float
    n_samples: int
    radius: float
    guaranteed: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return dict(vars(self))


@known_fields
@dataclass(frozen=True)
class AdmissibleSet:
    """D_adm(C) = {G stabilised by C : J(G, C) < threshold} (Definition 1, Bombois (2013) §8.2.1).

    Parameters
    ----------
    structure : PolynomialStructure
        The model structure G(z, θ) of the diagnosis models.
    controller : control.TransferFunction, (num, den) in z⁻¹ or number
        C(θ_com), the controller in the loop since commissioning.
    measure : Measure, optional
        J(G, C, ω); default the four-block measure (6.11) with unit weights.
        Its weights express the commissioning requirements (Bombois (2013) §8.2.1).
    omega : array_like, optional
        Frequency grid in [0, π] for sup_ω (default 1000 points on [0.001, π]).
        The supremum of one plant is refined between grid points.
    threshold : float
        The performance level (Bombois (2013) takes 1, footnote 2).

    Raises
    ------
    EmptyAdmissibleSetError
        For the four-block measure, when the exact lower bound
        inf_G J(G, C, ω) = ‖[C W_r1, W_r2]‖ / ‖[C/W_l1, 1/W_l2]‖ (Cauchy–Schwarz on
        |1 + GC|) reaches the threshold at some ω: then no plant is admissible.
    """

    structure: PolynomialStructure
    controller: Any
    measure: Measure = field(default_factory=FourBlock)
    omega: Any = field(default_factory=_default_grid)
    threshold: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.structure, PolynomialStructure):
            raise InputTypeError(
                f"structure must be a PolynomialStructure, got {type(self.structure).__name__}"
            )
        if not isinstance(self.measure, Measure):
            raise InputTypeError(
                f"measure must be a casadi_oed Measure, got {type(self.measure).__name__}"
            )
        omega = as_float_array(np.atleast_1d(self.omega), "omega")
        if omega.size < 2 or np.any(omega < 0) or np.any(omega > np.pi):
            raise InputError(
                f"omega must hold at least 2 frequencies in [0, π] rad/sample, got {omega.size} "
                f"in [{omega.min():.4g}, {omega.max():.4g}]"
            )
        object.__setattr__(self, "omega", np.sort(omega))
        threshold = as_number(self.threshold, "threshold", lower=0.0, lower_open=True)
        object.__setattr__(self, "threshold", threshold)
        tf_to_polynomials(self.controller, "controller")
        object.__setattr__(self, "_ratio", self._make_ratio(self.omega))
        bound = self.lower_bound()
        if bound is not None and bound.max() >= self.threshold:
            index = int(np.argmax(bound))
            raise EmptyAdmissibleSetError(
                f"D_adm(C) is empty: with this controller and measure every plant has "
                f"J(G, C, ω) >= {bound[index]:.6g} at omega = {self.omega[index]:.4g}, which is "
                f"not below threshold = {self.threshold:g}; lower the weights (measure) or raise "
                f"the threshold above {bound.max():.6g}"
            )

    def _make_ratio(self, omega: np.ndarray) -> QuadraticRatio:
        fraction = self.structure.plant_fraction(omega)
        return self.measure.ratio(omega, controller_response(self.controller, omega), fraction)

    def lower_bound(self) -> np.ndarray | None:
        """inf over every complex G(e^{jω}) of J(G, C, ω), per ω (four-block measure only)."""
        if not isinstance(self.measure, FourBlock):
            return None
        c_num, c_den = controller_response(self.controller, self.omega)
        wl1, wl2 = (weight_response(w, self.omega) for w in self.measure.left)
        wr1, wr2 = (weight_response(w, self.omega) for w in self.measure.right)
        # ‖W_l [G; 1]‖ ‖[C 1] W_r‖ / |1 + GC| ≥ ‖[C W_r1, W_r2]‖ / ‖[C/W_l1, 1/W_l2]‖,
        # written with C = c_num/c_den so that integrators (c_den = 0) stay finite.
        top = np.sqrt(np.abs(c_num * wr1) ** 2 + np.abs(c_den * wr2) ** 2)
        with np.errstate(divide="ignore"):
            bottom = np.sqrt(np.abs(c_num / wl1) ** 2 + np.abs(c_den / wl2) ** 2)
        return np.where(np.isfinite(bottom) & (bottom > 0), top / bottom, 0.0)

    # -- one plant --------------------------------------------------------------

    def performance_curve(self, theta: Any) -> np.ndarray:
        """J(G(θ), C, ω) on the grid, for θ of shape (k,) or many θ as rows (m, k)."""
        theta = as_float_array(theta, "theta", ndim=None)
        single = theta.ndim == 1
        rows = np.atleast_2d(theta)
        if rows.shape[1] != self.structure.n_params:
            raise DimensionError(
                f"theta must have {self.structure.n_params} entries, got shape {theta.shape}"
            )
        tilde = np.concatenate([rows, np.ones((rows.shape[0], 1))], axis=1)
        ratio = self._ratio
        # Many plants at once (the Monte Carlo and the sampled admissible sets) go through
        # BLAS (matmul); one plant through einsum, which is quicker for a single row.
        if tilde.shape[0] > 4:
            forms = np.moveaxis(ratio.numerator @ tilde.T, -1, 0)
            denominator = (ratio.denominator @ tilde.T).T
        else:
            forms = np.einsum("nmj,sj->snm", ratio.numerator, tilde)
            denominator = np.einsum("nj,sj->sn", ratio.denominator, tilde)
        top = (np.abs(forms) ** 2).sum(axis=-1)
        bottom = np.abs(denominator) ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            value = np.where(bottom > 0, np.sqrt(top / bottom), np.inf)
        return value[0] if single else value

    def is_stabilised(self, theta: Any) -> np.ndarray | bool:
        """Whether C stabilises G(θ) (closed-loop poles strictly inside the unit circle).

        Vectorised over rows of θ: the roots of every characteristic polynomial
        A F S + B R are the eigenvalues of its companion matrix, all in one call.
        """
        theta = np.asarray(theta, dtype=float)
        rows = np.atleast_2d(theta)
        numerator, denominator = tf_to_polynomials(self.controller, "controller")
        polynomials = []
        for row in rows:
            p = self.structure.polynomials(row)
            polynomials.append(
                characteristic_polynomial(
                    p["b"], np.convolve(p["a"], p["f"]), numerator, denominator
                )
            )
        width = max(len(p) for p in polynomials)
        stacked = np.array([np.pad(p, (0, width - len(p))) for p in polynomials])
        leading = stacked[:, 0]
        proper = np.abs(leading) > 1e-12
        monic = stacked[:, 1:] / np.where(proper, leading, 1.0)[:, None]
        degree = monic.shape[1]
        if degree == 0:
            stable = proper
        else:
            companion = np.zeros((rows.shape[0], degree, degree))
            companion[:, 0, :] = -monic
            companion[:, np.arange(1, degree), np.arange(degree - 1)] = 1.0
            radius = np.abs(np.linalg.eigvals(companion)).max(axis=1)
            stable = proper & (radius < 1.0)
        return bool(stable[0]) if theta.ndim == 1 else stable

    def performance(self, theta: Any) -> float:
        """J(G(θ), C) = sup_ω J(G(θ), C, ω) (8.1), the grid peak refined; ``inf`` if unstable."""
        theta = self.structure.check_theta(theta)
        if not self.is_stabilised(theta):
            return float("inf")
        curve = self.performance_curve(theta)
        index = int(np.argmax(curve))
        lower = self.omega[max(index - 1, 0)]
        upper = self.omega[min(index + 1, self.omega.size - 1)]

        def negative(w: float) -> float:
            return -float(self._single(theta, np.array([w]))[0])

        found = optimize.minimize_scalar(negative, bounds=(lower, upper), method="bounded")
        return float(max(curve[index], -found.fun))

    def _single(self, theta: np.ndarray, omega: np.ndarray) -> np.ndarray:
        return self._make_ratio(omega).evaluate(theta)

    def contains(self, theta: Any) -> bool:
        """G(θ) ∈ D_adm(C): stabilised and J(G(θ), C) < threshold (Definition 1)."""
        return self.performance(theta) < self.threshold

    def decide(self, theta: Any) -> str:
        """The decision rule (8.3): ``"H0"`` if G(θ) ∈ D_adm(C), else ``"H1"``."""
        return "H0" if self.contains(theta) else "H1"

    def contains_many(self, theta: Any) -> np.ndarray:
        """Membership of many plants (rows of θ) on the grid (no refinement between points)."""
        rows = np.atleast_2d(np.asarray(theta, dtype=float))
        inside = self.performance_curve(rows).max(axis=1) < self.threshold
        return inside & self.is_stabilised(rows)

    # -- reliability of a decision -----------------------------------------------

    def reliability(
        self,
        theta: Any,
        covariance: Any,
        *,
        n_samples: int = 2000,
        rng: np.random.Generator | int | None = None,
        tolerance: float = 1e-3,
    ) -> DecisionReliability:
        """A-posteriori reliability of the decision taken on θ̂ (Bombois (2013) §8.2.2).

        Parameters
        ----------
        theta : array_like, shape (k,)
            θ̂ (e.g. ``estimate.theta``).
        covariance : array_like, shape (k, k)
            P_θ (e.g. ``estimate.covariance``).
        n_samples : int
            Samples of N(θ̂, P_θ) for the sampled reliability.
        rng : numpy.random.Generator or int, optional
        tolerance : float
            Relative accuracy of the radius bisection.

        Returns
        -------
        DecisionReliability
        """
        theta = self.structure.check_theta(theta)
        covariance = as_float_array(covariance, "covariance", ndim=2)
        k = theta.size
        if covariance.shape != (k, k):
            raise DimensionError(f"covariance must be {k}x{k}, got {covariance.shape}")
        # An indefinite P_θ has no Gaussian and no ellipsoid: refused, not sampled.
        covariance = check_positive_definite(covariance, "covariance")
        information = inverse_of_positive_definite(covariance, "covariance")
        n_samples = as_count(n_samples, "n_samples", 1)
        tolerance = as_number(tolerance, "tolerance", lower=0.0, upper=1.0, lower_open=True)
        generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        hypothesis = self.decide(theta)
        samples = generator.multivariate_normal(theta, covariance, size=n_samples)
        inside = self.contains_many(samples)
        same = inside if hypothesis == "H0" else ~inside
        radius = self._largest_radius(theta, information, hypothesis, tolerance)
        return DecisionReliability(
            hypothesis,
            float(same.mean()),
            n_samples,
            radius,
            float(stats.chi2.cdf(radius**2, k)),
        )

    def _one_side(self, ellipsoid: Ellipsoid, hypothesis: str) -> bool:
        if hypothesis == "H0":
            if not is_robustly_stable(
                UncertaintyRegion(ellipsoid, self.structure), self.controller
            ):
                return False
            worst = worst_case_performance(
                UncertaintyRegion(ellipsoid, self.structure),
                self.controller,
                self.omega,
                measure=self.measure,
            )
            return bool(worst.value.max() < self.threshold)
        best = best_case_performance(
            ellipsoid, self.structure, self.controller, self.omega, measure=self.measure
        )
        # Sufficient for every θ of U outside: one frequency where even the best θ has J ≥ 1.
        return bool(best.max() >= self.threshold)

    def _largest_radius(
        self, theta: np.ndarray, information: np.ndarray, hypothesis: str, tolerance: float
    ) -> float:
        def fits(radius: float) -> bool:
            return self._one_side(Ellipsoid(theta, information, radius**2), hypothesis)

        low, high = 0.0, 1.0
        while fits(high):
            low, high = high, 2.0 * high
            if high > 1e3:
                return low
        while high - low > tolerance * max(high, 1e-12):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if fits(middle) else (low, middle)
        return low


def best_case_performance(
    ellipsoid: Ellipsoid,
    structure: PolynomialStructure,
    controller: Any,
    omega: Any,
    measure: Measure | None = None,
) -> np.ndarray:
    """min over θ ∈ U of J(G(θ), C, ω), per frequency (the dual of (6.13)).

    J² = θ̃ᵀNθ̃ / θ̃ᵀDθ̃, so min J² = 1 / max θ̃ᵀDθ̃ / θ̃ᵀNθ̃ over the whitened unit
    ball: the same Dinkelbach trust-region iteration as the worst case, with the
    forms swapped (the four-block numerator is positive where G(θ) is finite).
    Used for the detection constraint (8.17) and the H1 side of a decision.
    """
    measure = FourBlock() if measure is None else measure
    if not isinstance(ellipsoid, Ellipsoid):
        raise InputTypeError(f"ellipsoid must be an Ellipsoid, got {type(ellipsoid).__name__}")
    if not isinstance(structure, PolynomialStructure):
        raise InputTypeError(
            f"structure must be a PolynomialStructure, got {type(structure).__name__}"
        )
    if not isinstance(measure, Measure):
        raise InputTypeError(f"measure must be a casadi_oed Measure, got {type(measure).__name__}")
    if ellipsoid.dimension != structure.n_params:
        raise DimensionError(
            f"ellipsoid has dimension {ellipsoid.dimension}, the structure "
            f"{structure.n_params} parameters"
        )
    omega = as_float_array(np.atleast_1d(omega), "omega")
    fraction = structure.plant_fraction(omega)
    ratio = measure.ratio(omega, controller_response(controller, omega), fraction)
    white = ratio.congruence(ellipsoid.whitening().transform)
    numerator, denominator = white.forms()
    scale = np.maximum(np.linalg.norm(numerator, axis=(1, 2)), 1e-300)

    def parts_at(x: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        part = QuadraticRatio(white.omega[index], white.numerator[index], white.denominator[index])
        top, bottom = part.squared_parts(x)
        return bottom / scale[index], top / scale[index]

    zeta, _, _, _ = maximize_ratio_on_ball(
        denominator / scale[:, None, None], numerator / scale[:, None, None], parts_at
    )
    return 1.0 / np.sqrt(zeta)
