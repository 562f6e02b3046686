"""mpc.simulate_closed_loop: logs, save/load, plots, excitation settings."""

import numpy as np
import pytest

import casadi_oed as oed
import mpc
from casadi_oed.errors import DimensionError, InputError, InputTypeError

OE = oed.OE(1, 1, 1)
THETA0 = np.array([0.6, -0.9])


def information_run(n=40):
    requirement = 10.0 * np.array([[2.0, -4.0], [-4.0, 20.0]])
    experiment = oed.Experiment.from_plant(oed.Plant(OE, THETA0, 1.0), 30)
    constraint = mpc.InformationConstraint(requirement, experiment, start=5)
    settings = mpc.MPCSettings(prediction_horizon=5, input_bounds=(-1, 1), output_bounds=(-1, 1))
    controller = mpc.MPC(mpc.PolynomialModel(OE, THETA0), settings, constraint)
    plant = oed.Plant(OE, THETA0, 1.0)
    return mpc.simulate_closed_loop(
        plant,
        controller,
        n,
        reference=np.sin(0.2 * np.arange(60)),
        rng=0,
        settings=mpc.ClosedLoopSettings(metadata={"case": "t"}),
    )


def assert_same(a, b):
    from mpc.simulation import LOG_ARRAYS  # every array the log stores

    for name in LOG_ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.information, b.information)
    np.testing.assert_array_equal(a.requirement, b.requirement)
    assert a.status == b.status and a.fallback == b.fallback and a.metadata == b.metadata


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_log_round_trips_losslessly(tmp_path, suffix):
    log = information_run()
    assert np.isnan(log.information_slack).any() and (~np.isnan(log.information_slack)).any()
    path = log.save(tmp_path / f"log{suffix}")
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # no partial file left
    again = mpc.ClosedLoopLog.load(path)
    assert_same(log, again)
    assert again.summary() == log.summary()


