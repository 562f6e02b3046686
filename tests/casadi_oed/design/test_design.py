"""Least costly experiment design: reference cases C3/C4, checks, refinement, errors."""

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.cases import case_c3, case_c4
from casadi_oed.design import LeastCostlyProblem, least_costly_design
from casadi_oed.design.constraints import (
    SEED_RADIUS_FACTOR,
    ApplicationConstraint,
    ExcitationCost,
    PowerBound,
    RobustPerformanceConstraint,
    WeightedVarianceConstraint,
)
from casadi_oed.design.context import DesignContext
from casadi_oed.errors import InfeasibleDesignError, NotInformativeError, SolverError
from casadi_oed.information import information_matrix
from casadi_oed.measures import ComplementarySensitivity
from casadi_oed.robustness import worst_case_performance
from casadi_oed.spectra import MASpectrum, MultisineSpectrum, WhiteSpectrum
from tests.reference_problems import C2_STRUCTURE, C2_THETA, c3_constraint, notched_constraint


@pytest.mark.parametrize("lags", [1, 2, 5, 10])
def test_case_c3_minimum_input_power(lags):
    case = case_c3()
    expected = dict(zip(case.lags, case.min_power, strict=True))[lags]
    design = least_costly_design(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, setting="open"),
        [c3_constraint(np.asarray(case.omega))],
        spectrum=MASpectrum(lags),
        cost=ExcitationCost.input_power(),
    )
    assert design.cost == pytest.approx(expected, rel=1e-4)
    assert design.passed and design.power == pytest.approx(design.cost, rel=1e-9)
    # Optimality: the constraint is active (the worst case touches the bound).
    assert design.ratios["robust performance"] == pytest.approx(1.0, abs=1e-5)


def test_case_c3_active_constraint_matches_the_exact_worst_case():
    # Independent path: the designed ellipsoid fed to the LMI worst-case tool.
    case = case_c3()
    omega = np.asarray(case.omega)
    design = least_costly_design(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, setting="open"),
        [c3_constraint(omega)],
        spectrum=MASpectrum(10),
        cost=ExcitationCost.input_power(),
    )
    result = worst_case_performance(
        oed.UncertaintyRegion(design.ellipsoid(0.95), C2_STRUCTURE),
        1.0,
        omega,
        ComplementarySensitivity(),
        "lmi",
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
            oed.Experiment(
                oed.FIR(2, 1), case.theta0, case.noise_variance, case.n_samples, setting="open"
            ),
            [constraint],
            spectrum=spectrum,
            cost=ExcitationCost.input_power(),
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
            oed.Experiment(
                oed.FIR(2, 1), case.theta0, case.noise_variance, case.n_samples, setting="open"
            ),
            [constraint],
            spectrum=spectrum,
            cost=ExcitationCost.input_power(),
        ).cost
        for spectrum in (WhiteSpectrum(), MASpectrum(5))
    ]
    np.testing.assert_allclose(costs, case.min_power, rtol=1e-6)


def test_designed_information_matches_6_6_for_the_realised_spectrum():
    design = least_costly_design(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500), [c3_constraint()], spectrum=MASpectrum(5)
    )
    direct = information_matrix(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500), lambda w: design.spectrum(w)
    )
    np.testing.assert_allclose(design.information, direct, rtol=1e-8)


def test_refinement_fixes_a_design_solved_on_a_too_coarse_grid():
    # On three frequencies the bound holds there but not in between (a notch at
    # ω = 0.8); the dense check finds the violations and the loop adds them until the
    # check passes.
    constraint = notched_constraint()
    once = LeastCostlyProblem(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500),
        [constraint],
        MASpectrum(3),
        ExcitationCost(),
    ).solve()
    assert not once.passed
    design = least_costly_design(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500), [constraint], spectrum=MASpectrum(3)
    )
    assert design.passed and len(design.solver["refinements"]) >= 1
    assert design.cost > once.cost


