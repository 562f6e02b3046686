"""The Experiment carrier: construction, validation, dimensions; Dataset's σ² and Ts."""

import json

import control
import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.models import check_dimensions
from casadi_oed.nonlinear import LinearModel
from casadi_oed.polynomials import check_controller_dimensions

OE11 = oed.OE(nb=1, nf=1, nk=1)
THETA = [0.36, -0.7]


def test_the_constructors_agree():
    plant = oed.Plant(OE11, THETA, 0.1)
    direct = oed.Experiment(OE11, THETA, 0.1, 200, controller_id=0.5, sampling_time=0.05)
    from_plant = oed.Experiment.from_plant(plant, 200, controller_id=0.5, sampling_time=0.05)
    np.testing.assert_array_equal(direct.theta, from_plant.theta)
    assert direct.noise_variance == from_plant.noise_variance == 0.1
    assert direct.setting == "closed" and direct.n_samples == 200 and direct.sampling_time == 0.05
    assert direct.structure is OE11 and isinstance(direct.plant, oed.Plant)
    assert (direct.n_inputs, direct.n_outputs) == (1, 1)
    np.testing.assert_array_equal(direct.noise_covariance, [[0.1]])
    assert direct.with_samples(50).n_samples == 50 and direct.n_samples == 200
    data = oed.simulate(
        plant, np.random.default_rng(1).standard_normal(300), rng=0, sampling_time=0.05
    )
    estimate = oed.identify(OE11, data)
    designed = oed.Experiment.from_estimate(estimate, 500, controller_id=0.5)
    np.testing.assert_array_equal(designed.theta, estimate.theta)
    assert designed.noise_variance == estimate.noise_variance
    assert designed.sampling_time == 0.05


@pytest.mark.parametrize(
    ("changes", "error", "word"),
    [
        ({"theta": "abc"}, InputTypeError, "theta"),
        ({"theta": [1.0]}, DimensionError, "theta"),
        ({"theta": [np.nan, 0.1]}, InputError, "theta"),
        ({"noise_variance": None}, InputError, "noise_variance"),
        ({"noise_variance": "0.1"}, InputTypeError, "noise_variance"),
        ({"noise_variance": True}, InputTypeError, "noise_variance"),
        ({"noise_variance": np.nan}, InputError, "noise_variance"),
        ({"noise_variance": -1.0}, InputError, "noise_variance"),
        ({"noise_variance": 0.0}, InputError, "noise_variance"),
        ({"n_samples": 0}, InputError, "n_samples"),
        ({"n_samples": 2.5}, InputTypeError, "n_samples"),
        ({"n_samples": True}, InputTypeError, "n_samples"),
        ({"n_samples": "100"}, InputTypeError, "n_samples"),
        ({"sampling_time": -0.1}, InputError, "sampling_time"),
        ({"sampling_time": "1"}, InputTypeError, "sampling_time"),
        ({"setting": "loop"}, InputError, "setting"),
        ({"setting": "closed"}, InputError, "controller_id"),
        ({"setting": "open", "controller_id": 0.5}, InputError, "controller"),
        ({"controller_id": 50.0}, oed.UnstableModelError, "controller"),
    ],
)
def test_bad_facts_are_refused_by_name(changes, error, word):
    arguments = {"theta": THETA, "noise_variance": 0.1, "n_samples": 100, **changes}
    keywords = {k: arguments.pop(k) for k in ("controller_id", "setting", "sampling_time")
                if k in arguments}  # fmt: skip
    with pytest.raises(error, match=word):
        oed.Experiment(OE11, **arguments, **keywords)


def test_a_structure_needs_theta_and_a_model_without_a_loop_is_open():
    with pytest.raises(InputError, match="theta is required"):
        oed.Experiment(OE11, noise_variance=0.1)
    with pytest.raises(InputTypeError, match="model must be a ParametricModel"):
        oed.Experiment("OE", THETA, 0.1)
    model = LinearModel(np.array([[0.9]]), np.array([[1.0]]), np.array([[0.6]]))
    experiment = oed.Experiment(model, noise_variance=0.2, n_samples=10)
    np.testing.assert_array_equal(experiment.theta, model.theta)  # the model's own θ
    assert experiment.setting == "open"
    for keywords in ({"setting": "closed"}, {"controller_id": 0.5}, {"setting": "stealth"}):
        with pytest.raises(InputError, match="'open' or None"):
            oed.Experiment(model, noise_variance=0.2, **keywords)
    with pytest.raises(InputTypeError, match="polynomial model structure"):
        experiment.structure  # noqa: B018
    with pytest.raises(InputTypeError, match=r"experiment must be a casadi_oed\.Experiment"):
        oed.information_matrix(oed.Plant(OE11, THETA, 0.1), 1.0)
    with pytest.raises(InputError, match="n_samples"):
        oed.information_matrix(oed.Experiment(OE11, THETA, 0.1), 1.0)


