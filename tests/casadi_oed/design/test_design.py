"""Least costly experiment design: reference cases C3/C4, checks, refinement, errors."""

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.cases import case_c3, case_c4
from casadi_oed.design import LeastCostlyProblem, least_costly_design
from casadi_oed.design.constraints import (
    ApplicationConstraint,
    ExcitationCost,
    PowerBound,
    RobustPerformanceConstraint,
    WeightedVarianceConstraint,
)
from casadi_oed.errors import InfeasibleDesignError, NotInformativeError, SolverError
from casadi_oed.information import information_matrix
from casadi_oed.measures import ComplementarySensitivity
from casadi_oed.robustness import worst_case_performance
from casadi_oed.spectra import MASpectrum, MultisineSpectrum, WhiteSpectrum
from tests.reference_problems import C2_STRUCTURE, C2_THETA, c3_constraint


@pytest.mark.parametrize("lags", [1, 2, 5, 10])
def test_case_c3_minimum_input_power(lags):
    case = case_c3()
    expected = dict(zip(case.lags, case.min_power, strict=True))[lags]
    design = least_costly_design(
        C2_STRUCTURE,
        C2_THETA,
        0.1,
        500,
        [c3_constraint(np.asarray(case.omega))],
        spectrum=MASpectrum(lags),
        cost=ExcitationCost.input_power(),
        setting="open",
    )
    assert design.cost == pytest.approx(expected, rel=1e-4)
    assert design.passed and design.power == pytest.approx(design.cost, rel=1e-9)
    # Optimality: the constraint is active (the worst case touches the bound).
    assert design.margins["robust performance"] == pytest.approx(1.0, abs=1e-5)


def test_case_c3_active_constraint_matches_the_exact_worst_case():
    # Independent path: the designed ellipsoid fed to the LMI worst-case tool.
    case = case_c3()
    omega = np.asarray(case.omega)
    design = least_costly_design(
        C2_STRUCTURE,
        C2_THETA,
        0.1,
        500,
        [c3_constraint(omega)],
        spectrum=MASpectrum(10),
        cost=ExcitationCost.input_power(),
        setting="open",
    )
    result = worst_case_performance(
        design.ellipsoid(0.95), C2_STRUCTURE, 1.0, omega, ComplementarySensitivity(), "lmi"
    )
    g, _ = C2_STRUCTURE.freqresp(C2_THETA, omega)
    ratio = result.value / np.abs(g / (1 + g))
    assert ratio.max() == pytest.approx(1.05, abs=1e-4)


@pytest.mark.parametrize("rho", [0.5, -0.9])
def test_case_c4_application_constraint_closed_form(rho):
    case = case_c4()
    hessian = np.array([[1.0, rho], [rho, 1.0]])
    constraint = ApplicationConstraint.moose2(hessian, case.gamma, case.alpha)

    def design_with(spectrum):
        return least_costly_design(
            oed.FIR(2, 1),
            case.theta0,
            case.noise_variance,
            case.n_samples,
            [constraint],
            spectrum=spectrum,
            cost=ExcitationCost.input_power(),
            setting="open",
        )

    white = design_with(WhiteSpectrum())
    assert white.cost == pytest.approx(case.min_power * (1 + abs(rho)), rel=1e-6)
    # Enough lags: |ρ| ≤ cos(π/(M+1)) reaches the rho-independent minimum.
    lags = next(m for m in range(1, 30) if abs(rho) <= np.cos(np.pi / (m + 1)))
    assert design_with(MASpectrum(lags)).cost == pytest.approx(case.min_power, rel=1e-6)
    if lags > 1:
        assert design_with(MASpectrum(lags - 1)).cost > case.min_power * (1 + 1e-4)
    assert white.passed


def test_case_c4_diagonal_hessian_white_is_optimal():
    case = case_c4()
    constraint = ApplicationConstraint.moose2(np.diag([0.0, 1.0]), case.gamma, case.alpha)
    costs = [
        least_costly_design(
            oed.FIR(2, 1),
            case.theta0,
            case.noise_variance,
            case.n_samples,
            [constraint],
            spectrum=spectrum,
            cost=ExcitationCost.input_power(),
            setting="open",
        ).cost
        for spectrum in (WhiteSpectrum(), MASpectrum(5))
    ]
    np.testing.assert_allclose(costs, case.min_power, rtol=1e-6)


