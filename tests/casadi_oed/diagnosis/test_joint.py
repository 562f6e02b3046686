"""Joint diagnosis + re-identification design (8.16) on p.case D1 (the Landau loop).

The two-scenario initialisation (footnote 7) from routine data of the changed
plant gives θ_H0, θ_H1; the design is compared with the two experiments designed
one after the other, and its r_det is checked by Monte Carlo on the true systems.
"""

from types import SimpleNamespace

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.cases.lifetime import lifetime_case_d1
from casadi_oed.control_design import pid_for_model
from casadi_oed.diagnosis import (
    AdmissibleSet,
    JointOptions,
    JointSettings,
    diagnosis_rate,
    joint_design,
    predicted_rate,
    separate_designs,
    two_scenario_initialisation,
)

N = 2000
BETA = 10.0
ALPHA = 0.9
N_RUNS = 200


def scenario_experiments(admissible, theta_h0, theta_h1, variance_h0, variance_h1, n_samples):
    """(admissible, h0, h1): both scenarios as experiments in the loop [C_com G0]."""
    structure, controller = admissible.structure, admissible.controller
    return (
        admissible,
        oed.Experiment(structure, theta_h0, variance_h0, n_samples, controller_id=controller),
        oed.Experiment(structure, theta_h1, variance_h1, n_samples, controller_id=controller),
    )


@pytest.fixture(scope="module")
def problem():
    p = SimpleNamespace()
    p.case = lifetime_case_d1()
    p.admissible = AdmissibleSet(p.case.structure, p.case.controller, p.case.measure)
    routine = oed.simulate(
        p.case.plant_change,
        np.zeros(4000),
        controller=p.case.controller,
        rng=np.random.default_rng(3),
    )
    p.scenarios = two_scenario_initialisation(p.case.structure, routine, p.case.theta_com)
    p.new_controller = pid_for_model(p.case.structure, p.scenarios.theta_h1)
    p.arguments = scenario_experiments(
        p.admissible,
        p.scenarios.theta_h0,
        p.scenarios.theta_h1,
        p.scenarios.h0.noise_variance,
        p.scenarios.h1.noise_variance,
        N,
    )
    options = JointOptions(n_candidates=5)
    p.joint = joint_design(*p.arguments, BETA, p.new_controller, options=options)
    p.separate = separate_designs(*p.arguments, BETA, p.new_controller, options=options)
    return p


@pytest.mark.slow
def test_joint_design_is_not_worse_than_separate_designs(problem):
    p = problem
    assert p.joint.passed and p.separate.passed
    # The two-stage solution is feasible for (8.16): the p.joint optimum cannot cost more.
    assert p.joint.total_cost <= p.separate.total_cost * (1 + 1e-6)
    assert p.joint.cost_diagnosis_h0 <= BETA * (1 + 1e-6)
    # Recomputed independently: the costs are the output powers of y_r = G S r at θ_H1.
    for spectrum, cost in (
        (p.joint.diagnosis, p.joint.cost_diagnosis),
        (p.joint.reidentification, p.joint.cost_reidentification),
    ):
        omega = np.linspace(-np.pi, np.pi, 1 << 14, endpoint=False)
        plant, _ = p.case.structure.freqresp(p.scenarios.theta_h1, np.abs(omega))
        from casadi_oed.information import loop_responses

        sensitivity, _ = loop_responses(plant, p.case.controller, np.abs(omega))
        power = np.mean(np.abs(plant * sensitivity) ** 2 * spectrum(np.abs(omega)))
        assert power == pytest.approx(cost, rel=1e-6, abs=1e-9)


@pytest.mark.slow
def test_joint_design_information_matches_6_6_and_meets_alpha(problem):
    p = problem
    # I_0 and I_1 by the quadrature of information_matrix (6.6), an independent path.
    for theta, variance, information in (
        (p.scenarios.theta_h0, p.scenarios.h0.noise_variance, p.joint.information_h0),
        (p.scenarios.theta_h1, p.scenarios.h1.noise_variance, p.joint.information_h1),
    ):
        direct = oed.information_matrix(
            oed.Experiment(p.case.structure, theta, variance, N, controller_id=p.case.controller),
            p.joint.diagnosis,
        )
        assert np.allclose(direct, information, rtol=1e-6)
    # (8.10)–(8.11) by sampling: the sufficient conditions (8.13), (8.17) imply them.
    h1 = predicted_rate(p.admissible, p.scenarios.theta_h1, p.joint.information_h1, 5000, rng=0)
    h0 = predicted_rate(p.admissible, p.scenarios.theta_h0, p.joint.information_h0, 5000, rng=1)
    assert h1.rate >= ALPHA and 1 - h0.rate >= ALPHA


