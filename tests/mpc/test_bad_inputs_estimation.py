"""Bad inputs to the state estimators and the scenario generator get named errors.

Each case asserts a :mod:`casadi_oed.errors` class and the words of the message
(the argument and what is allowed; for a dimension mismatch both sizes).
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

import mpc
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from mpc.process_cases import CSTR
from tests.bad_input_tables import raises_named, table

A = np.array([[0.9, 0.1], [0.0, 0.8]])


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    """Valid objects to spoil, built once."""
    x, u, p = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("p", 1)
    symbols = (x, u, p)
    model = mpc.EstimationModel.from_map(
        symbols,
        ca.DM(A) @ x + ca.vertcat(0, u),
        x[0] * p[0],
        1.0,
        names={"parameters": ["gain"]},
    )
    prior = mpc.EstimatorPrior(
        [0.0, 0.0], np.eye(2), parameters=[1.0], estimated=["gain"], parameter_covariance=[[0.1]]
    )
    noise = mpc.NoiseCovariances(0.01 * np.eye(2), [[0.1]])
    ekf = mpc.ExtendedKalmanFilter(model, prior, noise)
    mhe = mpc.MovingHorizonEstimator(model, prior, noise, settings=mpc.MHESettings(horizon=2))
    return SimpleNamespace(
        symbols=symbols,
        model=model,
        prior=prior,
        noise=noise,
        ekf=ekf,
        mhe=mhe,
        process=CSTR.model(),
        ode=ca.vertcat(-x[0], u - x[1]),
        output=x[0],
    )


def _ode(w, **options):
    return mpc.EstimationModel.from_ode(w.symbols, w.ode, w.output, 0.1, **options)


def _prior(**changes):
    fields = {"state": [0.0, 0.0], "state_covariance": np.eye(2), "parameters": [1.0]}
    fields.update(changes)
    return mpc.EstimatorPrior(**fields)


def _ekf(w, prior=None, noise=None):
    return mpc.ExtendedKalmanFilter(w.model, prior or w.prior, noise or w.noise)


def _mhe(w, **options):
    return mpc.MovingHorizonEstimator(w.model, w.prior, w.noise, **options)


def _scenarios(*args, **options):
    return mpc.scenarios_from_ellipsoid(([1.0, 2.0], np.eye(2) * 0.1), *args, **options)


def _run(w, policy=None, **options):
    fields = {"x0": [0.0, 0.0], "parameters": [1.0], "noise_std": 0.1}
    fields.update(options)
    policy = np.zeros((3, 1)) if policy is None else policy
    return mpc.run_with_estimator(w.model, _ekf(w), policy, 3, **fields)


CASES = [
    # the sampled model
    (
        "ode text sampling time",
        lambda w: mpc.EstimationModel.from_ode(w.symbols, w.ode, w.output, "0.1"),
        InputTypeError,
        ("sampling_time",),
    ),
    (
        "ode negative sampling time",
        lambda w: mpc.EstimationModel.from_ode(w.symbols, w.ode, w.output, -1.0),
        InputError,
        ("sampling_time",),
    ),
    (
        "ode method as text",
        lambda w: _ode(w, method="rk4"),
        InputTypeError,
        ("method", "Discretisation"),
    ),
    ("ode zero substeps", lambda w: _ode(w, substeps=0), InputError, ("substeps",)),
    (
        "ode NaN tolerance",
        lambda w: _ode(w, method=mpc.Discretisation.CVODES, tolerance=np.nan),
        InputError,
        ("tolerance",),
    ),
    (
        "ode wrong rows",
        lambda w: mpc.EstimationModel.from_ode(w.symbols, w.ode[0], w.output, 0.1),
        DimensionError,
        ("ode", "2", "1"),
    ),
    (
        "ode symbols not a triple",
        lambda w: mpc.EstimationModel.from_ode(w.symbols[:2], w.ode, w.output, 0.1),
        InputTypeError,
        ("symbols",),
    ),
    (
        "ode foreign symbol",
        lambda w: mpc.EstimationModel.from_ode(w.symbols, w.ode + ca.SX.sym("q"), w.output, 0.1),
        InputError,
        ("q",),
    ),
    ("names typo", lambda w: _ode(w, names={"state": ["a", "b"]}), InputError, ("names", "states")),
    (
        "names wrong count",
        lambda w: _ode(w, names={"states": ["a"]}),
        DimensionError,
        ("states", "2"),
    ),
    (
        "process without sampling time",
        lambda w: mpc.estimation_model(w.process),
        InputError,
        ("sampling_time",),
    ),
    (
        "process measured unknown",
        lambda w: mpc.estimation_model(w.process, 0.005, measured=("C_c",)),
        InputError,
        ("measured", "C_c"),
    ),
    (
        "process measured text",
        lambda w: mpc.estimation_model(w.process, 0.005, measured="C_b"),
        InputTypeError,
        ("measured",),
    ),
    (
        "process option typo",
        lambda w: mpc.estimation_model(w.process, 0.005, substep=2),
        InputError,
        ("substep", "substeps"),
    ),
    (
        "model not a model",
        lambda w: mpc.ExtendedKalmanFilter("cstr", w.prior, w.noise),
        InputTypeError,
        ("model", "ProcessModel"),
    ),
    # prior and noise
    ("prior state NaN", lambda w: _prior(state=[np.nan, 0.0]), InputError, ("state",)),
    ("prior state text", lambda w: _prior(state="0"), InputTypeError, ("state",)),
    (
        "prior covariance shape",
        lambda w: _prior(state_covariance=np.eye(3)),
        DimensionError,
        ("state_covariance", "2x2", "(3, 3)"),
    ),
    (
        "prior covariance indefinite",
        lambda w: _prior(state_covariance=np.diag([1.0, -1.0])),
        InputError,
        ("state_covariance", "positive definite"),
    ),
    (
        "prior covariance asymmetric",
        lambda w: _prior(state_covariance=[[1.0, 0.5], [0.0, 1.0]]),
        InputError,
        ("state_covariance", "symmetric"),
    ),
    ("prior estimated as text", lambda w: _prior(estimated="gain"), InputTypeError, ("estimated",)),
    (
        "prior estimated without covariance",
        lambda w: _prior(estimated=[0]),
        InputError,
        ("parameter_covariance",),
    ),
    (
        "prior typo",
        lambda w: mpc.EstimatorPrior([0.0], [[1.0]], stat_covariance=1),
        InputTypeError,
        ("stat_covariance", "state_covariance"),
    ),
    (
        "noise measurement singular",
        lambda w: mpc.NoiseCovariances(np.eye(2), [[0.0]]),
        InputError,
        ("measurement",),
    ),
    (
        "noise process indefinite",
        lambda w: mpc.NoiseCovariances(np.diag([1.0, -1.0]), [[1.0]]),
        InputError,
        ("process", "semidefinite"),
    ),
    (
        "noise process text",
        lambda w: mpc.NoiseCovariances("eye", [[1.0]]),
        InputTypeError,
        ("process",),
    ),
    # the estimators
    (
        "ekf prior of 3 states",
        lambda w: _ekf(w, prior=mpc.EstimatorPrior([0.0] * 3, np.eye(3), [1.0])),
        DimensionError,
        ("prior.state", "3", "2"),
    ),
    (
        "ekf noise of 2 outputs",
        lambda w: _ekf(w, noise=mpc.NoiseCovariances(np.eye(2), np.eye(2))),
        DimensionError,
        ("noise.measurement", "2", "1"),
    ),
    (
        "ekf unknown parameter name",
        lambda w: _ekf(w, prior=_prior(estimated=["gian"], parameter_covariance=[[1.0]])),
        InputError,
        ("gian", "gain"),
    ),
    (
        "ekf parameter index out of range",
        lambda w: _ekf(w, prior=_prior(estimated=[3], parameter_covariance=[[1.0]])),
        InputError,
        ("estimated", "3"),
    ),
    (
        "ekf parameter twice",
        lambda w: _ekf(w, prior=_prior(estimated=[0, "gain"], parameter_covariance=np.eye(2))),
        InputError,
        ("twice",),
    ),
    (
        "ekf parameter bool",
        lambda w: _ekf(w, prior=_prior(estimated=[True], parameter_covariance=[[1.0]])),
        InputTypeError,
        ("estimated",),
    ),
    (
        "ekf prior wrong type",
        lambda w: mpc.ExtendedKalmanFilter(w.model, {}, w.noise),
        InputTypeError,
        ("prior", "EstimatorPrior"),
    ),
    ("ekf y of 2 entries", lambda w: w.ekf.update([1.0, 2.0]), DimensionError, ("y", "1", "2")),
    ("ekf y NaN", lambda w: w.ekf.update([np.nan]), InputError, ("y",)),
    (
        "ekf u of 2 entries",
        lambda w: w.ekf.update([1.0], [1.0, 2.0]),
        DimensionError,
        ("u", "1", "2"),
    ),
    ("mhe settings horizon 0", lambda w: mpc.MHESettings(horizon=0), InputError, ("horizon",)),
    (
        "mhe settings horizon bool",
        lambda w: mpc.MHESettings(horizon=True),
        InputTypeError,
        ("horizon",),
    ),
    (
        "mhe settings tolerance NaN",
        lambda w: mpc.MHESettings(tolerance=np.nan),
        InputError,
        ("tolerance",),
    ),
    (
        "mhe settings policy text",
        lambda w: mpc.MHESettings(on_failure="raise"),
        InputTypeError,
        ("on_failure", "FailurePolicy"),
    ),
    (
        "mhe settings hessian text",
        lambda w: mpc.MHESettings(exact_hessian="no"),
        InputTypeError,
        ("exact_hessian",),
    ),
    (
        "mhe settings typo",
        lambda w: mpc.MHESettings(horzon=5),
        InputTypeError,
        ("horzon", "horizon"),
    ),
    (
        "mhe settings wrong type",
        lambda w: _mhe(w, settings={"horizon": 3}),
        InputTypeError,
        ("settings", "MHESettings"),
    ),
    (
        "mhe bounds crossed",
        lambda w: _mhe(w, state_bounds=(1.0, 0.0)),
        InputError,
        ("state_bounds", "lower <= upper"),
    ),
    (
        "mhe bounds wrong length",
        lambda w: _mhe(w, state_bounds=([0.0] * 3, [1.0] * 3)),
        DimensionError,
        ("state_bounds", "2"),
    ),
    (
        "mhe bounds text",
        lambda w: _mhe(w, parameter_bounds=("0", 1.0)),
        InputTypeError,
        ("parameter_bounds",),
    ),
    (
        "mhe bounds not a pair",
        lambda w: _mhe(w, parameter_bounds=0.0),
        InputTypeError,
        ("parameter_bounds", "pair"),
    ),
    (
        "mhe u at the first update",
        lambda w: _mhe(w).update([0.0], [1.0]),
        InputError,
        ("u", "first"),
    ),
    ("mhe y of 2 entries", lambda w: w.mhe.update([0.0, 1.0]), DimensionError, ("y", "1", "2")),
    # the scenario generator
    ("scenarios alpha 1.5", lambda w: _scenarios(1.5), InputError, ("alpha",)),
    ("scenarios alpha text", lambda w: _scenarios("0.9"), InputTypeError, ("alpha",)),
    (
        "scenarios method text",
        lambda w: _scenarios(method="axes"),
        InputTypeError,
        ("method", "ScenarioMethod"),
    ),
    (
        "scenarios zero samples",
        lambda w: _scenarios(method=mpc.ScenarioMethod.SAMPLED, n_samples=0),
        InputError,
        ("n_samples",),
    ),
    (
        "scenarios centre text",
        lambda w: _scenarios(include_center="yes"),
        InputTypeError,
        ("include_center",),
    ),
    (
        "scenarios rng text",
        lambda w: _scenarios(method=mpc.ScenarioMethod.SAMPLED, rng="seed"),
        InputTypeError,
        ("rng",),
    ),
    (
        "scenarios covariance indefinite",
        lambda w: mpc.scenarios_from_ellipsoid(([1.0, 2.0], np.diag([1.0, -1.0]))),
        InputError,
        ("covariance",),
    ),
    (
        "scenarios covariance shape",
        lambda w: mpc.scenarios_from_ellipsoid(([1.0, 2.0], np.eye(3))),
        DimensionError,
        ("covariance", "2x2"),
    ),
    (
        "scenarios unknown source",
        lambda w: mpc.scenarios_from_ellipsoid("theta"),
        InputTypeError,
        ("estimate", "Ellipsoid"),
    ),
    (
        "scenarios estimator without parameters",
        lambda w: mpc.scenarios_from_ellipsoid(_ekf(w, prior=_prior())),
        InputError,
        ("estimates no parameters",),
    ),
    (
        "scenarios full parameters indices",
        lambda w: _scenarios().full_parameters([0.0, 0.0, 0.0], [0]),
        DimensionError,
        ("indices", "2"),
    ),
    # the loop
    (
        "run negative steps",
        lambda w: mpc.run_with_estimator(
            w.model, _ekf(w), np.zeros((3, 1)), -1, x0=[0.0, 0.0], parameters=[1.0], noise_std=0.1
        ),
        InputError,
        ("n_steps",),
    ),
    (
        "run policy shape",
        lambda w: _run(w, policy=np.zeros((2, 1))),
        DimensionError,
        ("policy", "(3, 1)", "(2, 1)"),
    ),
    ("run noise NaN", lambda w: _run(w, noise_std=np.nan), InputError, ("noise_std",)),
    ("run x0 of 3", lambda w: _run(w, x0=[0.0] * 3), DimensionError, ("x0", "2", "3")),
    (
        "run plant not a model",
        lambda w: mpc.run_with_estimator(
            "plant", _ekf(w), np.zeros((3, 1)), 3, x0=[0.0, 0.0], parameters=[1.0], noise_std=0.1
        ),
        InputTypeError,
        ("plant", "EstimationModel"),
    ),
    (
        "run estimator without update",
        lambda w: mpc.run_with_estimator(
            w.model, object(), np.zeros((3, 1)), 3, x0=[0.0, 0.0], parameters=[1.0], noise_std=0.1
        ),
        InputTypeError,
        ("estimator", "update"),
    ),
    ("run rms skip", lambda w: _run(w).rms_error(5), DimensionError, ("skip", "3")),
    (
        "loop estimator without update",
        lambda w: mpc.LoopEstimator(object()),
        InputTypeError,
        ("estimator", "update"),
    ),
    (
        "loop estimator outputs text",
        lambda w: mpc.LoopEstimator(w.ekf, outputs="C_b"),
        InputTypeError,
        ("outputs",),
    ),
    (
        "loop estimator output beyond y",
        lambda w: mpc.LoopEstimator(_ekf(w), outputs=(3,))([0.0, 1.0], [0.0]),
        DimensionError,
        ("outputs", "2 entries"),
    ),
    (
        "open-loop inputs columns",
        lambda w: mpc.predict_open_loop(w.model, [0.0, 0.0], [1.0], np.zeros((3, 2))),
        DimensionError,
        ("inputs", "1", "2"),
    ),
]


@table(CASES)
def test_bad_input_is_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)
