"""Working sets: a large robust-performance grid solved on the frequencies that bind."""

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.design import LeastCostlyProblem
from casadi_oed.design.constraints import ExcitationCost, RobustPerformanceConstraint
from casadi_oed.design.grid import representatives
from casadi_oed.design.problem import CompiledDesign
from casadi_oed.design.working_set import MIN_GRID, uses_working_set
from casadi_oed.errors import InfeasibleDesignError
from casadi_oed.measures import ComplementarySensitivity
from casadi_oed.spectra import MASpectrum
from tests.reference_problems import C2_STRUCTURE, C2_THETA, c3_constraint

#: Interior-point solutions of two problems with the same optimum agree to the
#: solver's tolerances (1e-8 on gap and feasibility), not to the last digit.
SOLVER_RTOL = 1e-6


def full_grid_design(experiment, constraints, spectrum, cost):
    """Refinement by a fresh build on the whole current grid every round."""
    history = []
    for _ in range(11):
        design = LeastCostlyProblem(
            experiment, constraints, spectrum, cost, spare_frequencies=0
        ).solve()
        failing = [c.failing_omega for c in design.checks if not c.passed]
        if not failing:
            return design, history
        added = representatives(np.concatenate(failing))
        history.append(added)
        constraints = [c.add_frequencies(added) for c in constraints]
    raise AssertionError("no convergence")


def notched(omega_count):
    """|T| ≤ a bound with a notch between grid points, on ``omega_count`` frequencies."""

    def bound(omega):
        g, _ = C2_STRUCTURE.freqresp(C2_THETA, omega)
        return np.abs(g / (1 + g)) * (1.05 - 0.03 * np.exp(-(((omega - 0.8) / 0.01) ** 2)))

    grid = np.geomspace(0.05, 3.0, omega_count)
    return RobustPerformanceConstraint(ComplementarySensitivity(), 1.0, bound, grid)


@pytest.fixture(autouse=True)
def _nothing_shared():
    CompiledDesign.forget()
    yield
    CompiledDesign.forget()


def test_working_set_design_equals_the_full_grid_design():
    experiment = oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500)
    spectrum, cost = MASpectrum(3), ExcitationCost()
    constraint = notched(80)
    assert uses_working_set(constraint) and constraint.omega.size >= MIN_GRID
    compiled = CompiledDesign(spectrum, cost)
    design = compiled.design(experiment, [constraint])
    reference, history = full_grid_design(experiment, [constraint], spectrum, cost)
    # The solver saw a fraction of the 80 LMIs, and the same optimum came out.
    assert max(max(sizes) for sizes in design.solver["working_sets"]) < constraint.omega.size
    assert design.passed and reference.passed
    assert design.cost == pytest.approx(reference.cost, rel=SOLVER_RTOL)
    # The notch lies between grid points: both refine, the same number of rounds.
    assert history and len(design.solver["refinements"]) == len(history)


def test_a_second_call_starts_from_the_remembered_frequencies():
    experiment = oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, controller_id=0.5)
    constraint = c3_constraint(np.linspace(1e-3, np.pi, 70), factor=1.3)
    compiled = CompiledDesign(MASpectrum(4), ExcitationCost())
    first = compiled.design(experiment, [constraint])
    second = compiled.design(experiment.with_samples(600), [constraint])
    reference, _ = full_grid_design(
        experiment.with_samples(600), [constraint], MASpectrum(4), ExcitationCost()
    )
    assert compiled.builds == 1
    # One solve for the second call: its first working set, the frequencies active in
    # the first call, already held every LMI that binds.
    assert len(second.solver["working_sets"]) == 1
    assert second.solver["working_sets"][0][0] < first.solver["working_sets"][-1][0]
    assert second.cost == pytest.approx(reference.cost, rel=SOLVER_RTOL)


def test_gamma_below_nominal_is_reported_as_the_full_grid_build_reports_it():
    omega = np.linspace(1e-3, np.pi, 70)
    g, _ = C2_STRUCTURE.freqresp(C2_THETA, omega)
    bound = 1.3 * np.abs(g / (1 + g))
    bound[33] = 0.9 * np.abs(g / (1 + g))[33]  # below the nominal at one frequency
    constraint = RobustPerformanceConstraint(ComplementarySensitivity(), 1.0, bound, omega)
    experiment = oed.Experiment(C2_STRUCTURE, C2_THETA, 0.1, 500, controller_id=0.5)
    with pytest.raises(InfeasibleDesignError) as full:
        LeastCostlyProblem(experiment, [constraint], MASpectrum(3), ExcitationCost())
    with pytest.raises(InfeasibleDesignError) as working:
        CompiledDesign(MASpectrum(3), ExcitationCost()).design(experiment, [constraint])
    assert str(working.value) == str(full.value)
    assert f"omega = {omega[33]:.6g}" in str(working.value)