@pytest.mark.slow
def test_designed_r_det_detects_the_true_change_by_monte_carlo(problem):
    """The designed r_det's detection and false-alarm rates on the true systems.

    Run count: the bounds are α ∓ 3 binomial standard errors of the N_RUNS-run rate
    (0.064 at 200), widening as the count falls, so N_RUNS = 200 is kept.
    """
    p = problem
    bound = 3 * np.sqrt(ALPHA * (1 - ALPHA) / N_RUNS)

    def excitation(rng):
        return p.joint.diagnosis.realize(N, rng)

    detection = diagnosis_rate(p.case.plant_change, p.admissible, excitation, N_RUNS, seed=21)
    false_alarm = diagnosis_rate(
        p.case.disturbance_change, p.admissible, excitation, N_RUNS, seed=22
    )
    assert detection.rate >= ALPHA - bound
    assert false_alarm.rate <= 1 - ALPHA + bound


@pytest.mark.slow
def test_beta_below_any_informative_diagnosis_is_reported_with_the_smallest_beta(problem):
    p = problem
    tiny = 1e-3 * p.joint.cost_diagnosis_h0
    with pytest.raises(oed.InfeasibleDesignError, match=r"beta = .* is below the H0 cost") as info:
        joint_design(*p.arguments, tiny, p.new_controller, omega_star=p.joint.omega_star)
    smallest = info.value.best_gamma
    assert info.value.constraint == "H0 cost bound beta"
    assert tiny < smallest <= p.joint.cost_diagnosis_h0 * (1 + 1e-6)
    # The reported β is achievable: slightly above it the design exists.
    again = joint_design(
        *p.arguments, 1.01 * smallest, p.new_controller, omega_star=p.joint.omega_star
    )
    assert again.cost_diagnosis_h0 <= 1.01 * smallest * (1 + 1e-6)


# -- the inputs, checked once (JointSettings) ---------------------------------------------------
@pytest.fixture(scope="module")
def settings_arguments():
    case = lifetime_case_d1()
    admissible = AdmissibleSet(case.structure, case.controller, case.measure)
    theta = case.theta_com
    return case, (admissible, theta, case.plant_change.theta, 0.1, 0.1, N, BETA, case.controller)


def test_joint_settings_fill_the_defaults_and_check_the_arguments(settings_arguments):
    _, arguments = settings_arguments
    settings = JointSettings(*arguments)
    assert isinstance(settings.spectrum, oed.MASpectrum) and settings.spectrum.n_coefficients == 10
    assert settings.cost == oed.ExcitationCost()
    np.testing.assert_allclose(settings.omega, np.linspace(1e-3, np.pi, 60))
    assert settings.use_prior and settings.N == N and isinstance(settings.N, int)
    bad = [
        (0, oed.InputTypeError, "admissible must be an AdmissibleSet"),
        (6, oed.InputError, r"beta must be finite and > 0, got -1"),
        (5, oed.InputError, r"N must be a positive integer, got 0"),
        (3, oed.InputError, r"noise_variance_h0 must be finite and > 0"),
        (2, oed.InputError, "theta_h1"),
    ]
    values = {0: "not a set", 6: -1.0, 5: 0, 3: 0.0, 2: np.ones(3)}
    for index, error, match in bad:
        changed = list(arguments)
        changed[index] = values[index]
        with pytest.raises(error, match=match):
            JointSettings(*changed)
    with pytest.raises(oed.InputTypeError, match="cost must be an ExcitationCost"):
        JointSettings(*arguments, cost="output")


def test_theta_h1_inside_d_adm_is_reported_before_any_solve(settings_arguments):
    """No diagnosis separates two scenarios that are both admissible: the error names
    theta_h1 (and the public functions check their inputs through JointSettings)."""
    case, arguments = settings_arguments
    inside = list(arguments)
    inside[2] = case.theta_com
    with pytest.raises(oed.InfeasibleDesignError, match="theta_h1 is itself inside D_adm") as info:
        joint_design(*scenario_experiments(*inside[:6]), *inside[6:])
    assert info.value.constraint == "detection (8.17)"
    with pytest.raises(oed.InfeasibleDesignError, match="theta_h1 is itself inside D_adm"):
        separate_designs(*scenario_experiments(*inside[:6]), *inside[6:])
    with pytest.raises(oed.InputError, match="beta must be finite and > 0"):
        separate_designs(*scenario_experiments(*arguments[:6]), 0.0, case.controller)