def test_designed_information_matches_6_6_for_the_realised_spectrum():
    design = least_costly_design(
        C2_STRUCTURE, C2_THETA, 0.1, 500, [c3_constraint()], spectrum=MASpectrum(5)
    )
    direct = information_matrix(
        C2_STRUCTURE, C2_THETA, 0.1, 500, lambda w: design.spectrum(w), setting="closed"
    )
    np.testing.assert_allclose(design.information, direct, rtol=1e-8)


def test_refinement_fixes_a_design_solved_on_a_too_coarse_grid():
    # On three frequencies the bound holds there but not in between; the dense
    # check finds the violations and the loop adds them until the check passes.
    coarse = np.array([0.05, 1.5, 3.0])
    dense = np.linspace(1e-3, np.pi, 400)
    g, _ = C2_STRUCTURE.freqresp(C2_THETA, dense)
    constraint = RobustPerformanceConstraint(
        ComplementarySensitivity(), 1.0, 1.05 * np.abs(g / (1 + g)), dense
    )
    constraint.omega, constraint.gamma = coarse, np.interp(coarse, dense, constraint.gamma)
    once = LeastCostlyProblem(
        C2_STRUCTURE, C2_THETA, 0.1, 500, [constraint], MASpectrum(3), ExcitationCost(), None
    ).solve()
    assert not once.passed
    design = least_costly_design(
        C2_STRUCTURE, C2_THETA, 0.1, 500, [constraint], spectrum=MASpectrum(3)
    )
    assert design.passed and len(design.solver["refinements"]) >= 1
    assert design.cost > once.cost


def test_weighted_variance_and_power_bound_hold_after_design():
    omega = np.linspace(0.01, np.pi, 30)
    structure, theta = oed.OE(2, 2), np.array([1.0, 0.5, -1.5, 0.7])
    design = least_costly_design(
        structure,
        theta,
        0.1,
        1000,
        [WeightedVarianceConstraint(1.0, 0.3, omega), PowerBound("u", 50.0)],
        spectrum=MASpectrum(8),
        cost=ExcitationCost.input_power(),
        setting="open",
    )
    assert design.passed
    gradient, _ = structure.gradients(theta, np.linspace(0.01, np.pi, 500))
    variance = np.einsum(
        "wi,ij,wj->w", gradient.conj(), np.linalg.inv(design.information), gradient
    ).real
    # Enforced on 30 frequencies and verified on 300 (the design's check); between
    # those, on this 500-point grid, only interpolation-size excesses remain.
    assert variance.max() <= 0.3**2 * (1 + 1e-4)


def test_re_solving_for_a_new_theta_init_equals_a_fresh_build():
    constraints = [c3_constraint(factor=1.3)]
    problem = LeastCostlyProblem(
        C2_STRUCTURE, C2_THETA, 0.1, 500, constraints, MASpectrum(4), ExcitationCost(), 0.5
    )
    problem.solve()
    moved = C2_THETA + np.array([0.02, -0.01])
    resolved = problem.solve(moved)
    fresh = LeastCostlyProblem(
        C2_STRUCTURE,
        moved,
        0.1,
        500,
        [c3_constraint(factor=1.3)],
        MASpectrum(4),
        ExcitationCost(),
        0.5,
    ).solve()
    assert resolved.cost == pytest.approx(fresh.cost, rel=1e-5)


def test_design_round_trips_through_json(tmp_path):
    design = least_costly_design(
        C2_STRUCTURE, C2_THETA, 0.1, 500, [c3_constraint()], spectrum=MASpectrum(3)
    )
    loaded = oed.Design.load(design.save(tmp_path / "design.json"))
    np.testing.assert_array_equal(loaded.coefficients, design.coefficients)
    np.testing.assert_array_equal(loaded.information, design.information)
    assert loaded.margins == design.margins and loaded.cost == design.cost


