"""Diagnosis (Bombois (2013) §8.2): D_adm (Definition 1), the rule (8.3), its rates (8.4)–(8.5).

Cases D1 (Landau loop) and D2 (first-order plant) of
``casadi_oed/cases/lifetime.py``: the project's own, Bombois (2013)'s examples being
unpublished.
"""

import numpy as np
import pytest
from scipy import stats

import casadi_oed as oed
from casadi_oed.cases.lifetime import lifetime_case_d1, lifetime_case_d2
from casadi_oed.diagnosis import (
    AdmissibleSet,
    EmptyAdmissibleSetError,
    diagnose,
    diagnosis_rate,
    predicted_rate,
    two_scenario_initialisation,
)

CASES = {"D1": lifetime_case_d1, "D2": lifetime_case_d2}
#: White r_det variance per case: predicted rates about 0.98 / 0.04 (N = 2000).
EXCITATION_VARIANCE = {"D1": 0.1, "D2": 1.0}
N = 2000
ALPHA = 0.9  # α0 = α1
N_RUNS = 200


def _admissible(case):
    return AdmissibleSet(case.structure, case.controller, case.measure)


@pytest.mark.parametrize("name", CASES)
def test_case_performance_matches_the_svd_of_the_four_block_matrix(name):
    case = CASES[name]()
    admissible = _admissible(case)
    omega = np.linspace(1e-3, np.pi, 40001)
    for theta, inside in (
        (case.theta_com, True),
        (case.plant_change.theta, False),
        (case.disturbance_change.theta, True),
    ):
        plant, _ = case.structure.freqresp(theta, omega)
        direct = case.measure.evaluate(plant, case.controller, omega).max()  # SVD of (6.11)
        assert admissible.performance(theta) == pytest.approx(direct, rel=1e-4)
        assert admissible.contains(theta) is inside
    # "near the boundary": both changes within 10 % of J = 1.
    assert 0.9 < admissible.performance(case.disturbance_change.theta) < 1.0
    assert 1.0 < admissible.performance(case.plant_change.theta) < 1.1


def test_empty_admissible_set_is_refused_with_the_bound():
    # Unit four-block weights: σ_max(T) >= 1 for every G (Cauchy–Schwarz), so J < 1 is impossible.
    case = lifetime_case_d1()
    with pytest.raises(EmptyAdmissibleSetError, match=r"D_adm\(C\) is empty.*threshold = 1"):
        AdmissibleSet(case.structure, case.controller, oed.FourBlock())
    # The bound is exact: plants reach it; random plant values never go below it.
    loose = AdmissibleSet(case.structure, case.controller, oed.FourBlock(), threshold=10.0)
    assert np.allclose(loose.lower_bound(), 1.0)
    rng = np.random.default_rng(0)
    omega = loose.omega[::50]
    values = rng.standard_normal((200, omega.size)) + 1j * rng.standard_normal((200, omega.size))
    measured = np.array([oed.FourBlock().evaluate(g, case.controller, omega) for g in values])
    assert measured.min() >= 1.0 - 1e-9


