"""Undermodelling detection: residual tests and the order check flag a too-simple model."""

from __future__ import annotations

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed import bias

SCENARIO = bias.undermodelled_oe_scenario()


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    return oed.simulate(SCENARIO.plant, rng.standard_normal(2000), rng=rng)


def test_reduced_order_model_is_flagged(data):
    estimate = oed.identify(SCENARIO.structure, data)
    check = bias.undermodelling_check(estimate, data)
    assert not check.bias_negligible
    verdicts = {c.name: c.passed for c in check.criteria}
    assert verdicts["residuals independent of the input"] is False
    assert verdicts["larger model inside the frequency-wise ellipses"] is False
    assert check.likelihood_ratio > 10 * 13.28  # χ²_0.99(4) = 13.28
    # OE: coloured residuals are reported, not judged (H = 1 does not bias G).
    assert verdicts["residuals white (H = 1: not a bias of G)"] is None
    assert "FAIL" in check.summary()


def test_full_order_model_passes(data):
    estimate = oed.identify(SCENARIO.plant.structure, data)
    check = bias.undermodelling_check(estimate, data, extra=1)
    assert check.bias_negligible, check.summary()
    assert check.larger is not None
    assert check.larger.structure == oed.OE(nb=5, nf=5)


def test_larger_structure_adds_to_every_polynomial():
    assert bias.detection.larger_structure(oed.ARMAX(2, 1, 1), 2) == oed.ARMAX(4, 3, 3)
    assert bias.detection.larger_structure(oed.OE(nb=2, nf=2, nk=3), 1) == oed.OE(3, 3, 3)
