"""Tests of the controller-validation tools (Bombois (2013) §6.2–6.3).

Reference case C2 (docs/cases.rst) for both worst-case paths; 50 random
problems against each other and against a brute-force search over U; robust
stability against the closed-loop poles of 10⁴ sampled plants per case; the
Taylor measure (6.18) against its closed form; the validation report.
"""

from __future__ import annotations

import json

import casadi as ca
import control
import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.cases import landau, landau_controller
from casadi_oed.errors import (
    DimensionError,
    InputError,
    InputTypeError,
    SolverError,
    UnstableModelError,
)
from casadi_oed.measures import ComplementarySensitivity, FourBlock, Sensitivity
from casadi_oed.robustness import (
    ellipsoid_form,
    is_robustly_stable,
    parametric_closed_loop_poles,
    taylor_worst_case,
    validate_controller,
    worst_case_performance,
)
from casadi_oed.robustness import lmi as robust_lmi
from casadi_oed.robustness.lmi import WorstCaseLMI
from casadi_oed.robustness.trust_region import maximize_quadratic_on_ball, maximize_ratio_on_ball
from casadi_oed.structures import ARX, FIR
from casadi_oed.uncertainty import Ellipsoid
from tests.random_problems import (
    Case,
    ball_points,
    brute_force_stability,
    brute_force_worst_case,
    measure_at,
    random_case,
    whitening,
)
from tests.reference_problems import C2, C2_STRUCTURE, c2_ellipsoid

OMEGA0 = np.array([0.1, 1.0])


# -- case C2 ---------------------------------------------------------------------------
def _c2():
    return C2, C2_STRUCTURE, c2_ellipsoid()


@pytest.mark.parametrize("method", ["exact", "lmi"])
def test_case_c2_worst_case_both_paths(method):
    """C2: |T(θ0)| and the worst case over U at the five frequencies, to 1e-5.

    The table has 6 decimals (half-unit rounding 5e-7), so 1e-5 absolute is met
    with a wide margin by an exact solution of the same problem.
    """
    case, structure, ellipsoid = _c2()
    result = worst_case_performance(
        oed.UncertaintyRegion(ellipsoid, structure),
        case.controller(),
        case.omega,
        measure=ComplementarySensitivity(),
        method=method,
    )
    np.testing.assert_allclose(result.nominal, case.nominal, atol=1e-5)
    np.testing.assert_allclose(result.value, case.worst_case, atol=1e-5)
    # The maximiser is on the boundary of U and attains the value (independent formula).
    np.testing.assert_allclose(ellipsoid.distance(result.theta), 1.0, atol=1e-6)
    for omega, theta, value in zip(result.omega, result.theta, result.value, strict=True):
        g, _ = structure.freqresp(theta, [omega])
        np.testing.assert_allclose(np.abs(g / (1 + g)), value, rtol=1e-6)


# -- random cases: both paths, brute force --------------------------------------------
N_RANDOM = 50


@pytest.fixture(scope="module")
def random_results():
    """50 random problems (seed 2024): exact, LMI and brute force at 5 frequencies each."""
    rng = np.random.default_rng(2024)
    out = []
    for _ in range(N_RANDOM):
        case = random_case(rng)
        exact = worst_case_performance(
            oed.UncertaintyRegion(case.ellipsoid, case.structure),
            case.controller,
            case.omega,
            case.measure,
            "exact",
        )
        lmi = worst_case_performance(
            oed.UncertaintyRegion(case.ellipsoid, case.structure),
            case.controller,
            case.omega,
            case.measure,
            "lmi",
        )
        brute = np.array([brute_force_worst_case(case, w, rng) for w in case.omega])
        out.append((case, exact, lmi, brute))
    return out


def test_random_cases_cover_orders_structures_and_measures(random_results):
    """The 50 cases span ARX/ARMAX/OE/BJ/FIR, k from 1 to ≥ 8, the four-block and scalars."""
    kinds = {type(case.structure).__name__ for case, *_ in random_results}
    measures = {type(case.measure).__name__ for case, *_ in random_results}
    sizes = {case.structure.n_params for case, *_ in random_results}
    assert kinds == {"ARX", "ARMAX", "OE", "BJ", "FIR"}
    assert {"FourBlock", "Sensitivity", "ComplementarySensitivity"} <= measures
    assert min(sizes) <= 2 and max(sizes) >= 8
    assert all(np.all(np.isfinite(exact.value)) for _, exact, _, _ in random_results)


