"""Random validation problems and brute-force references for the robustness tests.

Everything random takes a numpy Generator; the brute force never uses the code
under test beyond the plant's frequency response (``plant_fraction``, checked
against ``freqresp`` in the tests) and the measures' direct formulas
(``Measure.evaluate``, an independent formula per measure).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
from scipy.optimize import minimize

from casadi_oed.measures import (
    ComplementarySensitivity,
    ControlSensitivity,
    FourBlock,
    Measure,
    ProcessSensitivity,
    RelativeModelError,
    Sensitivity,
    weight_response,
)
from casadi_oed.polynomials import controller_response
from casadi_oed.robustness import (
    is_robustly_stable,
    parametric_closed_loop_poles,
    worst_case_performance,
)
from casadi_oed.structures import ARMAX, ARX, BJ, FIR, OE, PolynomialStructure
from casadi_oed.uncertainty import Ellipsoid, UncertaintyRegion, chi2_quantile


@dataclass
class Case:
    """One validation problem: U, the structure, a stabilising controller, a measure."""

    ellipsoid: Ellipsoid
    structure: PolynomialStructure
    controller: control.TransferFunction
    measure: Measure
    omega: np.ndarray


def _stable_monic(rng: np.random.Generator, order: int, radius: float) -> np.ndarray:
    """1 + a1 z⁻¹ + ... with random roots (real or complex pairs) in |z| < radius."""
    roots: list[complex] = []
    while len(roots) < order:
        if order - len(roots) >= 2 and rng.random() < 0.5:
            r, phi = radius * np.sqrt(rng.random()), rng.uniform(0.05, np.pi - 0.05)
            roots += [r * np.exp(1j * phi), r * np.exp(-1j * phi)]
        else:
            roots.append(rng.uniform(-radius, radius))
    return np.atleast_1d(np.real(np.poly(roots)))


def random_structure(rng: np.random.Generator) -> PolynomialStructure:
    """ARX, ARMAX, OE, BJ or FIR with polynomial orders 1–4 and nk in {0, 1, 2}."""
    kind = rng.choice(["ARX", "ARMAX", "OE", "BJ", "FIR"])
    order = lambda: int(rng.integers(1, 5))  # noqa: E731
    nk = int(rng.choice([0, 1, 1, 2]))
    if kind == "ARX":
        return ARX(order(), order(), nk)
    if kind == "ARMAX":
        return ARMAX(order(), order(), int(rng.integers(1, 3)), nk)
    if kind == "OE":
        return OE(order(), order(), nk)
    if kind == "BJ":
        return BJ(order(), int(rng.integers(1, 3)), int(rng.integers(1, 3)), order(), nk)
    return FIR(order(), nk)


def random_theta(rng: np.random.Generator, structure: PolynomialStructure) -> np.ndarray:
    """A θ with stable A, C, D, F (radius 0.9) and a random B."""
    polynomials = {}
    for letter in "acdf":
        count = getattr(structure, f"n{letter}")
        polynomials[letter] = _stable_monic(rng, count, 0.9)
    b = rng.standard_normal(structure.nb) * rng.uniform(0.2, 1.5)
    polynomials["b"] = np.concatenate([np.zeros(structure.nk), b])
    return structure.theta_from_polynomials(**polynomials)


def random_controller(
    rng: np.random.Generator, structure: PolynomialStructure, theta: np.ndarray
) -> control.TransferFunction:
    """A controller of order 0–2 (sometimes with an integrator) stabilising G(θ)."""
    for _ in range(2000):
        order = int(rng.integers(0, 3))
        denominator = _stable_monic(rng, order, 0.9)
        if order and rng.random() < 0.3:
            denominator = np.convolve(_stable_monic(rng, order - 1, 0.9), [1.0, -1.0])
        numerator = rng.standard_normal(order + 1) * rng.uniform(0.05, 1.0)
        controller = control.tf(numerator, denominator, True)
        poles = parametric_closed_loop_poles(structure, controller, theta)
        if poles.size == 0 or np.max(np.abs(poles)) < 0.97:
            return controller
    raise RuntimeError("no stabilising controller found")


def random_measure(rng: np.random.Generator) -> Measure:
    """Four-block (the default, weighted) or one of the scalar measures."""
    weight = lambda: control.tf(  # noqa: E731
        [rng.uniform(0.2, 2.0), rng.uniform(-0.9, 0.9) * 0.5], [1.0, rng.uniform(-0.9, 0.9)], True
    )
    kind = rng.integers(0, 7)
    if kind <= 1:
        return FourBlock(
            left=(weight(), rng.uniform(0.1, 2)), right=(rng.uniform(0.1, 2), weight())
        )
    return [
        Sensitivity(weight()),
        ComplementarySensitivity(weight()),
        ProcessSensitivity(rng.uniform(0.5, 2.0)),
        ControlSensitivity(weight()),
        RelativeModelError(weight()),
    ][kind - 2]


def random_ellipsoid(
    rng: np.random.Generator, center: np.ndarray, spread: float = 2.0
) -> Ellipsoid:
    """Random P⁻¹ with eigenvalues log-uniform over ``spread`` decades, χ²_0.95(k)."""
    k = center.size
    basis, _ = np.linalg.qr(rng.standard_normal((k, k)))
    values = 10.0 ** rng.uniform(2.0, 2.0 + spread, k)
    return Ellipsoid(center, basis @ np.diag(values) @ basis.T, chi2_quantile(0.95, k), 0.95)


def random_case(rng: np.random.Generator, margin: float | None = None) -> Case:
    """A random problem; U scaled so that its stability margin is ``margin``.

    With ``margin=None`` a margin is drawn in (1.1, 5): every plant of U is then
    stabilised and the worst case is finite at every frequency.
    """
    structure = random_structure(rng)
    theta = random_theta(rng, structure)
    controller = random_controller(rng, structure, theta)
    ellipsoid = random_ellipsoid(rng, theta)
    target = rng.uniform(1.1, 5.0) if margin is None else margin
    current = is_robustly_stable(UncertaintyRegion(ellipsoid, structure), controller).margin
    if np.isfinite(current):
        ellipsoid = ellipsoid.scaled(current / target)
    omega = np.sort(rng.uniform(1e-3, np.pi - 1e-3, 5))
    case = Case(ellipsoid, structure, controller, random_measure(rng), omega)
    if margin is None:
        # A relative model error is infinite where G(θ) = 0 for some θ ∈ U: shrink U
        # until it is finite on the frequencies (the brute force then checks the value).
        while not np.all(
            np.isfinite(
                worst_case_performance(
                    UncertaintyRegion(case.ellipsoid, structure), controller, omega, case.measure
                ).value
            )
        ):
            case.ellipsoid = case.ellipsoid.scaled(0.5)
    return case


# -- brute force -----------------------------------------------------------------------
def whitening(ellipsoid: Ellipsoid) -> tuple[np.ndarray, np.ndarray]:
    """(center, L) with θ = center + L x, ‖x‖ ≤ 1 ⇔ θ ∈ U (independent eigen-factor)."""
    values, vectors = np.linalg.eigh(ellipsoid.information)
    return ellipsoid.center, vectors @ np.diag(np.sqrt(ellipsoid.chi2 / values))


def _at_one_frequency(case: Case, omega: float) -> Any:
    """θ rows ↦ J(G(θ), C, ω) at one ω, with everything that does not depend on θ
    (plant rows, controller and weight values) evaluated once."""
    w = np.array([omega])
    z_num, z_den = (part[0] for part in case.structure.plant_fraction(w))
    c_num, c_den = (part[0] for part in controller_response(case.controller, w))
    measure = case.measure
    if isinstance(measure, FourBlock):
        values = [complex(weight_response(x, w)[0]) for x in (*measure.left, *measure.right)]
        measure = dataclasses.replace(measure, left=tuple(values[:2]), right=tuple(values[2:]))
    else:
        measure = dataclasses.replace(
            measure, weight=complex(weight_response(measure.weight, w)[0])
        )
    nominal = (z_num @ case.ellipsoid.center) / (1.0 + z_den @ case.ellipsoid.center)

    def function(thetas: np.ndarray) -> np.ndarray:
        plant = (thetas @ z_num) / (1.0 + thetas @ z_den)
        n = plant.size
        omegas, controller = np.full(n, omega), (np.full(n, c_num), np.full(n, c_den))
        if isinstance(measure, RelativeModelError):
            return measure.evaluate(plant, controller, omegas, nominal=np.full(n, nominal))
        return measure.evaluate(plant, controller, omegas)

    return function


def measure_at(case: Case, omega: float, thetas: np.ndarray) -> np.ndarray:
    """J(G(θ), C, ω) for many θ (rows) by the measure's direct formula."""
    return _at_one_frequency(case, omega)(thetas)


