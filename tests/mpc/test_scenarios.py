"""Parameter scenarios checked against the ellipsoid U, computed here independently.

U = {θ : (θ − θ̂)ᵀ P⁻¹ (θ − θ̂) ≤ χ²_k(α)} with χ² from scipy and the quadratic
form by ``numpy.linalg.solve``:

* axes: every vertex lies on the boundary (closed form, 1e-10), the 2k offsets
  come in ± pairs along mutually P⁻¹-orthogonal directions, the centre is θ̂;
* sampled: every scenario lies in U; the fraction of draws kept is a binomial
  proportion with mean α, so it must lie within 3 binomial standard errors
  √(α(1 − α)/n) of α (n the draws); the kept draws are N(θ̂, P) truncated to U,
  whose whitened squared radius has mean k·F_{k+2}(χ²)/F_k(χ²) (F the χ² CDFs),
  checked within 4 standard errors of the sample mean.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.stats import chi2

import casadi_oed as oed
import mpc

THETA = np.array([1.0, 0.95, -0.3])
COVARIANCE = np.array([[0.04, 0.01, 0.0], [0.01, 0.02, -0.005], [0.0, -0.005, 0.01]])


def _quadratic_form(points: np.ndarray) -> np.ndarray:
    offsets = points - THETA
    return np.einsum("ij,ij->i", offsets, np.linalg.solve(COVARIANCE, offsets.T).T)


@pytest.mark.parametrize("alpha", [0.5, 0.95, 0.99])
def test_axis_vertices_lie_on_the_boundary_of_u(alpha):
    scenarios = mpc.scenarios_from_ellipsoid((THETA, COVARIANCE), alpha)
    radius = chi2.ppf(alpha, 3)
    assert len(scenarios) == 7 and scenarios.method is mpc.ScenarioMethod.AXES
    np.testing.assert_array_equal(scenarios.points[0], THETA)
    np.testing.assert_allclose(_quadratic_form(scenarios.points[1:]), radius, rtol=1e-10)
    offsets = scenarios.points[1:] - THETA
    np.testing.assert_allclose(offsets[:3], -offsets[3:], rtol=1e-12)
    gram = offsets[:3] @ np.linalg.solve(COVARIANCE, offsets[:3].T)
    np.testing.assert_allclose(gram, radius * np.eye(3), atol=1e-10 * radius)
    np.testing.assert_allclose(scenarios.weights, np.full(7, 1 / 7))
    assert scenarios.coverage == alpha and scenarios.coverage_standard_error == 0.0


def test_axis_vertices_without_the_centre_from_an_ellipsoid():
    ellipsoid = oed.Ellipsoid.from_covariance(THETA, COVARIANCE, 0.9)
    scenarios = mpc.scenarios_from_ellipsoid(ellipsoid, include_center=False)
    assert len(scenarios) == 6
    np.testing.assert_allclose(_quadratic_form(scenarios.points), chi2.ppf(0.9, 3), rtol=1e-10)


def test_sampled_coverage_matches_chi2_within_binomial_error():
    alpha, n = 0.9, 4000
    method = mpc.ScenarioMethod.SAMPLED
    scenarios = mpc.scenarios_from_ellipsoid(
        (THETA, COVARIANCE), alpha, method=method, n_samples=n, rng=11
    )
    radius = chi2.ppf(alpha, 3)
    distances = _quadratic_form(scenarios.points)
    assert len(scenarios) == n and np.all(distances <= radius)
    drawn = scenarios.n_drawn
    assert drawn >= n
    standard_error = np.sqrt(alpha * (1 - alpha) / drawn)
    assert abs(scenarios.coverage - alpha) <= 3 * standard_error
    assert scenarios.coverage_standard_error == pytest.approx(standard_error)
    expected = 3 * chi2.cdf(radius, 5) / chi2.cdf(radius, 3)
    mean_error = distances.std() / np.sqrt(n)
    assert abs(distances.mean() - expected) <= 4 * mean_error
    np.testing.assert_allclose(scenarios.weights.sum(), 1.0)


def test_scenarios_of_an_estimator_use_its_parameter_block():
    x, u, p = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("p", 2)
    model = mpc.EstimationModel.from_map((x, u, p), p[0] * x + u, x * p[1], 1.0)
    prior = mpc.EstimatorPrior(
        [0.0], [[1.0]], parameters=[0.5, 2.0], estimated=[1], parameter_covariance=[[0.09]]
    )
    ekf = mpc.ExtendedKalmanFilter(model, prior, mpc.NoiseCovariances([[0.1]], [[0.1]]))
    ekf.update([0.3])
    scenarios = mpc.scenarios_from_ellipsoid(ekf, 0.95)
    center, variance = ekf.parameters[1], ekf.covariance[1, 1]
    np.testing.assert_allclose(
        scenarios.points[:, 0],
        center + np.array([0, 1, -1]) * np.sqrt(chi2.ppf(0.95, 1) * variance),
    )
    full = scenarios.full_parameters(ekf.parameters, [1])
    np.testing.assert_allclose(full[:, 0], 0.5)
    np.testing.assert_allclose(full[:, 1], scenarios.points[:, 0])
