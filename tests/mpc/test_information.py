"""mpc.InformationConstraint: the MPC that produces its own excitation (Bombois (2013) §7.4, C.58),
and reference case C5 (docs/cases.rst).

C5 runs (mpc.reference): OE G0 = 0.6 z⁻¹/(1 − 0.9 z⁻¹), λ = 1, N_p = N_c = 5,
|u| ≤ 1, |y| ≤ 1 soft, requirement R = γ χ²_0.99(2)/2 · V'' (MOOSE2, γ = 200),
window N = 3000, reference 0, θ = θ0 in the MPC.

What the Monte Carlo checks. The design guarantee of (7.7) (Bombois et al.,
MOOSE2) is probabilistic: if P⁻¹ ⪰ R, the ellipsoid U_θ0 = {θ : (θ − θ0)ᵀ P⁻¹
(θ − θ0) ≤ χ²_α} lies inside the application set E_app = {θ : (γ/2)(θ − θ0)ᵀ
V'' (θ − θ0) ≤ 1}, and θ̂ ∈ U_θ0 with probability α, so the identified model θ̂
lies in E_app with probability ≥ α. That fraction is asserted, and so is the
fraction of runs whose *identified* ellipsoid has the required shape, P̂⁻¹ ⪰ R
with the identified P̂⁻¹ = Σ ψ(θ̂)ψ(θ̂)ᵀ/σ̂² (C5 targets 1.1 R for this). Also
printed: the exact V(θ̂) ≤ 1/γ, θ0 ∈ U(θ̂), and the literal containment of
the whole identified U(θ̂) (centred at θ̂) in E_app, which the design does not
promise (U(θ̂) has about the size of U_θ0 ⊆ E_app but is off-centre; containment
with probability α is what P⁻¹ ⪰ 4R would guarantee).

Monte Carlo tolerance: with n runs and true probability p ≥ α, the fraction of
runs with θ̂ in the application set has standard error √(α(1−α)/n); the test
asserts at least α − 3 standard errors (n = 100: 0.99 − 0.030 = 0.960, i.e. at
most 4 misses).
"""

import numpy as np
import pytest

import casadi_oed as oed
import mpc
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.information import information_from_data
from casadi_oed.montecarlo import run_monte_carlo
from casadi_oed.uncertainty import inverse_square_root
from mpc.reference import c5_problem

STRUCTURE = oed.OE(1, 1, 1)
THETA0 = np.array([0.6, -0.9])


def experiment(n_samples=None, noise_variance=1.0, structure=STRUCTURE, theta=THETA0):
    """The Experiment of the tests: OE(1, 1, 1) at θ0 unless told otherwise."""
    return oed.Experiment.from_plant(oed.Plant(structure, theta, noise_variance), n_samples)


def test_tracker_matches_the_sample_information():
    for structure, theta in ((STRUCTURE, THETA0), (oed.ARX(2, 1, 1), [-1.2, 0.5, 0.8])):
        plant = oed.Plant(structure, theta, 0.5)
        data = oed.simulate(plant, np.random.default_rng(0).standard_normal(200), rng=1)
        model = mpc.PolynomialModel(structure, theta)
        tracker = mpc.InformationTracker(
            experiment(150, 0.5, structure, theta), model=model, start=20
        )
        for y, u in zip(data.y, data.u, strict=True):
            tracker.advance(y, u)
        window = oed.Dataset(data.u, data.y)
        _, psi = structure.prediction_error_and_gradient(theta, window.u, window.y)
        expected = psi[20:170].T @ psi[20:170] / 0.5
        np.testing.assert_allclose(tracker.information, expected, rtol=1e-12)
        full = mpc.InformationTracker(experiment(None, 0.5, structure, theta))
        for y, u in zip(data.y, data.u, strict=True):
            full.advance(y, u)
        np.testing.assert_allclose(
            full.information, information_from_data(structure, theta, window, 0.5), rtol=1e-12
        )
        # A new θ replays the data.
        full.set_theta(np.asarray(theta) * 1.01)
        reference = information_from_data(structure, np.asarray(theta) * 1.01, window, 0.5)
        np.testing.assert_allclose(full.information, reference, rtol=1e-12)


