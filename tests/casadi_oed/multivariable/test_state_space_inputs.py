"""Bad inputs to the state-space structure and its estimator raise named errors."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.multivariable import (
    MultivariableSettings,
    StateSpaceStructure,
    identifiable_covariance,
    identify_state_space,
    select_state_order,
)
from tests.bad_input_tables import raises_named, table

A = np.array([[0.6, 0.3], [-0.2, 0.5]])
B = np.array([[1.0, 0.3], [0.2, 0.8]])
C = np.array([[1.0, 0.5], [0.2, 1.0]])
K = np.array([[0.3, 0.1], [0.0, 0.2]])


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    """A structure, its θ, signals and a (sub)space estimate to spoil."""
    rng = np.random.default_rng(0)
    u = rng.standard_normal((300, 2))
    structure = StateSpaceStructure(2, 2, 2)
    theta = structure.to_theta(A, B, C, None, K)
    y = structure.simulate(theta, u) + 0.1 * rng.standard_normal((300, 2))
    subspace = oed.subspace_identify(u, y, 3)
    return SimpleNamespace(
        structure=structure, theta=theta, u=u, y=y, subspace=subspace, data=oed.Dataset(u=u, y=y)
    )


def _with(**changes):
    options = {"n_states": 2, "n_inputs": 2, "n_outputs": 2}
    options.update(changes)
    return lambda w: StateSpaceStructure(
        options.pop("n_states"), options.pop("n_inputs"), options.pop("n_outputs"), **options
    )


CASES = [
    ("n_states text", _with(n_states="2"), InputTypeError, ("n_states", "integer")),
    ("n_states zero", _with(n_states=0), InputError, ("n_states", ">= 1")),
    ("n_states float", _with(n_states=2.5), InputTypeError, ("n_states",)),
    ("n_inputs bool", _with(n_inputs=True), InputTypeError, ("n_inputs",)),
    ("n_outputs negative", _with(n_outputs=-1), InputError, ("n_outputs",)),
    (
        "parametrisation typo",
        _with(parametrisation="ful"),
        InputError,
        ("parametrisation", "'full'"),
    ),
    ("parametrisation number", _with(parametrisation=3), InputTypeError, ("parametrisation",)),
    ("indices count", _with(observability_indices=(2,)), DimensionError, ("one entry per output",)),
    ("indices sum", _with(observability_indices=(2, 1)), InputError, ("sum to n_states=2",)),
    (
        "indices negative",
        _with(observability_indices=(3, -1)),
        InputError,
        ("observability_indices[1]",),
    ),
    ("indices text", _with(observability_indices="11"), InputTypeError, ("observability_indices",)),
    (
        "indices with full",
        _with(parametrisation="full", observability_indices=(1, 1)),
        InputError,
        ("observability_indices", "'observable'"),
    ),
    ("feedthrough text", _with(feedthrough="no"), InputTypeError, ("feedthrough", "True or False")),
    ("noise_model int", _with(noise_model=1), InputTypeError, ("noise_model",)),
    (
        "theta length",
        lambda w: w.structure.prediction_error(w.theta[:-1], w.u, w.y),
        DimensionError,
        ("theta", "12 entries", "A[0,0]"),
    ),
    (
        "theta NaN",
        lambda w: w.structure.freqresp(np.full(12, np.nan), [0.1]),
        InputError,
        ("theta",),
    ),
    ("theta text", lambda w: w.structure.matrices(["a"] * 12), InputTypeError, ("theta",)),
    (
        "u three channels",
        lambda w: w.structure.prediction_error(w.theta, np.hstack([w.u, w.u[:, :1]]), w.y),
        DimensionError,
        ("u must have shape (N, 2)", "2 input(s)", "(300, 3)"),
    ),
    (
        "y one channel",
        lambda w: w.structure.prediction_error_and_gradient(w.theta, w.u, w.y[:, 0]),
        DimensionError,
        ("y must have shape (N, 2)", "a vector"),
    ),
    (
        "u NaN",
        lambda w: w.structure.simulate(w.theta, np.where(w.u > 2, np.nan, w.u)),
        InputError,
        ("u",),
    ),
    (
        "u y lengths",
        lambda w: w.structure.prediction_error(w.theta, w.u, w.y[:-1]),
        DimensionError,
        ("300 samples", "299"),
    ),
    ("omega inf", lambda w: w.structure.gradients(w.theta, [0.1, np.inf]), InputError, ("omega",)),
    (
        "A shape",
        lambda w: w.structure.to_theta(A[:1], B, C),
        DimensionError,
        ("A must have shape (2, 2)",),
    ),
    ("A None", lambda w: w.structure.to_theta(None, B, C), InputTypeError, ("A must be an array",)),
    (
        "B NaN",
        lambda w: w.structure.to_theta(A, np.full((2, 2), np.nan), C),
        InputError,
        ("B",),
    ),
    (
        "subspace type",
        lambda w: w.structure.from_subspace(A),
        InputTypeError,
        ("SubspaceEstimate",),
    ),
    (
        "subspace order",
        lambda w: w.structure.from_subspace(w.subspace),
        DimensionError,
        ("A must have shape (2, 2)", "(3, 3)"),
    ),
    ("markov count", lambda w: w.structure.markov_parameters(w.theta, 0), InputError, ("count",)),
    (
        "scale shape",
        lambda w: w.structure.theta_scale(np.ones(3), np.ones(2)),
        DimensionError,
        ("input_scale", "2 positive factors"),
    ),
    (
        "description typo",
        lambda w: StateSpaceStructure.from_dict(dict(w.structure.to_dict(), n_state=2)),
        InputError,
        ("n_state", "did you mean 'n_states'"),
    ),
    (
        "description missing",
        lambda w: StateSpaceStructure.from_dict({"model": "StateSpaceStructure"}),
        InputError,
        ("n_states",),
    ),
    (
        "covariance shape",
        lambda w: identifiable_covariance(w.structure, w.theta, np.eye(3)),
        DimensionError,
        ("information", "12x12"),
    ),
    ("data array", lambda w: identify_state_space(w.u, 2), InputTypeError, ("data", "Dataset")),
    ("order text", lambda w: identify_state_space(w.data, "2"), InputTypeError, ("n_states",)),
    (
        "max_order zero",
        lambda w: identify_state_space(w.data, max_order=0),
        InputError,
        ("max_order",),
    ),
    (
        "settings dict",
        lambda w: identify_state_space(w.data, 2, settings={"tolerance": 1e-3}),
        InputTypeError,
        ("settings", "MultivariableSettings"),
    ),
    (
        "settings typo",
        lambda w: MultivariableSettings(tolerence=1e-3),
        InputTypeError,
        ("tolerence",),
    ),
    (
        "select max_order",
        lambda w: select_state_order(w.u, w.y, max_order=-1),
        InputError,
        ("max_order",),
    ),
    (
        "select channels",
        lambda w: select_state_order(w.u, w.y[:10]),
        DimensionError,
        ("same number of samples",),
    ),
]


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)
