"""The prepared worst case (WorstCaseFunction) against the plain per-call computation.

:class:`~casadi_oed.robustness.WorstCaseFunction` checks the region and whitens U once
and is then evaluated many times (the design check's peak searches). Its values must be
those of :func:`~casadi_oed.robustness.worst_case_performance` on the same frequencies to
the last digit, and, one frequency at a time, those of the per-frequency computation to
the certified accuracy of the Dinkelbach bracket, and of the independent S-lemma LMI
(Bombois (2013) (6.15)–(6.17)) to Clarabel's accuracy.
"""

from __future__ import annotations

import numpy as np
import pytest

from casadi_oed.errors import InputError, UnstableModelError
from casadi_oed.measures import Sensitivity
from casadi_oed.robustness import WorstCaseFunction, worst_case_performance
from casadi_oed.uncertainty import UncertaintyRegion
from tests.random_problems import random_case
from tests.reference_problems import C2, C2_STRUCTURE, c2_ellipsoid

N_CASES = 12


@pytest.fixture(scope="module")
def cases():
    """12 random problems (seed 7) with 40 frequencies each, every plant of U stabilised."""
    rng = np.random.default_rng(7)
    out = []
    for _ in range(N_CASES):
        case = random_case(rng)
        out.append((case, np.sort(rng.uniform(1e-3, np.pi - 1e-3, 40))))
    return out


def _region(case):
    return UncertaintyRegion(case.ellipsoid, case.structure)


def test_prepared_equals_plain_call_on_the_same_grid(cases):
    """Same frequencies in one call: value, maximiser, bound and nominal identical."""
    for case, omega in cases:
        prepared = WorstCaseFunction(_region(case), case.controller, case.measure)
        for grid in (omega, omega[::7], omega[3:4]):
            fast = prepared(grid)
            plain = worst_case_performance(_region(case), case.controller, grid, case.measure)
            for name in ("omega", "value", "theta", "nominal", "upper"):
                np.testing.assert_array_equal(getattr(fast, name), getattr(plain, name))


def test_one_frequency_at_a_time_matches_the_batch_to_the_certified_bracket(cases):
    """The peak search's single-frequency calls against the dense batch.

    Each value is a ratio attained in U (a lower bound) with a certified upper bound
    at most 1e-11 above it (relative), so two evaluations of one frequency agree to
    that bracket: each lies in the other's [value, upper] up to 1e-11.
    """
    for case, omega in cases:
        prepared = WorstCaseFunction(_region(case), case.controller, case.measure)
        batch = prepared(omega)
        single = [prepared(omega[i : i + 1]) for i in range(omega.size)]
        value = np.array([s.value[0] for s in single])
        upper = np.array([s.upper[0] for s in single])
        assert np.all(batch.value <= upper * (1 + 1e-11)), case
        assert np.all(value <= batch.upper * (1 + 1e-11)), case
        np.testing.assert_allclose(value, batch.value, rtol=1e-11, atol=0)


def test_prepared_against_the_independent_lmi_path(cases):
    """At 3 frequencies of each case, the LMI (6.17) per frequency agrees to 1e-6.

    Clarabel's default tolerances (1e-8) bound the LMI's relative error well below 1e-6.
    """
    for case, omega in cases:
        grid = omega[[0, 19, 39]]
        fast = WorstCaseFunction(_region(case), case.controller, case.measure)(grid)
        lmi = WorstCaseFunction(_region(case), case.controller, case.measure, method="lmi")
        reference = np.concatenate([lmi(grid[i : i + 1]).value for i in range(grid.size)])
        np.testing.assert_allclose(fast.value, reference, rtol=1e-6)


def test_prepared_checks_its_inputs():
    """Bad method, unstable nominal loop and frequencies outside [0, π] are named."""
    region = UncertaintyRegion(c2_ellipsoid(), C2_STRUCTURE)
    with pytest.raises(InputError, match="method"):
        WorstCaseFunction(region, C2.controller(), method="fast")
    with pytest.raises(UnstableModelError, match="unstable"):
        WorstCaseFunction(region, 1e4, Sensitivity())
    prepared = WorstCaseFunction(region, C2.controller(), Sensitivity())
    with pytest.raises(InputError, match="omega"):
        prepared([0.1, 4.0])
