"""The shared argument checks: flags, dict keys and dataclass field rules."""

from __future__ import annotations

import doctest
import warnings
from dataclasses import dataclass

import numpy as np
import pytest

from casadi_oed import checks
from casadi_oed.checks import (
    as_flag,
    check_fields,
    check_keys,
    count,
    known_fields,
    number,
    optional,
)
from casadi_oed.errors import InputError, InputTypeError


def test_module_examples_pass():
    result = doctest.testmod(checks, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 2
    assert result.failed == 0


@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_as_flag_accepts_booleans(value):
    assert as_flag(value, "verbose") is bool(value)


@pytest.mark.parametrize("value", ["no", "False", 0, 1, 1.0, None])
def test_as_flag_refuses_everything_else(value):
    with pytest.raises(InputTypeError, match="verbose must be True or False"):
        as_flag(value, "verbose")


def test_check_keys_names_the_unknown_key_and_suggests_the_closest():
    with pytest.raises(InputError, match=r"nominal has unknown key\(s\) 'k_gg'.*'k_g'"):
        check_keys({"k_gg": 1.0}, "nominal", ["k_g", "E_g"])
    assert check_keys({"k_g": 1.0}, "nominal", ["k_g", "E_g"]) == {"k_g": 1.0}


@pytest.mark.parametrize(("mapping", "error"), [([1.0], InputTypeError), ({1: 2}, InputTypeError)])
def test_check_keys_refuses_non_dicts_and_non_text_keys(mapping, error):
    with pytest.raises(error, match="nominal"):
        check_keys(mapping, "nominal", ["a"])


@dataclass(frozen=True)
class _Settings:
    tolerance: float = 1e-8
    repeats: int = 3
    limit: float | None = None

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "tolerance": number(lower=0.0, lower_open=True),
                "repeats": count(1),
                "limit": optional(number(upper=10.0)),
            },
        )


def test_check_fields_normalises_numpy_scalars():
    settings = _Settings(tolerance=np.float64(1e-6), repeats=np.int64(2), limit=np.float32(1))
    assert type(settings.tolerance) is float and type(settings.repeats) is int
    assert settings.limit == 1.0 and _Settings().limit is None


@pytest.mark.parametrize(
    ("changes", "error", "words"),
    [
        ({"tolerance": "1e-6"}, InputTypeError, "tolerance"),
        ({"tolerance": 0.0}, InputError, "tolerance must be finite and > 0"),
        ({"tolerance": np.nan}, InputError, "tolerance"),
        ({"repeats": 2.0}, InputTypeError, "repeats must be an integer >= 1"),
        ({"repeats": True}, InputTypeError, "repeats"),
        ({"repeats": -1}, InputError, "repeats must be an integer >= 1"),
        ({"limit": 11.0}, InputError, "limit must be finite and <= 10"),
    ],
)
def test_check_fields_names_the_bad_field(changes, error, words):
    with pytest.raises(error, match=words):
        _Settings(**changes)


@known_fields
@dataclass(frozen=True)
class _Options:
    horizon: int = 10
    weight: float = 1.0


def test_known_fields_names_a_misspelt_keyword():
    with pytest.raises(InputTypeError, match=r"_Options got unknown keyword 'horizn'.*'horizon'"):
        _Options(horizn=5)
    with pytest.raises(InputTypeError, match="at most 2 positional"):
        _Options(1, 2.0, 3)
    assert _Options(5, weight=2.0) == _Options(horizon=5, weight=2.0)


@pytest.mark.parametrize(
    ("value", "words"),
    [
        (np.array(["1.5", "2"]), "array of text"),
        (np.array([1.0, "a"], dtype=object), "array of text"),
        (np.array([1.0 + 2.0j]), "must be real"),
        ([1.0, 2.0 + 1e-3j], "must be real"),
    ],
)
def test_as_float_array_refuses_text_arrays_and_complex_values(value, words):
    with pytest.raises(InputTypeError, match=f"weights must be .*{words}|{words}"):
        checks.as_float_array(value, "weights")


def test_as_float_array_keeps_complex_values_with_zero_imaginary_part():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning: nothing was discarded
        np.testing.assert_array_equal(checks.as_float_array(np.array([1.0 + 0j]), "x"), [1.0])
