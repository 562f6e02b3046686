"""Every settings dataclass of the public packages refuses what it cannot mean.

The dataclasses whose every field has a default (settings, options, measures,
rules) are found by walking the packages, so a new one is covered without
editing this file. For each field whose
default is a plain number or flag the test passes what a user might type by
mistake — text, a bool for a number, NaN, a fraction or a negative value for a
count, an integer for a flag — and a misspelt keyword; each must be an error of
:mod:`casadi_oed.errors` (never a bare ``TypeError``, never accepted).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import pkgutil

import pytest

from casadi_oed.errors import InputTypeError, OEDError

PACKAGES = ("casadi_oed", "mpc", "crystallization", "inkjet")


def _settings_classes() -> list[type]:
    found = []
    for package in PACKAGES:
        root = importlib.import_module(package)
        for info in pkgutil.walk_packages(root.__path__, package + "."):
            if info.name.endswith("__main__"):
                continue
            module = importlib.import_module(info.name)
            for name, item in vars(module).items():
                if (
                    isinstance(item, type)
                    and dataclasses.is_dataclass(item)
                    and item.__module__ == module.__name__
                    and not name.startswith("_")
                    and not inspect.isabstract(item)
                ):
                    found.append(item)
    return found


def _required(cls: type) -> list[str]:
    return [
        field.name
        for field in dataclasses.fields(cls)
        if field.init
        and field.default is dataclasses.MISSING
        and field.default_factory is dataclasses.MISSING
    ]


CLASSES = [cls for cls in _settings_classes() if not _required(cls)]


def _bad_values(default: object) -> list[object]:
    if isinstance(default, bool):
        return ["no", 1]
    if isinstance(default, int):
        return ["3", 2.5, True, -7]
    if isinstance(default, float):
        return ["1.0", True, math.nan]
    return []


CASES = [
    pytest.param(cls, field.name, bad, id=f"{cls.__name__}.{field.name}={bad!r}")
    for cls in CLASSES
    for field in dataclasses.fields(cls)
    if field.init
    for bad in _bad_values(field.default)
]


def test_the_walk_finds_the_settings_of_every_package():
    modules = {cls.__module__.split(".")[0] for cls in CLASSES}
    assert modules == set(PACKAGES)
    assert len(CLASSES) >= 25 and len(CASES) >= 240


@pytest.mark.parametrize("cls", CLASSES, ids=lambda cls: cls.__name__)
def test_a_misspelt_keyword_is_named(cls):
    with pytest.raises(InputTypeError, match="zz_unknown"):
        cls(zz_unknown=1)


@pytest.mark.parametrize(("cls", "name", "bad"), CASES)
def test_a_bad_field_value_is_a_named_error(cls, name, bad):
    with pytest.raises(OEDError, match=name):
        cls(**{name: bad})
