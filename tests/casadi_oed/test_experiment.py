"""Experiments: closed-loop simulation against a sample-by-sample loop, data files."""

import control
import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import InputError


def simulate_by_hand(plant, r, controller, e):
    """The loop u = r − C y, y = G u + H e run one sample at a time (state space)."""
    g, h = plant.transfer_functions()
    plant_ss = control.ss(control.tf2ss(control.ss2tf(control.ss(g))))
    noise_ss = control.ss(h)
    controller_ss = control.ss(controller)
    xg = np.zeros(plant_ss.nstates)
    xh = np.zeros(noise_ss.nstates)
    xc = np.zeros(controller_ss.nstates)
    u_out, y_out = np.zeros(r.size), np.zeros(r.size)
    for t in range(r.size):
        v = (noise_ss.C @ xh).item() + noise_ss.D.item() * e[t]
        y_free = (plant_ss.C @ xg).item() + v  # G is strictly proper here (nk >= 1)
        u = r[t] - ((controller_ss.C @ xc).item() + controller_ss.D.item() * y_free)
        y_out[t], u_out[t] = y_free, u
        xg = plant_ss.A @ xg + plant_ss.B[:, 0] * u
        xh = noise_ss.A @ xh + noise_ss.B[:, 0] * e[t]
        xc = controller_ss.A @ xc + controller_ss.B[:, 0] * y_free
    return u_out, y_out


def test_closed_loop_simulation_matches_a_sample_by_sample_loop():
    structure = oed.BJ(nb=2, nc=1, nd=1, nf=2, nk=1)
    plant = oed.Plant(structure, [1.0, 0.5, 0.3, -0.5, -1.5, 0.7], 0.2)
    controller = control.tf([0.1, -0.02], [1.0, -0.5], True)
    rng = np.random.default_rng(0)
    r = rng.standard_normal(300)
    data = oed.simulate(plant, r, controller=controller, rng=rng)
    u, y = simulate_by_hand(plant, r, controller, data.noise)
    np.testing.assert_allclose(data.u, u, atol=1e-10)
    np.testing.assert_allclose(data.y, y, atol=1e-10)
    np.testing.assert_allclose(data.u, r - control.forced_response(controller, U=data.y).y[0])


def test_seeded_simulation_is_reproducible():
    plant = oed.Plant(oed.OE(1, 1), [0.36, -0.7], 0.1)
    first = oed.simulate(plant, np.ones(50), rng=3)
    second = oed.simulate(plant, np.ones(50), rng=np.random.default_rng(3))
    np.testing.assert_array_equal(first.y, second.y)
    with pytest.raises(InputError, match="rng"):
        oed.simulate(plant, np.ones(5))


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_dataset_round_trip_is_bitwise(tmp_path, suffix):
    plant = oed.Plant(oed.OE(1, 1), [0.36, -0.7], 0.1)
    rng = np.random.default_rng(4)
    data = oed.simulate(plant, rng.standard_normal(200), controller=0.5, rng=rng)
    data = oed.Dataset(data.u, data.y, data.r, data.noise, data.controller, {"Ts": 0.05})
    path = data.save(tmp_path / f"experiment{suffix}")
    loaded = oed.Dataset.load(path)
    for name in ("u", "y", "r", "noise"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(data, name))
    np.testing.assert_array_equal(loaded.controller[0], data.controller[0])
    assert loaded.metadata == {"Ts": 0.05}
    assert not (tmp_path / f"experiment{suffix}.partial").exists()


def test_dataset_rejects_unknown_suffix(tmp_path):
    data = oed.Dataset(np.ones(3), np.ones(3))
    with pytest.raises(InputError, match=r"\.npz or \.json"):
        data.save(tmp_path / "data.pkl")


def test_a_failed_save_leaves_the_earlier_file_intact(tmp_path):
    from casadi_oed.files import atomic_write

    path = tmp_path / "result.json"
    path.write_text("earlier result")

    def failing_writer(handle):
        handle.write(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(path, failing_writer)
    assert path.read_text() == "earlier result"
    assert not (tmp_path / "result.json.partial").exists()


def test_setting_is_inferred_from_the_controller_and_closed_needs_one():
    # setting="closed" without C_id used to run silently as the open loop.
    from casadi_oed.errors import InputError as _InputError

    plant = oed.Plant(oed.OE(nb=1, nf=1, nk=1), [0.36, -0.7], 0.1)
    assert oed.Experiment.from_plant(plant, 100).setting == "open"
    assert oed.Experiment.from_plant(plant, 100, controller_id=1.0).setting == "closed"
    assert oed.Experiment.from_plant(plant, 100, setting="stealth").setting == "stealth"
    with pytest.raises(_InputError, match="setting='closed' needs controller_id"):
        oed.Experiment.from_plant(plant, 100, setting="closed")
    with pytest.raises(_InputError, match="setting='closed' needs controller_id"):
        oed.information_matrix(
            oed.Experiment(plant.structure, plant.theta, 0.1, 100, setting="closed"), 1.0
        )
    # Without a setting the open loop is what it computes, the same as asking for it.
    np.testing.assert_array_equal(
        oed.information_matrix(oed.Experiment(plant.structure, plant.theta, 0.1, 100), 1.0),
        oed.information_matrix(
            oed.Experiment(plant.structure, plant.theta, 0.1, 100, setting="open"), 1.0
        ),
    )
    design = oed.least_costly_design(
        oed.Experiment(plant.structure, plant.theta, 0.1, 500),
        oed.ApplicationConstraint.moose2(np.eye(2), 100.0),
        spectrum=oed.WhiteSpectrum(),
        cost=oed.ExcitationCost.input_power(),
    )
    assert design.setting == "open"
