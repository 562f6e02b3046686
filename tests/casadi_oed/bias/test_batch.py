"""Batched prediction-error estimates agree with identify record by record."""

from __future__ import annotations

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed import bias

SCENARIO = bias.undermodelled_oe_scenario()


@pytest.mark.parametrize(
    "structure", [oed.OE(nb=2, nf=2), oed.FIR(nb=3), oed.ARX(na=2, nb=2)], ids=str
)
def test_identify_batch_equals_identify_on_each_record(structure):
    spectrum = oed.DesignedSpectrum(oed.WhiteSpectrum(), [1.0])
    u, y = bias.simulate_records(SCENARIO.plant, spectrum, 600, 4, np.random.default_rng(5))
    start = oed.identify(structure, oed.Dataset(u=u[0], y=y[0])).theta
    batch = bias.identify_batch(structure, u, y, start)
    for row in range(u.shape[0]):
        single = oed.identify(structure, oed.Dataset(u=u[row], y=y[row]))
        spread = np.sqrt(np.diag(single.covariance))
        # Both stop on the same relative-decrease test, at iterates a hair apart.
        np.testing.assert_array_less(np.abs(batch.theta[row] - single.theta), 1e-4 * spread)
        np.testing.assert_allclose(batch.covariance[row], single.covariance, rtol=1e-4)
        assert batch.noise_variance[row] == pytest.approx(single.noise_variance, rel=1e-8)