def test_random_cases_paths_agree(random_results):
    """Exact (Dinkelbach/TRS) and LMI (Clarabel) paths agree to 1e-6 relative.

    The exact path is exact to rounding; Clarabel's default tolerances (1e-8)
    bound the LMI's relative error well below 1e-6.
    """
    worst = max(
        np.max(np.abs(exact.value - lmi.value) / exact.value) for _, exact, lmi, _ in random_results
    )
    assert worst < 1e-6


def test_random_cases_against_brute_force(random_results):
    """Never below brute force by more than 1e-9, never above by more than 1e-4 (relative).

    Brute force is 20 000 samples of U (a quarter inside, the rest on the boundary)
    and SLSQP polishing of the best three: a lower bound, exact up to the
    polishing accuracy. The exact value must dominate it (1e-9 covers rounding)
    and be approached by it (1e-4 covers an imperfect polish).
    """
    for case, exact, lmi, brute in random_results:
        assert np.all(exact.value >= brute * (1 - 1e-9)), case
        # The exact path's certified bracket [value, upper] is 1e-12 wide.
        assert np.all(exact.upper >= exact.value)
        assert np.all(exact.upper <= exact.value * (1 + 1e-11)), case
        assert np.all(lmi.value >= brute * (1 - 1e-7)), case  # Clarabel's 1e-8 tolerance
        assert np.all(exact.value <= brute * (1 + 1e-4)), case


def test_random_cases_worst_theta_on_boundary_and_attains(random_results):
    """Both paths return θ on ∂U that attains the value (by the direct formula).

    Exact path: the iterate *is* the attained ratio, so rounding only (1e-12);
    LMI path: θ is recovered from the dual to solver accuracy (1e-6).
    """
    for case, exact, lmi, _ in random_results:
        for result, tolerance in ((exact, 1e-12), (lmi, 1e-6)):
            np.testing.assert_allclose(
                case.ellipsoid.distance(result.theta), 1.0, atol=max(tolerance, 1e-9)
            )
            attained = np.array(
                [
                    measure_at(case, w, theta[None])[0]
                    for w, theta in zip(case.omega, result.theta, strict=True)
                ]
            )
            np.testing.assert_allclose(attained, result.value, rtol=tolerance)


def test_unbounded_frequencies_when_u_is_not_robustly_stable():
    """C2 with U scaled past its stability margin (11.4, crossing at ω = 0): J_WC = inf
    on a low-frequency band in both paths, with a θ ∈ U that puts a pole at e^{jω}."""
    _, structure, ellipsoid = _c2()
    ellipsoid = ellipsoid.scaled(14.0)
    omega = np.linspace(0.0, np.pi, 60)
    results = [
        worst_case_performance(
            oed.UncertaintyRegion(ellipsoid, structure), 1.0, omega, Sensitivity(), method
        )
        for method in ("exact", "lmi")
    ]
    unbounded = ~np.isfinite(results[0].value)
    assert unbounded[0] and 0 < unbounded.sum() < omega.size
    np.testing.assert_array_equal(unbounded, ~np.isfinite(results[1].value))
    np.testing.assert_allclose(
        results[0].value[~unbounded], results[1].value[~unbounded], rtol=1e-6
    )
    thetas = results[0].theta[unbounded]
    assert np.all(ellipsoid.distance(thetas) <= 1.0 + 1e-12)
    for w, theta in zip(omega[unbounded], thetas, strict=True):
        g, _ = structure.freqresp(theta, [w])
        assert abs(1.0 + g[0]) < 1e-9


