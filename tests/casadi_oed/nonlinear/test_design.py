"""Experiment design over input profiles: least costly vs criterion-optimal designs."""

import numpy as np
import pytest
from scipy.stats import chi2

from casadi_oed.errors import InfeasibleDesignError, InputError
from casadi_oed.nonlinear import (
    BatchExperiment,
    PathConstraints,
    PiecewiseConstant,
    ProfileCost,
    RequiredInformation,
    design_experiment,
    excitation_cost,
    least_costly_experiment,
    scaled_to_requirement,
)

from ._textbook import first_order, first_order_response

EDGES = np.arange(0.0, 20.1, 2.0)
TIMES = np.arange(0.5, 20.01, 0.5)
VARIANCE = 1e-2
MODEL = first_order(input_bounds=(-1.0, 1.0))
ZERO = PiecewiseConstant(EDGES, np.zeros(10))
COST = ProfileCost(ZERO)  # input energy ∫ u² dt
REQUIRED = RequiredInformation(variances=np.array([1e-3, 2e-3]))


def binary(seed, level=0.5):
    return PiecewiseConstant(EDGES, np.random.default_rng(seed).choice([-level, level], 10))


def closed_form_information(profile):
    _, gradient = first_order_response(0.5, 2.0, EDGES, profile.values[:, 0], TIMES)
    return gradient.T @ gradient / VARIANCE


@pytest.fixture(scope="module")
def least_costly():
    experiment = BatchExperiment(binary(4), TIMES, VARIANCE)
    return least_costly_experiment(MODEL, experiment, REQUIRED, COST)


@pytest.fixture(scope="module")
def d_optimal():
    experiment = BatchExperiment(binary(4), TIMES, VARIANCE)
    return design_experiment(MODEL, experiment, criterion="D", cost=COST, budget=2.0)


def test_least_costly_design_meets_the_requirement_on_an_independent_check(least_costly):
    covariance = np.linalg.inv(closed_form_information(least_costly.profile))
    assert np.all(np.diag(covariance) <= REQUIRED.variances)
    assert least_costly.margin >= 0
    assert np.all(np.abs(least_costly.profile.values) <= 1.0)
    # ∫u² dt of a piecewise constant profile, by hand.
    assert least_costly.cost == pytest.approx(np.sum(2.0 * least_costly.profile.values**2))


def test_least_costly_design_is_cheaper_than_scaled_d_optimal_and_random_designs(
    least_costly, d_optimal
):
    experiment = BatchExperiment(binary(4), TIMES, VARIANCE)
    scaled_d, _ = scaled_to_requirement(MODEL, d_optimal.experiment, ZERO, REQUIRED)
    scaled_random, _ = scaled_to_requirement(MODEL, experiment, ZERO, REQUIRED)
    for profile in (scaled_d, scaled_random):
        # The scaled designs just meet the requirement (closed form) ...
        covariance = np.linalg.inv(closed_form_information(profile))
        assert np.max(np.diag(covariance) / REQUIRED.variances) == pytest.approx(1.0, abs=1e-5)
        # ... at a higher cost than the least costly design.
        assert least_costly.cost < 0.95 * excitation_cost(
            MODEL, experiment.with_profile(profile), COST
        )


def test_application_bound_is_chi2_over_two_gamma_times_the_hessian():
    hessian = np.array([[40.0, 10.0], [10.0, 5.0]])
    required = RequiredInformation.application(hessian, gamma=0.05, alpha=0.95)
    np.testing.assert_allclose(required.matrix, chi2.ppf(0.95, 2) / 0.1 * hessian)
    experiment = BatchExperiment(binary(7), TIMES, VARIANCE)
    design = least_costly_experiment(MODEL, experiment, required, COST)
    excess = closed_form_information(design.profile) - required.matrix
    assert np.linalg.eigvalsh(excess).min() >= 0
    assert design.margin >= 0


def test_criterion_designs_respect_budget_and_beat_each_other_on_their_own_criterion(d_optimal):
    experiment = BatchExperiment(binary(4), TIMES, VARIANCE)
    designs = {"D": d_optimal}
    for criterion in ("A", "E"):
        designs[criterion] = design_experiment(
            MODEL, experiment, criterion=criterion, cost=COST, budget=2.0
        )
    informations = {c: closed_form_information(d.profile) for c, d in designs.items()}
    for design in designs.values():
        assert design.cost <= 2.0 * (1 + 1e-6)
    # The random start, scaled to the same budget (information ∝ amplitude²).
    start = closed_form_information(experiment.profile)
    start = start * 2.0 / excitation_cost(MODEL, experiment, COST)
    log_det = {c: np.linalg.slogdet(i)[1] for c, i in informations.items()}
    trace = {c: np.trace(np.linalg.inv(i)) for c, i in informations.items()}
    smallest = {c: np.linalg.eigvalsh(i)[0] for c, i in informations.items()}
    assert log_det["D"] >= max(log_det.values()) - 1e-6
    assert log_det["D"] > np.linalg.slogdet(start)[1]
    assert trace["A"] <= min(trace.values()) * (1 + 1e-6)
    assert smallest["E"] >= max(smallest.values()) * (1 - 1e-6)


def test_path_constraints_hold_in_the_design():
    experiment = BatchExperiment(binary(4), TIMES, VARIANCE)
    constraints = PathConstraints(rate_limit=0.2, output_bounds={"y": (-1.0, 1.0)})
    design = design_experiment(
        MODEL, experiment, criterion="D", cost=COST, budget=2.0, constraints=constraints
    )
    jumps = np.abs(np.diff(design.profile.values[:, 0])) / 2.0
    assert np.all(jumps <= 0.2 + 1e-6)
    outputs = MODEL.simulate(design.profile, TIMES).outputs[:, 0]
    assert np.all(np.abs(outputs) <= 1.0 + 1e-6)


def test_requirement_that_cannot_hold_is_reported_with_the_constraint():
    experiment = BatchExperiment(binary(4), TIMES, VARIANCE)
    impossible = RequiredInformation(variances=np.array([1e-7, 1e-7]))
    with pytest.raises(InfeasibleDesignError, match="parameter variance bounds") as info:
        least_costly_experiment(MODEL, experiment, impossible, COST)
    assert info.value.constraint == "parameter variance bounds"
    with pytest.raises(InfeasibleDesignError, match="does not meet the required information"):
        scaled_to_requirement(MODEL, experiment, ZERO, impossible)


def test_design_refuses_a_start_without_excitation():
    with pytest.raises(InputError, match="zero excitation is a saddle"):
        least_costly_experiment(MODEL, BatchExperiment(ZERO, TIMES, VARIANCE), REQUIRED, COST)