def test_a_covariance_for_several_outputs():
    from casadi_oed.experiment import _check_noise

    stored, covariance = _check_noise([[0.2, 0.05], [0.05, 0.1]], 2)
    np.testing.assert_array_equal(stored, covariance)
    np.testing.assert_array_equal(_check_noise([0.2, 0.1], 2)[1], np.diag([0.2, 0.1]))
    np.testing.assert_array_equal(_check_noise(0.3, 2)[1], 0.3 * np.eye(2))
    with pytest.raises(InputError, match="symmetric"):
        _check_noise([[0.2, 0.05], [0.0, 0.1]], 2)
    with pytest.raises(InputError, match="positive definite"):
        _check_noise([[0.1, 0.2], [0.2, 0.1]], 2)
    with pytest.raises(DimensionError, match="2x2"):
        _check_noise(np.eye(3), 2)
    with pytest.raises(InputTypeError, match="noise_variance"):
        _check_noise(np.eye(2), 1)


def test_dimensions_are_stated_and_checked():
    plant = oed.Plant(OE11, THETA, 0.1)
    data = oed.simulate(plant, np.ones(50), rng=0)
    for item in (OE11, plant, data, oed.Experiment.from_plant(plant)):
        assert (item.n_inputs, item.n_outputs) == (1, 1)
    check_dimensions(OE11, "structure", data, "data")

    class TwoOutputs:
        n_inputs, n_outputs = 1, 2

    with pytest.raises(DimensionError, match=r"structure has 1 input.*data has 1 input"):
        check_dimensions(OE11, "structure", TwoOutputs(), "data")
    mimo = control.tf([[[1.0], [1.0]]], [[[1.0, 0.5], [1.0, 0.2]]], True)
    with pytest.raises(DimensionError, match="controller_id must be 1x1"):
        check_controller_dimensions(mimo, "controller_id")
    with pytest.raises(DimensionError, match="controller_id"):
        oed.Experiment(OE11, THETA, 0.1, controller_id=mimo)
    with pytest.raises(DimensionError, match="controller"):
        oed.simulate(plant, np.ones(10), controller=mimo, rng=0)


def test_dataset_keeps_noise_variance_and_sampling_time(tmp_path):
    plant = oed.Plant(OE11, THETA, 0.1)
    data = oed.simulate(plant, np.ones(40), rng=0, sampling_time=0.5)
    assert data.noise_variance == 0.1 and data.sampling_time == 0.5
    assert oed.simulate(plant, np.ones(40), rng=0).sampling_time is None
    for suffix in (".json", ".npz"):
        loaded = oed.Dataset.load(data.save(tmp_path / f"data{suffix}"))
        assert loaded.noise_variance == 0.1 and loaded.sampling_time == 0.5
    assert oed.Dataset.merge(data, data).noise_variance == 0.1
    other = oed.Dataset(data.u, data.y, sampling_time=0.5, noise_variance=0.2)
    assert oed.Dataset.merge(data, other).noise_variance is None
    with pytest.raises(InputError, match="noise_variance"):
        oed.Dataset(data.u, data.y, noise_variance=-1.0)
    # A file written without the fields loads with None.
    path = data.save(tmp_path / "old.json")
    content = json.loads(path.read_text())
    content.pop("noise_variance", None)
    content.pop("sampling_time", None)
    path.write_text(json.dumps(content))
    old = oed.Dataset.load(path)
    assert old.noise_variance is None and old.sampling_time is None


def test_design_files_of_the_previous_format_still_load(tmp_path):
    design = oed.least_costly_design(
        oed.Experiment(oed.FIR(2), [10.0, -9.0], 1.0, 500, setting="open"),
        oed.ApplicationConstraint.moose2(np.eye(2), 100.0),
        spectrum=oed.WhiteSpectrum(),
        cost=oed.ExcitationCost.input_power(),
    )
    assert design.n_samples == 500 and design.experiment.n_samples == 500
    path = design.save(tmp_path / "design.json")
    content = json.loads(path.read_text())
    assert content["n_samples"] == 500
    content["N"] = content.pop("n_samples")
    content["version"] = 2
    path.write_text(json.dumps(content))
    old = oed.Design.load(path)
    assert old.n_samples == 500 and old.cost == design.cost
