"""Experiment length: cost versus N, costless identification, matching a cost."""

import control
import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.design.constraints import ApplicationConstraint, ExcitationCost
from casadi_oed.design.duration import cost_versus_duration, costless_duration, duration_to_match
from casadi_oed.information import information_matrix
from casadi_oed.spectra import MASpectrum, WhiteSpectrum

ARX = oed.ARX(na=2, nb=2, nk=1)
THETA = np.array([-1.5, 0.7, 1.0, 0.5])
# A second-order controller makes r = 0 informative for ARX(2, 2) (cf. the
# identification tests); closed-loop poles are inside |z| < 0.9.
RICH_CONTROLLER = control.tf([0.3, -0.1, 0.05], [1.0, 0.0, 0.0], True)


def test_costless_duration_matches_the_generalised_eigenvalue():
    hessian = np.diag([1.0, 2.0, 0.5, 1.0])
    constraint = ApplicationConstraint(hessian, gamma=0.01)
    n_star = costless_duration(
        oed.Experiment(ARX, THETA, 1.0, controller_id=RICH_CONTROLLER), [constraint]
    )
    noise = information_matrix(
        oed.Experiment(ARX, THETA, 1.0, 1, controller_id=RICH_CONTROLLER), 0.0
    )
    requirement = constraint.requirement(4)
    root = np.linalg.cholesky(noise)
    scaled = np.linalg.solve(root, np.linalg.solve(root, requirement).T)
    # N I_v ⪰ R  ⇔  N ≥ λ_max(I_v^{-1/2} R I_v^{-1/2}): closed form for the smallest N.
    assert n_star == int(np.ceil(np.linalg.eigvalsh(scaled).max()))


def test_no_costless_duration_with_a_too_simple_controller():
    constraint = ApplicationConstraint(np.eye(4), gamma=0.01)
    assert (
        costless_duration(oed.Experiment(ARX, THETA, 1.0, controller_id=0.3), [constraint]) is None
    )


def test_open_loop_cost_scales_as_one_over_n():
    # Open-loop FIR: P⁻¹ = N Φ-part only, so the optimal power is exactly c/N.
    constraint = ApplicationConstraint(np.array([[1.0, 0.5], [0.5, 1.0]]), gamma=0.01)
    study = cost_versus_duration(
        oed.Experiment(oed.FIR(2), [10.0, -9.0], 1.0, setting="open"),
        [250, 500, 1000],
        [constraint],
        spectrum=WhiteSpectrum(),
        cost=ExcitationCost.input_power(),
    )
    np.testing.assert_allclose(study.cost * study.N, study.cost[0] * 250, rtol=1e-6)
    assert study.costless_N is None


def test_closed_loop_cost_decreases_to_zero_at_the_costless_length():
    constraint = ApplicationConstraint(np.diag([1.0, 2.0, 0.5, 1.0]), gamma=0.01)
    n_star = costless_duration(
        oed.Experiment(ARX, THETA, 1.0, controller_id=RICH_CONTROLLER), [constraint]
    )
    lengths = [max(2, n_star // 8), max(3, n_star // 4), max(4, n_star // 2), n_star]
    study = cost_versus_duration(
        oed.Experiment(ARX, THETA, 1.0, controller_id=RICH_CONTROLLER),
        lengths,
        [constraint],
        spectrum=MASpectrum(4),
    )
    assert np.all(np.diff(study.cost) < 0)
    assert study.cost[-1] == 0.0 and study.costless_N == n_star


def test_duration_to_match_finds_the_smallest_length():
    constraint = ApplicationConstraint(np.array([[1.0, -0.9], [-0.9, 1.0]]), gamma=0.01)
    experiment = oed.Experiment(oed.FIR(2), [10.0, -9.0], 1.0, setting="open")
    shaped = oed.least_costly_design(
        experiment.with_samples(500), [constraint], MASpectrum(10), ExcitationCost.input_power()
    )
    n, white = duration_to_match(
        shaped.cost,
        experiment,
        [constraint],
        WhiteSpectrum(),
        ExcitationCost.input_power(),
        n_samples_start=500,
    )
    # White noise needs (1 + |ρ|) times the power (case C4): N = 500 · 1.9 samples.
    assert n == 950
    assert white.cost <= shaped.cost * (1 + 1e-6)
    with pytest.raises(oed.InputError, match="n_samples_max"):
        costless_duration(
            oed.Experiment(ARX, THETA, 1.0, controller_id=RICH_CONTROLLER),
            [constraint],
            n_samples_max=1,
        )


def test_plot_keeps_lengths_that_cost_nothing():
    import matplotlib.pyplot as plt

    from casadi_oed.design import DurationStudy

    study = DurationStudy(np.array([100, 200, 400]), np.array([3.0, 1.0, 0.0]), [], 300)
    axis = study.plot()
    labels = [line.get_label() for line in axis.get_lines()]
    assert "J_r = 0: no excitation needed" in labels
    marker = axis.get_lines()[labels.index("J_r = 0: no excitation needed")]
    assert list(marker.get_xdata()) == [400]
    assert list(axis.get_lines()[0].get_xdata()) == [100, 200]
    plt.close("all")


@pytest.mark.parametrize("measure", [oed.Sensitivity(), oed.ComplementarySensitivity()])
def test_costless_duration_through_unbounded_worst_cases_case_c1(measure):
    # The bisection starts at N = 1, where U is so large that the worst
    # case is unbounded (some θ ∈ U destabilises the loop) or barely bounded; that is
    # "not validated", never a crash (Dinkelbach used to raise at ζ = 1.00001).
    from casadi_oed.cases import landau, landau_controller
    from casadi_oed.design.duration import _noise_only_passes
    from casadi_oed.design.problem import DesignContext, SolverState, information_terms

    structure, theta = oed.ARX(na=4, nb=2, nk=3), landau().theta0
    controller = landau_controller()
    omega = np.linspace(1e-3, np.pi, 30)
    constraint = oed.RobustPerformanceConstraint(measure, controller, 2.0, omega)
    n_star = costless_duration(
        oed.Experiment(structure, theta, 0.1, controller_id=controller), [constraint]
    )
    assert isinstance(n_star, int) and n_star > 1
    context = DesignContext(structure, theta, 0.1, 1, controller, "closed", MASpectrum(1))
    noise, _ = information_terms(context)
    context = SolverState(context, np.eye(structure.n_params))
    check = constraint.check(context, noise)
    assert not check.passed and check.ratio > 1.0
    # The answer is the smallest passing N, checked directly on both sides.
    outcome = {}
    for n in (n_star - 1, n_star):
        context.context = context.context.with_samples(n)
        outcome[n] = _noise_only_passes(context, [constraint], noise)
    assert outcome == {n_star - 1: False, n_star: True}
