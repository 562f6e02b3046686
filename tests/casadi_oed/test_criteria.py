"""The Criterion type and the one-line summary every study prints."""

import numpy as np
import pytest

from casadi_oed.criteria import Criterion, all_passed, format_summary
from casadi_oed.errors import InputError, InputTypeError


def test_summary_states_checks_then_measurements():
    criteria = [
        Criterion("spread", True, "2.3 m/s"),
        Criterion("price", None, "1.9 s per step"),
        Criterion("validated", False, "J_WC/γ = 1.014"),
    ]
    assert format_summary(criteria) == (
        "spread: pass (2.3 m/s); validated: FAIL (J_WC/γ = 1.014); "
        "reported (no target): price: 1.9 s per step"
    )
    assert not all_passed(criteria)
    assert all_passed(criteria[:2])
    assert format_summary(criteria[1:2]) == "reported (no target): price: 1.9 s per step"


def test_numpy_bool_is_a_verdict_and_text_is_refused():
    assert Criterion("x", np.bool_(True)).passed is True
    with pytest.raises(InputTypeError, match="passed"):
        Criterion("x", "no")
    with pytest.raises(InputError, match="name"):
        Criterion("", True)
    with pytest.raises(InputTypeError, match="criteria"):
        format_summary([("x", True, "")])


def test_to_dict_keeps_the_verdict():
    assert Criterion("a", None, "3").to_dict() == {"name": "a", "passed": None, "detail": "3"}
    assert Criterion("a", False, "3").verdict == "FAIL"
