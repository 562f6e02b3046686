"""Data sets with several input and output channels (MATLAB's iddata with m inputs, p outputs)."""

import numpy as np
import pytest

from casadi_oed import OE, Dataset, identify
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from tests.bad_input_tables import raises_named, table


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(4)
    n = 200
    u = rng.standard_normal((n, 2)) + np.array([1.0, -2.0])
    y = rng.standard_normal((n, 3)) + np.arange(n)[:, None] * [0.01, 0.0, -0.02]
    return Dataset(
        u,
        y,
        r=u - 0.5,
        noise=0.1 * y,
        names=(("valve", "heater"), ("level", "temperature", "pressure")),
        units=(("%", "kW"), ("m", "K", "bar")),
        sampling_time=0.5,
    )


def test_dimensions_and_labels(data):
    assert (data.n_inputs, data.n_outputs, data.n_samples) == (2, 3, 200)
    assert data.input_data.shape == (200, 2) and data.output_data.shape == (200, 3)
    assert data.input_names == ("valve", "heater")
    assert data.output_units == ("m", "K", "bar")


def test_default_names_are_numbered_per_channel():
    d = Dataset(np.ones((10, 2)), np.ones((10, 3)))
    assert d.input_names == ("u1", "u2")
    assert d.output_names == ("y1", "y2", "y3")
    assert d.input_units == ("", "")


def test_single_channel_column_is_stored_as_a_vector():
    column = np.arange(12.0).reshape(12, 1)
    d = Dataset(column, 2 * column)
    assert d.u.shape == (12,) and d.n_inputs == 1
    assert d.names == ("u", "y")  # single-input single-output data look as before
    assert d.input_data.shape == (12, 1)
    np.testing.assert_array_equal(d.output_data[:, 0], 2 * column[:, 0])


def test_detrend_removes_each_channels_own_line(data):
    t = np.arange(data.n_samples)
    out = data.detrend("linear")
    for signal, original in ((out.u, data.u), (out.y, data.y)):
        for column in range(signal.shape[1]):
            slope, intercept = np.polyfit(t, original[:, column], 1)
            expected = original[:, column] - (slope * t + intercept)
            np.testing.assert_allclose(signal[:, column], expected, atol=1e-10)
    np.testing.assert_array_equal(out.r, data.r)  # r is left as it is


def test_detrend_per_experiment_and_channel():
    rng = np.random.default_rng(1)
    first = Dataset(rng.standard_normal((50, 2)) + np.array([3, 4]), rng.standard_normal(50) + 5)
    second = Dataset(rng.standard_normal((40, 2)) - [1, 2], rng.standard_normal(40) - 6)
    merged = Dataset.merge(first, second).detrend()
    for part in merged.experiments():
        np.testing.assert_allclose(part.u.mean(axis=0), 0.0, atol=1e-12)
        np.testing.assert_allclose(part.y.mean(), 0.0, atol=1e-12)


def test_merge_keeps_channels_and_refuses_different_counts(data):
    merged = Dataset.merge(data, data)
    assert merged.u.shape == (400, 2) and merged.noise.shape == (400, 3)
    assert merged.boundaries == (200,)
    np.testing.assert_array_equal(merged.experiments()[1].y, data.y)
    with pytest.raises(DimensionError, match="channel counts"):
        Dataset.merge(data, Dataset(np.ones(20), np.ones(20)))


def test_split_keeps_channels(data):
    head, tail = data.split(0.25)
    assert head.u.shape == (50, 2) and tail.y.shape == (150, 3)
    np.testing.assert_array_equal(np.vstack([head.r, tail.r]), data.r)
    assert head.output_names == data.output_names