def polish(function: Any, starts: np.ndarray, step: float = 1e-7) -> float:
    """max of a vectorised ``function`` of x (rows) over ‖x‖ ≤ 1 by SLSQP from ``starts``.

    The gradient is a batched central difference (one call per gradient).
    """
    k = starts.shape[1]
    offsets = np.vstack([np.eye(k), -np.eye(k)]) * step

    def value(x: np.ndarray) -> float:
        return -float(function(x[None])[0])

    def gradient(x: np.ndarray) -> np.ndarray:
        values = function(x + offsets)
        return -(values[:k] - values[k:]) / (2 * step)

    best = -np.inf
    for start in starts:
        result = minimize(
            value,
            start,
            jac=gradient,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": lambda x: 1.0 - x @ x, "jac": lambda x: -2 * x}],
            options={"ftol": 1e-13, "maxiter": 100},
        )
        x = result.x / max(1.0, float(np.linalg.norm(result.x)))  # stay inside U
        best = max(best, -value(x))
    return best


def ball_points(rng: np.random.Generator, n: int, k: int, interior: float) -> np.ndarray:
    """``n`` unit-ball points, a fraction ``interior`` uniform inside, the rest on the sphere."""
    directions = rng.standard_normal((n, k))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = np.ones(n)
    m = int(interior * n)
    radii[:m] = rng.random(m) ** (1.0 / k)
    return directions * radii[:, None]


