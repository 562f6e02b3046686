"""Nonlinear experiment design over a design space: criteria, starts, several experiments,
sequential, robust and factorial designs.

The reactor kinetics example of Pyomo.DoE is checked against an independent
scipy Radau integration of its sensitivity equations; the other properties run
on textbook models small enough for a test (the same code paths).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from casadi_oed.cases.reactor import reactor_kinetics, reference_information
from casadi_oed.errors import (
    InfeasibleDesignError,
    InputError,
    NotInformativeError,
    SolverError,
)
from casadi_oed.nonlinear import (
    BatchExperiment,
    DesignPoint,
    DesignSpace,
    DoESettings,
    ExperimentCost,
    LeastCost,
    MultiStartSettings,
    ODEModel,
    ODEOptions,
    PiecewiseConstant,
    RequiredInformation,
    SampleSelection,
    SequentialSettings,
    criterion_at,
    ellipsoid_samples,
    factorial_figure,
    factorial_map,
    fisher_information,
    latin_hypercube_starts,
    multistart_design,
    optimal_design,
    robust_design,
    sequential_coverage,
    sigma_points,
    with_initial_state,
)
from casadi_oed.plotting import save_figure

from ._textbook import TIGHT, first_order

EDGES = np.linspace(0.0, 8.0, 5)
TIMES = np.arange(1.0, 8.01, 1.0)
MODEL = first_order(input_bounds=(-1.0, 1.0))
TEMPLATE = BatchExperiment(PiecewiseConstant(EDGES, [0.5, -0.5, 0.5, -0.5]), TIMES, 1e-2)


def log10_det(matrix):
    sign, value = np.linalg.slogdet(matrix)
    assert sign > 0
    return value / np.log(10.0)


@pytest.fixture(scope="module")
def reactor():
    return reactor_kinetics()


@pytest.fixture(scope="module")
def d_optimal():
    return optimal_design(MODEL, TEMPLATE, None, "D")


def test_reactor_information_agrees_with_an_independent_radau_integration_to_8_digits(reactor):
    temperatures = np.array([640.0, 300.0, 410.0, 520.0, 300.0, 700.0, 350.0, 450.0])
    expected = reference_information(temperatures, 3.2)
    model = reactor.model.with_settings(TIGHT)
    # The design integrator (a CasADi expression of the design variables) ...
    point = DesignPoint(temperatures[:, None], {"CA": 3.2}, 1.0, np.ones(9))
    axes = {"CA(0)": [3.2], "T[0]": [640.0]}
    design = factorial_map(model, reactor.template, reactor.space, axes, point=point)
    # ... and the simulation of the experiment with CA(0) = 3.2 M.
    experiment = reactor.template.with_profile(reactor.template.profile.with_values(temperatures))
    simulated = fisher_information(with_initial_state(model, {"CA": 3.2}), experiment)
    for information in (design.informations[0, 0], simulated.information):
        assert np.linalg.norm(information - expected) <= 1e-8 * np.linalg.norm(expected)
        assert abs(np.linalg.det(information) / np.linalg.det(expected) - 1) <= 1e-8


def test_reactor_d_design_from_pyomos_start_reaches_its_local_optimum(reactor):
    result = optimal_design(reactor.model, reactor.template, reactor.space, "D")
    start = log10_det(fisher_information(reactor.model, reactor.template).information)
    # Pyomo.DoE's own start (T = 500 K then 300 K, CA0 = 5 M) leads to log10 det 19.29.
    assert start == pytest.approx(19.2409, abs=1e-3)
    assert result.value == pytest.approx(19.2913, abs=1e-3)
    assert result.solver.success and result.solver.iterations > 0 and result.solver.seconds > 0
    assert result.point.initial_states["CA"] == pytest.approx(5.0)
    covariance = np.linalg.inv(result.information)
    np.testing.assert_allclose(result.standard_deviations, np.sqrt(np.diag(covariance)))


def test_a_constant_temperature_start_is_singular_and_refused(reactor):
    # With T constant, A_i and E_i enter only through k_i: the information is singular.
    start = np.concatenate([np.full(8, 400.0), [5.0]])
    with pytest.raises(NotInformativeError, match="singular information"):
        optimal_design(reactor.model, reactor.template, reactor.space, "D", start=start)


@pytest.mark.parametrize("criterion", ["A", "E", "ME", "pseudo-A"])
def test_each_criterion_beats_the_d_optimal_design_on_its_own_measure(criterion, d_optimal):
    # Started from the D-optimum, a local method can only improve its own criterion.
    result = optimal_design(MODEL, TEMPLATE, None, criterion, start=d_optimal.point)
    loss = {
        "A": lambda m: np.trace(np.linalg.inv(m)),
        "E": lambda m: -np.linalg.eigvalsh(m)[0],
        "ME": lambda m: np.linalg.cond(m),
        "pseudo-A": lambda m: -np.trace(m),
    }[criterion]
    # The checked information is that of an independent simulation of the design.
    checked = fisher_information(MODEL.with_settings(TIGHT), result.experiment).information
    np.testing.assert_allclose(result.information, checked, rtol=1e-9)
    before, after = loss(d_optimal.information), loss(result.information)
    assert after <= before + 1e-6 * abs(before)
    assert np.all(np.abs(result.point.values) <= 1.0)


def test_prior_information_is_added_to_the_criterion(d_optimal):
    prior = np.diag([50.0, 5.0])
    result = optimal_design(MODEL, TEMPLATE, None, "D", prior_information=prior)
    data = fisher_information(MODEL.with_settings(TIGHT), result.experiment).information
    np.testing.assert_allclose(result.information, data + prior, rtol=1e-9)
    assert result.value == pytest.approx(log10_det(data + prior), abs=1e-9)


def test_least_costly_design_meets_the_requirement_at_the_lowest_cost(d_optimal):
    required = RequiredInformation(matrix=0.5 * d_optimal.information)
    cost = ExperimentCost(reference=PiecewiseConstant(EDGES, np.zeros(4)))
    result = optimal_design(MODEL, TEMPLATE, None, LeastCost(required), cost=cost)
    assert result.margin >= 0
    # ∫ u² dt by hand: each hold lasts 2.
    assert result.value == pytest.approx(2.0 * np.sum(result.point.values**2), rel=1e-9)
    assert result.value < 2.0 * np.sum(d_optimal.point.values**2)
    with pytest.raises(InfeasibleDesignError, match="required"):
        optimal_design(
            MODEL,
            TEMPLATE,
            None,
            LeastCost(RequiredInformation(matrix=10.0 * d_optimal.information)),
            cost=cost,
            settings=DoESettings(max_iterations=40),
        )


def test_duration_and_rounded_sample_selection_within_their_bounds():
    space = DesignSpace(duration=(4.0, 12.0), sampling=SampleSelection(budget=4, rounding=True))
    result = optimal_design(MODEL, TEMPLATE, space, "D")
    point = result.point
    assert 4.0 <= point.duration <= 12.0
    assert set(np.unique(point.weights)) <= {0.0, 1.0} and point.weights.sum() == 4
    # The experiment to run samples the selected, stretched times only.
    stretched = TIMES * point.duration / 8.0
    np.testing.assert_allclose(result.experiment.sampling_times, stretched[point.weights > 0])
    checked = fisher_information(MODEL.with_settings(TIGHT), result.experiment).information
    np.testing.assert_allclose(result.information, checked, rtol=1e-9)
    # The relaxed weights bound every integer selection with the same profile.
    assert result.relaxed_value >= result.value - 1e-9


@pytest.mark.slow
def test_multistart_best_is_at_least_every_random_start_optimum_and_reports_reseeds():
    singular = np.zeros(4)  # u = 0: no information at all
    result = multistart_design(
        MODEL,
        TEMPLATE,
        None,
        "D",
        multistart=MultiStartSettings(n_starts=3, screen=12),
        starts=[singular],
    )
    assert result.reseeds[0] >= 1 and np.all(result.reseeds[1:] == 0)
    # The screened starts are the 3 best of 12 hypercube points by the criterion.
    screened = latin_hypercube_starts(DesignSpace().layout(MODEL, TEMPLATE), 12, seed=0)
    scores = [
        log10_det(
            fisher_information(
                MODEL, TEMPLATE.with_profile(TEMPLATE.profile.with_values(point))
            ).information
        )
        for point in screened
    ]
    best_three = screened[np.argsort(scores)[::-1][:3]]
    np.testing.assert_allclose(np.sort(result.starts[1:], axis=0), np.sort(best_three, axis=0))
    assert np.any(result.starts[0] != 0)  # the re-seeded start, not the singular one
    rng = np.random.default_rng(5)
    random_optima = [
        optimal_design(MODEL, TEMPLATE, None, "D", start=rng.uniform(-1, 1, 4)).value
        for _ in range(2)
    ]
    assert result.best.value >= max(random_optima) - 1e-6
    worst, median, best = result.spread
    assert worst <= median <= best == pytest.approx(result.best.value, abs=1e-6)


def test_bound_moves_reach_the_reactor_optimum_few_starts_find(reactor):
    """From the local optimum with pulses on holds 1 and 6 (log10 det 19.2009), T[6] put on
    its lower bound and re-solved reaches the single pulse on hold 1 (19.4314: the best of
    ~300 starts, reached from 3-5 % of them); the value is checked on the Radau information."""
    two_pulses = [300.0, 414.3, 300.0, 300.0, 300.0, 300.0, 548.7, 300.0, 5.0]
    result = multistart_design(
        reactor.model,
        reactor.template,
        reactor.space,
        "D",
        multistart=MultiStartSettings(n_starts=1, bound_moves=1, max_moves=2),
        starts=[two_pulses],
    )
    assert result.values[0] == pytest.approx(19.2009, abs=1e-3)
    moved = [m for m in result.moves if m.before == pytest.approx(result.values[0], abs=1e-9)]
    assert moved and (moved[0].variable, moved[0].bound) == ("T[6]", "lower")
    assert result.best.value == pytest.approx(19.4314, abs=1e-3)
    assert result.best.value >= np.nanmax(result.values) + 0.2
    temperatures = result.best.point.values.ravel()
    assert temperatures[1] == pytest.approx(490.0, abs=5.0) and np.all(
        temperatures[[0, 2, 3]] == 300
    )
    expected = reference_information(temperatures, result.best.point.initial_states["CA"])
    assert result.best.value == pytest.approx(log10_det(expected), abs=1e-6)
    assert result.spread[2] == pytest.approx(result.best.value, abs=1e-6)


def test_a_singular_reactor_start_is_reseeded_and_the_result_says_so(reactor):
    # T constant: A_i and E_i enter only through k_i, the information has rank 2 of 4.
    constant = np.concatenate([np.full(8, 400.0), [5.0]])
    singular = np.linalg.eigvalsh(reference_information(constant[:8], 5.0))
    assert singular[1] < 1e-9 * singular[-1]
    result = multistart_design(
        reactor.model,
        reactor.template,
        reactor.space,
        "D",
        multistart=MultiStartSettings(n_starts=1, bound_moves=0),
        starts=[constant],
    )
    assert result.reseeds[0] >= 1 and result.reseeds[1] == 0 and not result.failures
    accepted = result.starts[0]
    assert not np.allclose(accepted, constant)
    # The re-seeded start is informative on the independent Radau integration.
    eigenvalues = np.linalg.eigvalsh(reference_information(accepted[:8], accepted[8]))
    assert eigenvalues[0] > 1e-8 * eigenvalues[-1]
    assert np.all(np.isfinite(result.values))


def test_a_multistart_whose_every_start_fails_names_each_failure():
    # One IPOPT iteration converges from no start of the textbook design.
    with pytest.raises(SolverError, match=r"start 0: IPOPT did not converge; start 1: IPOPT"):
        multistart_design(
            MODEL,
            TEMPLATE,
            None,
            "D",
            multistart=MultiStartSettings(n_starts=2, max_iterations=1, bound_moves=0),
        )


def test_two_experiments_together_are_at_least_as_informative_as_one_after_the_other(reactor):
    space = DesignSpace(inputs=False, initial_states={"x": (0.0, 5.0)}, duration=(1.0, 6.0))
    model, template = _relaxation_model(), _relaxation_template()
    first = optimal_design(model, template, space, "D")
    second = optimal_design(model, template, space, "D", prior_information=first.information)
    # Started from the sequential pair, designing both together can only improve on it.
    together = optimal_design(
        model, template, space, "D", n_experiments=2, start=[first.point, second.point]
    )
    pair = log10_det(first.information + second.information - first.information)
    assert second.value == pytest.approx(pair, abs=1e-9)
    assert together.value >= second.value - 1e-6
    total = sum(
        fisher_information(designed, experiment).information
        for designed, experiment in zip(together.models, together.experiments, strict=True)
    )
    assert together.value == pytest.approx(log10_det(total), abs=1e-6)
    # The experiments are ordered by the first design variable (symmetry broken).
    assert together.points[0].initial_states["x"] <= together.points[1].initial_states["x"]


@pytest.mark.slow
def test_robust_design_is_better_on_average_over_the_ellipsoid():
    model = first_order(log=True, input_bounds=(-1.0, 1.0))
    wrong = model.nominal_theta + np.array([0.4, -0.3])
    covariance = np.diag([0.3, 0.3]) ** 2
    local = optimal_design(model, TEMPLATE, None, "D", theta=wrong)
    robust = robust_design(model, TEMPLATE, None, "D", theta=wrong, covariance=covariance)
    draws = ellipsoid_samples(wrong, covariance, 40, rng=np.random.default_rng(3))
    local_values = criterion_at(model, TEMPLATE, None, local, draws)
    robust_values = criterion_at(model, TEMPLATE, None, robust, draws)
    # The robust design maximises the cubature average of the same criterion.
    assert np.mean(robust_values) >= np.mean(local_values) - 1e-3
    points = sigma_points(wrong, covariance)
    np.testing.assert_allclose(np.cov(points.T, bias=True), covariance, atol=1e-14)


def test_factorial_map_matches_independent_informations_and_draws(tmp_path, reactor):
    axes = {"CA(0)": [1.0, 5.0], "T[0]": [700.0]}
    result = factorial_map(reactor.model, reactor.template, reactor.space, axes)
    for i, temperature in enumerate(axes["T[0]"]):
        for j, concentration in enumerate(axes["CA(0)"]):
            expected = reference_information([temperature] + [300.0] * 7, concentration)
            # The map uses the model's integrator (tolerances 1e-9): det to about 1e-6.
            assert result.values[i, j] == pytest.approx(log10_det(expected), abs=1e-5)
    figure = factorial_figure(result, title="reactor")
    axis = figure.axes[0]
    assert axis.get_xlabel() == "CA(0)" and axis.get_ylabel() == "T[0]"
    name = save_figure(figure, tmp_path / "factorial.png")
    assert (tmp_path / name).stat().st_size > 1000


def _relaxation_model(initial_state: float = 1.0) -> ODEModel:
    return ODEModel(
        lambda x, u, p: [-p[0] * x[0] + p[1]],
        lambda x, u, p: [x[0]],
        [initial_state],
        states=["x"],
        inputs=["u"],
        parameters=["k", "b"],
        outputs=["y"],
        nominal={"k": 0.5, "b": 1.0},
        options=ODEOptions(name="relaxation"),
    )


def _relaxation_template() -> BatchExperiment:
    return BatchExperiment(PiecewiseConstant([0.0, 4.0], [0.0]), [1.0, 2.0, 3.0, 4.0], 1e-4)


@pytest.mark.slow
def test_sequential_design_coverage_is_within_three_binomial_errors_of_the_level():
    """100 runs of design → run → estimate → redesign on a two-parameter relaxation.

    The fraction covered over n independent runs has standard error
    √(0.95 · 0.05 / n) = 0.022 for n = 100; 3 s.e. is the band.
    """
    space = DesignSpace(inputs=False, initial_states={"x": (0.0, 5.0)})
    study = sequential_coverage(
        _relaxation_model(),
        _relaxation_template(),
        space,
        "D",
        n_runs=100,
        seed=11,
        settings=SequentialSettings(n_rounds=1),
    )
    assert not study.failures and study.covered.shape == (100, 2)
    assert np.all(np.abs(study.fraction - 0.95) <= 3 * study.standard_error)


def test_named_errors_for_infeasible_bounds_and_a_variable_that_does_not_enter():
    with pytest.raises(InputError, match="infeasible bound set"):
        DesignSpace(initial_states={"CA": (5.0, 1.0)})
    # A sample at t = 0 of a zero initial state carries no information.
    template = BatchExperiment(TEMPLATE.profile, np.concatenate([[0.0], TIMES]), 1e-2)
    space = DesignSpace(sampling=SampleSelection(budget=3))
    with pytest.raises(InputError, match=r"\['w\[0\]'\] do not enter the information"):
        optimal_design(MODEL, template, space, "D")


def test_a_designed_initial_state_reuses_the_integrators_and_matches_a_fresh_model():
    """with_initial_state hands its model's compiled integrators (and its models of other
    integrator settings) to the designed model; their information equals a model built
    from scratch with that initial state (the integrators do not depend on x(t0)), and
    the closed form of the relaxation dx/dt = −k x + b: ∂x/∂k = −t (x0 − b/k) e^(−kt)
    − (b/k²)(1 − e^(−kt)), ∂x/∂b = (1 − e^(−kt))/k."""
    model, template = _relaxation_model(), _relaxation_template()
    fisher_information(model, template)  # compiles the model's integrators
    check = optimal_design(model, template, DesignSpace(inputs=False, initial_states={"x": (0, 5)}))
    designed = with_initial_state(model, {"x": 3.0})
    integrators = [key for key in model._function_cache if key[0] in ("step", "hold")]
    assert integrators
    assert all(designed._function_cache[k] is model._function_cache[k] for k in integrators)
    # The design information depends on x(t0) (it is not a design variable here): not shared.
    assert not any(key[0] == "design_information" for key in designed._function_cache)
    fresh = _relaxation_model(3.0)
    np.testing.assert_allclose(
        fisher_information(designed, template).information,
        fisher_information(fresh, template).information,
        rtol=1e-12,
    )
    k, b, t = 0.5, 1.0, template.sampling_times
    decay = np.exp(-k * t)
    rows = np.column_stack(
        [-t * (3.0 - b / k) * decay - b / k**2 * (1 - decay), (1 - decay) / k]
    ) / np.sqrt(template.noise_variance[0])
    np.testing.assert_allclose(
        fisher_information(designed, template).information, rows.T @ rows, rtol=1e-7
    )
    # The check's model of the designed state (carried over from the parent's) is that
    # state's model with the check's integrator, not the parent's initial state.
    settings = DoESettings().check_settings
    variant = designed._function_cache[("checking model", settings)]
    np.testing.assert_allclose(
        fisher_information(variant, template).information,
        fisher_information(fresh.with_settings(settings), template).information,
        rtol=1e-12,
    )
    assert check.value > log10_det(fisher_information(model, template).information)


def test_the_entering_check_reuses_its_interior_jacobian_and_still_names_a_dead_variable():
    """check_entering sums the Jacobian norms of dM/dz at the start and at a fixed
    interior point; the interior one is computed once per layout and θ. The cached
    norms equal a fresh Jacobian's, and a variable that does not enter (the weight of
    a sample at t = 0 of a zero initial state) is refused from every start."""
    from casadi_oed.nonlinear.optimal import design_problem

    template = BatchExperiment(TEMPLATE.profile, np.concatenate([[0.0], TIMES]), 1e-2)
    space = DesignSpace(sampling=SampleSelection(budget=3))
    nlp = design_problem(MODEL, template, space, "D", {})
    rng = np.random.default_rng(4)
    for _ in range(3):
        start = nlp.layout.lower + rng.uniform(size=nlp.layout.size) * (
            nlp.layout.upper - nlp.layout.lower
        )
        with pytest.raises(InputError, match=r"\['w\[0\]'\] do not enter the information"):
            nlp.check_entering(start)
    (cached,) = [
        value
        for key, value in MODEL._function_cache.items()
        if key[:2] == ("entering inside", id(nlp.function))
    ]
    inside = nlp.layout.lower + np.random.default_rng(0).uniform(0.2, 0.8, nlp.layout.size) * (
        nlp.layout.upper - nlp.layout.lower
    )
    z = ca.MX.sym("z", nlp.layout.size)
    fresh = ca.Function("j", [z], [ca.jacobian(ca.vec(nlp.function(z, nlp.thetas[0])), z)])
    np.testing.assert_allclose(
        cached, np.linalg.norm(np.asarray(fresh(inside)), axis=0), rtol=1e-12, atol=0
    )
    dead = nlp.layout.names.index("w[0]")
    assert cached[dead] == 0 and np.all(np.delete(cached, dead) > 0)


def test_the_reference_hold_matrix_is_the_hand_written_sensitivity_system():
    """reference_information hands Radau the reactor's (x, vec S) system as one matrix
    per hold; it equals the right-hand side written term by term (x' = J x,
    S' = J S + ∂(J x)/∂θ with ∂k/∂log A = k, ∂k/∂log E = −1000 E/(R T) k)."""
    from casadi_oed.cases.reactor import GAS_CONSTANT, _hold_matrix

    values = np.array([84.79, 371.72, 7.78, 15.05])
    rng = np.random.default_rng(9)
    for temperature in (300.0, 523.0, 700.0):
        factor = -1000.0 * values[2:] / (GAS_CONSTANT * temperature)
        (k1, k2), (d1, d2) = values[:2] * np.exp(factor), factor * values[:2] * np.exp(factor)
        y = rng.standard_normal(15)
        x, sens = y[:3], y[3:].reshape(3, 4)
        jacobian = np.array([[-k1, 0.0, 0.0], [k1, -k2, 0.0], [0.0, k2, 0.0]])
        direct = np.zeros((3, 4))
        direct[:, 0] = np.array([-1.0, 1.0, 0.0]) * k1 * x[0]
        direct[:, 2] = np.array([-1.0, 1.0, 0.0]) * d1 * x[0]
        direct[:, 1] = np.array([0.0, -1.0, 1.0]) * k2 * x[1]
        direct[:, 3] = np.array([0.0, -1.0, 1.0]) * d2 * x[1]
        expected = np.concatenate([jacobian @ x, (jacobian @ sens + direct).ravel()])
        np.testing.assert_allclose(_hold_matrix(temperature, values) @ y, expected, rtol=1e-13)