def small_problem(formulation, pacing=mpc.Pacing.SCHEDULE, window=150):
    """R reachable in `window` samples with |u| ≤ 1 and no output bound."""
    requirement = 0.5 * window * np.array([[2.0, -4.0], [-4.0, 20.0]])
    settings = mpc.InformationSettings(formulation=formulation, pacing=pacing)
    constraint = mpc.InformationConstraint(requirement, experiment(window), settings=settings)
    mpc_settings = mpc.MPCSettings(prediction_horizon=5, input_bounds=(-1.0, 1.0))
    return mpc.MPC(mpc.PolynomialModel(STRUCTURE, THETA0), mpc_settings, constraint)


@pytest.mark.parametrize(
    "formulation, pacing",
    [
        (mpc.PSDFormulation.MINORS, mpc.Pacing.SCHEDULE),
        (mpc.PSDFormulation.CHOLESKY, mpc.Pacing.SCHEDULE),
        (mpc.PSDFormulation.CHOLESKY, mpc.Pacing.EXTRAPOLATE),
    ],
)
def test_the_requirement_is_met_at_the_end_of_the_window(formulation, pacing):
    controller = small_problem(formulation, pacing)
    plant = oed.Plant(STRUCTURE, THETA0, 1.0)
    log = mpc.simulate_closed_loop(plant, controller, 150, rng=4)
    assert log.information_margin()[-1] >= 0.0
    final = log.information[-1] - controller.information.requirement
    assert np.linalg.eigvalsh(final).min() >= 0.0
    assert np.all(np.abs(log.u) <= 1.0)
    # Independent path: the sample information of the logged data.
    np.testing.assert_allclose(
        log.information[-1],
        information_from_data(STRUCTURE, THETA0, log.dataset(), 1.0),
        rtol=1e-10,
    )


def test_the_first_step_leaves_the_zero_excitation_saddle():
    controller = small_problem(mpc.PSDFormulation.MINORS)
    u = controller.step(0.0, 0.0)  # at rest, warm start u = 0: ψ ≡ 0 there
    solution = controller.last_solution
    assert abs(u) > 0.1 and np.abs(solution.plan).min() > 0.1
    assert solution.information_active
    # From rest, 5 samples cannot reach the scheduled 5/135 of R: a partial slack.
    assert 0.0 < solution.information_slack < 1.0


def test_plain_mpc_once_the_requirement_is_met():
    controller = small_problem(mpc.PSDFormulation.CHOLESKY, window=60)
    log = mpc.simulate_closed_loop(oed.Plant(STRUCTURE, THETA0, 1.0), controller, 80, rng=5)
    met = np.flatnonzero(log.information_margin() >= 0)[0]
    assert met < 60
    assert np.all(np.isnan(log.information_slack[met + 1 :]))
    assert np.allclose(log.u[65:], 0.0, atol=1e-6)  # back to regulation: no excitation


def test_start_slack_is_the_smallest_feasible_slack():
    constraint = mpc.InformationConstraint(np.array([[4.0, 1.0], [1.0, 2.0]]), experiment(100))
    constraint.attach(mpc.PolynomialModel(STRUCTURE, THETA0))
    values = np.concatenate([np.ones(5), [1.0, 0.5, 3.0], np.eye(2).ravel()])
    whitened = np.array([[0.2, 0.05], [0.05, 0.6]])
    slack = constraint.start_slack(whitened, values, 5)
    requirement = constraint.whitened_requirement

    def smallest(matrix):
        return np.linalg.eigvalsh(matrix).min()

    assert smallest(3.0 * (whitened - 0.5 * requirement) + slack * requirement) == pytest.approx(
        0.0, abs=1e-9
    )
    assert smallest(3.0 * (whitened - 0.5 * requirement) + 0.99 * slack * requirement) < 0
    assert constraint.start_slack(10 * np.eye(2), values, 5) == 0.0