# -- the numerical kernels -------------------------------------------------------------
def test_trust_region_subproblem_including_hard_case():
    """Batched TRS against dense sampling of the ball, with hard and interior cases."""
    rng = np.random.default_rng(7)
    k, batch = 3, 40
    a = rng.standard_normal((batch, k, k))
    q_mat = a + a.transpose(0, 2, 1)
    q_mat[::4] = -np.einsum("nij,nkj->nik", a[::4], a[::4])  # concave: interior optimum
    q = rng.standard_normal((batch, k)) * 0.3
    values, vectors = np.linalg.eigh(q_mat)
    top = vectors[:, :, -1]
    hard = slice(1, None, 4)
    q[hard] -= np.einsum("ni,ni->n", q[hard], top[hard])[:, None] * top[hard]  # q ⟂ top
    x, value, multiplier = maximize_quadratic_on_ball(q_mat, q)
    direct = np.einsum("ni,nij,nj->n", x, q_mat, x) + 2 * np.einsum("ni,ni->n", q, x)
    np.testing.assert_allclose(value, direct, rtol=1e-12, atol=1e-12)
    assert np.all(np.linalg.norm(x, axis=1) <= 1 + 1e-12)
    assert np.all(multiplier >= 0)
    points = ball_points(rng, 200_000, k, 0.5)
    sampled = np.einsum("pi,nij,pj->np", points, q_mat, points) + 2 * q @ points.T
    # Sampling is a lower bound within ~1e-2 of the maximum in 3-D.
    assert np.all(value >= sampled.max(axis=1) - 1e-12)
    assert np.all(value <= sampled.max(axis=1) + 5e-2 * np.abs(value).max())
    # In the hard case with λ = λ_max > 0 the maximiser is on the sphere.
    on_sphere = values[hard, -1] > 0
    np.testing.assert_allclose(np.linalg.norm(x[hard][on_sphere], axis=1), 1.0, atol=1e-12)


def test_dinkelbach_certificate_and_non_convergence():
    """The certified bracket [ζ, upper] contains the sampled maximum of the ratio and is
    1e-12 wide; a failed iteration is never silent (SolverError with the status)."""
    numerator = np.array([[[2.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 1.0]]])
    denominator = np.array([[[0.5, 0.1, 0.2], [0.1, 0.3, 0.1], [0.2, 0.1, 1.0]]])

    def parts_at(x, index):
        t = np.concatenate([x, np.ones((x.shape[0], 1))], axis=1)
        return (
            np.einsum("ni,nij,nj->n", t, numerator[index], t),
            np.einsum("ni,nij,nj->n", t, denominator[index], t),
        )

    points = ball_points(np.random.default_rng(6), 200_000, 2, 0.5)
    top, bottom = parts_at(points, np.zeros(points.shape[0], dtype=int))
    sampled = np.max(top / bottom)
    floor = np.array([np.min(bottom)]) * 0.99  # a valid lower bound of d on the ball
    zeta, x, upper, iterations = maximize_ratio_on_ball(numerator, denominator, parts_at, floor)
    assert iterations > 1 and np.linalg.norm(x) == pytest.approx(1.0, abs=1e-12)
    top, bottom = parts_at(x, [0])
    assert top / bottom == pytest.approx(zeta, rel=1e-14)
    assert zeta[0] >= sampled - 1e-12 and upper[0] >= zeta[0]
    assert upper[0] - zeta[0] <= 1e-12 * zeta[0]
    plain = maximize_ratio_on_ball(numerator, denominator, parts_at)
    assert plain[0] == pytest.approx(zeta, rel=1e-13)
    with pytest.raises(SolverError) as error:
        maximize_ratio_on_ball(numerator, denominator, parts_at, max_iterations=1)
    assert error.value.status == "max_iterations"


