"""The fast paths of the MIMO bracket and μ against the paths they replace.

* the dense interior-point method (``solver="dense"``) against Clarabel on the
  same multiplier LMI, and against closed forms on small SDPs;
* μ by the certified level iteration against the bisection on μ (Clarabel
  only, the previous path), and accepted by the bisection's own certificate.
"""

from __future__ import annotations

import numpy as np
import pytest

from casadi_oed.robustness import MIMOBracketSettings, mimo_worst_case
from casadi_oed.robustness.mimo import (
    _certified,
    _fraction,
    _mu_bisection,
    _mu_level,
    _mu_levels,
)
from casadi_oed.robustness.mimo_ipm import DenseSDP, dense_sdp
from casadi_oed.robustness.mimo_lft import lmi_blocks, row_whitened
from tests.random_problems import random_mimo_case


def test_dense_sdp_gives_the_largest_eigenvalue_and_an_active_lp_bound():
    """max −t s.t. t I − H ⪰ 0 has t = λ_max(H); with t ≥ λ_max + 2 added, t = λ_max + 2."""
    rng = np.random.default_rng(4)
    half = rng.normal(size=(6, 6)) + 1j * rng.normal(size=(6, 6))
    hermitian = 0.5 * (half + half.conj().T)
    top = np.linalg.eigvalsh(hermitian).max()
    eye = -np.eye(6, dtype=complex)[None]
    free = DenseSDP(-hermitian, eye, np.array([-1.0]), np.zeros(0), np.zeros((1, 0)))
    solution = dense_sdp(free)
    assert solution.status == "solved"
    assert solution.y[0] == pytest.approx(top, rel=1e-8)
    assert solution.primal_objective == pytest.approx(-top, rel=1e-8)
    floor = top + 2.0
    bounded = DenseSDP(-hermitian, eye, np.array([-1.0]), np.array([-floor]), -np.ones((1, 1)))
    solution = dense_sdp(bounded)
    assert solution.status == "solved"
    assert solution.y[0] == pytest.approx(floor, rel=1e-8)
    assert solution.primal_objective == pytest.approx(-floor, rel=1e-8)


def test_dense_bracket_upper_equals_clarabels_on_random_two_by_two_cases():
    """The certified γ of the dense IPM and of Clarabel agree to the acceptance 1e-6.

    Both are certified levels of multipliers accepted when their level, primal t
    and dual objective agree to 1e-6 relative (in γ² = t), so the two γ differ
    by at most about 1e-6 relative; neither may fall below the attained lower.
    """
    rng = np.random.default_rng(77)
    transfers = ("four_block", "sensitivity", "complementary_sensitivity")
    for case in range(6):
        structure, ellipsoid, controller, omega = random_mimo_case(rng, n_frequencies=2)
        brackets = [
            mimo_worst_case(
                structure,
                ellipsoid,
                controller,
                omega,
                transfer=transfers[case % 3],
                settings=MIMOBracketSettings(samples=50, ascent_steps=5, solver=solver),
            )
            for solver in ("dense", "clarabel")
        ]
        np.testing.assert_allclose(brackets[0].upper, brackets[1].upper, rtol=1e-6)
        assert np.all(brackets[0].upper >= brackets[0].lower * (1 - 1e-12))


def _mu_phis(structure, ellipsoid, controller, omega):
    parts, rows = _fraction(structure, ellipsoid, controller, omega, "sensitivity")
    covariance = np.linalg.inv(ellipsoid.information)
    d_w = row_whitened(parts[2], covariance, ellipsoid.chi2, rows)
    return [lmi_blocks(None, None, d_w[:, f], None, np.sort(rows))[2] for f in range(omega.size)]