def test_channel_selection_by_name_and_index(data):
    part = data.channels(inputs="heater", outputs=["pressure", 0])
    assert (part.n_inputs, part.n_outputs) == (1, 2)
    np.testing.assert_array_equal(part.u, data.u[:, 1])
    np.testing.assert_array_equal(part.r, data.r[:, 1])
    np.testing.assert_array_equal(part.y, data.y[:, [2, 0]])
    np.testing.assert_array_equal(part.noise, data.noise[:, [2, 0]])
    assert part.names == ("heater", ("pressure", "level"))
    assert part.output_units == ("bar", "m")


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_save_and_load_round_trip(data, tmp_path, suffix):
    loaded = Dataset.load(data.save(tmp_path / f"channels{suffix}"))
    for name in ("u", "y", "r", "noise"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(data, name))
    assert loaded.names == data.names and loaded.units == data.units
    assert loaded.sampling_time == data.sampling_time


def test_siso_structure_refuses_multichannel_data(data):
    with pytest.raises(DimensionError, match="input"):
        identify(OE(1, 1), data.channels(outputs=0))


CASES = [
    ("r shape", lambda d: Dataset(d.u, d.y, r=d.u[:, :1]), DimensionError, ["r", "shape"]),
    ("noise shape", lambda d: Dataset(d.u, d.y, noise=d.y[:, :2]), DimensionError, ["noise"]),
    ("samples", lambda d: Dataset(d.u, d.y[:-1]), DimensionError, ["samples"]),
    ("3-D", lambda d: Dataset(np.ones((4, 2, 2)), np.ones(4)), DimensionError, ["u", "(N,"]),
    ("no samples", lambda d: Dataset(np.ones((0, 2)), np.ones((0, 1))), DimensionError, ["u"]),
    (
        "name count",
        lambda d: Dataset(d.u, d.y, names=(("a",), ("x", "y", "z"))),
        DimensionError,
        ["names", "1 input", "2 input"],
    ),
    (
        "one name for two",
        lambda d: Dataset(d.u, d.y[:, 0], names=("valve", "level")),
        InputError,
        ["names", "valve", "2 input"],
    ),
    (
        "name type",
        lambda d: Dataset(d.u, d.y, names=((1, 2), ("a", "b", "c"))),
        InputTypeError,
        ["names", "strings"],
    ),
    (
        "controller",
        lambda d: Dataset(d.u, d.y, controller=([1.0], [1.0])),
        InputError,
        ["controller", "single-input", "2 inputs"],
    ),
    ("unknown channel", lambda d: d.channels(inputs="pump"), InputError, ["inputs", "pump"]),
    ("index range", lambda d: d.channels(outputs=[3]), InputError, ["outputs", "3"]),
    ("bool index", lambda d: d.channels(outputs=[True]), InputTypeError, ["outputs"]),
    ("no channel", lambda d: d.channels(inputs=[]), InputError, ["inputs", "at least one"]),
    ("text data", lambda d: Dataset([["1", "2"]], [[1.0]]), InputTypeError, ["u", "text"]),
    (
        "nan channel",
        lambda d: Dataset(np.where(np.eye(200, 2) > 0, np.nan, d.u), d.y),
        InputError,
        ["u", "NaN"],
    ),
]


@table(CASES)
def test_bad_channels(data, call, error, words):
    raises_named(data, call, error, words)


def _single_channel_methods():
    from casadi_oed import residuals
    from casadi_oed.nonparametric import empirical_transfer_function
    from casadi_oed.order_selection import arx_order_search
    from casadi_oed.prediction import predict

    return {
        "predict": lambda d, e: predict(e, d),
        "residual_tests": lambda d, e: residuals.residual_tests(e, d),
        "select_order": lambda d, e: arx_order_search(d, [1], [1], [1]),
        "the nonparametric estimate": lambda d, e: empirical_transfer_function(d),
    }


@pytest.mark.parametrize("what", list(_single_channel_methods()))
def test_single_channel_methods_refuse_several_channels(data, what):
    siso = data.channels(inputs=0, outputs=0)
    estimate = identify(OE(1, 1), Dataset(siso.u, siso.y))
    with pytest.raises(DimensionError, match=r"data\.channels") as caught:
        _single_channel_methods()[what](data, estimate)
    assert what in str(caught.value) and "valve" in str(caught.value)