def assert_same_design(loaded, design):
    """Every field of two designs equal, types included (issue 9, item 13)."""
    import dataclasses

    import control

    for item in dataclasses.fields(oed.Design):
        a, b = getattr(loaded, item.name), getattr(design, item.name)
        if item.name == "spectrum":
            # Dataclass equality compares the class too: MASpectrum(1) != WhiteSpectrum().
            assert type(a.parametrization) is type(b.parametrization)
            assert a.parametrization == b.parametrization
            np.testing.assert_array_equal(a.coefficients, b.coefficients)
        elif item.name == "controller_id":
            assert type(a) is type(b), (type(a), type(b))
            if isinstance(b, control.TransferFunction):
                np.testing.assert_array_equal(a.num[0][0], b.num[0][0])
                np.testing.assert_array_equal(a.den[0][0], b.den[0][0])
                assert a.dt == b.dt
            elif isinstance(b, tuple):
                for x, y in zip(a, b, strict=True):
                    np.testing.assert_array_equal(x, y)
            else:
                assert a == b
        elif item.name == "checks":
            assert [c.to_dict() for c in a] == [c.to_dict() for c in b]
        elif isinstance(b, np.ndarray):
            assert type(a) is np.ndarray
            np.testing.assert_array_equal(a, b)
        else:
            assert type(a) is type(b) and a == b, item.name
    assert loaded.to_dict() == design.to_dict()


@pytest.mark.parametrize(
    ("spectrum", "controller_id"),
    [
        (WhiteSpectrum(rtol=1e-9), None),
        (MASpectrum(3, rtol=1e-9), "tf"),
        (MASpectrum(2), "pair"),
        (MultisineSpectrum([0.3, 1.2]), "gain"),
    ],
    ids=["white", "MA rtol + TransferFunction", "MA + (num, den)", "multisine + gain"],
)
def test_design_round_trip_keeps_types_and_settings(tmp_path, spectrum, controller_id):
    import control

    controllers = {
        None: None,
        "tf": control.tf([0.2, 0.0], [1.0, -0.5], 0.05),
        "pair": (np.array([0.2]), np.array([1.0, -0.5])),
        "gain": 0.3,
    }
    controller = controllers[controller_id]
    constraint = ApplicationConstraint(np.eye(2), gamma=0.01)
    design = least_costly_design(
        C2_STRUCTURE,
        C2_THETA,
        0.1,
        500,
        [constraint],
        spectrum=spectrum,
        cost=ExcitationCost.input_power(),
        controller_id=controller,
    )
    loaded = oed.Design.load(design.save(tmp_path / "design.json"))
    assert_same_design(loaded, design)
    # The reloaded design computes what the original does.
    assert loaded.induced_power("u") == design.induced_power("u")


def test_realisations_have_the_designed_spectrum():
    design = least_costly_design(
        C2_STRUCTURE, C2_THETA, 0.1, 500, [c3_constraint()], spectrum=MASpectrum(5)
    )
    r = design.realize(200_000, rng=0)
    lags = np.arange(5)
    autocorrelation = [np.mean(r[m:] * r[: r.size - m]) for m in lags]
    # Sample autocorrelations have standard error ≈ c0/√N = power/450.
    np.testing.assert_allclose(autocorrelation, design.coefficients, atol=5 * design.power / 450)
    periodic = design.realize(1024, rng=1, periodic=True)
    periodogram = np.abs(np.fft.rfft(periodic)) ** 2 / 1024
    np.testing.assert_allclose(
        periodogram, design.spectrum(2 * np.pi * np.arange(513) / 1024), atol=1e-9
    )


# -- errors ----------------------------------------------------------------------------


def test_gamma_below_nominal_names_the_smallest_feasible_gamma():
    with pytest.raises(InfeasibleDesignError) as caught:
        least_costly_design(
            C2_STRUCTURE, C2_THETA, 0.1, 500, [c3_constraint(factor=0.99)], spectrum=MASpectrum(3)
        )
    omega = np.linspace(1e-3, np.pi, 40)
    g, _ = C2_STRUCTURE.freqresp(C2_THETA, omega)
    # γ is per frequency here, so the best achievable ratio is the nominal one.
    assert caught.value.constraint == "robust performance"
    assert caught.value.best_gamma == pytest.approx(np.abs(g / (1 + g)).max(), rel=1e-9)
    assert "smallest feasible gamma" in str(caught.value)


def test_spectrum_that_cannot_excite_enough():
    # One sinusoid gives rank 2 in open loop; OE(2, 2) has four parameters.
    with pytest.raises(NotInformativeError) as caught:
        least_costly_design(
            oed.OE(2, 2),
            [1.0, 0.5, -1.5, 0.7],
            0.1,
            500,
            [ApplicationConstraint(np.eye(4), 1.0)],
            spectrum=MultisineSpectrum([0.5]),
            setting="open",
        )
    assert caught.value.directions.shape == (4, 2)


