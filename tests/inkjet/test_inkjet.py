"""Tests of the inkjet case study: physics, identification, pulse bounds, design."""

import warnings

import numpy as np
import pytest
from scipy.signal import cont2discrete, ss2tf

import casadi_oed as oed
from casadi_oed.criteria import Criterion, format_summary
from casadi_oed.errors import InputError, SolverError
from inkjet.design import CONTINUATION_TAPERS_US, PulseDesign, reference_output
from inkjet.evaluation import dod_curve, jetting_instant, neighbour_effect
from inkjet.identification import (
    identify_sweep,
    periodic_experiment,
    simulate_model,
    to_fast_rate,
)
from inkjet.model_set import linearised_resonance
from inkjet.plots import plot_reference
from inkjet.pulse import STANDARD_PULSE, PulseBounds, pulse_signal, pulse_train
from inkjet.simulator import HeadParameters, Printhead, drops

JETTING_US = 12.6
"""Jetting instant of the standard pulse on the default head (peak nozzle velocity)."""


@pytest.fixture(scope="module")
def sweep():
    head = Printhead(HeadParameters(), 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return identify_sweep(head, [20.0, 60.0], np.random.default_rng(1))


def test_linearisation_matches_simulated_small_pulse_in_time_and_frequency():
    head = Printhead(HeadParameters(), 1)
    linear = head.linearise(0.0)
    u = 0.3 * pulse_train(STANDARD_PULSE, [0.0], 2000)  # 7.5 V: below the jetting threshold
    simulation = head.simulate(u)
    assert simulation.velocity.max() < HeadParameters().capillary_speed
    simulated = simulation.y[0]
    state = np.zeros(linear["A"].shape[0])
    predicted = np.zeros(u.size)
    for t in range(u.size):
        predicted[t] = (linear["C"] @ state)[0]
        state = linear["A"] @ state + linear["B"][:, 0] * u[t]
    # RK4 at h = 0.1 µs against the exact ZOH map: the piezo lag (h/τ_p = 0.5) dominates.
    assert np.max(np.abs(simulated - predicted)) < 5e-3 * np.max(np.abs(simulated))
    # Frequency response of (A, B, C) against the FFT ratio of the simulated record.
    spectrum_y, spectrum_u = np.fft.rfft(simulated), np.fft.rfft(u)
    bins = np.array([4, 8, 12])  # 20, 40, 60 kHz at 2000 samples of 0.1 µs
    z = np.exp(1j * 2 * np.pi * bins / u.size)
    model = [
        (linear["C"] @ np.linalg.solve(zk * np.eye(len(state)) - linear["A"], linear["B"]))[0, 0]
        for zk in z
    ]
    np.testing.assert_allclose(spectrum_y[bins] / spectrum_u[bins], model, rtol=0.02)


def test_refill_moves_first_resonance_up_and_damping_down():
    head = Printhead(HeadParameters(), 1)
    rest, refilled = linearised_resonance(head, 0.0), linearised_resonance(head, 150.0)
    assert refilled.frequency > rest.frequency + 2.0
    assert refilled.damping < rest.damping


def test_fast_rate_map_matches_zero_order_hold_of_the_continuous_system():
    a = np.array([[0.0, 1.0], [-0.4, -0.1]])
    b, c, d = np.array([[0.0], [1.0]]), np.array([[1.0, 0.3]]), np.zeros((1, 1))
    slow = ss2tf(*cont2discrete((a, b, c, d), 0.8, "zoh")[:4])
    fast = ss2tf(*cont2discrete((a, b, c, d), 0.1, "zoh")[:4])
    numerator, denominator = to_fast_rate(slow[0][0], slow[1], 8)
    np.testing.assert_allclose(denominator, fast[1], atol=1e-10)
    np.testing.assert_allclose(numerator, fast[0][0], atol=1e-10)


def test_identified_models_fit_fresh_data_and_contain_the_linearisation(sweep):
    models, model_set = sweep
    head = Printhead(HeadParameters(), 1)
    for model in models:
        # Identified vs fresh data, twice: the stored fit and a new record.
        assert model.direct_fit >= 95.0
        assert model.cross_fit >= 95.0
        fresh = periodic_experiment(
            Printhead(HeadParameters(), 3), model.dod_frequency, np.random.default_rng(7)
        )
        assert oed.compare(model.cross, fresh[1]).fit >= 95.0
        # Identified vs the simulator's linearisation at the same refill.
        linear = linearised_resonance(head, model.mean_refill)
        assert abs(model.resonance.frequency - linear.frequency) < 0.3
        assert abs(model.resonance.damping - linear.damping) < 0.003
        assert model_set.contains(linear.frequency, linear.damping)
    low = models[0]
    assert low.direct.metadata["sampling_time_us"] == pytest.approx(0.1)
    assert np.all(np.isfinite(low.direct_identified.covariance))
    # The refill moves the first resonance up between 20 and 60 kHz.
    assert models[1].resonance.frequency > models[0].resonance.frequency + 0.4
    with pytest.raises(InputError, match="dod_frequency = 80 kHz is outside"):
        model_set.check_dod(80.0)


@pytest.mark.parametrize(
    ("zeta", "message"),
    [
        (np.r_[0.2, STANDARD_PULSE[1:]], "t_rR = 0.2 µs is outside"),
        (np.r_[STANDARD_PULSE[:3], 40.0, STANDARD_PULSE[4:]], "V_R = 40 V is outside"),
        (np.r_[1.0, 7.0, 2.0, 25.0, STANDARD_PULSE[4:]], "t_rR = 1 µs .* slew rate 25"),
        (np.r_[2.0, 11.0, 2.0, 25.0, STANDARD_PULSE[4:]], "pulse length 16 µs exceeds"),
    ],
)
def test_pulses_outside_physical_bounds_raise_naming_the_argument(zeta, message):
    with pytest.raises(InputError, match=message):
        PulseBounds().check(zeta)


def test_delay_outside_bounds_raises():
    with pytest.raises(InputError, match="delay t_a = 13 µs"):
        PulseBounds().check(STANDARD_PULSE, 13.0)


def test_smoothed_pulse_is_the_trapezoid_away_from_corners():
    time = np.array([1.0, 5.0, 10.0, 20.0])
    np.testing.assert_allclose(
        pulse_signal(STANDARD_PULSE, time), [12.5, 25.0, 12.5, 0.0], atol=1e-6
    )


def test_design_beats_a_brute_force_grid_over_the_delay(sweep):
    _, model_set = sweep
    nominal = model_set.nominal.structure.polynomials(model_set.nominal.theta)
    cross = model_set.cross.structure.polynomials(model_set.cross.theta)
    models = [(nominal["b"], nominal["f"])]
    reference = reference_output(nominal["b"], nominal["f"], part_a_end=JETTING_US)
    problem = PulseDesign(1)
    result = problem.solve(models, (cross["b"], cross["f"]), reference)
    grid = [
        problem.costs(result.zeta, delay, models, (cross["b"], cross["f"]), reference)[0]
        for delay in np.linspace(0.0, 12.0, 61)
    ]
    assert result.worst_case <= min(grid) + 1e-6
    standard = problem.costs(STANDARD_PULSE, 0.0, models, (cross["b"], cross["f"]), reference)
    assert result.worst_case < 0.8 * standard[0]


def test_design_that_does_not_converge_raises_solver_error(sweep):
    _, model_set = sweep
    nominal = model_set.nominal.structure.polynomials(model_set.nominal.theta)
    cross = model_set.cross.structure.polynomials(model_set.cross.theta)
    reference = reference_output(nominal["b"], nominal["f"], part_a_end=JETTING_US)
    with pytest.raises(SolverError, match="did not converge") as error:
        PulseDesign(1, max_iterations=2).solve(
            [(nominal["b"], nominal["f"])], (cross["b"], cross["f"]), reference
        )
    assert error.value.status == "Maximum_Iterations_Exceeded"


def test_dod_curve_drop_speeds_and_threshold():
    head = Printhead(HeadParameters(), 1)
    curve = dod_curve(head, STANDARD_PULSE, np.array([20.0, 70.0]), n_drops=4)
    # The first drop starts from rest: the same speed at every DoD frequency.
    assert curve.speeds[0, 0] == pytest.approx(curve.speeds[1, 0], rel=1e-9)
    assert 5.0 < curve.speeds[0, 0] < 12.0
    # The 70 kHz train rings up the residual oscillation of the first mode (≈ 72 kHz).
    assert curve.speeds[1, -1] > curve.speeds[1, 0] + 3.0
    weak = STANDARD_PULSE.copy()
    weak[3] = 5.0
    assert np.all(np.isnan(dod_curve(head, weak, np.array([20.0]), n_drops=2).speeds))


def test_dod_spread_is_caused_by_residual_oscillation():
    """Standard pulse: the spread collapses when the channel is at rest before each pulse."""
    head = Printhead(HeadParameters(), 1)
    frequencies = np.array([20.0, 35.0, 45.0, 70.0])
    ringing = dod_curve(head, STANDARD_PULSE, frequencies)
    at_rest = dod_curve(head, STANDARD_PULSE, frequencies, quiet=True)
    assert ringing.spread > 8.0
    assert at_rest.spread < 0.1 * ringing.spread
    # The first drop of every train starts from rest either way.
    np.testing.assert_allclose(ringing.speeds[:, 0], at_rest.speeds[:, 0], rtol=1e-9)


def test_delay_between_neighbours_reduces_their_effect_on_a_drop(sweep):
    _, model_set = sweep
    nominal = model_set.nominal.structure.polynomials(model_set.nominal.theta)
    cross = model_set.cross.structure.polynomials(model_set.cross.theta)
    reference = reference_output(nominal["b"], nominal["f"], part_a_end=JETTING_US)
    result = PulseDesign(1).solve(
        [(nominal["b"], nominal["f"])], (cross["b"], cross["f"]), reference
    )
    # Bombois (2013): 7.93 µs on the real head; here ≈ 10.0 µs (the run_chapter summary reports it).
    assert 8.0 < result.delay < 11.0
    head = Printhead(HeadParameters(), 3)
    assert neighbour_effect(head, result.zeta, result.delay) < neighbour_effect(
        head, result.zeta, 0.0
    )


def test_jetting_instant_is_the_peak_nozzle_velocity_of_a_lone_drop():
    head = Printhead(HeadParameters(), 1)
    instant = jetting_instant(head, STANDARD_PULSE)
    # Two ways: the drop record of the simulator, and the argmax of the raw velocity.
    simulation = head.simulate(pulse_train(STANDARD_PULSE, [0.0], 500))
    assert instant == pytest.approx(simulation.time[np.argmax(simulation.velocity[0])])
    record = drops(simulation, np.zeros(1, dtype=int), head.parameters)[0]
    assert instant == pytest.approx(record.time[0])
    assert instant == pytest.approx(JETTING_US, abs=0.05)
    # It is the PAINT signal's deepest point (Fig. 10.4): the wave that jets the drop.
    assert abs(simulation.time[np.argmin(simulation.y[0])] - instant) < 0.3
    weak = STANDARD_PULSE.copy()
    weak[3] = 5.0
    with pytest.raises(InputError, match="jets no drop"):
        jetting_instant(head, weak)
    with pytest.raises(InputError, match="one channel"):
        jetting_instant(Printhead(HeadParameters(), 3), STANDARD_PULSE)


def test_reference_keeps_part_a_and_zeroes_part_b(sweep):
    _, model_set = sweep
    nominal = model_set.nominal.structure.polynomials(model_set.nominal.theta)
    reference = reference_output(nominal["b"], nominal["f"], part_a_end=JETTING_US, taper=1.0)
    time = 0.1 * np.arange(1000)
    response = simulate_model(nominal["b"], nominal["f"], pulse_signal(STANDARD_PULSE, time))
    part_a, part_b = time <= JETTING_US, time >= JETTING_US + 1.0
    np.testing.assert_allclose(reference[part_a], response[part_a], rtol=1e-12)
    assert np.all(reference[part_b] == 0.0)
    # The residual that Bombois (2013)'s 15 µs split would keep is a sizeable part of y_ref.
    seed = reference_output(nominal["b"], nominal["f"])
    kept = (time > JETTING_US) & (time < 18.0)
    assert np.sum(seed[kept] ** 2) > 0.05 * np.sum(seed**2)
    with pytest.raises(InputError, match="part_a_end"):
        reference_output(nominal["b"], nominal["f"], part_a_end=150.0)
    with pytest.raises(InputError, match="taper"):
        reference_output(nominal["b"], nominal["f"], taper=-1.0)


def test_hard_split_is_the_default_and_the_limit_of_short_tapers(sweep):
    _, model_set = sweep
    nominal = model_set.nominal.structure.polynomials(model_set.nominal.theta)
    time = 0.1 * np.arange(1000)
    response = simulate_model(nominal["b"], nominal["f"], pulse_signal(STANDARD_PULSE, time))
    hard = reference_output(nominal["b"], nominal["f"], part_a_end=JETTING_US, taper=0.0)
    # Bombois (2013)'s split (Fig. 10.8): the response up to the jetting instant, zero after it.
    np.testing.assert_array_equal(hard, np.where(time <= JETTING_US, response, 0.0))
    default = reference_output(nominal["b"], nominal["f"], part_a_end=JETTING_US)
    np.testing.assert_array_equal(default, hard)
    # Independent path: a taper shorter than one sample, between two samples, is the step.
    split = JETTING_US + 0.04
    short = reference_output(nominal["b"], nominal["f"], part_a_end=split, taper=0.02)
    step = reference_output(nominal["b"], nominal["f"], part_a_end=split, taper=0.0)
    np.testing.assert_array_equal(short, step)
    np.testing.assert_array_equal(step, np.where(time <= split, response, 0.0))


def test_continuation_reaches_a_design_of_the_hard_split_that_jets(sweep):
    _, model_set = sweep
    nominal = model_set.nominal.structure.polynomials(model_set.nominal.theta)
    cross = model_set.cross.structure.polynomials(model_set.cross.theta)
    models, pair = [(nominal["b"], nominal["f"])], (cross["b"], cross["f"])
    references = [
        reference_output(nominal["b"], nominal["f"], part_a_end=JETTING_US, taper=taper)
        for taper in CONTINUATION_TAPERS_US
    ]
    problem = PulseDesign(1)
    stages = problem.solve_sequence(models, pair, references)
    assert len(stages) == len(references) == 2
    first, last = stages
    # Stage 1 is the plain solve of the tapered y_ref from the standard pulse.
    alone = problem.solve(models, pair, references[0])
    assert first.worst_case == pytest.approx(alone.worst_case, rel=1e-6)
    # The last stage starts from the first: IPOPT descends from that point on the hard split.
    start = problem.costs(first.zeta, first.delay, models, pair, references[-1])[0]
    assert last.worst_case <= start + 1e-9
    assert last.worst_case == pytest.approx(
        problem.costs(last.zeta, last.delay, models, pair, references[-1])[0], rel=1e-9
    )
    curve = dod_curve(Printhead(HeadParameters(), 1), last.zeta, np.array([20.0, 70.0]))
    assert curve.missing == 0
    standard = dod_curve(Printhead(HeadParameters(), 1), STANDARD_PULSE, np.array([20.0, 70.0]))
    assert curve.spread < 0.5 * standard.spread
    with pytest.raises(InputError, match="references"):
        problem.solve_sequence(models, pair, [])


def test_split_at_the_jetting_instant_leaves_less_residual_after_the_drop(sweep):
    _, model_set = sweep
    nominal = model_set.nominal.structure.polynomials(model_set.nominal.theta)
    cross = model_set.cross.structure.polynomials(model_set.cross.theta)
    models = [(nominal["b"], nominal["f"])]
    time = 0.1 * np.arange(1000)
    residual = {}
    for split, taper in ((JETTING_US, 1.0), (15.0, 3.0)):
        reference = reference_output(nominal["b"], nominal["f"], part_a_end=split, taper=taper)
        result = PulseDesign(1).solve(models, (cross["b"], cross["f"]), reference)
        y = simulate_model(nominal["b"], nominal["f"], pulse_signal(result.zeta, time))
        residual[split] = np.sum(y[time > 18.0] ** 2)
    assert residual[JETTING_US] < 0.8 * residual[15.0]


def test_dod_curve_reports_lone_speed_missing_drops_and_relative_spread():
    head = Printhead(HeadParameters(), 1)
    curve = dod_curve(head, STANDARD_PULSE, np.array([20.0, 70.0]), n_drops=3)
    simulation = head.simulate(pulse_train(STANDARD_PULSE, [0.0], 500))
    lone = drops(simulation, np.zeros(1, dtype=int), head.parameters)[0].speed[0]
    assert curve.lone_speed == pytest.approx(lone, rel=1e-9)
    assert curve.missing == 0
    assert curve.relative_spread == pytest.approx(curve.spread / lone)
    weak = STANDARD_PULSE.copy()
    weak[3] = 5.0
    assert dod_curve(head, weak, np.array([20.0]), n_drops=2).missing == 2


def test_summary_states_pass_or_fail_for_every_criterion():
    summary = format_summary(
        [Criterion("fit", True, "97%"), Criterion("ratio >= 4", False, "x3.1")]
    )
    assert summary == "fit: pass (97%); ratio >= 4: FAIL (x3.1)"


def test_reference_figure_draws_the_given_signals():
    import matplotlib.pyplot as plt

    time = 0.1 * np.arange(50)
    response, reference = np.sin(time), np.where(time < 2.0, np.sin(time), 0.0)
    figure = plot_reference(time, response, reference, 2.0, {"robust": 0.5 * response})
    lines = figure.axes[0].lines
    np.testing.assert_allclose(lines[0].get_ydata(), response)
    np.testing.assert_allclose(lines[1].get_ydata(), reference)
    np.testing.assert_allclose(lines[2].get_ydata(), 0.5 * response)
    assert lines[3].get_xdata()[0] == pytest.approx(2.0)
    plt.close(figure)