def test_refined_constraint_is_checked_on_the_grid_of_the_users_frequencies():
    # The check grid is CHECK_DENSITY times the user's grid, whatever refinement adds:
    # a grid that grew with the refined omega moved its points every round.
    from casadi_oed.design.grid import CHECK_DENSITY

    coarse = np.array([0.05, 1.5, 3.0])
    constraint = RobustPerformanceConstraint(ComplementarySensitivity(), 1.0, 1.2, coarse)
    design = LeastCostlyProblem(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500), [constraint], MASpectrum(3),
        ExcitationCost(),
    ).solve()  # fmt: skip
    refined = constraint.refined(np.array([0.8, 0.81]), design.checks[0])
    twice = refined.refined(np.array([2.2]), design.checks[0])
    expected = np.linspace(0.05, 3.0, CHECK_DENSITY * coarse.size)
    for grown in (refined, twice):
        np.testing.assert_array_equal(grown.check_grid(), expected)
    assert twice.omega.size >= 6 and np.all(np.isin([0.8, 0.81, 2.2], twice.omega))


def test_failing_points_beside_a_peak_are_spaced_and_all_fail():
    from casadi_oed.design.grid import FAILING_TOLERANCE
    from casadi_oed.design.robust_performance import MAX_BESIDE, beside_peaks

    dense = np.linspace(0.0, 1.0, 101)
    ratio = 1.0 + 0.05 - 4.0 * (dense - 0.5) ** 2  # fails on |ω - 0.5| < 0.112
    peak = np.array([0.5012])
    beside = beside_peaks(dense, ratio, peak)
    step = dense[1] - dense[0]
    assert beside.size >= 5
    assert np.all(np.interp(beside, dense, ratio) > 1.0 + FAILING_TOLERANCE)
    everything = np.sort(np.concatenate([beside, peak]))
    assert np.min(np.diff(everything)) >= 1.5 * step - 1e-12
    assert beside_peaks(dense, ratio - 0.1, np.zeros(0)).size == 0
    flat = np.full(dense.size, 2.0)  # the whole band fails: spread, at most MAX_BESIDE
    spread = beside_peaks(dense, flat, np.zeros(0))
    assert spread.size == MAX_BESIDE and spread.min() == 0.0 and spread.max() >= 0.98


def test_refinement_brackets_each_located_peak_by_half_a_check_step():
    from casadi_oed.design.robust_performance import bracketing

    dense = np.linspace(0.0, 1.0, 11)
    found = bracketing(np.array([0.52, 0.98]), dense)
    np.testing.assert_allclose(found, [0.47, 0.93, 0.57, 1.0])  # clipped to the grid
    assert bracketing(np.zeros(0), dense).size == 0
    constraint = notched_constraint()
    once = LeastCostlyProblem(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500), [constraint], MASpectrum(3),
        ExcitationCost(),
    ).solve()  # fmt: skip
    check = once.checks[0]
    refined = constraint.refined(check.failing_omega, check)
    half = 0.5 * np.diff(constraint.check_grid()[:2])
    for peak in check.failing_omega:
        for omega in (peak - half, peak, peak + half):
            assert np.isclose(refined.omega, omega, rtol=0, atol=1e-12).any()


def test_refined_design_holds_between_the_check_points():
    # The independent look: J_WC/γ of the refined design on a grid 100 times the check
    # grid. The check admits 1 + 1e-6 at its points, step h apart; a function with
    # |r''| ≤ K exceeds its value at the nearer point by at most K (h/2)² / 2
    # between them (Taylor at the maximum, where r' = 0).
    constraint = notched_constraint()
    experiment = oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500)
    design = least_costly_design(experiment, [constraint], spectrum=MASpectrum(3))
    context = DesignContext.from_experiment(experiment, MASpectrum(3))
    check = constraint.check_grid()
    fine = np.linspace(check[0], check[-1], 100 * (check.size - 1) + 1)
    ratio = constraint._ratio_function(context, design.information)(fine)
    curvature = np.max(np.abs(np.diff(ratio, 2))) / (fine[1] - fine[0]) ** 2
    step = check[1] - check[0]
    assert design.passed and np.all(ratio[::100] <= 1.0 + 1e-6)
    assert ratio.max() <= 1.0 + 1e-6 + curvature * (step / 2) ** 2 / 2