def test_power_bound_too_tight_is_infeasible():
    with pytest.raises(InfeasibleDesignError, match="power of r"):
        least_costly_design(
            C2_STRUCTURE,
            C2_THETA,
            0.1,
            500,
            [c3_constraint(), PowerBound("r", 0.01)],
            spectrum=MASpectrum(3),
            setting="open",
        )


def test_solver_failure_raises_solver_error_with_its_status(monkeypatch):
    problem = LeastCostlyProblem(
        C2_STRUCTURE, C2_THETA, 0.1, 500, [c3_constraint()], MASpectrum(2), ExcitationCost()
    )
    monkeypatch.setattr(problem, "_solve_with_fallback", lambda: ("user_limit", "CLARABEL"))
    with pytest.raises(SolverError) as caught:
        problem.solve()
    assert caught.value.status == "user_limit" and caught.value.solver == "CLARABEL"


# -- Monte Carlo -------------------------------------------------------------------------


@pytest.mark.slow
def test_monte_carlo_validation_on_the_identified_ellipsoid():
    # Closed loop with C_id = 0.5; design for |T| ≤ 1.05 |T(θ0)| with radius factor 2,
    # so that the identified ellipsoid U(θ̂) validates whenever it contains θ0.
    # Pass fraction must be ≥ α − 3 binomial standard errors over 200 runs.
    omega = np.linspace(1e-3, np.pi, 40)
    g, _ = C2_STRUCTURE.freqresp(C2_THETA, omega)
    bound = 1.05 * np.abs(g / (1 + g))
    constraint = RobustPerformanceConstraint(
        ComplementarySensitivity(), 1.0, bound, omega, radius_factor=2.0
    )
    controller_id = 0.5
    design = least_costly_design(
        C2_STRUCTURE, C2_THETA, 0.1, 500, [constraint], MASpectrum(5), controller_id=controller_id
    )
    plant = oed.Plant(C2_STRUCTURE, C2_THETA, 0.1)
    rng = np.random.default_rng(7)
    runs, passed = 200, 0
    for _ in range(runs):
        data = oed.simulate(plant, design.realize(rng=rng), controller=controller_id, rng=rng)
        ellipsoid = oed.identify(C2_STRUCTURE, data).ellipsoid(0.95)
        worst = worst_case_performance(
            ellipsoid, C2_STRUCTURE, 1.0, omega, ComplementarySensitivity()
        )
        passed += bool(np.all(worst.value <= bound))
    alpha = 0.95
    assert passed / runs >= alpha - 3 * np.sqrt(alpha * (1 - alpha) / runs)


def test_relative_model_error_design_holds_on_sampled_plants():
    # |(G − G0)/G| ≤ 0.1 on the whole designed ellipsoid, verified independently by
    # evaluating the ratio at 4000 points on its boundary (the maximum is on it).
    from casadi_oed.measures import RelativeModelError

    omega = np.linspace(1e-3, np.pi, 40)
    design = least_costly_design(
        C2_STRUCTURE,
        C2_THETA,
        0.1,
        500,
        [RobustPerformanceConstraint(RelativeModelError(weight=1.0), 1.0, 0.1, omega)],
        spectrum=MASpectrum(5),
        cost=ExcitationCost.input_power(),
        setting="open",
    )
    assert design.passed
    g0, _ = C2_STRUCTURE.freqresp(C2_THETA, omega)
    boundary = design.ellipsoid(0.95).sample(4000, rng=0, surface=True)
    worst = max(
        np.max(
            np.abs((C2_STRUCTURE.freqresp(t, omega)[0] - g0) / C2_STRUCTURE.freqresp(t, omega)[0])
        )
        for t in boundary
    )
    assert 0.09 < worst <= 0.1 * (1 + 1e-6)


def test_stealth_design_information_is_the_stealth_formula():
    omega = np.linspace(1e-3, np.pi, 40)
    design = least_costly_design(
        C2_STRUCTURE,
        C2_THETA,
        0.1,
        500,
        [RobustPerformanceConstraint(ComplementarySensitivity(), 1.0, 0.6, omega)],
        spectrum=MASpectrum(5),
        controller_id=0.5,
        setting="stealth",
    )
    direct = information_matrix(
        C2_STRUCTURE, C2_THETA, 0.1, 500, lambda w: design.spectrum(w), 0.5, "stealth"
    )
    np.testing.assert_allclose(design.information, direct, rtol=1e-9)
    assert design.passed
