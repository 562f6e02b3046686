"""Compile once: the re-solved compiled problem gives the designs fresh builds give."""

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.design import LeastCostlyProblem, least_costly_design
from casadi_oed.design.constraints import (
    ExcitationCost,
    PowerBound,
    WeightedVarianceConstraint,
)
from casadi_oed.design.duration import cost_versus_duration
from casadi_oed.design.grid import representatives
from casadi_oed.design.problem import CompiledDesign
from casadi_oed.spectra import MASpectrum
from tests.reference_problems import C2_STRUCTURE, C2_THETA, c3_constraint, notched_constraint


def rebuilt(experiment, constraints, spectrum, cost):
    """Refinement by a fresh build on the current grid every round (no slots), the
    grids refined as the library refines them."""
    for _ in range(11):
        design = LeastCostlyProblem(
            experiment, constraints, spectrum, cost, spare_frequencies=0
        ).solve()
        failing = [c.failing_omega for c in design.checks if not c.passed]
        if not failing:
            return design
        added = representatives(np.concatenate(failing))
        constraints = [
            c.refined(added, check) for c, check in zip(constraints, design.checks, strict=True)
        ]
    raise AssertionError("no convergence")


@pytest.fixture(autouse=True)
def _nothing_shared():
    CompiledDesign.forget()
    yield
    CompiledDesign.forget()


def test_unused_slots_leave_the_solution_unchanged():
    experiment = oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, controller_id=0.5)
    designs = [
        LeastCostlyProblem(
            experiment, [c3_constraint(factor=1.3)], MASpectrum(4), ExcitationCost(),
            spare_frequencies=spare,
        ).solve()
        for spare in (0, 7)
    ]  # fmt: skip
    np.testing.assert_allclose(designs[1].coefficients, designs[0].coefficients, rtol=1e-9)
    assert designs[1].cost == pytest.approx(designs[0].cost, rel=1e-9)


def test_refinement_in_slots_equals_a_fresh_build_every_round():
    experiment = oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500)
    spectrum, cost = MASpectrum(3), ExcitationCost()
    compiled = CompiledDesign(spectrum, cost)
    design = compiled.design(experiment, [notched_constraint()])
    fresh = rebuilt(experiment, [notched_constraint()], spectrum, cost)
    assert design.solver["refinements"] and compiled.builds == 1
    assert design.cost == pytest.approx(fresh.cost, rel=1e-9)
    np.testing.assert_allclose(design.information, fresh.information, rtol=1e-8)


def test_cost_versus_duration_compiles_once_and_matches_fresh_builds():
    experiment = oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, setting="open")
    constraints = [c3_constraint()]
    lengths = [250, 500, 1000]
    study = cost_versus_duration(experiment, lengths, constraints, MASpectrum(4), ExcitationCost())
    compiled = CompiledDesign.shared(MASpectrum(4), ExcitationCost(), C2_STRUCTURE, constraints)
    assert compiled.builds == 1
    for n, cost in zip(lengths, study.cost, strict=True):
        fresh = rebuilt(experiment.with_samples(n), constraints, MASpectrum(4), ExcitationCost())
        assert cost == pytest.approx(fresh.cost, rel=1e-9)


def test_a_later_call_with_another_theta_reuses_the_compiled_problem():
    constraints = [c3_constraint(factor=1.3)]
    first = oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, controller_id=0.5)
    least_costly_design(first, constraints, MASpectrum(4))
    moved = oed.Experiment(
        C2_STRUCTURE, C2_THETA + np.array([0.02, -0.01]), 0.1, 300, controller_id=0.5
    )
    design = least_costly_design(moved, constraints, MASpectrum(4))
    compiled = CompiledDesign.shared(MASpectrum(4), None, C2_STRUCTURE, constraints)
    fresh = rebuilt(moved, constraints, MASpectrum(4), ExcitationCost())
    assert compiled.builds == 1 and design.n_samples == 300
    assert design.cost == pytest.approx(fresh.cost, rel=1e-9)


def test_a_changed_constant_is_a_new_compiled_problem():
    # A power bound's limit is a constant of the compiled problem: a new limit, a new build.
    experiment = oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, setting="open")
    loose, tight = PowerBound("r", 50.0), PowerBound("r", 0.5)
    rp = c3_constraint(factor=1.3)
    least_costly_design(experiment, [rp, loose], MASpectrum(3))
    design = least_costly_design(experiment, [rp, tight], MASpectrum(3))
    shared = [
        CompiledDesign.shared(MASpectrum(3), None, C2_STRUCTURE, [rp, bound])
        for bound in (loose, tight)
    ]
    fresh = rebuilt(experiment, [rp, tight], MASpectrum(3), ExcitationCost())
    assert shared[0] is not shared[1] and shared[1].builds == 1
    assert design.cost == pytest.approx(fresh.cost, rel=1e-9)


def test_weighted_variance_slots_match_a_fresh_build():
    omega = np.linspace(0.01, np.pi, 12)
    structure, theta = oed.OE(2, 2), np.array([1.0, 0.5, -1.5, 0.7])
    experiment = oed.Experiment(structure, theta, 0.1, 1000, setting="open")
    constraints = [WeightedVarianceConstraint(1.0, 0.3, omega)]
    spectrum, cost = MASpectrum(6), ExcitationCost.input_power()
    compiled = CompiledDesign(spectrum, cost)
    design = compiled.design(experiment, constraints)
    fresh = rebuilt(experiment, constraints, spectrum, cost)
    assert compiled.builds == 1 and design.passed
    assert design.cost == pytest.approx(fresh.cost, rel=1e-9)


def test_refinement_beyond_the_spare_slots_rebuilds(monkeypatch):
    from casadi_oed.design import problem

    monkeypatch.setattr(problem, "SPARE_FREQUENCIES", 3)  # one peak and its brackets
    experiment = oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500)
    compiled = CompiledDesign(MASpectrum(3), ExcitationCost())
    many = notched_constraint().add_frequencies(np.linspace(0.2, 2.8, 10))
    compiled.design(experiment, [notched_constraint()])
    builds = compiled.builds
    design = compiled.design(experiment, [many])
    fresh = rebuilt(experiment, [many], MASpectrum(3), ExcitationCost())
    assert compiled.builds == builds + 1
    assert design.cost == pytest.approx(fresh.cost, rel=1e-9)
