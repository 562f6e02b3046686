"""Study reports: standard JSON, non-finite numbers kept visible, bad values named."""

from __future__ import annotations

import json
from datetime import date

import pytest

from casadi_oed.errors import InputTypeError
from casadi_oed.files import save_report


def test_non_finite_numbers_are_written_as_text_in_standard_json(tmp_path):
    path = save_report(
        {"a": float("nan"), "b": [1.0, float("-inf")], "c": {"d": 2}}, tmp_path / "r.json"
    )
    text = path.read_text()
    content = json.loads(text, parse_constant=lambda name: pytest.fail(f"non-standard {name}"))
    assert content == {"a": "nan", "b": [1.0, "-inf"], "c": {"d": 2}}


def test_a_value_json_cannot_hold_is_named_and_the_old_report_kept(tmp_path):
    path = save_report({"a": 1}, tmp_path / "r.json")
    with pytest.raises(InputTypeError, match=r"when"):
        save_report({"when": date(2026, 1, 1)}, path)
    assert json.loads(path.read_text()) == {"a": 1}