def test_log_contents():
    log = information_run()
    assert log.n_steps == 40
    # The window is samples 5..34: nothing before, nothing added after.
    assert np.all(log.information[:5] == 0.0)
    np.testing.assert_array_equal(log.information[34], log.information[-1])
    assert np.all(np.abs(log.u) <= 1.0)
    assert log.information_margin()[-1] >= 0.0
    np.testing.assert_allclose(log.feedback, log.y)
    np.testing.assert_allclose(log.reference, np.sin(0.2 * np.arange(40)))
    assert all(status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") for status in log.status)
    assert log.summary()["failures"] == 0
    with pytest.raises(InputError, match=r"\.npz or \.json"):
        log.save("log.txt")


def test_noise_reproduces_a_run():
    plant = oed.Plant(OE, THETA0, 0.5)
    controller = mpc.LinearController(0.4, (-0.5, 0.5))
    first = mpc.simulate_closed_loop(plant, controller, 50, rng=3)
    controller.reset()
    second = mpc.simulate_closed_loop(plant, controller, 50, noise=first.noise)
    np.testing.assert_array_equal(first.y, second.y)
    # A variance within rtol 0.5 on 50 samples says little. The
    # claim is exact: e is σ_e · (standard normals of the seeded generator), σ_e² = 0.5.
    expected = np.sqrt(0.5) * np.random.default_rng(3).standard_normal(50)
    np.testing.assert_array_equal(first.noise, expected)


def test_classical_excitation_is_told_to_the_mpc():
    settings = mpc.MPCSettings(prediction_horizon=4)
    controller = mpc.MPC(mpc.PolynomialModel(OE, THETA0), settings)
    r = np.random.default_rng(1).standard_normal(30)
    log = mpc.simulate_closed_loop(oed.Plant(OE, THETA0, 0.0), controller, 30, excitation=r)
    np.testing.assert_allclose(log.u, log.controller_output + r)
    # The MPC's predictor followed the applied input: ŷ = y exactly (noise-free plant).
    model = mpc.PolynomialModel(OE, THETA0)
    y, _ = model.simulate(log.u)
    np.testing.assert_allclose(log.y, y, atol=1e-12)
    z = model.initial_state()
    for y_t, u_t in zip(log.y, log.u, strict=True):
        z = np.asarray(model.step_function(z, y_t, u_t, THETA0)[0]).ravel()
    np.testing.assert_allclose(controller.state, z, atol=1e-12)


def test_an_information_tracker_can_be_passed():
    tracker = mpc.InformationTracker(oed.Experiment.from_plant(oed.Plant(OE, THETA0, 1.0)))
    plant = oed.Plant(OE, THETA0, 1.0)
    log = mpc.simulate_closed_loop(
        plant, lambda y, reference: -0.3 * y, 60, rng=2, information=tracker
    )
    expected = oed.information.information_from_data(OE, THETA0, log.dataset(), 1.0)
    np.testing.assert_allclose(log.information[-1], expected, rtol=1e-12)
    assert log.status == ["n/a"] * 60


def test_plots(tmp_path):
    import matplotlib.pyplot as plt

    log = information_run()
    axes = mpc.plot_closed_loop(
        log, input_bounds=(-1, 1), output_bounds=(-1, 1), sampling_time=0.1, window=(1.0, 3.0)
    )
    assert [axis.get_ylabel() for axis in axes] == ["output y", "input u", "r, controller"]
    assert axes[-1].get_xlabel() == "time [s]" and axes[0].get_xlim() == (1.0, 3.0)
    np.testing.assert_allclose(axes[1].get_lines()[0].get_ydata(), log.u)
    information = mpc.plot_information(log)
    np.testing.assert_allclose(information.get_lines()[0].get_ydata(), log.information_margin())
    assert information.get_ylabel() == "information margin"
    solver = mpc.plot_solver(log)
    np.testing.assert_allclose(solver.get_lines()[0].get_ydata(), 1e3 * log.solve_time)
    assert information.lines[1].get_ydata()[0] == 0.0  # the requirement line
    assert len(solver.lines) == 1 + bool((~log.success).any())
    plt.close("all")


def test_simulation_arguments_are_checked():
    plant = oed.Plant(OE, THETA0, 1.0)
    controller = mpc.LinearController(0.1)
    with pytest.raises(InputError, match="rng is required"):
        mpc.simulate_closed_loop(plant, controller, 10)
    with pytest.raises(InputError, match="n_steps"):
        mpc.simulate_closed_loop(plant, controller, 0, rng=0)
    with pytest.raises(DimensionError, match="noise has 5"):
        mpc.simulate_closed_loop(plant, controller, 10, noise=np.zeros(5))
    with pytest.raises(DimensionError, match="reference has 3"):
        mpc.simulate_closed_loop(plant, controller, 10, rng=0, reference=[1.0, 2.0, 3.0])
    with pytest.raises(InputTypeError, match="plant must be"):
        mpc.simulate_closed_loop("plant", controller, 10, rng=0)
    with pytest.raises(InputError, match="non-finite input at step 0"):
        mpc.simulate_closed_loop(plant, lambda y, r: np.nan, 10, rng=0)
    with pytest.raises(InputError, match="no information"):
        mpc.simulate_closed_loop(plant, controller, 5, rng=0).information_margin()


def test_a_transfer_function_is_a_plant_too():
    import control

    g = control.tf([0.6], [1.0, -0.9], True)  # 0.6 z⁻¹/(1 − 0.9 z⁻¹), output error
    controller = mpc.LinearController(0.5)
    from_tf = mpc.simulate_closed_loop(g, controller, 40, reference=1.0)
    plant = oed.Plant(oed.OE(nb=1, nf=1, nk=1), [0.6, -0.9], 0.0)
    from_plant = mpc.simulate_closed_loop(plant, mpc.LinearController(0.5), 40, reference=1.0)
    np.testing.assert_allclose(from_tf.y, from_plant.y, atol=1e-12)
    np.testing.assert_allclose(from_tf.u, from_plant.u, atol=1e-12)
    with pytest.raises(InputTypeError, match="strictly proper discrete transfer function"):
        mpc.simulate_closed_loop("plant", controller, 10)