def test_dinkelbach_stalled_at_rounding_returns_its_bracket_wide_stall_raises():
    """On Landau with a 64× larger ellipsoid one frequency used to raise
    "did not converge ... ζ = 3852.53, upper bound 3852.53" (gap 8e-12 against 1e-12).
    A bracket narrowed to rounding level is an answer; an open one still raises."""
    c1 = landau()
    structure = ARX(na=4, nb=2, nk=c1.nk)
    rng = np.random.default_rng(0)
    plant = oed.Plant(structure, c1.theta0, 0.1)
    data = oed.simulate(plant, rng.standard_normal(2000), controller=landau_controller(), rng=rng)
    estimate = oed.identify(structure, data)
    controller = control.tf([0.710419, -1.515684, 0.863239], [1.0, -1.0, 0.0], True)
    small = estimate.ellipsoid(0.95)
    ellipsoid = Ellipsoid(small.center, small.information, 64 * small.chi2, 0.95)
    omega = np.linspace(1e-3, np.pi, 400)
    measure = ComplementarySensitivity()
    exact = worst_case_performance(
        oed.UncertaintyRegion(ellipsoid, structure), controller, omega, measure=measure
    )
    finite = np.isfinite(exact.value)
    assert 20 < finite.sum() < omega.size  # both bounded and unbounded frequencies
    assert np.all(exact.upper[finite] >= exact.value[finite])
    assert np.all(exact.upper[finite] - exact.value[finite] <= 1e-6 * exact.value[finite])
    # The frequency that stalled, against the independent S-lemma LMI (Clarabel, ~1e-8).
    lmi = worst_case_performance(
        oed.UncertaintyRegion(ellipsoid, structure),
        controller,
        omega[[23]],
        measure=measure,
        method="lmi",
    )
    assert exact.value[23] == pytest.approx(lmi.value[0], rel=1e-6)
    report = validate_controller(
        oed.UncertaintyRegion(ellipsoid, structure), controller, omega, 2.0, measure=measure
    )
    assert not report.passed

    # An iteration stopped with an open bracket (one step, a valid floor) is a failure.
    numerator = np.array([[[2.0, 0.3, 0.1], [0.3, 1.0, 0.2], [0.1, 0.2, 1.0]]])
    denominator = np.array([[[0.5, 0.1, 0.2], [0.1, 0.3, 0.1], [0.2, 0.1, 1.0]]])

    def parts_at(x, index):
        t = np.concatenate([x, np.ones((x.shape[0], 1))], axis=1)
        return (
            np.einsum("ni,nij,nj->n", t, numerator[index], t),
            np.einsum("ni,nij,nj->n", t, denominator[index], t),
        )

    with pytest.raises(SolverError) as error:
        maximize_ratio_on_ball(numerator, denominator, parts_at, np.array([0.1]), max_iterations=1)
    assert error.value.status == "max_iterations"
    assert "relative gap" in str(error.value)


def test_lmi_rank_one_decomposition_of_a_degenerate_dual():
    """N = I, D = e e ᵀ: every unit x is a maximiser (value 2) and Z has rank > 1."""
    lmi = WorstCaseLMI(2)
    zeta, x = lmi.solve(np.eye(3), np.diag([0.0, 0.0, 1.0]))
    assert zeta == pytest.approx(2.0, rel=1e-7)
    assert np.linalg.norm(x) == pytest.approx(1.0, abs=1e-6)


def test_lmi_solver_failure_raises(monkeypatch):
    """A status other than optimal (Clarabel, then SCS) raises SolverError naming both."""
    _, structure, ellipsoid = _c2()
    monkeypatch.setattr(robust_lmi, "_ACCEPTED", ())
    with pytest.raises(SolverError, match=r"CLARABEL.*SCS") as error:
        worst_case_performance(
            oed.UncertaintyRegion(ellipsoid, structure), 1.0, [0.3], method="lmi"
        )
    assert error.value.status == "optimal"


def test_ellipsoid_form_is_the_s_lemma_matrix():
    """θ ∈ U ⇔ θ̃ᵀ B θ̃ ≤ 0 for the B of (6.17)."""
    _, _, ellipsoid = _c2()
    rng = np.random.default_rng(8)
    form = ellipsoid_form(ellipsoid)
    thetas = ellipsoid.center + rng.standard_normal((500, 2)) * 0.05
    tilde = np.hstack([thetas, np.ones((500, 1))])
    inside = np.einsum("pi,ij,pj->p", tilde, form, tilde) <= 0
    np.testing.assert_array_equal(inside, ellipsoid.contains(thetas))