def test_weighted_variance_and_power_bound_hold_after_design():
    omega = np.linspace(0.01, np.pi, 30)
    structure, theta = oed.OE(2, 2), np.array([1.0, 0.5, -1.5, 0.7])
    design = least_costly_design(
        oed.Experiment(structure, theta, 0.1, 1000, setting="open"),
        [WeightedVarianceConstraint(1.0, 0.3, omega), PowerBound("u", 50.0)],
        spectrum=MASpectrum(8),
        cost=ExcitationCost.input_power(),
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
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, controller_id=0.5),
        constraints,
        MASpectrum(4),
        ExcitationCost(),
    )
    problem.solve()
    moved = C2_THETA + np.array([0.02, -0.01])
    resolved = problem.solve(moved)
    fresh = LeastCostlyProblem(
        oed.Experiment(C2_STRUCTURE, moved, 0.1, 500, controller_id=0.5),
        [c3_constraint(factor=1.3)],
        MASpectrum(4),
        ExcitationCost(),
    ).solve()
    assert resolved.cost == pytest.approx(fresh.cost, rel=1e-5)


def test_design_round_trips_through_json(tmp_path):
    design = least_costly_design(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500), [c3_constraint()], spectrum=MASpectrum(3)
    )
    loaded = oed.Design.load(design.save(tmp_path / "design.json"))
    np.testing.assert_array_equal(loaded.coefficients, design.coefficients)
    np.testing.assert_array_equal(loaded.information, design.information)
    assert loaded.ratios == design.ratios and loaded.cost == design.cost


def assert_same_design(loaded, design):
    """Every field of two designs equal, types included."""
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
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, controller_id=controller),
        [constraint],
        spectrum=spectrum,
        cost=ExcitationCost.input_power(),
    )
    loaded = oed.Design.load(design.save(tmp_path / "design.json"))
    assert_same_design(loaded, design)
    # The reloaded design computes what the original does.
    assert loaded.induced_power("u") == design.induced_power("u")


def test_realisations_have_the_designed_spectrum():
    design = least_costly_design(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500), [c3_constraint()], spectrum=MASpectrum(5)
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
            oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500),
            [c3_constraint(factor=0.99)],
            spectrum=MASpectrum(3),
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
            oed.Experiment(oed.OE(2, 2), [1.0, 0.5, -1.5, 0.7], 0.1, 500, setting="open"),
            [ApplicationConstraint(np.eye(4), 1.0)],
            spectrum=MultisineSpectrum([0.5]),
        )
    assert caught.value.directions.shape == (4, 2)


def test_power_bound_too_tight_is_infeasible():
    with pytest.raises(InfeasibleDesignError, match="power of r"):
        least_costly_design(
            oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, setting="open"),
            [c3_constraint(), PowerBound("r", 0.01)],
            spectrum=MASpectrum(3),
        )


def test_solver_failure_raises_solver_error_with_its_status(monkeypatch):
    problem = LeastCostlyProblem(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500),
        [c3_constraint()],
        MASpectrum(2),
        ExcitationCost(),
    )
    monkeypatch.setattr(problem, "_solve_with_fallback", lambda: ("user_limit", "CLARABEL"))
    with pytest.raises(SolverError) as caught:
        problem.solve()
    assert caught.value.status == "user_limit" and caught.value.solver == "CLARABEL"


# -- Monte Carlo -------------------------------------------------------------------------


@pytest.mark.slow
def test_monte_carlo_validation_on_the_identified_ellipsoid():
    """The default design validates on U(θ̂) in at least α − 3 s.e. of the runs.

    Run count: the threshold is α − 3 binomial standard errors of the run count
    (0.95 − 0.046 at 200 runs), lower for fewer runs, so the 200 runs are kept.
    """
    # The *default* design (radius factor 2) validates on the
    # identified ellipsoid U(θ̂) whenever it contains θ0. Closed loop with C_id = 0.5;
    # design for |T| ≤ 1.05 |T(θ0)|. Pass fraction must be ≥ α − 3 binomial standard
    # errors over 200 runs.
    omega = np.linspace(1e-3, np.pi, 40)
    g, _ = C2_STRUCTURE.freqresp(C2_THETA, omega)
    bound = 1.05 * np.abs(g / (1 + g))
    constraint = RobustPerformanceConstraint(ComplementarySensitivity(), 1.0, bound, omega)
    assert constraint.radius_factor == 2.0
    controller_id = 0.5
    design = least_costly_design(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, controller_id=controller_id),
        [constraint],
        spectrum=MASpectrum(5),
    )
    plant = oed.Plant(C2_STRUCTURE, C2_THETA, 0.1)
    rng = np.random.default_rng(7)
    runs, passed = 200, 0
    for _ in range(runs):
        data = oed.simulate(plant, design.realize(rng=rng), controller=controller_id, rng=rng)
        ellipsoid = oed.identify(C2_STRUCTURE, data).ellipsoid(0.95)
        worst = worst_case_performance(
            oed.UncertaintyRegion(ellipsoid, C2_STRUCTURE), 1.0, omega, ComplementarySensitivity()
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
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, setting="open"),
        [
            RobustPerformanceConstraint(
                RelativeModelError(weight=1.0), 1.0, 0.1, omega, radius_factor=SEED_RADIUS_FACTOR
            )
        ],
        spectrum=MASpectrum(5),
        cost=ExcitationCost.input_power(),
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
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, controller_id=0.5, setting="stealth"),
        [RobustPerformanceConstraint(ComplementarySensitivity(), 1.0, 0.6, omega)],
        spectrum=MASpectrum(5),
    )
    direct = information_matrix(
        oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, controller_id=0.5, setting="stealth"),
        lambda w: design.spectrum(w),
    )
    np.testing.assert_allclose(design.information, direct, rtol=1e-9)
    assert design.passed