def test_decision_reliability_sampling_is_above_its_guaranteed_bound():
    case = lifetime_case_d1()
    admissible = _admissible(case)
    rng = np.random.default_rng(5)
    r = np.sqrt(EXCITATION_VARIANCE["D1"]) * rng.standard_normal(N)
    data = oed.simulate(case.plant_change, r, controller=case.controller, rng=rng)
    result = diagnose(data, admissible, theta_init=case.theta_com, with_reliability=True, rng=1)
    reliability = result.reliability
    assert (
        result.hypothesis == reliability.hypothesis == ("H1" if result.performance >= 1 else "H0")
    )
    # The ellipsoid is one subset of the side: its probability bounds the sampled one.
    errors = 3 * np.sqrt(reliability.sampled * (1 - reliability.sampled) / 2000) + 1 / 2000
    assert reliability.guaranteed <= reliability.sampled + errors
    assert 0 < reliability.radius
    # A larger ellipsoid crosses the boundary: some plant of it is on the other side.
    ellipsoid = oed.Ellipsoid(
        result.estimate.theta, result.estimate.information, (1.2 * reliability.radius) ** 2
    )
    assert not admissible._one_side(ellipsoid, reliability.hypothesis)


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("change", ["plant_change", "disturbance_change"])
def test_monte_carlo_rates_meet_alpha_and_the_asymptotic_prediction(name, change):
    """Monte Carlo rates of (8.4)/(8.5) against α and the asymptotic prediction.

    Run count: both bounds are 3 binomial standard errors of the N_RUNS-run rate
    (3·√(0.9·0.1/200) = 0.064 around α), so they widen as the count falls: a
    smaller count would loosen them, and N_RUNS = 200 is kept.
    """
    case = CASES[name]()
    admissible = _admissible(case)
    plant = getattr(case, change)
    variance = EXCITATION_VARIANCE[name]
    mc = diagnosis_rate(
        plant, admissible, lambda rng: np.sqrt(variance) * rng.standard_normal(N), N_RUNS, seed=11
    )
    information = oed.information_matrix(
        oed.Experiment(
            plant.structure, plant.theta, plant.noise_variance, N, controller_id=case.controller
        ),
        variance,
    )
    asymptotic = predicted_rate(admissible, plant.theta, information, 20000, rng=2)
    # Two paths: Monte Carlo of (8.4)/(8.5) against θ̂ ~ N(θ0, I(θ0, Φ)⁻¹).
    tolerance = 3 * np.hypot(mc.standard_error, asymptotic.standard_error)
    assert abs(mc.rate - asymptotic.rate) <= tolerance
    if change == "plant_change":  # detection rate ≥ α1
        assert mc.rate >= ALPHA - 3 * np.sqrt(ALPHA * (1 - ALPHA) / N_RUNS)
    else:  # false-alarm rate ≤ 1 − α0
        assert mc.rate <= (1 - ALPHA) + 3 * np.sqrt(ALPHA * (1 - ALPHA) / N_RUNS)


def test_routine_data_alone_do_not_reach_the_detection_level_on_d2():
    # Without excitation the feedback noise still informs the model (closed loop),
    # but not enough: the designed/white r_det is what buys the rates above.
    case = lifetime_case_d2()
    admissible = _admissible(case)
    plant = case.plant_change
    information = oed.information_matrix(
        oed.Experiment(
            plant.structure, plant.theta, plant.noise_variance, N, controller_id=case.controller
        ),
        1e-12,
    )
    assert predicted_rate(admissible, plant.theta, information, 20000, rng=3).rate < ALPHA


def _routine(plant, controller, seed, n=4000):
    return oed.simulate(plant, np.zeros(n), controller=controller, rng=seed)


def test_two_scenario_initialisation_recovers_the_changed_part():
    case = lifetime_case_d1()
    # Plant change: θ_H1 (H fixed, G re-estimated) is consistent with the true G.
    scenarios = two_scenario_initialisation(
        case.structure, _routine(case.plant_change, case.controller, 1), case.theta_com
    )
    free = scenarios.h1.free
    offset = scenarios.theta_h1[free] - case.plant_change.theta[free]
    distance = offset @ np.linalg.solve(scenarios.h1.covariance, offset)
    assert distance <= stats.chi2.ppf(0.999, free.sum())
    assert np.array_equal(scenarios.theta_h1[~free], case.theta_com[~free])
    assert np.array_equal(scenarios.theta_h0[free], case.theta_com[free])
    # Disturbance change: θ_H0 (G fixed, H re-estimated) finds d1 = −0.9 and σ² = 0.2.
    scenarios = two_scenario_initialisation(
        case.structure, _routine(case.disturbance_change, case.controller, 2), case.theta_com
    )
    noise = scenarios.h0.free
    offset = scenarios.theta_h0[noise] - case.disturbance_change.theta[noise]
    assert offset @ np.linalg.solve(scenarios.h0.covariance, offset) <= stats.chi2.ppf(0.999, 1)
    # σ̂² is off only by the (small) plant change inside D_adm that G_com ignores.
    assert scenarios.h0.noise_variance == pytest.approx(0.2, rel=0.15)


def test_two_scenario_initialisation_needs_independent_g_and_h():
    plant = oed.Plant(oed.ARX(2, 1, 1), [-1.2, 0.5, 0.3], 0.1)
    data = oed.simulate(plant, np.zeros(500), controller=0.5, rng=0)
    with pytest.raises(oed.InputTypeError, match="Box–Jenkins"):
        two_scenario_initialisation(oed.ARX(2, 1, 1), data, plant.theta)