# -- robust stability ------------------------------------------------------------------
def test_closed_loop_poles_match_control_feedback():
    """Batched companion roots of A F C_den + B C_num = poles of feedback(G C, 1)."""
    rng = np.random.default_rng(9)
    case = random_case(rng)
    thetas = case.ellipsoid.sample(3, rng)
    poles = parametric_closed_loop_poles(case.structure, case.controller, thetas)
    for theta, mine in zip(thetas, poles, strict=True):
        g, _ = case.structure.transfer_functions(theta)
        reference = control.feedback(g * case.controller, 1).poles()
        reference = reference[np.abs(reference) > 1e-9]
        mine = mine[np.abs(mine) > 1e-9]
        assert np.sort_complex(mine).size == reference.size
        for pole in reference:
            assert np.min(np.abs(mine - pole)) < 1e-6 * max(1.0, abs(pole))


@pytest.fixture(scope="module")
def stability_cases():
    """24 random cases: 12 with a random margin in (0.5, 2), 6 just inside (1.02), 6 just
    outside (0.98) the stability boundary."""
    rng = np.random.default_rng(77)
    margins = list(rng.uniform(0.5, 2.0, 12)) + [1.02] * 6 + [0.98] * 6
    out = []
    for margin in margins:
        case = random_case(rng, margin=margin)
        out.append(
            (
                margin,
                case,
                is_robustly_stable(
                    oed.UncertaintyRegion(case.ellipsoid, case.structure), case.controller
                ),
            )
        )
    return out


def test_robust_stability_against_brute_force(stability_cases):
    """is_robustly_stable agrees with the spectral radius of 10⁴ sampled plants (+ polish).

    Just outside (margin 0.98) the brute force must find an unstable plant; just
    inside (1.02) none of its 10⁴ + polished plants may be unstable.
    """
    rng = np.random.default_rng(78)
    for target, case, result in stability_cases:
        assert result.margin == pytest.approx(target, rel=1e-9)
        radius = brute_force_stability(case, rng)
        assert result.stable == (radius < 1.0), (target, radius, case)
        assert bool(result) == result.stable


def test_critical_plant_has_a_pole_on_the_unit_circle(stability_cases):
    """At scaling = margin the returned θ is on that boundary with a pole at e^{jω*}."""
    for _, case, result in stability_cases:
        assert case.ellipsoid.distance(result.theta)[0] == pytest.approx(result.margin**2, rel=1e-9)
        poles = parametric_closed_loop_poles(case.structure, case.controller, result.theta)
        if np.isfinite(result.frequency):
            target = np.exp(1j * result.frequency)
            distance = min(np.min(np.abs(poles - target)), np.min(np.abs(poles - target.conj())))
            assert distance < 1e-6
        else:
            assert np.any(~np.isfinite(poles))


def test_margin_is_not_overestimated_inside(stability_cases):
    """No sampled plant of the ellipsoid scaled to 0.999·margin is unstable."""
    rng = np.random.default_rng(79)
    for _, case, result in stability_cases[:8]:
        scaled = Case(
            case.ellipsoid.scaled(0.999 * result.margin),
            case.structure,
            case.controller,
            case.measure,
            case.omega,
        )
        assert brute_force_stability(scaled, rng, n_samples=4000, n_starts=2) < 1.0