def test_information_arguments_are_checked():
    with pytest.raises(InputError, match="positive semidefinite"):
        mpc.InformationConstraint(np.array([[1.0, 0.0], [0.0, -1.0]]), experiment(10))
    with pytest.raises(DimensionError, match="square"):
        mpc.InformationConstraint(np.ones((2, 3)), experiment(10))
    with pytest.raises(InputError, match="n_samples"):
        mpc.InformationConstraint(np.eye(2), experiment(None))  # no window length
    with pytest.raises(InputError, match="noise_variance"):
        mpc.InformationConstraint(np.eye(2), experiment(10, -1.0))
    with pytest.raises(InputTypeError, match="settings"):
        mpc.InformationConstraint(np.eye(2), experiment(10), settings={"backoff": 0.1})
    with pytest.raises(InputError, match="lead"):
        mpc.InformationSettings(lead=1.0)
    with pytest.raises(InputTypeError, match="formulation"):
        mpc.InformationSettings(formulation="cholesky")
    with pytest.raises(DimensionError, match="requirement must be 2x2"):
        mpc.MPC(
            mpc.PolynomialModel(STRUCTURE, THETA0),
            information=mpc.InformationConstraint(np.eye(3), experiment(10)),
        )


# -- reference case C5 ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def c5():
    problem = c5_problem()
    plant = problem.plant
    noise = np.random.default_rng(2013).standard_normal(problem.window)
    excited = mpc.simulate_closed_loop(plant, problem.controller(), problem.window, noise=noise)
    plain = mpc.simulate_closed_loop(
        plant, problem.controller(information=False), problem.window, noise=noise
    )
    return problem, excited, plain


def test_c5_requirement_met_inputs_within_bounds_and_violations_reported(c5):
    problem, log, _ = c5
    requirement = problem.requirement
    # R = γ χ²₀.₉₉(2)/2 · V''(θ0) (MOOSE2). Derived here independently of the module's
    # Gauss–Newton (2/M) JᵀJ (not the docstring's eigenvalues): the
    # full second differences of V itself, step 10⁻³ relative (V(θ0) = 0, so the two
    # Hessians coincide; truncation O(h²) ~ 1e-6, IPOPT noise / h² ~ 1e-4 measured).
    from casadi_oed.uncertainty import chi2_quantile

    theta, cost = problem.theta0, problem.application_cost
    steps = 1e-3 * np.abs(theta) * np.eye(2)
    second = np.array(
        [
            [
                (
                    cost(theta + a + b)
                    - cost(theta + a - b)
                    - cost(theta - a + b)
                    + cost(theta - a - b)
                )
                / (4 * a.sum() * b.sum())
                for b in steps
            ]
            for a in steps
        ]
    )
    scale = problem.requirement_scale * problem.gamma
    derived = scale * chi2_quantile(problem.alpha, 2) / 2 * second
    np.testing.assert_allclose(requirement, derived, rtol=1e-3)
    information = information_from_data(problem.structure, problem.theta0, log.dataset(), 1.0)
    np.testing.assert_allclose(information, log.information[-1], rtol=1e-10)
    margin = np.linalg.eigvalsh(information - requirement).min()
    assert margin >= 0.0
    assert log.information_margin()[-1] >= 0.0
    assert np.all(np.abs(log.u) <= 1.0)
    violation = log.output_violation(problem.settings.output_bounds)
    report = {
        "smallest eigenvalue of P^-1 - R": margin,
        "steps with noise-free |y| > 1": int(np.sum(violation > 1e-9)),
        "largest noise-free violation": float(violation.max()),
        "largest planned violation (slack)": float(log.output_slack.max()),
        "steps with measured |y| > 1": int(np.sum(np.abs(log.y) > 1.0)),
        "failed steps": int(np.sum(~log.success)),
    }
    print("C5:", report)
    assert report["failed steps"] == 0
    assert report["largest noise-free violation"] <= 1e-6  # measured, not assumed: reported above


