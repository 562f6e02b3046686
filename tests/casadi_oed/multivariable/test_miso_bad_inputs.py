"""Bad inputs to the MISO structures and the multivariable information get a named error.

Each case asserts the exception class (a :class:`~casadi_oed.errors.OEDError`)
and the words its message must contain: the argument, the channel and what is
allowed.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError, InputTypeError, NotInformativeError
from casadi_oed.multivariable.information import (
    LineSpectrum,
    check_channels_informative,
    multivariable_information,
)
from casadi_oed.multivariable.miso import MISOARX, MISOBJ, MISOOE, miso_from_dict
from tests.bad_input_tables import raises_named, table

OE2 = MISOOE(nb=[2, 1], nf=[1, 1], nk=[1, 2])
THETA = np.array([1.0, 0.5, 0.8, -0.7, -0.6])


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    """Valid data of a two-input OE system, and one whose second input is zero."""
    rng = np.random.default_rng(0)
    u = rng.standard_normal((400, 2))
    y = OE2.simulate(THETA, u)[:, 0] + 0.1 * rng.standard_normal(400)
    silent = u.copy()
    silent[:, 1] = 0.0
    y_silent = OE2.simulate(THETA, silent)[:, 0] + 0.1 * rng.standard_normal(400)
    return SimpleNamespace(
        u=u,
        y=y,
        data=oed.Dataset(u, y),
        three_inputs=oed.Dataset(np.column_stack([u, u[:, 0]]), y),
        silent=oed.Dataset(silent, y_silent, names=(("heater", "valve"), "y")),
    )


def _information(**changes: Any) -> np.ndarray:
    arguments = {
        "structure": OE2,
        "theta": THETA,
        "noise_covariance": 0.1,
        "n_samples": 100,
        "spectrum": 1.0,
    }
    arguments.update(changes)
    keywords = {key: arguments.pop(key) for key in ("controller", "rtol") if key in arguments}
    return multivariable_information(*arguments.values(), **keywords)


CASES: list[tuple[str, Callable[[SimpleNamespace], Any], type, tuple[str, ...]]] = [
    # -- structures -------------------------------------------------------------------
    ("nf one short", lambda w: MISOOE([2, 1], [1], [1, 1]), DimensionError, ("nf", "2")),
    ("nk one long", lambda w: MISOOE([2, 1], [1, 1], [1, 2, 3]), DimensionError, ("nk", "2")),
    ("nk negative", lambda w: MISOOE([2, 1], [1, 1], [1, -1]), InputError, ("nk[1]", ">= 0")),
    ("nb zero", lambda w: MISOOE([0, 1], [1, 1]), InputError, ("nb", "u1")),
    ("nb empty", lambda w: MISOOE([], []), InputError, ("nb", "one entry per input")),
    ("nb float", lambda w: MISOOE([1.5, 1], [1, 1]), InputTypeError, ("nb[0]", "integer")),
    ("nb bool", lambda w: MISOOE([True, 1], [1, 1]), InputTypeError, ("nb[0]", "integer")),
    ("nb text", lambda w: MISOOE("21", [1, 1]), InputTypeError, ("nb", "integer")),
    ("nc text", lambda w: MISOBJ([1, 1], "1", 1, [1, 1]), InputTypeError, ("nc", "integer")),
    ("na negative", lambda w: MISOARX(-1, [1, 1]), InputError, ("na", ">= 0")),
    ("theta short", lambda w: OE2.simulate(THETA[:4], w.u), DimensionError, ("theta", "5")),
    ("theta nan", lambda w: OE2.simulate([np.nan, 0, 0, 0, 0], w.u), InputError, ("theta",)),
    (
        "u three channels",
        lambda w: OE2.prediction_error(THETA, np.ones((10, 3)), np.ones(10)),
        DimensionError,
        ("u", "2 input"),
    ),
    (
        "u and y lengths",
        lambda w: OE2.prediction_error(THETA, np.ones((10, 2)), np.ones(9)),
        DimensionError,
        ("u", "y", "samples"),
    ),
    (
        "b not per input",
        lambda w: OE2.theta_from_polynomials(b=[[0, 1.0, 0.5]]),
        DimensionError,
        ("b", "2 polynomials"),
    ),
    (
        "b without its delay",
        lambda w: OE2.theta_from_polynomials(b=[[1.0, 0.5], [0, 0, 1.0]]),
        InputError,
        ("b[0]", "nk[0]=1"),
    ),
    (
        "f not monic",
        lambda w: OE2.theta_from_polynomials(f=[[2.0, 1], [1, 0]]),
        InputError,
        ("f[0]", "monic"),
    ),
    ("kind unknown", lambda w: miso_from_dict({"model": "MISOXYZ"}), InputError, ("MISOOE",)),
    (
        "fields bad",
        lambda w: miso_from_dict({"model": "MISOOE", "na": 1}),
        InputError,
        ("MISOOE", "fields"),
    ),
    # -- identification ---------------------------------------------------------------
    (
        "data three inputs",
        lambda w: oed.identify(OE2, w.three_inputs),
        DimensionError,
        ("3 input", "2 input"),
    ),
    ("input not excited", lambda w: oed.identify(OE2, w.silent), NotInformativeError, ("valve",)),
    # -- information ------------------------------------------------------------------
    (
        "spectrum 3x3",
        lambda w: _information(spectrum=np.eye(3)),
        DimensionError,
        ("spectrum", "2 x 2"),
    ),
    (
        "spectrum not Hermitian",
        lambda w: _information(spectrum=[[1, 1j], [1j, 1]]),
        InputError,
        ("spectrum", "Hermitian"),
    ),
    (
        "spectrum indefinite",
        lambda w: _information(spectrum=[[1, 2], [2, 1]]),
        InputError,
        ("spectrum", "semidefinite"),
    ),
    ("spectrum negative", lambda w: _information(spectrum=-1.0), InputError, ("spectrum", ">= 0")),
    ("spectrum bool", lambda w: _information(spectrum=True), InputTypeError, ("spectrum",)),
    ("spectrum None", lambda w: _information(spectrum=None), InputError, ("spectrum", "required")),
    (
        "spectrum callable nan",
        lambda w: _information(spectrum=lambda om: np.full((om.size, 2, 2), np.nan)),
        InputError,
        ("spectrum", "NaN"),
    ),
    (
        "spectrum callable shape",
        lambda w: _information(spectrum=lambda om: np.ones((om.size, 3))),
        DimensionError,
        ("spectrum", "(F, m, m)"),
    ),
    (
        "lines channel count",
        lambda w: _information(spectrum=LineSpectrum([0.5], np.ones((1, 3, 3)))),
        DimensionError,
        ("spectrum", "3 channel", "2 input"),
    ),
    (
        "lines above pi",
        lambda w: LineSpectrum([4.0], np.ones((1, 2, 2))),
        InputError,
        ("omega", "pi"),
    ),
    (
        "lines repeated",
        lambda w: LineSpectrum([1.0, 1.0], np.ones((2, 1, 1))),
        InputError,
        ("omega", "distinct"),
    ),
    (
        "lines complex at 0",
        lambda w: LineSpectrum([0.0], [[[1, 1j], [-1j, 1]]]),
        InputError,
        ("power", "real"),
    ),
    (
        "lines keyword typo",
        lambda w: LineSpectrum(omegas=[0.5], power=np.ones((1, 1, 1))),
        InputTypeError,
        ("omegas", "omega"),
    ),
    (
        "lines amplitude shape",
        lambda w: LineSpectrum.from_amplitudes([0.5, 1.0], np.ones((3, 2))),
        DimensionError,
        ("amplitudes", "(L, m)"),
    ),
    (
        "controller 1x2",
        lambda w: _information(controller=np.ones((1, 2))),
        DimensionError,
        ("controller", "(F, 2, 1)"),
    ),
    (
        "controller text",
        lambda w: _information(controller="pid"),
        InputTypeError,
        ("controller", "2 x 1 gain"),
    ),
    (
        "controller callable shape",
        lambda w: _information(controller=lambda om: np.ones((om.size, 1, 2))),
        DimensionError,
        ("controller", "(F, 2, 1)"),
    ),
    (
        "controller nan",
        lambda w: _information(controller=np.full((2, 1), np.nan)),
        InputError,
        ("controller", "NaN"),
    ),
    (
        "controller continuous",
        lambda w: _information(controller=__import__("control").ss([], [], [], np.ones((2, 1)))),
        InputError,
        ("controller", "discrete"),
    ),
    (
        "noise negative",
        lambda w: _information(noise_covariance=-0.1),
        InputError,
        ("noise_covariance", "positive definite"),
    ),
    (
        "noise 2x2 for 1 output",
        lambda w: _information(noise_covariance=np.eye(2)),
        DimensionError,
        ("noise_covariance", "1 x 1"),
    ),
    (
        "noise bool",
        lambda w: _information(noise_covariance=True),
        InputTypeError,
        ("noise_covariance",),
    ),
    ("n_samples zero", lambda w: _information(n_samples=0), InputError, ("n_samples",)),
    ("n_samples text", lambda w: _information(n_samples="100"), InputTypeError, ("n_samples",)),
    ("rtol bool", lambda w: _information(rtol=True), InputTypeError, ("rtol",)),
    ("rtol one", lambda w: _information(rtol=1.0), InputError, ("rtol",)),
    (
        "structure siso",
        lambda w: multivariable_information(oed.OE(1, 1), [1, -0.5], 0.1, 10, 1.0),
        InputTypeError,
        ("structure", "MultivariableStructure"),
    ),
    # -- informativity ----------------------------------------------------------------
    (
        "unexcited input named",
        lambda w: check_channels_informative(
            OE2, THETA, _information(spectrum=np.diag([1.0, 0.0]))
        ),
        NotInformativeError,
        ("input channel u2 lacks excitation", "b1[u2]", "f1[u2]"),
    ),
    (
        "input names count",
        lambda w: check_channels_informative(OE2, THETA, np.eye(5), input_names=["a"]),
        DimensionError,
        ("input_names", "2 inputs"),
    ),
    (
        "information shape",
        lambda w: check_channels_informative(OE2, THETA, np.eye(4)),
        DimensionError,
        ("information", "5 x 5"),
    ),
    (
        "tolerance zero",
        lambda w: check_channels_informative(OE2, THETA, np.eye(5), tolerance=0.0),
        InputError,
        ("tolerance",),
    ),
]


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)
