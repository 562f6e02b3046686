"""Bad inputs of the multivariable worst-case bracket, μ bound and validation report."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.multivariable import MIMOARX
from casadi_oed.robustness import (
    MIMOBracketSettings,
    mimo_robust_stability,
    mimo_worst_case,
    validate_mimo_controller,
)
from tests.bad_input_tables import raises_named, table


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    structure = MIMOARX(1, 1, 1, n_outputs=2, n_inputs=2, diagonal=True)
    theta = np.array([-0.5, 1.0, 0.2, -0.3, 0.1, 0.8])
    ellipsoid = oed.Ellipsoid.from_covariance(theta, np.eye(6) * 1e-3, 0.95)
    omega = np.array([0.2, 1.5])
    controller = np.broadcast_to(0.3 * np.eye(2), (2, 2, 2)).astype(complex)
    return SimpleNamespace(s=structure, e=ellipsoid, w=omega, c=controller)


def _bracket(w, **changes):
    args = {"structure": w.s, "ellipsoid": w.e, "controller": w.c, "omega": w.w}
    options = {key: changes.pop(key) for key in ("transfer", "settings") if key in changes}
    args.update(changes)
    return mimo_worst_case(*args.values(), **options)


def _validate(w, bounds):
    return validate_mimo_controller(w.s, w.e, w.c, w.w, bounds)


NON_SQUARE = MIMOARX(1, 1, 1, n_outputs=2, n_inputs=1, diagonal=True)
NON_SQUARE_U = oed.Ellipsoid.from_covariance(np.array([-0.5, 1.0, -0.3, 0.8]), np.eye(4), 0.95)

CASES = [
    (
        "SISO structure",
        lambda w: _bracket(w, structure=oed.ARX(1, 1)),
        InputTypeError,
        ("structure", "MIMOARX"),
    ),
    (
        "ellipsoid text",
        lambda w: _bracket(w, ellipsoid="U"),
        InputTypeError,
        ("ellipsoid", "Ellipsoid"),
    ),
    (
        "ellipsoid dimension",
        lambda w: _bracket(w, ellipsoid=oed.Ellipsoid.from_covariance(np.zeros(3), np.eye(3))),
        DimensionError,
        ("ellipsoid", "6 parameters"),
    ),
    (
        "controller shape",
        lambda w: _bracket(w, controller=np.zeros((2, 2, 3))),
        DimensionError,
        ("controller", "(F, m, p)", "(2, 2, 2)"),
    ),
    (
        "controller frequencies",
        lambda w: _bracket(w, controller=w.c[:1]),
        DimensionError,
        ("controller", "(2, 2, 2)"),
    ),
    (
        "controller NaN",
        lambda w: _bracket(w, controller=w.c * np.nan),
        InputError,
        ("controller", "finite"),
    ),
    (
        "controller text",
        lambda w: _bracket(w, controller=np.full((2, 2, 2), "k")),
        InputTypeError,
        ("controller", "complex"),
    ),
    (
        "omega above pi",
        lambda w: _bracket(w, omega=np.array([0.2, 4.0])),
        InputError,
        ("omega", "[0, π]"),
    ),
    ("omega NaN", lambda w: _bracket(w, omega=np.array([0.2, np.nan])), InputError, ("omega",)),
    ("omega text", lambda w: _bracket(w, omega="low"), InputTypeError, ("omega", "numeric")),
    (
        "transfer typo",
        lambda w: _bracket(w, transfer="four-block"),
        InputError,
        ("transfer", "four_block"),
    ),
    (
        "relative error of a 2x1 plant",
        lambda w: mimo_worst_case(
            NON_SQUARE, NON_SQUARE_U, np.zeros((2, 1, 2)), w.w, transfer="relative_error"
        ),
        DimensionError,
        ("square", "2 outputs", "1 inputs"),
    ),
    (
        "settings type",
        lambda w: _bracket(w, settings={"samples": 3}),
        InputTypeError,
        ("settings", "MIMOBracketSettings"),
    ),
    (
        "stability settings type",
        lambda w: mimo_robust_stability(w.s, w.e, w.c, w.w, settings="fast"),
        InputTypeError,
        ("settings", "MIMOBracketSettings"),
    ),
    ("samples zero", lambda w: MIMOBracketSettings(samples=0), InputError, ("samples",)),
    ("samples bool", lambda w: MIMOBracketSettings(samples=True), InputTypeError, ("samples",)),
    (
        "ascent negative",
        lambda w: MIMOBracketSettings(ascent_steps=-1),
        InputError,
        ("ascent_steps",),
    ),
    (
        "bisection text",
        lambda w: MIMOBracketSettings(bisection_steps="many"),
        InputTypeError,
        ("bisection_steps",),
    ),
    (
        "solver unknown",
        lambda w: MIMOBracketSettings(solver="mosek"),
        InputError,
        ("solver", "clarabel", "cvxpy"),
    ),
    ("settings typo", lambda w: MIMOBracketSettings(sample=3), InputTypeError, ("sample",)),
    ("bounds list", lambda w: _validate(w, [1.0]), InputTypeError, ("bounds", "dict")),
    ("bounds empty", lambda w: _validate(w, {}), InputError, ("bounds", "four_block")),
    (
        "bounds typo",
        lambda w: _validate(w, {"four-block": 2.0}),
        InputError,
        ("bounds", "four_block"),
    ),
    (
        "bound negative",
        lambda w: _validate(w, {"sensitivity": -1.0}),
        InputError,
        ("bounds['sensitivity']", "positive"),
    ),
    (
        "bound NaN",
        lambda w: _validate(w, {"sensitivity": np.nan}),
        InputError,
        ("bounds['sensitivity']", "finite"),
    ),
    (
        "bound text",
        lambda w: _validate(w, {"sensitivity": "small"}),
        InputTypeError,
        ("bounds['sensitivity']",),
    ),
    (
        "bound bool",
        lambda w: _validate(w, {"sensitivity": True}),
        InputTypeError,
        ("bounds['sensitivity']",),
    ),
    (
        "bound length",
        lambda w: _validate(w, {"sensitivity": [1.0, 2.0, 3.0]}),
        InputError,
        ("bounds['sensitivity']", "2 values"),
    ),
]


@table(CASES)
def test_bad_input_is_refused_by_name(world, call, error, words):
    raises_named(world, call, error, words)