def test_c5_input_does_not_depend_on_the_noise(c5):
    # The OE predictor ignores y and ψ is evaluated at the fixed θ0: the MPC's input
    # sequence is a deterministic function of the reference. The Monte Carlo study
    # below relies on this.
    problem, log, _ = c5
    noise = np.random.default_rng(7).standard_normal(300)
    other = mpc.simulate_closed_loop(problem.plant, problem.controller(), 300, noise=noise)
    np.testing.assert_allclose(other.u, log.u[:300], atol=1e-9)


def test_c5_tracking_cost_against_plain_mpc(c5):
    problem, log, plain = c5
    assert np.abs(plain.u).max() < 1e-12  # reference 0: the plain MPC never excites
    information = information_from_data(problem.structure, problem.theta0, plain.dataset(), 1.0)
    assert np.abs(information).max() < 1e-20  # no information at all
    excess = log.tracking_cost() - plain.tracking_cost()
    ratio = log.tracking_cost() / plain.tracking_cost()
    print(
        f"C5 tracking cost: with the information constraint {log.tracking_cost():.1f}, plain "
        f"MPC {plain.tracking_cost():.1f} (ratio {ratio:.3f}, excitation cost {excess:.1f})"
    )
    noise_free = log.y - log.noise
    assert excess == pytest.approx(
        np.sum(noise_free**2) + 2 * np.sum(noise_free * log.noise), rel=1e-9
    )
    assert 1.0 < ratio < 2.0
    # Where the ratio comes from. The plain MPC never excites, so
    # its cost is Σ e² (χ²(N): within N ± 5√(2N)). Meeting R forces the excitation's
    # own cost: ψ_b(t) = x(t) (the noise-free state), y − e = b x, so
    # Σ (y − e)² = b² Σ ψ_b² ≥ b² R_bb (the information of b is Σ ψ_b²/σ², σ² = 1).
    # The cross term Σ (y − e) e is N(0, Σ (y − e)²) given u, since u does not depend
    # on the noise (test above): |cross| ≤ 5 √Σ(y − e)².
    n = problem.window
    assert plain.tracking_cost() == pytest.approx(np.sum(plain.noise**2), rel=1e-12)
    assert abs(plain.tracking_cost() - n) <= 5 * np.sqrt(2 * n)
    own = np.sum(noise_free**2)
    assert own >= problem.theta0[0] ** 2 * problem.requirement[0, 0] * (1 - 1e-9)
    assert abs(np.sum(noise_free * log.noise)) <= 5 * np.sqrt(own)


def c5_trial(rng, index, u, problem):
    structure, theta0 = problem.structure, problem.theta0
    data = oed.simulate(oed.Plant(structure, theta0, 1.0), u, rng=rng)
    estimate = oed.identify(structure, data)
    ellipsoid = estimate.ellipsoid(problem.alpha)
    transform = inverse_square_root(problem.requirement)
    scaled = transform @ (estimate.information - problem.requirement) @ transform.T
    # Literal containment of the whole identified U(θ̂) in the (Taylor) application set:
    # the largest (γ/2)(θ − θ0)ᵀ V'' (θ − θ0) over the boundary of U (k = 2: a circle).
    angles = np.linspace(0.0, 2.0 * np.pi, 3601)
    values, vectors = np.linalg.eigh(estimate.information)
    factor = vectors / np.sqrt(values / ellipsoid.chi2)
    boundary = estimate.theta + (factor @ np.vstack([np.cos(angles), np.sin(angles)])).T
    contained = bool(np.all(problem.application_set_contains(boundary)))
    return {
        "theta": estimate.theta,
        "ellipsoid_contained": float(contained),
        "inside_application_set": float(problem.application_set_contains(estimate.theta)),
        "theta0_in_ellipsoid": float(ellipsoid.contains(theta0)),
        "identified_information_margin": float(np.linalg.eigvalsh(scaled).min()),
    }