def test_no_crossing_missed_between_grid_points():
    """Nominal closed-loop poles at |p| = 0.99998 (a V-shaped dip of ρ(ω) of width ~2e-5)
    and at 0.79: a 16-interval grid finds the same margin as a 2¹⁸-interval grid to
    1e-9 relative, and the critical plant has its pole on the unit circle."""
    radius, angle = 0.99998, 2.0247
    poles = [radius * np.exp(1j * angle), 0.79 * np.exp(1j * 0.575)]
    p = np.real(np.poly(poles + [z.conjugate() for z in poles]))
    structure = ARX(na=4, nb=1, nk=1)
    theta = np.r_[p[1] - 0.05, p[2:], 0.05]  # C = 1: A + B = p
    rng = np.random.default_rng(33)  # a P⁻¹ where a Brent refinement (x-tol √eps) was 2e-6 off
    a = rng.standard_normal((5, 5))
    ellipsoid = Ellipsoid(theta, 1e4 * (a @ a.T + 0.1 * np.eye(5)), 9.0)
    coarse = is_robustly_stable(oed.UncertaintyRegion(ellipsoid, structure), 1.0, n_grid=16)
    fine = is_robustly_stable(oed.UncertaintyRegion(ellipsoid, structure), 1.0, n_grid=2**18)
    assert coarse.margin == pytest.approx(fine.margin, rel=1e-9)
    assert coarse.frequency == pytest.approx(fine.frequency, abs=1e-7)
    assert abs(coarse.frequency - angle) < 1e-3  # at the lightly damped pole pair
    # Independent check: the critical plant has a pole on the unit circle at ω*.
    critical = parametric_closed_loop_poles(structure, 1.0, coarse.theta)
    assert np.min(np.abs(critical - np.exp(1j * coarse.frequency))) < 1e-8
    # Brute force: the ellipsoid scaled to 0.999·margin stays stable.
    scaled = Case(ellipsoid.scaled(0.999 * coarse.margin), structure, 1.0, FourBlock(), OMEGA0)
    assert brute_force_stability(scaled, rng, n_samples=4000, n_starts=2) < 1.0


def test_ill_posed_loop_through_infinity():
    """FIR(nb=1, nk=0) with C = 2: P = 1 + 2 b0 has no poles; the loop becomes ill posed at
    b0 = −1/2, so margin = |b0 + 1/2| / sqrt(χ P) and the crossing is at z = ∞."""
    structure = FIR(nb=1, nk=0)
    ellipsoid = Ellipsoid([0.3], [[400.0]], 4.0)
    result = is_robustly_stable(oed.UncertaintyRegion(ellipsoid, structure), 2.0)
    assert result.margin == pytest.approx(0.8 / np.sqrt(4.0 / 400.0), rel=1e-12)
    assert result.frequency == np.inf and result.stable
    np.testing.assert_allclose(result.theta, [-0.5], atol=1e-12)


def test_landau_identification_controller_over_an_ellipsoid():
    """C1 (lightly damped, |p| = 0.986) with the project's C_id: both paths agree after
    whitening (docs/conventions.rst, "Numerics"); the stability margin matches brute force."""
    c1 = landau()
    structure = ARX(na=4, nb=2, nk=c1.nk)
    rng = np.random.default_rng(12)
    basis, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    information = basis @ np.diag(10.0 ** rng.uniform(5, 8, 6)) @ basis.T
    ellipsoid = Ellipsoid(c1.theta0, information, 12.59, 0.95)
    controller = landau_controller()
    stability = is_robustly_stable(oed.UncertaintyRegion(ellipsoid, structure), controller)
    ellipsoid = ellipsoid.scaled(stability.margin / 1.5)  # margin 1.5 after scaling
    omega = np.geomspace(1e-3, np.pi, 40)
    exact = worst_case_performance(
        oed.UncertaintyRegion(ellipsoid, structure), controller, omega, method="exact"
    )
    lmi = worst_case_performance(
        oed.UncertaintyRegion(ellipsoid, structure), controller, omega, method="lmi"
    )
    np.testing.assert_allclose(exact.value, lmi.value, rtol=1e-6)
    assert np.all(exact.value >= exact.nominal)
    case = Case(ellipsoid, structure, controller, FourBlock(), omega)
    assert brute_force_stability(case, rng, n_samples=4000, n_starts=2) < 1.0