# -- weights and bounds where the check and the refinement look -----
def _landau():
    import control

    from casadi_oed.cases import landau, landau_controller

    structure, theta, controller = oed.ARX(na=4, nb=2, nk=3), landau().theta0, landau_controller()
    plant = structure.transfer_functions(theta)[0]
    return (
        structure,
        theta,
        controller,
        control.minreal(controller / (1 + plant * controller), verbose=False),
    )


def test_frequency_bound_forms():
    from casadi_oed.design.grid import FrequencyBound
    from casadi_oed.measures import weight_response

    weight = _landau()[3]
    grid = np.linspace(1e-3, np.pi, 40)
    # A transfer function is exact anywhere, e.g. at the resonance 0.394 where |T/G0| dips.
    exact = FrequencyBound(weight, grid, "weight")
    at = np.array([0.394, 1.4817])
    np.testing.assert_allclose(exact.on(at), np.abs(weight_response(weight, at)), rtol=1e-14)
    # (0.0482 exact against 0.0728 interpolated linearly from the 40 grid values.)
    assert exact.on(at)[0] < 0.7 * np.interp(0.394, grid, exact.on(grid))
    # Values: log-log interpolation, exact on the grid, between neighbours in between.
    values = FrequencyBound(exact.on(grid), grid, "weight")
    np.testing.assert_allclose(values.on(grid), exact.on(grid), rtol=1e-13)
    middle = 0.5 * (grid[:-1] + grid[1:])
    low = np.minimum(exact.on(grid[:-1]), exact.on(grid[1:]))
    high = np.maximum(exact.on(grid[:-1]), exact.on(grid[1:]))
    assert np.all(
        (values.on(middle) >= low * (1 - 1e-12)) & (values.on(middle) <= high * (1 + 1e-12))
    )
    # Relative to a nominal: γ = 1.1 J0 on the grid is 1.1 J0 everywhere.
    nominal = lambda w: np.abs(weight_response(weight, w))  # noqa: E731
    relative = FrequencyBound(1.1 * nominal(grid), grid, "gamma")
    np.testing.assert_allclose(relative.on(middle, nominal), 1.1 * nominal(middle), rtol=1e-12)
    callable_bound = FrequencyBound(lambda w: 2.0 + np.cos(w), grid, "gamma")
    np.testing.assert_allclose(callable_bound.on(middle), 2.0 + np.cos(middle), rtol=1e-15)
    with pytest.raises(oed.InputError, match="gamma must be finite and > 0"):
        FrequencyBound(lambda w: np.cos(w), grid, "gamma")