@pytest.mark.slow
def test_c5_monte_carlo_identified_model_inside_the_application_set(c5):
    """θ̂ lands in the application set with probability ≥ α (Bombois (2013) (7.7)).

    Run count: the threshold is α − 3 binomial standard errors of the run count
    (0.95 − 0.065 at 100 runs), lower for fewer runs, so the 100 runs are kept.
    """
    from functools import partial

    problem, log, _ = c5
    runs = 100
    result = run_monte_carlo(
        partial(c5_trial, u=log.u, problem=problem), runs, seed=5, n_jobs=1, progress=False
    )
    assert len(result) == runs
    inside = result.stack("inside_application_set")
    alpha = problem.alpha
    threshold = alpha - 3.0 * np.sqrt(alpha * (1 - alpha) / runs)
    # The exact application cost at a few estimates (each needs 10 MPC solves).
    theta = result.stack("theta")
    exact = [problem.application_cost(t) <= 1.0 / problem.gamma for t in theta[:20]]
    print(
        f"C5 Monte Carlo ({runs} runs): θ̂ in the application set {inside.mean():.3f} "
        f"(threshold {threshold:.3f}); θ0 in U(θ̂) "
        f"{result.stack('theta0_in_ellipsoid').mean():.3f}; "
        f"exact V(θ̂) <= 1/γ in {np.mean(exact):.2f} of the first 20; identified P^-1 ⪰ R in "
        f"{np.mean(result.stack('identified_information_margin') >= 0):.2f}; whole U(θ̂) inside "
        f"the application set in {result.stack('ellipsoid_contained').mean():.2f}"
    )
    assert inside.mean() >= threshold
    assert np.mean(result.stack("identified_information_margin") >= 0) >= threshold
    assert np.mean(exact) >= 0.9


@pytest.mark.slow
def test_c5_monte_carlo_whole_identified_ellipsoid_inside_with_twice_the_radius():
    """With 4R the whole identified U(θ̂) is inside the application set w.p. ≥ α.

    Run count: the threshold is α − 3 binomial standard errors of the run count
    (0.885 at 100 runs), lower for fewer runs, so the 100 runs are kept; the
    window of 6000 samples is what carries 4R under |u| ≤ 1, not a Monte Carlo size.
    """
    # Asking the MPC for 4R (twice the radius, mpc.reference.C5Problem.requirement_scale)
    # puts the whole identified U(θ̂) inside the unchanged application set whenever
    # θ0 ∈ U(θ̂), i.e. with probability α: literal containment, at α − 3 SE.
    from functools import partial

    problem = c5_problem(window=6000, requirement_scale=4.0)
    noise = np.random.default_rng(2013).standard_normal(problem.window)
    log = mpc.simulate_closed_loop(problem.plant, problem.controller(), problem.window, noise=noise)
    assert log.information_margin()[-1] >= 0.0 and np.all(np.abs(log.u) <= 1.0)
    assert int(np.sum(~log.success)) == 0
    runs = 100
    result = run_monte_carlo(
        partial(c5_trial, u=log.u, problem=problem), runs, seed=5, n_jobs=1, progress=False
    )
    contained = result.stack("ellipsoid_contained").mean()
    alpha = problem.alpha
    violation = log.output_violation(problem.settings.output_bounds)
    print(
        f"C5 with 4R: whole U(θ̂) inside the application set in {contained:.2f} of {runs} runs; "
        f"noise-free |y| > 1 on {int(np.sum(violation > 1e-9))} steps (max excess "
        f"{violation.max():.2f}); tracking cost {log.tracking_cost():.0f}"
    )
    assert contained >= alpha - 3.0 * np.sqrt(alpha * (1 - alpha) / runs)
