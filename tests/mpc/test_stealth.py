"""mpc.Stealth (Bombois (2013) §7.4, Figure 7.3): exactness with G_init = G0, the stealth
information formula against Monte Carlo, and the leakage when G_init ≠ G0.

Monte Carlo tolerance: the covariance test uses n = 1000 runs; the Frobenius
error of a sample covariance of n draws has standard deviation
√((‖P‖²_F + (tr P)²)/n)/‖P‖_F, which the test computes and requires below 5 %,
so the 15 % bound sits at least three standard deviations from the truth.
"""

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.signal import lfilter

import casadi_oed as oed
import mpc
from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.information import information_from_data
from casadi_oed.montecarlo import run_monte_carlo

OE = oed.OE(1, 1, 1)
THETA0 = np.array([0.6, -0.9])  # case C5's plant
G0 = OE.transfer_functions(THETA0)[0]


def test_discrete_filter_is_lfilter():
    x = np.random.default_rng(0).standard_normal(100)
    for num, den in (
        ([0.0, 0.5, 0.2], [1.0, -1.2, 0.5]),
        ([1.0, -0.5], [1.0]),
        ([2.0], [1.0, 0.3]),
    ):
        filt = mpc.DiscreteFilter((np.array(num), np.array(den)))
        np.testing.assert_allclose([filt.step(v) for v in x], lfilter(num, den, x), atol=1e-12)
    assert mpc.DiscreteFilter(G0).strictly_proper


def arx_problem():
    """ARX plant and an MPC that uses the measured output (its predictor is ARX)."""
    structure = oed.ARX(2, 2, 1)
    theta = np.array([-1.5, 0.7, 1.0, 0.5])
    plant = oed.Plant(structure, theta, 0.1)
    settings = mpc.MPCSettings(
        prediction_horizon=8, rate_weight=0.05, input_bounds=(-0.4, 0.4), output_bounds=(-2.0, 2.0)
    )
    return plant, lambda: mpc.MPC(mpc.PolynomialModel(structure, theta), settings)


