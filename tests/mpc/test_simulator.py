"""mpc.Simulator, the observers of simulate_closed_loop, dimensions and errors mid-run."""

import dataclasses

import numpy as np
import pytest

import casadi_oed as oed
import mpc
from casadi_oed.errors import DimensionError, InputError, InputTypeError, OEDError

OE = oed.OE(1, 1, 1)
THETA0 = np.array([0.6, -0.9])


def test_simulator_steps_the_plant_as_the_closed_loop_does():
    plant = oed.Plant(OE, THETA0, 0.5)
    log = mpc.simulate_closed_loop(plant, mpc.LinearController(0.4, (-0.5, 0.5)), 50, rng=3)
    simulator = mpc.Simulator(plant, noise=log.noise)
    assert (simulator.n_inputs, simulator.n_outputs) == (1, 1)
    y = [simulator.reset()]
    for u in log.u[:-1]:
        y.append(simulator.step(u))
    np.testing.assert_array_equal(y, log.y)
    assert simulator.t == 49
    # reset replays the same realisation from rest.
    assert simulator.reset() == log.y[0]
    np.testing.assert_array_equal(simulator.state, np.zeros_like(simulator.state))
    # The noise-free output is ŷ(t | t−1) = y − e.
    assert simulator.output == pytest.approx(log.y[0] - log.noise[0], abs=1e-15)
    with pytest.raises(DimensionError, match="noise has 50 samples"):
        simulator.prepare(51)


def test_simulator_draws_its_own_noise_and_checks_its_arguments():
    plant = oed.Plant(OE, THETA0, 0.5)
    simulator = mpc.Simulator(plant, rng=7, sampling_time=0.1)
    first = simulator.reset()
    expected = np.sqrt(0.5) * np.random.default_rng(7).standard_normal()
    assert first == pytest.approx(expected, abs=1e-15)
    assert simulator.noise_variance == 0.5 and simulator.sampling_time == 0.1
    with pytest.raises(InputError, match="rng is required"):
        mpc.Simulator(plant)
    with pytest.raises(InputError, match="reset"):
        mpc.Simulator(plant, rng=0).step(0.0)
    with pytest.raises(InputError, match="finite"):
        simulator.step(np.nan)
    with pytest.raises(InputTypeError, match="plant must be"):
        mpc.Simulator("plant")


def test_simulator_integrates_an_ode_model_one_hold_at_a_time():
    ode = oed.nonlinear.ODEModel(
        lambda x, u, p: -p[0] * x + u,
        lambda x, u, p: 2.0 * x,
        [1.0],
        states=["x"],
        inputs=["u"],
        parameters=["k"],
        outputs=["y"],
        nominal={"k": 0.5},
        settings=oed.nonlinear.IntegratorSettings(abstol=1e-12, reltol=1e-12),
    )
    simulator = mpc.Simulator(ode, sampling_time=0.5, initial_input=0.0)
    inputs = [1.0, -0.5, 0.25, 0.0]
    y = [simulator.reset()]
    y += [simulator.step(u) for u in inputs]
    # Exact solution of dx/dt = −k x + u under a held input.
    x, exact = 1.0, [2.0]
    for u in inputs:
        x = u / 0.5 + (x - u / 0.5) * np.exp(-0.5 * 0.5)
        exact.append(2.0 * x)
    np.testing.assert_allclose(y, exact, rtol=1e-6)
    np.testing.assert_allclose(simulator.state, [x], rtol=1e-6)
    with pytest.raises(InputError, match="sampling_time"):
        mpc.Simulator(ode)


class Counter:
    """An observer: counts its calls and checks that step t is recorded when it is called."""

    def __init__(self):
        self.steps = []

    def observe(self, step, log):
        assert np.isfinite(log.u[step])
        self.steps.append(step)


def test_observers_are_called_every_step():
    counter = Counter()
    plant = oed.Plant(OE, THETA0, 1.0)
    log = mpc.simulate_closed_loop(plant, mpc.LinearController(0.3), 12, rng=0, observers=[counter])
    assert counter.steps == list(range(12))
    assert isinstance(counter, mpc.Observer)
    with pytest.raises(InputTypeError, match=r"observers\[0\]"):
        mpc.simulate_closed_loop(plant, mpc.LinearController(0.3), 5, rng=0, observers=[42])
    assert log.n_steps == 12