def brute_force_worst_case(
    case: Case, omega: float, rng: np.random.Generator, n_samples: int = 20000, n_starts: int = 3
) -> float:
    """max over U of J at one ω: dense sampling (boundary and interior) + SLSQP polish."""
    center, factor = whitening(case.ellipsoid)
    at_omega = _at_one_frequency(case, omega)

    def function(x: np.ndarray) -> np.ndarray:
        return at_omega(center + x @ factor.T)

    points = ball_points(rng, n_samples, center.size, 0.25)
    values = function(points)
    return max(float(np.max(values)), polish(function, points[np.argsort(values)[-n_starts:]]))


def max_pole_modulus(case: Case, thetas: np.ndarray) -> np.ndarray:
    """Largest closed-loop pole modulus for each θ (rows)."""
    poles = parametric_closed_loop_poles(case.structure, case.controller, thetas)
    return np.max(np.abs(poles), axis=-1)


def brute_force_stability(
    case: Case, rng: np.random.Generator, n_samples: int = 10000, n_starts: int = 3
) -> float:
    """max over U of the closed-loop spectral radius: ``n_samples`` plants (half on the
    boundary of U) plus a bounded local search from the worst of them."""
    center, factor = whitening(case.ellipsoid)

    def function(x: np.ndarray) -> np.ndarray:
        return max_pole_modulus(case, center + x @ factor.T)

    points = ball_points(rng, n_samples, center.size, 0.5)
    values = function(points)
    return max(float(np.max(values)), polish(function, points[np.argsort(values)[-n_starts:]]))


def loop_response(case: Case, theta: Any, omega: np.ndarray) -> np.ndarray:
    """1 + G(θ) C at ω through ``freqresp`` (for checks of crossing points)."""
    g, _ = case.structure.freqresp(theta, omega)
    c = np.asarray(control.frequency_response(case.controller, omega).complex).ravel()
    return 1.0 + g * c


def random_mimo_case(rng: np.random.Generator, n_frequencies: int = 1) -> tuple[Any, ...]:
    """A 2 × 2 MIMO ARX (6 parameters), a small-gain decentralised static controller and an
    ellipsoid: (structure, ellipsoid, controller responses (F, 2, 2), sorted frequencies)."""
    from casadi_oed.multivariable import MIMOARX
    from casadi_oed.uncertainty import Ellipsoid

    structure = MIMOARX(1, 1, 1, n_outputs=2, n_inputs=2, diagonal=True)
    theta = np.empty(6)
    for row in range(2):
        theta[3 * row] = rng.uniform(-0.8, 0.2)
        theta[3 * row + 1 : 3 * row + 3] = rng.normal(size=2) * 0.5
        theta[3 * row + 1 + row] += 1.0
    factor = rng.normal(size=(6, 6))
    covariance = (factor @ factor.T / 6 + np.eye(6)) * 10 ** rng.uniform(-4, -2.5)
    ellipsoid = Ellipsoid.from_covariance(theta, covariance, 0.95)
    omega = np.sort(rng.uniform(0.05, 2.5, n_frequencies))
    controller = np.broadcast_to(0.2 * np.eye(2), (n_frequencies, 2, 2)).astype(complex)
    return structure, ellipsoid, controller, omega