# -- Taylor measure (6.18) -------------------------------------------------------------
def test_taylor_worst_case_quadratic_cost_closed_form():
    """V = ½ (θ−θ̂)ᵀ H (θ−θ̂): ζ = (χ/2) λ_max(H, P⁻¹) and ζ P⁻¹ − R ⪰ 0 is singular."""
    rng = np.random.default_rng(13)
    center = np.array([1.0, -0.5, 0.2])
    a = rng.standard_normal((3, 3))
    information = a @ a.T + 3 * np.eye(3)
    hessian = np.diag([2.0, 0.5, 1.0]) + 0.1
    ellipsoid = Ellipsoid(center, information, 7.81)

    def cost(theta):
        delta = theta - ca.DM(center)
        return 0.5 * ca.mtimes([delta.T, ca.DM(hessian), delta])

    result = taylor_worst_case(ellipsoid, cost)
    generalized = np.linalg.eigvals(np.linalg.solve(information, hessian)).real.max()
    assert result.value == pytest.approx(7.81 / 2 * generalized, rel=1e-12)
    np.testing.assert_allclose(result.hessian, hessian, rtol=1e-12)
    np.testing.assert_allclose(result.R, 7.81 / 2 * hessian, rtol=1e-12)
    gap = np.linalg.eigvalsh(result.value * information - result.R)
    assert gap.min() == pytest.approx(0.0, abs=1e-9 * result.value) and gap.min() > -1e-9
    assert ellipsoid.distance(result.theta)[0] == pytest.approx(1.0, rel=1e-12)
    assert result.cost_at_theta == pytest.approx(result.value, rel=1e-12)  # V is quadratic


def test_taylor_worst_case_nonquadratic_cost_with_casadi_function():
    """A quartic cost as a casadi.Function: Hessian by AD; the quadratic model with the
    gradient term matches dense sampling of U."""
    center = np.array([0.3, 0.1])
    ellipsoid = Ellipsoid(center, np.diag([100.0, 50.0]), 5.99)
    theta = ca.SX.sym("t", 2)
    cost = ca.Function("V", [theta], [theta[0] ** 4 + theta[0] * theta[1] + theta[1] ** 2])
    result = taylor_worst_case(ellipsoid, cost, model="quadratic")
    expected_hessian = np.array([[12 * 0.3**2, 1.0], [1.0, 2.0]])
    np.testing.assert_allclose(result.hessian, expected_hessian, rtol=1e-12)
    np.testing.assert_allclose(result.gradient, [4 * 0.3**3 + 0.1, 0.3 + 0.2], rtol=1e-12)
    _center_w, factor = whitening(ellipsoid)
    deltas = ball_points(np.random.default_rng(14), 100_000, 2, 0.3) @ factor.T
    model = (
        cost(center).full().item()
        + deltas @ result.gradient
        + 0.5 * np.einsum("pi,ij,pj->p", deltas, result.hessian, deltas)
    )
    assert result.value >= model.max() - 1e-12
    assert result.value <= model.max() + 1e-4 * abs(model.max())
    with pytest.raises(InputError, match="model"):
        taylor_worst_case(ellipsoid, cost, model="cubic")
    with pytest.raises(InputTypeError, match="cost"):
        taylor_worst_case(ellipsoid, lambda t: t[5])