def square(n, period=40):
    return np.where((np.arange(n) // (period // 2)) % 2 == 0, 1.0, -1.0)


def regulated_loop():
    """The ARX loop of arx_problem with a square reference, and its unexcited run."""
    plant, controller = arx_problem()
    g0 = plant.transfer_functions()[0]
    n = 200
    noise = np.sqrt(0.1) * np.random.default_rng(1).standard_normal(n)
    r = 0.3 * np.random.default_rng(2).standard_normal(n)
    reference = 0.8 * square(n + 20)
    unexcited = mpc.simulate_closed_loop(plant, controller(), n, reference=reference, noise=noise)
    return plant, controller, g0, n, noise, r, reference, unexcited


def test_stealth_with_the_true_model_leaves_the_loop_untouched():
    plant, controller, g0, n, noise, r, reference, unexcited = regulated_loop()
    # The unclipped form of Bombois (2013) §7.4 (input_bounds=(-inf, inf)): u = u_e + r exactly.
    unbounded = mpc.Stealth(controller(), g0, r, input_bounds=(-np.inf, np.inf))
    excited = mpc.simulate_closed_loop(plant, unbounded, n, reference=reference, noise=noise)
    # The controller is nonlinear here: its input bounds are active on many steps.
    assert np.sum(np.abs(unexcited.u) >= 0.4 - 1e-9) > 20
    g0_r = lfilter(*oed.structures.tf_to_polynomials(g0), r)
    np.testing.assert_allclose(excited.r, r, atol=0)
    np.testing.assert_allclose(excited.u - r, unexcited.u, atol=1e-9)
    np.testing.assert_allclose(excited.y - g0_r, unexcited.y, atol=1e-9)
    np.testing.assert_allclose(excited.feedback, unexcited.y, atol=1e-9)
    assert np.abs(excited.u).max() > 0.4 + 0.1  # which breaks the physical bound
    leak = mpc.leakage(excited, unexcited, g0)
    assert leak["input_max"] < 1e-9 and leak["output_max"] < 1e-9
    # Without stealth the same r does change what the controller does.
    classic = mpc.simulate_closed_loop(
        plant, controller(), n, reference=reference, noise=noise, excitation=r
    )
    assert np.abs(classic.u - classic.r - unexcited.u).max() > 1e-2


def test_bounded_stealth_keeps_the_input_bound_and_stays_invisible():
    """Default: r is clipped to the MPC's slack; the loop is still untouched (exactly)."""
    plant, controller, g0, n, noise, r, reference, unexcited = regulated_loop()
    excited = mpc.simulate_closed_loop(
        plant, mpc.Stealth(controller(), g0, r), n, reference=reference, noise=noise
    )
    assert np.abs(excited.u).max() <= 0.4 + 1e-12
    applied = excited.r
    # The applied excitation is r clipped to [−0.4 − u_e, 0.4 − u_e] (u_e inside the bounds).
    np.testing.assert_allclose(
        applied, np.clip(r, -0.4 - unexcited.u, 0.4 - unexcited.u), atol=1e-9
    )
    clipped = int(np.sum(np.abs(applied - r) > 0))
    assert clipped > 10  # the bounds are active: this test exercises the clipping
    assert excited.metadata["stealth"]["clipped_steps"] == clipped
    assert excited.metadata["stealth"]["clipped_energy"] == pytest.approx(
        np.sum((r - applied) ** 2)
    )
    g0_r = lfilter(*oed.structures.tf_to_polynomials(g0), applied)
    np.testing.assert_allclose(excited.u - applied, unexcited.u, atol=1e-9)
    np.testing.assert_allclose(excited.y - g0_r, unexcited.y, atol=1e-9)
    leak = mpc.leakage(excited, unexcited, g0)
    assert leak["input_max"] < 1e-9 and leak["output_max"] < 1e-9
    # A classic (non-stealth) excitation is clipped the same way: the bound is physical.
    classic = mpc.simulate_closed_loop(
        plant, controller(), n, reference=reference, noise=noise, excitation=r
    )
    assert np.abs(classic.u).max() <= 0.4 + 1e-12
    assert np.sum(np.abs(classic.r - r) > 0) > 10


def test_excitation_in_slack_never_pushes_the_input_further_out():
    bounds = (-1.0, 1.0)
    assert mpc.excitation_in_slack(0.5, 0.8, bounds) == pytest.approx(0.2)
    assert mpc.excitation_in_slack(-0.5, -0.8, bounds) == pytest.approx(-0.2)
    assert mpc.excitation_in_slack(0.3, 0.2, bounds) == 0.3
    # u_c above the bound (an unsaturated controller): r may pull it back, never push.
    assert mpc.excitation_in_slack(0.4, 1.5, bounds) == 0.0
    assert mpc.excitation_in_slack(-0.4, 1.5, bounds) == -0.4
    assert mpc.excitation_in_slack(0.4, 0.0, (-np.inf, np.inf)) == 0.4
    with pytest.raises(InputError, match="input_bounds"):
        mpc.Stealth(mpc.LinearController(0.5), G0, np.zeros(3), input_bounds=(1.0, -1.0))
    with pytest.raises(InputError, match="g_init has a direct feedthrough"):
        mpc.Stealth(mpc.LinearController(0.5, (-1, 1)), 0.5, np.zeros(3))


def test_leakage_when_g_init_differs_from_g0():
    plant, controller = arx_problem()
    g0 = plant.transfer_functions()[0]
    theta_init = plant.theta * np.array([1.0, 1.0, 1.1, 0.9])
    g_init = plant.structure.transfer_functions(theta_init)[0]
    n = 300
    noise = np.sqrt(0.1) * np.random.default_rng(3).standard_normal(n)
    r = 0.3 * np.random.default_rng(4).standard_normal(n)
    unexcited = mpc.simulate_closed_loop(plant, controller(), n, noise=noise)
    excited = mpc.simulate_closed_loop(plant, mpc.Stealth(controller(), g_init, r), n, noise=noise)
    leak = mpc.leakage(excited, unexcited, g0)
    assert leak["input"] > 1e-3  # a 10 % error in b is visible
    # Independent path, exact for the (nonlinear, constrained) MPC: the controller sees
    # y − G_init r_a = y_e' + (G0 − G_init) r_a, so the leakage is the unexcited loop's
    # response to the output disturbance d = (G0 − G_init) r_a, which for the ARX plant
    # (H0 = 1/A0) is the noise e + A0 d.
    applied = excited.r
    b0, a0 = oed.structures.tf_to_polynomials(g0)
    bi, ai = oed.structures.tf_to_polynomials(g_init)
    d = lfilter(b0, a0, applied) - lfilter(bi, ai, applied)
    disturbed = mpc.simulate_closed_loop(
        plant, controller(), n, noise=noise + lfilter(a0, [1.0], d)
    )
    np.testing.assert_allclose(excited.u - applied, disturbed.u, atol=1e-7)
    assert np.linalg.norm(disturbed.u - unexcited.u) / np.linalg.norm(applied) == pytest.approx(
        leak["input"], rel=1e-6
    )
    # With a linear controller the leakage is (G0 − G_init) r through the loop, exactly:
    # u − r − u_e = −C S0 (G0 − G_init) r.
    gain = 0.3
    linear = mpc.simulate_closed_loop(plant, mpc.LinearController(gain), n, noise=noise)
    leaked = mpc.simulate_closed_loop(
        plant, mpc.Stealth(mpc.LinearController(gain), g_init, r), n, noise=noise
    )
    b0, a0 = oed.structures.tf_to_polynomials(g0)
    bi, ai = oed.structures.tf_to_polynomials(g_init)
    seen = lfilter(b0, a0, r) - lfilter(bi, ai, r)  # what the controller sees of r
    predicted = -gain * lfilter(a0, np.polyadd(a0[::-1], gain * b0[::-1])[::-1], seen)
    np.testing.assert_allclose(leaked.u - r - linear.u, predicted, atol=1e-10)


def test_from_design_realises_a_stealth_design():
    hessian = np.array([[3.4468, -2.4934], [-2.4934, 6.3054]])
    constraint = oed.ApplicationConstraint.moose2(hessian, 20.0, 0.95)
    design = oed.least_costly_design(
        oed.Experiment(OE, THETA0, 1.0, 500, setting="stealth"),
        [constraint],
        spectrum=oed.MASpectrum(5),
    )
    stealth = mpc.Stealth.from_design(mpc.LinearController(0.5), design, rng=0)
    assert stealth.excitation.size == 500
    np.testing.assert_allclose(stealth.excitation, design.realize(500, 0))
    np.testing.assert_allclose(stealth.model_filter.numerator, [0.0, 0.6])
    plant = oed.Plant(OE, THETA0, 1.0)
    log = mpc.simulate_closed_loop(plant, stealth, 500, rng=1)
    np.testing.assert_array_equal(log.r, stealth.excitation)
    np.testing.assert_allclose(log.u, log.controller_output + log.r)
    with pytest.raises(InputError, match="excitation is given twice"):
        mpc.simulate_closed_loop(plant, stealth, 10, rng=1, excitation=np.ones(10))
    closed = oed.least_costly_design(
        oed.Experiment(OE, THETA0, 1.0, 500, controller_id=0.5),
        [constraint],
        spectrum=oed.MASpectrum(5),
    )
    with pytest.raises(InputError, match="setting must be 'stealth'"):
        mpc.Stealth.from_design(mpc.LinearController(0.5), closed, rng=0)
    with pytest.raises(InputTypeError, match="design"):
        mpc.Stealth.from_design(mpc.LinearController(0.5), {"setting": "stealth"})
    with pytest.raises(InputTypeError, match="controller"):
        mpc.Stealth(42, G0, np.zeros(3))


@dataclass(frozen=True)
class StealthStudy:
    """One closed-loop stealth experiment on C5's plant under a saturated controller."""

    design: oed.Design
    n_samples: int = 500
    gain: float = 0.5
    saturation: float = 0.3

    def controller(self):
        return mpc.LinearController(self.gain, (-self.saturation, self.saturation))

    def __call__(self, rng, index):
        plant = oed.Plant(OE, THETA0, 1.0)
        # The formula is the unclipped form of Bombois (2013) §7.4: the saturation is the
        # controller's nonlinearity here, not a bound on the applied input.
        stealth = mpc.Stealth.from_design(
            self.controller(), self.design, rng=rng, input_bounds=(-np.inf, np.inf)
        )
        log = mpc.simulate_closed_loop(plant, stealth, self.n_samples, rng=rng)
        estimate = oed.identify(OE, log.dataset())
        saturated = np.mean(np.abs(log.controller_output) >= self.saturation - 1e-12)
        return {"theta": estimate.theta, "saturated": saturated}


def noise_information(study, repeats, rng):
    """M_e of Bombois (2013) §7.4 from unexcited runs (r = 0), per N samples."""
    total = np.zeros((2, 2))
    plant = oed.Plant(OE, THETA0, 1.0)
    for _ in range(repeats):
        log = mpc.simulate_closed_loop(plant, study.controller(), study.n_samples, rng=rng)
        total += information_from_data(OE, THETA0, log.dataset(), 1.0)
    return total / repeats


@pytest.mark.slow
def test_stealth_information_formula_matches_the_monte_carlo_covariance():
    """The Monte Carlo covariance of θ̂ against (I_r + M_e)⁻¹ of Bombois (2013) §7.4.

    Run count: the 15 % Frobenius bound is to be at least 3 sampling standard
    deviations, √((‖P‖²_F + (tr P)²)/n)/‖P‖_F ≤ 0.05 (asserted as ``sampling``).
    For this P, (‖P‖²_F + (tr P)²)/‖P‖²_F = 2.24, so n ≥ 2.24/0.05² = 896; 920 runs
    give 0.0493 (measured error 0.023). The saturated fraction (> 0.2, measured
    0.56) is a mean over all samples and needs no more.
    """
    hessian = np.array([[3.4468, -2.4934], [-2.4934, 6.3054]])
    constraint = oed.ApplicationConstraint.moose2(hessian, 20.0, 0.95)
    design = oed.least_costly_design(
        oed.Experiment(OE, THETA0, 1.0, 500, setting="stealth"),
        [constraint],
        spectrum=oed.MASpectrum(5),
    )
    study = StealthStudy(design)
    excitation = oed.information_matrix(
        oed.Experiment(OE, THETA0, 1.0, 500, setting="stealth"), design.spectrum
    )
    np.testing.assert_allclose(excitation, design.information, rtol=1e-8)
    m_e = noise_information(study, 40, np.random.default_rng(11))
    predicted = np.linalg.inv(excitation + m_e)
    runs = 920
    result = run_monte_carlo(study, runs, seed=99, n_jobs=2, progress=False)
    assert len(result) == runs and not result.failures
    theta = result.stack("theta")
    sample = np.cov(theta.T)
    error = np.linalg.norm(sample - predicted) / np.linalg.norm(predicted)
    sampling = np.sqrt(
        (np.linalg.norm(predicted) ** 2 + np.trace(predicted) ** 2) / runs
    ) / np.linalg.norm(predicted)
    without_m_e = np.linalg.norm(sample - np.linalg.inv(excitation)) / np.linalg.norm(sample)
    print(
        f"stealth covariance: relative Frobenius error {error:.3f} (sampling sd {sampling:.3f}); "
        f"M_e / excitation information trace ratio {np.trace(m_e) / np.trace(excitation):.3f}; "
        f"error if M_e is neglected {without_m_e:.3f}; controller saturated on "
        f"{result.stack('saturated').mean():.2f} of the samples"
    )
    assert sampling < 0.05
    assert error < 0.15
    assert result.stack("saturated").mean() > 0.2  # a nonlinear controller indeed


def test_fit_excitation_to_slack_rehearsal_is_the_closed_loop_information():
    """The superposition rehearsal against the closed-loop stealth run (same noise, G_init = G0)."""
    plant, _ = arx_problem()
    structure, theta = plant.structure, plant.theta
    g0 = plant.transfer_functions()[0]
    n, bounds = 300, (-0.6, 0.6)

    def controller():
        return mpc.LinearController(0.4, bounds)

    noise = np.sqrt(0.1) * np.random.default_rng(5).standard_normal(n)
    r = 0.4 * np.random.default_rng(6).standard_normal(n)
    routine = mpc.simulate_closed_loop(plant, controller(), n, noise=noise)
    unclipped = mpc.simulate_closed_loop(
        plant, mpc.Stealth(controller(), g0, r, input_bounds=(-np.inf, np.inf)), n, noise=noise
    )
    requirement = 0.9 * information_from_data(structure, theta, unclipped.dataset(), 0.1)
    experiment = oed.Experiment.from_plant(oed.Plant(structure, theta, 0.1), n)
    fit = mpc.fit_excitation_to_slack(r, routine, experiment, requirement, bounds)
    assert fit.unscaled_margin < 0 < fit.scale - 1  # clipping lost information; r is scaled up
    assert 0 < fit.clipped_fraction < 1
    excited = mpc.simulate_closed_loop(
        plant, mpc.Stealth(controller(), g0, fit.excitation), n, noise=noise
    )
    assert np.abs(excited.u).max() <= bounds[1] + 1e-12
    achieved = information_from_data(structure, theta, excited.dataset(), 0.1)
    margin = oed.uncertainty.information_margin(achieved, requirement)
    assert margin == pytest.approx(fit.margin, abs=1e-9)
    assert margin == pytest.approx(0.0, abs=1e-6)  # the smallest κ meeting the target 0
    # The same data without scaling: the rehearsal's unscaled margin is the run's.
    plain_run = mpc.simulate_closed_loop(plant, mpc.Stealth(controller(), g0, r), n, noise=noise)
    unscaled = information_from_data(structure, theta, plain_run.dataset(), 0.1)
    assert oed.uncertainty.information_margin(unscaled, requirement) == pytest.approx(
        fit.unscaled_margin, abs=1e-9
    )
    with pytest.raises(oed.errors.InfeasibleDesignError, match="too little slack"):
        mpc.fit_excitation_to_slack(r, routine, experiment, 50 * requirement, bounds)
    with pytest.raises(oed.errors.DimensionError, match="routine"):
        mpc.fit_excitation_to_slack(r, routine.dataset(0, 100), experiment, requirement, bounds)
