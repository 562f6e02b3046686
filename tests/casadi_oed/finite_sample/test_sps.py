"""Sign-perturbed-sums regions: exact coverage at small N, the outer ellipsoid, the batch test.

Tolerances of the Monte Carlo tests: a coverage estimated from n independent runs has
standard error √(p(1 − p)/n); the tests allow 3 of them around the exact value (a false
failure about 1 time in 370), with p the value under test.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import casadi_oed as oed
from casadi_oed import finite_sample as fs
from casadi_oed.finite_sample.sps import _dual_bounds

FIR2 = oed.FIR(nb=2)
ARX11 = oed.ARX(na=1, nb=1)


def _three_se(p: float, n: int) -> float:
    return 3.0 * np.sqrt(p * (1.0 - p) / n)


@pytest.mark.slow
def test_fir_coverage_is_exact_at_n_10_where_the_ellipsoid_follows_the_f_law():
    """N = 10, k = 2, Gaussian noise, 500 runs: SPS covers θ0 with probability 1 − q/m = 0.95.

    The asymptotic ellipsoid (χ²₀.₉₅(2), σ̂² = SSR/N) covers with the classical linear
    model's probability P(F(2, N−2) ≤ χ²(N−2)/(2N)) = 0.847, computed here from the F
    law, not by the code under test: it is off by 0.10, 11 standard errors.
    """
    n, runs = 10, 500
    r = np.random.default_rng(0).standard_normal(n)
    result = fs.sps_coverage(
        oed.Plant(FIR2, [1.0, 0.5], 1.0), r, runs=fs.RunSettings(n_runs=runs, seed=3, n_jobs=1)
    )
    assert result.nominal == pytest.approx(0.95)
    assert abs(result.sps / runs - 0.95) <= _three_se(0.95, runs)
    exact_ellipsoid = stats.f.cdf(stats.chi2.ppf(0.95, 2) * (n - 2) / (2 * n), 2, n - 2)
    assert abs(result.ellipsoid / runs - exact_ellipsoid) <= _three_se(exact_ellipsoid, runs)
    assert result.ellipsoid / runs < 0.95 - _three_se(0.95, runs)
    assert result.bounding >= result.sps  # the region lies inside its bounding ellipsoid
    low, high = result.interval("sps")
    assert low <= 0.95 <= high


def test_arx_coverage_is_exact_at_n_20():
    """ARX(1, 1), N = 20, 500 runs: the perturbed outputs make the ARX region exact too."""
    runs = 500
    r = np.random.default_rng(1).standard_normal(20)
    result = fs.sps_coverage(
        oed.Plant(ARX11, [-0.7, 0.5], 1.0), r, runs=fs.RunSettings(n_runs=runs, seed=4, n_jobs=1)
    )
    assert abs(result.sps / runs - 0.95) <= _three_se(0.95, runs)
    assert result.bounding == -1 and result.bounded == -1


@pytest.fixture(scope="module")
def fir_region() -> fs.SPSRegion:
    data = oed.simulate(
        oed.Plant(FIR2, [1.0, 0.5], 1.0), np.random.default_rng(0).standard_normal(30), rng=2
    )
    return fs.sps_region(FIR2, data, rng=5)


def test_outer_bound_of_each_sum_matches_the_exact_maximum_direction_by_direction(fir_region):
    """γ_i = max ‖x‖² s.t. ‖x‖² ≤ ‖h − M x‖²: along a unit direction u the constraint is
    a quadratic in the step s whose largest root is closed-form; the maximum over 20 000
    directions must equal the S-lemma dual within the grid's resolution (1e-4) and never
    exceed it (the dual is an upper bound)."""
    region = fir_region
    phi, y = region._phi, region._y
    n = phi.shape[0]
    values, vectors = np.linalg.eigh(region.information)
    root_inverse = vectors @ np.diag(values**-0.5) @ vectors.T
    gammas, _ = _dual_bounds(region)
    angles = np.linspace(0.0, np.pi, 20_000)
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    residual = y - phi @ region.theta_ls
    for i in range(0, region._signs.shape[0], 7):
        signs = region._signs[i]
        h = root_inverse @ (phi.T @ (signs * residual)) / n
        m = root_inverse @ ((phi.T * signs) @ phi / n) @ root_inverse
        mu = directions @ m  # rows (M u)ᵀ
        a = 1.0 - np.sum(mu**2, axis=1)
        b = mu @ h
        root = (np.abs(b) + np.sqrt(b**2 + a * (h @ h))) / a  # the larger |s| of ±u
        brute = np.max(root**2)
        assert brute <= gammas[i] * (1 + 1e-9)
        assert gammas[i] <= brute * (1 + 1e-4)


def test_bounding_ellipsoid_and_box_contain_every_member_of_a_grid(fir_region):
    low, high = fir_region.bounding_box()
    x, y = (
        np.linspace(low[0] - 0.5, high[0] + 0.5, 120),
        np.linspace(low[1] - 0.5, high[1] + 0.5, 120),
    )
    grid = np.stack(np.meshgrid(x, y), axis=-1).reshape(-1, 2)
    inside = fir_region.contains(grid)
    assert inside.sum() > 50
    outer = fir_region.bounding_ellipsoid()
    assert np.all(outer.contains(grid[inside]))
    assert np.all((grid[inside] >= low) & (grid[inside] <= high))
    assert outer.alpha == pytest.approx(0.95)


def test_least_squares_estimate_has_rank_one_and_far_points_are_rejected(fir_region):
    assert fir_region.ranks(fir_region.theta_ls)[0] == 1
    assert fir_region.contains(fir_region.theta_ls)
    assert not fir_region.contains(fir_region.theta_ls + 100.0)
    ranks = fir_region.ranks(np.random.default_rng(0).normal(size=(200, 2)))
    assert ranks.min() >= 1 and ranks.max() <= 100


def test_fir_quadratic_shortcut_equals_the_regenerated_output_sums(fir_region):
    """For na = 0 the general (ARX) sums with regenerated outputs reduce to the FIR ones."""
    theta = np.random.default_rng(1).normal(size=(40, 2))
    z0, zi = fir_region._fir_values(theta)
    z0_general, zi_general = fir_region._arx_batch(theta)
    np.testing.assert_allclose(z0_general, z0, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(zi_general, zi, rtol=1e-10, atol=1e-12)


def test_arx_perturbed_outputs_with_all_plus_signs_are_the_measured_ones():
    """With every α = +1 the regenerated outputs are the data, so every Z_i equals Z_0."""
    data = oed.simulate(
        oed.Plant(ARX11, [-0.7, 0.5], 0.5), np.random.default_rng(2).standard_normal(25), rng=3
    )
    region = fs.sps_region(ARX11, data, settings=fs.SPSSettings(n_sums=4, n_excluded=1), rng=0)
    plus = fs.SPSRegion(
        region.structure,
        region.theta_ls,
        region.settings,
        region.information,
        region._y,
        region._u,
        region._phi,
        np.ones_like(region._signs),
        region._order,
    )
    z0, zi = plus._arx_batch(np.array([[-0.5, 0.3], [-0.9, 0.7]]))
    np.testing.assert_allclose(zi, np.repeat(z0[:, None], 3, axis=1), rtol=1e-10)


def test_records_not_at_rest_use_the_first_samples_as_initial_conditions():
    """from_rest=False: the sums start after the largest lag; the LS centre is the
    least-squares fit on those rows only (numpy lstsq on the shifted data)."""
    u = np.random.default_rng(3).standard_normal(40)
    data = oed.simulate(oed.Plant(FIR2, [1.0, 0.5], 0.2), u, rng=4)
    region = fs.sps_region(FIR2, data, settings=fs.SPSSettings(from_rest=False), rng=1)
    rows = np.stack([u[1:-1], u[:-2]], axis=1)
    expected = np.linalg.lstsq(rows, data.y[2:], rcond=None)[0]
    np.testing.assert_allclose(region.theta_ls, expected, rtol=1e-10)
    assert region._phi.shape[0] == 38


def test_a_record_too_short_to_bound_says_so():
    """N = 6, k = 2: single-sign patterns make many sums unbounded; bounded says False."""
    data = oed.simulate(
        oed.Plant(FIR2, [1.0, 0.5], 1.0), np.random.default_rng(0).standard_normal(6), rng=0
    )
    region = fs.sps_region(FIR2, data, rng=0)
    assert not region.bounded
    with pytest.raises(oed.NotInformativeError, match="too short"):
        region.bounding_ellipsoid()