def test_an_error_mid_run_carries_the_partial_log():
    plant = oed.Plant(OE, THETA0, 1.0)

    def failing(y, reference):
        if failing.calls == 7:
            raise RuntimeError("sensor lost")
        failing.calls += 1
        return -0.3 * y

    failing.calls = 0
    with pytest.raises(mpc.ClosedLoopError, match="step 7: sensor lost") as caught:
        mpc.simulate_closed_loop(plant, failing, 20, rng=4)
    partial = caught.value.log
    assert isinstance(caught.value, OEDError) and partial.n_steps == 7
    full = mpc.simulate_closed_loop(plant, lambda y, r: -0.3 * y, 20, rng=4)
    np.testing.assert_array_equal(partial.y, full.y[:7])
    np.testing.assert_array_equal(partial.u, full.u[:7])
    assert len(partial.status) == 7
    # A casadi_oed error keeps its type and gains the log.
    with pytest.raises(InputError, match="non-finite input at step 3") as caught:
        mpc.simulate_closed_loop(plant, lambda y, r: np.nan if r[0] > 0 else 0.1, 9, rng=0,
                                 reference=[0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1])  # fmt: skip
    assert caught.value.log.n_steps == 3


class TwoInputs:
    n_inputs, n_outputs = 2, 1

    def step(self, y, reference):
        return 0.0


def test_dimensions_are_checked_against_each_other():
    plant = oed.Plant(OE, THETA0, 1.0)
    with pytest.raises(DimensionError, match=r"controller has 2 input\(s\).*plant has 1 input"):
        mpc.simulate_closed_loop(plant, TwoInputs(), 5, rng=0)
    controller = mpc.MPC(mpc.PolynomialModel(OE, THETA0), mpc.MPCSettings(prediction_horizon=3))
    assert (controller.n_inputs, controller.n_outputs) == (1, 1)
    stealth = mpc.Stealth(controller, 0.0, np.zeros(3), input_bounds=(-np.inf, np.inf))
    assert (stealth.n_inputs, stealth.n_outputs) == (1, 1)

    class Wide(mpc.PolynomialModel):
        n_outputs = 2

    with pytest.raises(DimensionError, match=r"single-input single-output.*2 output\(s\)"):
        mpc.MPC(Wide(OE, THETA0))


def test_the_log_dataset_keeps_ts_and_the_known_noise_variance(tmp_path):
    plant = oed.Plant(OE, THETA0, 0.5)
    settings = mpc.ClosedLoopSettings(sampling_time=0.05)
    log = mpc.simulate_closed_loop(plant, mpc.LinearController(0.3), 30, rng=1, settings=settings)
    assert log.sampling_time == 0.05 and log.noise_variance == 0.5
    data = log.dataset()
    assert data.sampling_time == 0.05
    if "noise_variance" in {item.name for item in dataclasses.fields(oed.Dataset)}:
        assert data.noise_variance == 0.5
    again = mpc.ClosedLoopLog.load(log.save(tmp_path / "log.json"))
    assert again.sampling_time == 0.05 and again.noise_variance == 0.5
    # A given realisation has no known variance unless it is stated.
    unknown = mpc.simulate_closed_loop(plant, mpc.LinearController(0.3), 30, noise=log.noise)
    assert unknown.noise_variance is None and unknown.dataset().sampling_time is None
    stated = mpc.simulate_closed_loop(
        plant, mpc.LinearController(0.3), 30, noise=log.noise, noise_variance=0.5
    )
    assert stated.noise_variance == 0.5


def test_stealth_is_the_one_way_to_a_stealth_run():
    plant = oed.Plant(OE, THETA0, 1.0)
    stealth = mpc.Stealth(mpc.LinearController(0.3), plant.transfer_functions()[0], np.ones(5))
    with pytest.raises(InputError, match="excitation is given twice"):
        mpc.simulate_closed_loop(plant, stealth, 5, rng=0, excitation=np.ones(5))
    with pytest.raises(TypeError, match="stealth"):
        mpc.simulate_closed_loop(plant, mpc.LinearController(0.3), 5, rng=0, stealth=0.5)
    log = mpc.simulate_closed_loop(plant, stealth, 5, rng=0)
    assert log.metadata["stealth"]["clipped_steps"] == 0
    with pytest.raises(InputTypeError, match="settings must be a ClosedLoopSettings"):
        mpc.simulate_closed_loop(plant, stealth, 5, rng=0, settings={"progress": True})