# -- validation report -----------------------------------------------------------------
def test_validation_report_pass_fail_plot_and_json():
    """C2 with γ above and below J_WC; the plot has three labelled lines; JSON round trip."""
    import matplotlib

    matplotlib.use("Agg")
    _case, structure, ellipsoid = _c2()
    omega = np.geomspace(0.01, 3.0, 30)
    measure = ComplementarySensitivity()
    good = validate_controller(
        oed.UncertaintyRegion(ellipsoid, structure), 1.0, omega, gamma=0.6, measure=measure
    )
    assert good.passed and good.stable and good.performance_ok and bool(good)
    assert good.worst_ratio == pytest.approx(np.max(good.worst_case) / 0.6)
    assert good.worst_frequency == omega[np.argmax(good.worst_case)]
    np.testing.assert_array_equal(good.worst_plant, good.worst_theta[np.argmax(good.worst_case)])
    # γ between nominal and worst case at low frequency: performance fails, stability holds.
    gamma = np.where(omega < 0.1, 0.56, 0.6)
    bad = validate_controller(
        oed.UncertaintyRegion(ellipsoid, structure), 1.0, omega, gamma=gamma, measure=measure
    )
    assert bad.stable and not bad.performance_ok and not bad.passed
    assert bad.worst_frequency < 0.1 and bad.worst_ratio > 1.0
    # A much larger U is not robustly stable (margin 11.4 for C2).
    unstable = validate_controller(
        oed.UncertaintyRegion(ellipsoid.scaled(12.0), structure), 1.0, omega, 10.0, measure
    )
    assert not unstable.stable and not unstable.passed
    ax = good.plot()
    labels = [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")]
    assert labels == [
        f"nominal {measure.label} at $\\hat\\theta$",
        f"worst case {measure.label} over U",
        "bound γ",
        "largest J_WC/γ",
    ]
    assert measure.label == "|T|"  # unweighted: no undefined W in the labels
    np.testing.assert_allclose(ax.get_lines()[1].get_ydata(), good.worst_case)
    content = json.loads(json.dumps(good.to_dict()))
    assert content["passed"] is True and len(content["worst_case"]) == omega.size
    assert content["stability"]["margin"] == pytest.approx(good.stability.margin)
    assert isinstance(good.worst_plant_tf(), control.TransferFunction)
    with pytest.raises(DimensionError, match="gamma"):
        validate_controller(
            oed.UncertaintyRegion(ellipsoid, structure), 1.0, omega, gamma=np.ones(3)
        )
    with pytest.raises(InputError, match="gamma"):
        validate_controller(oed.UncertaintyRegion(ellipsoid, structure), 1.0, omega, gamma=-1.0)


# -- clear errors -----------------------------------------------------------------------
def test_clear_errors():
    """Mismatched ellipsoid, unstable nominal loop, wrong weights, bad arguments."""
    _case, structure, ellipsoid = _c2()
    wrong = Ellipsoid(np.zeros(3), np.eye(3), 1.0)
    with pytest.raises(DimensionError, match=r"dimension 3.*2 parameters.*b1, f1"):
        worst_case_performance(oed.UncertaintyRegion(wrong, structure), 1.0, [0.1])
    with pytest.raises(DimensionError, match="dimension 3"):
        is_robustly_stable(oed.UncertaintyRegion(wrong, structure), 1.0)
    with pytest.raises(UnstableModelError, match=r"nominal closed loop.*unstable"):
        worst_case_performance(oed.UncertaintyRegion(ellipsoid, structure), -5.0, [0.1])
    with pytest.raises(UnstableModelError, match="nominal"):
        is_robustly_stable(oed.UncertaintyRegion(ellipsoid, structure), -5.0)
    with pytest.raises(DimensionError, match=r"weight.*one entry per frequency"):
        worst_case_performance(
            oed.UncertaintyRegion(ellipsoid, structure), 1.0, [0.1, 0.2], Sensitivity(np.ones(3))
        )
    with pytest.raises(DimensionError, match=r"right\[1\]"):
        worst_case_performance(
            oed.UncertaintyRegion(ellipsoid, structure),
            1.0,
            [0.1, 0.2],
            FourBlock(right=(1.0, [1.0, 2.0, 3.0])),
        )
    with pytest.raises(InputError, match="method"):
        worst_case_performance(
            oed.UncertaintyRegion(ellipsoid, structure), 1.0, [0.1], method="fast"
        )
    with pytest.raises(InputTypeError, match="measure"):
        worst_case_performance(oed.UncertaintyRegion(ellipsoid, structure), 1.0, [0.1], measure="T")
    with pytest.raises(InputError, match=r"omega must lie in \[0, π\]"):
        worst_case_performance(oed.UncertaintyRegion(ellipsoid, structure), 1.0, [4.0])
    with pytest.raises(InputTypeError, match="Ellipsoid"):
        worst_case_performance(oed.UncertaintyRegion(np.eye(2), structure), 1.0, [0.1])
    with pytest.raises(InputError, match="n_grid"):
        is_robustly_stable(oed.UncertaintyRegion(ellipsoid, structure), 1.0, n_grid=4)
    from casadi_oed.structures import PolynomialStructure

    with pytest.raises(InputError, match="linear-fractional"):
        is_robustly_stable(
            oed.UncertaintyRegion(
                Ellipsoid(np.array([0.1, 0.2, 0.3]), np.eye(3), 1.0),
                PolynomialStructure(na=1, nb=1, nf=1),
            ),
            1.0,
        )
