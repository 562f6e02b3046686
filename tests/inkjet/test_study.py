"""Tests of the printhead study's steps: typed results, criteria, the one-call robust pulse."""

import doctest
from types import SimpleNamespace

import numpy as np
import pytest

import inkjet
from casadi_oed.criteria import format_summary
from casadi_oed.errors import InputError, InputTypeError
from inkjet.study import LIKE_FOR_LIKE_V_Q, chapter_criteria, design_robust_pulse


def test_design_robust_pulse_example_runs():
    finder = doctest.DocTestFinder()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for test in finder.find(design_robust_pulse, "design_robust_pulse"):
        runner.run(test)
    assert runner.summarize(verbose=False).attempted >= 3
    assert runner.summarize(verbose=False).failed == 0


def test_design_robust_pulse_is_exported_and_checks_its_arguments():
    assert inkjet.design_robust_pulse is design_robust_pulse
    with pytest.raises(InputError, match="grid"):
        design_robust_pulse([20.0, 60.0], (0, 2))
    with pytest.raises(InputTypeError, match="rng"):
        design_robust_pulse([20.0, 60.0], (2, 2), rng=0)


def _stand_ins(lone_robust: float):
    """Minimal step results: every criterion met, the like-for-like ratio below 4."""
    identification = SimpleNamespace(
        direct_fits=[97.0, 98.0], cross_fits=[96.0, 99.0], contained=(True, True)
    )
    robust = SimpleNamespace(worst_case=0.38, delay=10.0)
    designs = SimpleNamespace(
        robust=robust, nominal=SimpleNamespace(delay=10.1), nominal_worst_case=0.39
    )
    curve = SimpleNamespace(missing=0, speeds=np.zeros((21, 10)))
    evaluation = SimpleNamespace(
        spreads={"standard": 11.5, "nominal": 2.5, "robust": 2.3},
        curves={"robust": curve},
        quiet={"standard": 0.5, "robust": 0.3},
        crosstalk={"t_a = 0": 1.7, "t_a = 10.00 µs": 0.5},
        perturbations={"a": {"ratio": 2.0}, "b": {"ratio": 6.0}},
        lone_speeds={"standard": 7.9, "robust": lone_robust},
        relative_spreads={"standard": 11.5 / 7.9, "robust": 2.3 / lone_robust},
    )
    return identification, designs, evaluation


def test_like_for_like_ratio_is_a_measurement_with_its_explanation():
    criteria = chapter_criteria(*_stand_ins(5.4))
    measured = [c for c in criteria if c.passed is None]
    assert len(measured) == 1 and "like-for-like" in measured[0].name
    assert f"V_Q ≈ {LIKE_FOR_LIKE_V_Q:g} V" in measured[0].detail
    assert "35 V bound" in measured[0].detail
    assert all(c.passed for c in criteria if c.passed is not None)
    summary = format_summary(criteria)
    assert "FAIL" not in summary
    assert summary.index("reported (no target): ") < summary.index("like-for-like")
