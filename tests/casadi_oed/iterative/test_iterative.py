"""Iterative model/controller improvement, Bombois (2013), chapter 9: cost (9.7)–(9.9), problem
(9.12),
the scheme with and without the receding-horizon redesign."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.design import ExcitationCost
from casadi_oed.errors import InfeasibleDesignError, InputError
from casadi_oed.iterative import (
    IntervalPlanner,
    IterativeSettings,
    ModellingErrorCost,
    PIDRule,
    iterative_design,
    modelling_error,
    realize_excitation,
    run_iterative,
    smallest_gamma,
)
from casadi_oed.iterative.planner import SILENT
from casadi_oed.uncertainty import chi2_quantile

from .rules_for_tests import FIRST_ORDER, THETA0, VARIANCE, PolePlacementPI

RULE = PolePlacementPI()


@pytest.fixture(scope="module")
def initial() -> oed.Estimate:
    """M_1 from 200 closed-loop samples under C(G0)."""
    plant = oed.Plant(FIRST_ORDER, THETA0, VARIANCE)
    rng = np.random.default_rng(3)
    data = oed.simulate(
        plant,
        0.3 * rng.standard_normal(200),
        controller=RULE.controller(FIRST_ORDER, THETA0),
        rng=rng,
    )
    return oed.identify(FIRST_ORDER, data)


@pytest.fixture(scope="module")
def cost(initial: oed.Estimate) -> ModellingErrorCost:
    return ModellingErrorCost(FIRST_ORDER, initial.theta, initial.noise_variance, RULE)


def _design(initial, cost, t_max_factor=1.2, n=4, updates="every", beta=1.0):
    g1 = smallest_gamma(initial.information, cost.hessian, 0.95)
    settings = IterativeSettings(n, 500, t_max_factor * g1, cost=ExcitationCost(beta_y=beta))
    controller = RULE.controller(FIRST_ORDER, initial.theta)
    plan = iterative_design(
        FIRST_ORDER,
        initial.theta,
        initial.information,
        initial.noise_variance,
        controller,
        cost.hessian,
        settings,
        updates=updates,
    )
    return plan, g1, settings


# -- the rule and the cost (9.7)–(9.9) -------------------------------------------------------
def test_gain_jacobian_by_differences_matches_the_closed_form():
    _, jacobian = RULE.gain_jacobian(FIRST_ORDER, THETA0)
    np.testing.assert_allclose(jacobian, RULE.analytic_jacobian(THETA0), rtol=1e-5, atol=1e-9)


def test_modelling_error_matches_the_impulse_response_energy():
    # Two static-gain controllers on G0: S_k = F/(F + k B), V = σ² Σ h_t², h = H0 (S1 − S2).
    plant = oed.Plant(FIRST_ORDER, THETA0, VARIANCE)
    f, b, d = np.array([1.0, -0.7]), np.array([0.0, 0.36]), np.array([1.0, -0.5])
    impulse = np.zeros(4000)
    impulse[0] = 1.0
    responses = [lfilter(f, f + gain * b, lfilter([1.0], d, impulse)) for gain in (0.8, 1.5)]
    expected = VARIANCE * float(np.sum((responses[0] - responses[1]) ** 2))
    value = modelling_error(plant, ([0.8], [1.0]), ([1.5], [1.0]))
    assert value == pytest.approx(expected, rel=1e-9)
    assert modelling_error(plant, ([0.8], [1.0]), ([0.8], [1.0])) == 0.0


def test_hessian_matches_central_differences_of_the_cost(cost):
    theta, k, h = cost.theta_hat, FIRST_ORDER.n_params, 1e-3
    assert cost.exact(theta) == 0.0
    np.testing.assert_allclose(np.array(cost.function(theta)[1]).ravel(), 0.0, atol=1e-12)
    differences = np.zeros((k, k))
    for i in range(k):
        for j in range(k):
            ei, ej = h * np.eye(k)[i], h * np.eye(k)[j]
            differences[i, j] = (
                cost.exact(theta + ei + ej)
                - cost.exact(theta + ei - ej)
                - cost.exact(theta - ei + ej)
                + cost.exact(theta - ei - ej)
            ) / (4 * h * h)
    hessian = cost.hessian
    scale = np.abs(hessian).max()
    np.testing.assert_allclose(hessian, differences, atol=1e-4 * scale)
    # C(·) ignores the noise model: d1 has a zero row, V'' is PSD and singular.
    np.testing.assert_allclose(hessian[1], 0.0, atol=1e-12 * scale)
    assert np.linalg.eigvalsh(hessian).min() > -1e-12 * scale


@pytest.mark.slow
def test_hessian_of_the_pid_rule_on_the_landau_loop():
    """The PID rule (Nelder–Mead minimax) on case D1: V'' against second differences of
    V along random directions. The rule has a kink at θ̂ (its one-sided slopes differ by
    ~10 %, measured), so agreement is to 15 %, not to truncation error."""
    from casadi_oed.cases.lifetime import lifetime_case_d1

    case = lifetime_case_d1()
    rule = PIDRule(start=(0.719, -1.535, 0.873))
    cost = ModellingErrorCost(case.structure, case.theta_com, 0.1, rule)
    rng = np.random.default_rng(0)
    for _ in range(3):
        v = rng.standard_normal(case.structure.n_params)
        v /= np.linalg.norm(v)
        h = 1e-3
        second = (cost.exact(case.theta_com + h * v) + cost.exact(case.theta_com - h * v)) / h**2
        assert v @ cost.hessian @ v == pytest.approx(second, rel=0.15)


# -- problem (9.12) ---------------------------------------------------------------------------
def test_one_interval_is_the_smallest_gamma_of_the_current_model(initial, cost):
    plan, g1, _ = _design(initial, cost, t_max_factor=2.0, n=1)
    largest = eigh(cost.hessian, initial.information, eigvals_only=True).max()
    expected = 0.5 * chi2_quantile(0.95, 3) * largest
    assert g1 == pytest.approx(expected, rel=1e-9)
    assert plan.gamma[0] == pytest.approx(expected, rel=1e-5)
    assert plan.spectra[0].power < 1e-6  # no later interval profits from excitation


def test_without_binding_t_max_all_excitation_is_in_the_first_interval(initial, cost):
    plan, _, _ = _design(initial, cost, t_max_factor=10.0)
    powers = np.array([s.power for s in plan.spectra])
    assert powers[0] > 0.01
    assert np.all(powers[1:] < 1e-4 * powers[0])


def test_binding_t_max_spreads_the_excitation_and_holds(initial, cost):
    plan, _, _ = _design(initial, cost, t_max_factor=1.2)
    powers = np.array([s.power for s in plan.spectra])
    assert plan.interval_cost[0] == pytest.approx(plan.t_max[0], rel=1e-5)
    assert powers[1] > 0.1 * powers[0]
    assert np.all(plan.interval_cost <= plan.t_max * (1 + 1e-6))


def test_designed_information_checked_with_the_information_matrix(initial, cost):
    plan, _, settings = _design(initial, cost)
    controller = RULE.controller(FIRST_ORDER, initial.theta)
    information = initial.information.copy()
    for i in range(settings.n_intervals):
        np.testing.assert_allclose(plan.information[i], information, rtol=1e-6)
        assert smallest_gamma(information, cost.hessian, 0.95) <= plan.gamma[i] * (1 + 1e-5)
        information = information + oed.information_matrix(
            oed.Experiment(
                FIRST_ORDER,
                initial.theta,
                initial.noise_variance,
                settings.n_samples,
                controller_id=controller,
            ),
            plan.spectra[i],
        )


def test_iterative_design_beats_identify_once(initial, cost):
    every, _, _ = _design(initial, cost)
    once, _, _ = _design(initial, cost, updates="once")
    assert np.all([s.power < 1e-9 for s in once.spectra[1:]])
    np.testing.assert_allclose(once.gamma[1:], once.gamma[1])
    assert every.total_cost < 0.97 * once.total_cost


def test_infeasible_t_max_names_the_smallest_feasible_one(initial, cost):
    g1 = smallest_gamma(initial.information, cost.hessian, 0.95)
    with pytest.raises(InfeasibleDesignError, match="t_max=") as error:
        _design(initial, cost, t_max_factor=0.5)
    assert error.value.best_gamma == pytest.approx(g1, rel=1e-4)
    plan, _, _ = _design(initial, cost, t_max_factor=1.001)
    assert plan.interval_cost[0] <= 1.001 * g1 * (1 + 1e-6)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t_max": (1.0, 2.0)}, "one per interval"),
        ({"t_max": -1.0}, "t_max must be > 0"),
        ({"n_intervals": 0}, "n_intervals must be a positive integer"),
    ],
)
def test_settings_are_validated(kwargs, match):
    values = {"n_intervals": 3, "n_samples": 100, "t_max": 1.0, **kwargs}
    with pytest.raises(InputError, match=match):
        IterativeSettings(**values)


# -- the scheme --------------------------------------------------------------------------------
@pytest.mark.slow
def test_scheme_runs_the_redesign_and_the_baseline_keeps_its_controller(initial, cost):
    """Paired runs (same seeds) of the scheme with the receding-horizon redesign and of
    "identify once, then control". Asserted: one plan per interval with the redesign,
    every plan's designed Σ T below the baseline's, the baseline's controller fixed
    after interval 1, each true T_i within T_max (V_i ≤ γ_i holds here, α = 0.95).

    Measured and NOT asserted (benchmarks/bench_iterative.py d2, benchmarks/README.md):
    on this first-order plant with Bombois (2013)'s objective (9.12) the *true* Σ T_i of the
    scheme is above the baseline's (40 paired seeds, β_y = 1: +33 % without, +48 % with
    the redesign): γ_i is the α-quantile bound χ²_α(k) λ_max(P_i V'')/2, ≈ 7× the mean
    V_i here, so (9.12) buys excitation (Σ J 0.0030 against the baseline's 0.0015) whose
    modelling-error gain the true system repays ~20× less. objective="expected" prices
    V_i at its mean (test_expected_objective_minimises_the_mean_modelling_error)."""
    plant = oed.Plant(FIRST_ORDER, THETA0, VARIANCE)
    g1 = smallest_gamma(initial.information, cost.hessian, 0.95)
    settings = IterativeSettings(4, 500, 1.2 * g1, cost=ExcitationCost(beta_y=0.1))
    for seed in range(2):
        every = run_iterative(plant, initial, RULE, settings, rng=seed)
        once = run_iterative(plant, initial, RULE, settings, updates="once", rng=seed)
        assert len(every.plans) == 4 and len(once.plans) == 1
        assert every.predicted_cost < once.predicted_cost
        assert np.ptp([r.gains for r in once.intervals[1:]], axis=0).max() == 0.0
        assert np.ptp([r.gains for r in every.intervals[1:]], axis=0).max() > 0.0
        for record in every.intervals:
            assert record.modelling_error <= record.designed_gamma
            assert record.cost <= settings.t_max_values[0]


def test_expected_objective_minimises_the_mean_modelling_error(initial, cost):
    """objective="expected": the same constraints, Σ ½ tr(P_i V'') + J_ri minimised. Each
    plan is optimal for its own objective over the same feasible set (checked both ways),
    and expected_error is ½ tr(P_i V'') of the recomputed P_i."""
    bound, g1, _ = _design(initial, cost)
    expected_settings = IterativeSettings(
        4, 500, 1.2 * g1, cost=ExcitationCost(beta_y=1.0), objective="expected"
    )
    expected = iterative_design(
        FIRST_ORDER,
        initial.theta,
        initial.information,
        initial.noise_variance,
        RULE.controller(FIRST_ORDER, initial.theta),
        cost.hessian,
        expected_settings,
    )
    assert expected.objective == "expected" and bound.objective == "bound"
    assert expected.expected_cost <= bound.expected_cost * (1 + 1e-5)
    assert bound.total_cost <= expected.total_cost * (1 + 1e-5)
    for plan in (bound, expected):
        means = [0.5 * np.trace(np.linalg.solve(p, cost.hessian)) for p in plan.information]
        np.testing.assert_allclose(plan.expected_error, means, rtol=1e-9)
        # E V_i ≤ γ_i: the bound is χ²_α(k) λ_max / tr times the mean (≥ 1 here).
        assert np.all(plan.expected_error < plan.gamma)
    np.testing.assert_allclose(expected.gamma, expected.smallest_gamma)
    with pytest.raises(InputError, match="objective must be one of"):
        IterativeSettings(4, 500, 1.0, objective="mean")


def test_run_raises_the_infeasible_t_max_error(initial, cost):
    g1 = smallest_gamma(initial.information, cost.hessian, 0.95)
    plant = oed.Plant(FIRST_ORDER, THETA0, VARIANCE)
    settings = IterativeSettings(2, 200, 0.5 * g1)
    with pytest.raises(InfeasibleDesignError, match=r"t_max=.* is infeasible") as error:
        run_iterative(plant, initial, RULE, settings, rng=0, initial_cost=cost)
    assert error.value.best_gamma == pytest.approx(g1, rel=1e-4)
    with pytest.raises(InputError, match="initial_cost must be the ModellingErrorCost"):
        run_iterative(plant, initial, PolePlacementPI(0.5), settings, rng=0, initial_cost=cost)


def test_measured_costs_agree_with_the_true_costs_and_validation_is_per_interval(initial, cost):
    """Two ways to the interval cost (9.6): V_i, J_ri on G0 by quadrature and V̂_i, Ĵ_ri
    measured on the simulated plant with the interval's noise. Paired over 12 seeds,
    their mean difference is within 4 standard errors of zero (the s.e. from the
    sample). The validation of C(M_i) over D_i: interval 1 is validate_controller on
    U_1 itself; "identify once" keeps M_2, so D_2 = D_3."""
    plant = oed.Plant(FIRST_ORDER, THETA0, VARIANCE)
    g1 = smallest_gamma(initial.information, cost.hessian, 0.95)
    settings = IterativeSettings(3, 2000, 1.2 * g1)
    measure = oed.FourBlock(left=(0.3, 0.3), right=(1.0, 1.0))
    omega = np.linspace(0.01, np.pi, 40)
    dv, dj = [], []
    for seed in range(12):
        run = run_iterative(
            plant,
            initial,
            RULE,
            settings,
            updates="once",
            rng=seed,
            initial_cost=cost,
            measure=measure,
            omega=omega,
        )
        first, second, third = run.intervals
        assert first.excitation_cost > 0 and first.measured_excitation_cost > 0
        assert second.excitation_cost == 0.0 and second.measured_excitation_cost == 0.0
        assert third.validation == second.validation
        dv.append(sum(r.measured_modelling_error - r.modelling_error for r in run.intervals))
        dj.append(first.measured_excitation_cost - first.excitation_cost)
    assert run.measured_cost == pytest.approx(sum(r.measured_cost for r in run.intervals))
    for differences in (np.array(dv), np.array(dj)):
        standard_error = differences.std(ddof=1) / np.sqrt(differences.size)
        assert abs(differences.mean()) < 4 * standard_error
    report = oed.validate_controller(
        oed.UncertaintyRegion(initial.ellipsoid(0.95), FIRST_ORDER),
        RULE.controller(FIRST_ORDER, initial.theta),
        omega,
        1.0,
        measure,
    )
    assert first.validation == {
        "worst_ratio": pytest.approx(report.worst_ratio, rel=1e-12),
        "stable": report.stable,
        "passed": report.passed,
    }


def test_interval_planner_keeps_the_plan_or_redesigns_on_the_tail(initial, cost):
    """The planner shared by run_iterative and run_iterative_mpc: without the redesign the
    plan of interval 1 is applied interval by interval; with it, interval i gets the first
    spectrum of a plan over intervals i..n (n − i + 1 spectra); an excited interval's r is
    the realisation of that spectrum with the same generator state, a silent one is None."""
    g1 = smallest_gamma(initial.information, cost.hessian, 0.95)
    settings = IterativeSettings(3, 500, 1.2 * g1, cost=ExcitationCost(beta_y=0.1))
    common = (FIRST_ORDER, RULE, settings, initial.noise_variance, cost)
    fixed = IntervalPlanner(*common, redesign=False, updates="every")
    receding = IntervalPlanner(*common, redesign=True, updates="every")
    for i in range(3):
        index, spectrum, r = fixed.excitation(i, initial, np.random.default_rng(i))
        assert index == i and spectrum is fixed.plans[0].spectra[i]
        index, spectrum, r = receding.excitation(i, initial, np.random.default_rng(i))
        assert index == 0 and len(receding.plans[-1].spectra) == 3 - i
        if spectrum.power <= SILENT * initial.noise_variance:
            assert r is None
        else:
            expected = realize_excitation(spectrum, 500, np.random.default_rng(i))
            assert np.array_equal(r, expected)
    assert len(fixed.plans) == 1 and len(receding.plans) == 3
    assert fixed.plans[0].spectra[0].power > SILENT * initial.noise_variance
    given = IntervalPlanner(*common, redesign=False, updates="every", plan=fixed.plans[0])
    assert given.excitation(0, initial, np.random.default_rng(0))[1] is fixed.plans[0].spectra[0]
    assert given.plans == [fixed.plans[0]]