@pytest.mark.parametrize("steps", [8, 12])
def test_mu_level_iteration_equals_the_bisection_within_its_resolution(steps):
    """Level-iteration μ within 2^−steps (relative) of the Clarabel bisection's μ.

    The bisection returns the upper end of a bracket of relative width 2^−steps
    around the least certifiable μ, so the two agree to that width; the level
    iteration's μ is itself accepted by the bisection's certificate test.
    """
    rng = np.random.default_rng(31)
    resolution = 2.0**-steps
    for _ in range(3):
        structure, ellipsoid, controller, omega = random_mimo_case(rng, n_frequencies=1)
        (phis,) = _mu_phis(structure, ellipsoid, controller, omega)
        level = _mu_level(phis, resolution, dense=True)
        bisection = _mu_bisection(phis, steps, dense=False)
        assert np.isfinite(level)
        assert level == pytest.approx(bisection, rel=resolution)
        zero = np.zeros((phis[0].shape[1],) * 2, complex)
        # Clarabel decides feasibility to its tolerance (1e-8): 1e-7 above the level
        # μ is the closest a boundary point is decidable, far inside 2^−steps.
        assert _certified(phis, level * (1 + 1e-7), zero, dense=False)


def test_mu_level_iteration_converges_to_the_fine_bisection():
    """At resolution 2^−16 the level iteration and a 16-step bisection agree to 2^−16.

    The coarse run (2^−8) is never below the fine one by more than round-off
    (each step only lowers μ) and within 2^−8 of it.
    """
    rng = np.random.default_rng(8)
    structure, ellipsoid, controller, omega = random_mimo_case(rng, n_frequencies=1)
    (phis,) = _mu_phis(structure, ellipsoid, controller, omega)
    fine = _mu_level(phis, 2.0**-16, dense=True)
    assert fine == pytest.approx(_mu_bisection(phis, 16, dense=True), rel=2.0**-16)
    coarse = _mu_level(phis, 2.0**-8, dense=True)
    assert fine <= coarse * (1 + 1e-12)
    assert coarse == pytest.approx(fine, rel=2.0**-8)


def test_batched_bracket_and_mu_equal_the_one_frequency_runs():
    """All frequencies in one batch give the γ and μ of the frequencies run one at a time.

    The batch performs the same iterations per member, so the certified values
    agree to round-off (1e-9 relative: the members' linear algebra runs in
    stacked rather than single calls).
    """
    rng = np.random.default_rng(12)
    structure, ellipsoid, controller, omega = random_mimo_case(rng, n_frequencies=4)
    settings = MIMOBracketSettings(samples=20, ascent_steps=2)
    batch = mimo_worst_case(structure, ellipsoid, controller, omega, settings=settings)
    for f in range(omega.size):
        one = slice(f, f + 1)
        single = mimo_worst_case(
            structure, ellipsoid, controller[one], omega[one], settings=settings
        )
        assert single.upper[0] == pytest.approx(batch.upper[f], rel=1e-9)
    phis = _mu_phis(structure, ellipsoid, controller, omega)
    together = _mu_levels(phis, 2.0**-10, dense=True)
    alone = [_mu_level(one, 2.0**-10, dense=True) for one in phis]
    np.testing.assert_allclose(together, alone, rtol=1e-9)


def test_one_blas_thread_sets_one_thread_inside_and_restores_the_count():
    """Inside the block BLAS has one thread; after it (also after an error) the old count.

    The count is set to 2 first, so that the restore is seen even where the
    environment already asks for one thread.
    """
    from threadpoolctl import threadpool_info, threadpool_limits

    from casadi_oed.threads import one_blas_thread

    def counts():
        return {
            p["filepath"]: p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas"
        }

    # (A BLAS built single-threaded stays at 1 under any limit.)
    with threadpool_limits(limits=2, user_api="blas"):
        before = counts()
        assert 2 in before.values()
        with one_blas_thread():
            assert set(counts().values()) == {1}
        assert counts() == before
        with pytest.raises(ValueError, match="inside"), one_blas_thread():
            raise ValueError("inside")
        assert counts() == before