def test_transfer_function_weight_is_exact_between_grid_points_case_c1():
    # Landau closed loop, W = T0/G0 = C/(1 + G0 C) (|W| dips at the resonance).
    # Interpolating W linearly between the 40 grid points overestimated it near 0.394
    # and the design over-paid 2.4x (cost 224.8, exact margin 0.649). With W exact the
    # design is tight: its exact margin, computed here on 20000 frequencies, is 1.
    from casadi_oed.measures import weight_response

    structure, theta, controller, weight = _landau()
    omega = np.linspace(1e-3, np.pi, 40)
    constraint = WeightedVarianceConstraint(weight, 0.1, omega)
    design = least_costly_design(
        oed.Experiment(structure, theta, 0.1, 500, controller_id=controller),
        [constraint],
        spectrum=MASpectrum(1),
    )
    fine = np.linspace(1e-3, np.pi, 20000)
    gradient, _ = structure.gradients(theta, fine)
    variance = np.einsum(
        "wi,ij,wj->w", gradient.conj(), np.linalg.inv(design.information), gradient
    ).real
    exact = np.sqrt(np.max(np.abs(weight_response(weight, fine)) ** 2 * variance)) / 0.1
    assert design.passed and 0.999 <= exact <= 1.0 + 1e-4
    assert design.ratios["weighted variance"] == pytest.approx(exact, rel=1e-4)
    # The refined constraint still holds the transfer function, not grid values.
    assert constraint.add_frequencies(np.array([0.394])).weight is weight


def test_per_frequency_gamma_refinement_is_neither_infeasible_nor_chasing_case_c1():
    # γ(ω) = 1.1 |S(θ_init)| on 60 frequencies: refinement adds ω ≈ 0.01, where linear
    # interpolation put γ below the nominal |S| and raised InfeasibleDesignError for a
    # frequency the user never gave. Relative to the nominal, γ is 1.1|S| there too.
    from casadi_oed.measures import weight_response

    structure, theta, controller, _ = _landau()

    def nominal(w, which):
        g, _ = structure.freqresp(theta, w)
        c = weight_response(controller, w)
        return np.abs(1 / (1 + g * c)) if which == "S" else np.abs(g * c / (1 + g * c))

    omega = np.linspace(1e-3, np.pi, 60)
    sensitivity = RobustPerformanceConstraint(
        oed.Sensitivity(), controller, 1.1 * nominal(omega, "S"), omega
    )
    design = least_costly_design(
        oed.Experiment(structure, theta, 0.1, 500, controller_id=controller),
        [sensitivity],
        spectrum=MASpectrum(10),
    )
    assert design.passed
    # The exact requirement holds on a fine independent grid, including those gaps.
    fine = np.union1d(np.geomspace(1e-3, 0.2, 400), np.linspace(1e-3, np.pi, 2000))
    worst = worst_case_performance(
        oed.UncertaintyRegion(design.ellipsoid(0.95), structure),
        controller,
        fine,
        measure=oed.Sensitivity(),
    )
    assert np.max(worst.value / (1.1 * nominal(fine, "S"))) <= 1.0 + 1e-3
    # A smooth requirement (1.1 |T0| on 100 frequencies, MA(30), σ² = 0.05): the
    # refined design costs at most 1.2x the grid design (it was 1.16x, 191.2/47.97 in
    # the variant, from chasing interpolation artefacts).
    omega = np.linspace(1e-3, np.pi, 100)
    complementary = RobustPerformanceConstraint(
        ComplementarySensitivity(), controller, 1.1 * nominal(omega, "T"), omega
    )
    args = (oed.Experiment(structure, theta, 0.05, 500, controller_id=controller), [complementary])
    grid_only = LeastCostlyProblem(*args, MASpectrum(30), ExcitationCost()).solve()
    refined = least_costly_design(*args, spectrum=MASpectrum(30))
    assert refined.passed and grid_only.cost <= refined.cost <= 1.02 * grid_only.cost


def test_vector_gamma_below_nominal_names_the_frequency_and_the_gamma_needed():
    omega = np.linspace(1e-3, np.pi, 40)
    g, _ = C2_STRUCTURE.freqresp(C2_THETA, omega)
    gamma = 1.05 * np.abs(g / (1 + g))
    gamma[7] = 0.9 * np.abs(g / (1 + g))[7]
    constraint = RobustPerformanceConstraint(ComplementarySensitivity(), 1.0, gamma, omega)
    with pytest.raises(InfeasibleDesignError) as caught:
        least_costly_design(
            oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500), [constraint], spectrum=MASpectrum(3)
        )
    message = str(caught.value)
    assert f"omega = {omega[7]:.6g}" in message and "a frequency of the given grid" in message
    assert f"gamma(omega) > {np.abs(g / (1 + g))[7]:.6g} is needed there" in message
