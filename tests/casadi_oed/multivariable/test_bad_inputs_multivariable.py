"""Bad inputs to the multivariable identification get a casadi_oed.errors exception naming
the argument and what is allowed."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError, InputTypeError, NotInformativeError
from casadi_oed.multivariable import (
    MIMOARX,
    MultivariableEstimate,
    MultivariableSettings,
    identify_multivariable,
)
from tests.bad_input_tables import raises_named, table
from tests.casadi_oed.multivariable import _systems as system

ARX = system.STRUCTURE


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    u, y = system.open_loop(1, 300, np.random.default_rng(0))
    data = oed.Dataset(u[0], y[0])
    estimate = oed.identify(ARX, data)
    folder = tmp_path_factory.mktemp("multivariable")
    path = estimate.save(folder / "estimate.json")
    edited = json.loads(path.read_text())
    edited["noise_covariance"] = [[1.0, 2.0], [2.0, 1.0]]
    indefinite = folder / "indefinite.json"
    indefinite.write_text(json.dumps(edited))
    return SimpleNamespace(
        u=u[0], y=y[0], data=data, estimate=estimate, path=path, indefinite=indefinite,
        dataset_path=data.save(folder / "data.json"),
    )  # fmt: skip


def _estimate(world: SimpleNamespace, **changes) -> MultivariableEstimate:
    fields = {
        "structure": ARX,
        "theta": world.estimate.theta,
        "covariance": world.estimate.covariance,
        "noise_covariance": world.estimate.noise_covariance,
        "n_samples": 300,
    }
    return MultivariableEstimate(**{**fields, **changes})


def _identify(world: SimpleNamespace, u=None, y=None, **options):
    data = oed.Dataset(world.u if u is None else u, world.y if y is None else y)
    return identify_multivariable(ARX, data, **options)


def _silent_input(world: SimpleNamespace):
    u = world.u.copy()
    u[:, 1] = 0.0
    return _identify(world, u=u)


CASES = [
    # MIMOARX
    (
        "na text",
        lambda w: MIMOARX("2", 1, n_outputs=2, n_inputs=2),
        InputTypeError,
        ("na", "integers"),
    ),
    ("na bool", lambda w: MIMOARX(True, 1, n_outputs=2, n_inputs=2), InputTypeError, ("na",)),
    ("na float", lambda w: MIMOARX(1.5, 1, n_outputs=2, n_inputs=2), InputTypeError, ("na",)),
    ("na negative", lambda w: MIMOARX(-1, 1, n_outputs=2, n_inputs=2), InputError, ("na", ">= 0")),
    ("nk negative", lambda w: MIMOARX(1, 1, [[1, -1], [1, 1]]), InputError, ("nk", ">= 0")),
    ("na not square", lambda w: MIMOARX([[1, 1]], [[1, 1]]), DimensionError, ("na", "n_outputs")),
    ("nb rows", lambda w: MIMOARX([[1, 1], [1, 1]], [[1, 1]]), DimensionError, ("nb", "p x m")),
    (
        "na 3-d",
        lambda w: MIMOARX(np.ones((2, 2, 2), int), 1, n_inputs=1),
        DimensionError,
        ("na", "matrix"),
    ),
    ("no dimensions", lambda w: MIMOARX(1, 1), InputError, ("n_outputs", "n_inputs")),
    (
        "n_inputs zero",
        lambda w: MIMOARX(1, 1, n_outputs=2, n_inputs=0),
        InputError,
        ("n_inputs", "positive"),
    ),
    (
        "n_outputs text",
        lambda w: MIMOARX(1, 1, n_outputs="2", n_inputs=1),
        InputError,
        ("n_outputs",),
    ),
    (
        "diagonal text",
        lambda w: MIMOARX(1, 1, n_outputs=2, n_inputs=2, diagonal="yes"),
        InputTypeError,
        ("diagonal",),
    ),
    (
        "no parameter",
        lambda w: MIMOARX(0, 0, n_outputs=2, n_inputs=2),
        InputError,
        ("no parameter",),
    ),
    (
        "theta length",
        lambda w: ARX.simulate(np.zeros(7), w.u),
        DimensionError,
        ("theta", "8 entries"),
    ),
    ("theta nan", lambda w: ARX.simulate(np.full(8, np.nan), w.u), InputError, ("theta", "NaN")),
    (
        "u columns",
        lambda w: ARX.simulate(system.THETA0, w.u[:, :1]),
        DimensionError,
        ("u", "2 input"),
    ),
    (
        "u vector",
        lambda w: ARX.prediction_error(system.THETA0, w.u[:, 0], w.y),
        DimensionError,
        ("u", "vector"),
    ),
    (
        "y length",
        lambda w: ARX.prediction_error(system.THETA0, w.u, w.y[:-1]),
        DimensionError,
        ("samples",),
    ),
    (
        "y text",
        lambda w: ARX.prediction_error(system.THETA0, w.u, "y"),
        InputTypeError,
        ("y", "numeric"),
    ),
    ("omega text", lambda w: ARX.freqresp(system.THETA0, "fast"), InputTypeError, ("omega",)),
    ("omega inf", lambda w: ARX.gradients(system.THETA0, [0.1, np.inf]), InputError, ("omega",)),
    # identify_multivariable / identify
    (
        "structure",
        lambda w: identify_multivariable(oed.ARX(1, 1), w.data),
        InputTypeError,
        ("structure", "MultivariableStructure"),
    ),
    ("data array", lambda w: identify_multivariable(ARX, w.u), InputTypeError, ("data", "Dataset")),
    (
        "channels",
        lambda w: _identify(w, u=w.u[:, 0]),
        DimensionError,
        ("1 input channel", "2 input(s)"),
    ),
    (
        "settings type",
        lambda w: identify_multivariable(ARX, w.data, settings={"tolerance": 1e-3}),
        InputTypeError,
        ("settings", "MultivariableSettings"),
    ),
    (
        "theta_init length",
        lambda w: identify_multivariable(ARX, w.data, theta_init=[0.0]),
        DimensionError,
        ("theta_init", "8 entries"),
    ),
    (
        "theta_init nan",
        lambda w: identify_multivariable(ARX, w.data, theta_init=[np.nan] * 8),
        InputError,
        ("theta_init", "NaN"),
    ),
    ("too short", lambda w: _identify(w, u=w.u[:6], y=w.y[:6]), DimensionError, ("N=6", "N >= 10")),
    (
        "short experiment",
        lambda w: identify_multivariable(ARX, oed.Dataset(w.u, w.y, boundaries=(299,))),
        DimensionError,
        ("[1]", "longest lag"),
    ),
    (
        "silent output",
        lambda w: _identify(w, y=w.y * [1.0, 0.0]),
        InputError,
        ("output channel 'y2'", "zero"),
    ),
    (
        "silent input",
        _silent_input,
        NotInformativeError,
        ("input 'u2' (zero at every sample)", "b(1,2)_1"),
    ),
    (
        "prior",
        lambda w: oed.identify(ARX, w.data, prior=w.estimate),
        InputError,
        ("prior", "multivariable"),
    ),
    (
        "noise_variance",
        lambda w: oed.identify(ARX, w.data, noise_variance=0.1),
        InputError,
        ("noise_variance",),
    ),
    (
        "neither structure",
        lambda w: oed.identify("ARX", w.data),
        InputTypeError,
        ("MultivariableStructure",),
    ),
    (
        "dependent outputs",
        lambda w: identify_multivariable(
            MIMOARX(1, 1, 1, n_outputs=3, n_inputs=2),
            oed.Dataset(w.u, np.column_stack([w.y, w.y[:, 0]])),
        ),
        InputError,
        ("['y1', 'y3']", "linearly dependent", "remove"),
    ),
    # MultivariableSettings
    (
        "iterations zero",
        lambda w: MultivariableSettings(max_iterations=0),
        InputError,
        ("max_iterations", ">= 1"),
    ),
    ("tolerance one", lambda w: MultivariableSettings(tolerance=1.0), InputError, ("tolerance",)),
    (
        "tolerance text",
        lambda w: MultivariableSettings(informativity_tolerance="small"),
        InputTypeError,
        ("informativity_tolerance",),
    ),
    (
        "settings typo",
        lambda w: MultivariableSettings(tolerence=1e-6),
        InputTypeError,
        ("tolerence", "tolerance"),
    ),
    # MultivariableEstimate
    (
        "estimate structure",
        lambda w: _estimate(w, structure=oed.ARX(1, 1)),
        InputTypeError,
        ("structure", "MultivariableStructure"),
    ),
    (
        "estimate covariance",
        lambda w: _estimate(w, covariance=np.eye(3)),
        DimensionError,
        ("covariance", "8x8"),
    ),
    (
        "estimate indefinite",
        lambda w: _estimate(w, covariance=-np.eye(8)),
        InputError,
        ("covariance",),
    ),
    (
        "estimate noise shape",
        lambda w: _estimate(w, noise_covariance=np.eye(3)),
        DimensionError,
        ("noise_covariance", "2x2"),
    ),
    ("estimate samples", lambda w: _estimate(w, n_samples=0), InputError, ("n_samples", ">= 1")),
    (
        "estimate metadata",
        lambda w: _estimate(w, metadata=[1]),
        InputTypeError,
        ("metadata", "dict"),
    ),
    (
        "estimate sampling time",
        lambda w: _estimate(w, sampling_time=-1.0),
        InputError,
        ("sampling_time",),
    ),
    (
        "alpha one",
        lambda w: w.estimate.frequency_uncertainty([0.1], alpha=1.0),
        InputError,
        ("alpha",),
    ),
    (
        "alpha text",
        lambda w: w.estimate.frequency_uncertainty([0.1], alpha="high"),
        InputTypeError,
        ("alpha",),
    ),
    (
        "uncertainty omega",
        lambda w: w.estimate.frequency_uncertainty([np.nan]),
        InputError,
        ("omega", "NaN"),
    ),
    (
        "ellipses output",
        lambda w: w.estimate.frequency_uncertainty([0.1]).ellipses(2, 0),
        DimensionError,
        ("output", "0..1"),
    ),
    (
        "ellipses input",
        lambda w: w.estimate.frequency_uncertainty([0.1]).ellipses(0, 0.5),
        InputTypeError,
        ("input", "integer"),
    ),
    (
        "horizon zero",
        lambda w: w.estimate.predict(w.data, horizon=0),
        InputError,
        ("horizon", ">= 1"),
    ),
    (
        "horizon bool",
        lambda w: w.estimate.predict(w.data, horizon=True),
        InputTypeError,
        ("horizon",),
    ),
    ("predict array", lambda w: w.estimate.predict(w.u), InputTypeError, ("data", "Dataset")),
    (
        "compare channels",
        lambda w: w.estimate.compare(oed.Dataset(w.u, w.y[:, 0])),
        DimensionError,
        ("1 output channel",),
    ),
    (
        "load dataset file",
        lambda w: MultivariableEstimate.load(w.dataset_path),
        InputError,
        ("data.json",),
    ),
    (
        "load indefinite",
        lambda w: MultivariableEstimate.load(w.indefinite),
        InputError,
        ("indefinite.json", "noise_covariance"),
    ),
    (
        "from_dict kind",
        lambda w: MultivariableEstimate.from_dict({"kind": "casadi_oed.Estimate"}),
        InputError,
        ("MultivariableEstimate",),
    ),
    (
        "from_dict field",
        lambda w: MultivariableEstimate.from_dict({**w.estimate.to_dict(), "theta": "x"}),
        InputError,
        ("theta",),
    ),
]


@table(CASES)
def test_bad_input_is_refused_by_name(world, call, error, words):
    raises_named(world, call, error, words)
