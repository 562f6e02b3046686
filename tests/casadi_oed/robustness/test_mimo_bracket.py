"""The MIMO worst-case bracket: exact on one output, a valid bracket on 2 × 2 plants."""

from __future__ import annotations

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.measures import (
    ComplementarySensitivity,
    FourBlock,
    RelativeModelError,
    Sensitivity,
)
from casadi_oed.multivariable import MIMOARX
from casadi_oed.robustness import (
    MIMOBracketSettings,
    mimo_robust_stability,
    mimo_worst_case,
    worst_case_performance,
)
from tests.random_problems import random_mimo_case

C_NUM, C_DEN = [0.5, -0.2], [1.0, -1.0]
OMEGA = np.array([0.05, 0.3, 1.0, 2.5])


def _controller_response(omega):
    z = np.exp(-1j * omega)
    return np.polyval(C_NUM[::-1], z) / np.polyval(C_DEN[::-1], z)


@pytest.fixture(scope="module")
def siso_world():
    theta = np.array([-0.7, 0.5, 0.3])
    covariance = np.array([[1.0, 0.3, 0.0], [0.3, 1.5, -0.2], [0.0, -0.2, 0.8]]) * 1e-3
    ellipsoid = oed.Ellipsoid.from_covariance(theta, covariance, 0.95)
    region = oed.UncertaintyRegion(ellipsoid, oed.ARX(1, 2, 1))
    structure = MIMOARX(1, 2, 1, n_outputs=1, n_inputs=1)
    return region, structure, ellipsoid


@pytest.mark.parametrize(
    ("transfer", "measure"),
    [
        ("sensitivity", Sensitivity()),
        ("complementary_sensitivity", ComplementarySensitivity()),
        ("four_block", FourBlock()),
        ("relative_error", RelativeModelError()),
    ],
)
def test_one_output_upper_bound_is_the_exact_siso_worst_case(siso_world, transfer, measure):
    """For one output row the multiplier LMI is the S-lemma LMI (6.17), hence exact.

    The upper bound is certified a posteriori (never below the exact value beyond
    round-off) and within 1e-6 of it.
    """
    region, structure, ellipsoid = siso_world
    exact = worst_case_performance(region, (C_NUM, C_DEN), OMEGA, measure).value
    response = _controller_response(OMEGA)[:, None, None]
    bracket = mimo_worst_case(structure, ellipsoid, response, OMEGA, transfer=transfer)
    np.testing.assert_allclose(bracket.upper, exact, rtol=0, atol=1e-6)
    assert np.all(bracket.upper >= exact * (1 - 1e-12))
    assert np.all(bracket.lower <= exact + 1e-9)


def test_two_by_two_bracket_is_ordered_over_thirty_random_cases():
    """upper ≥ lower (attained) on 30 random 2 × 2 problems; the gap is reported.

    The gap stays below 50 %: the row-wise multipliers lose only the correlation
    between the rows' parameters.
    """
    rng = np.random.default_rng(20131)
    settings = MIMOBracketSettings(samples=200, ascent_steps=20)
    transfers = ("four_block", "sensitivity", "complementary_sensitivity")
    gaps = []
    for case in range(30):
        structure, ellipsoid, controller, omega = random_mimo_case(rng)
        bracket = mimo_worst_case(
            structure,
            ellipsoid,
            controller,
            omega,
            transfer=transfers[case % 3],
            settings=settings,
        )
        # upper is certified by an eigenvalue computation: only round-off may remain.
        assert np.all(bracket.upper >= bracket.lower * (1 - 1e-12))
        gaps.extend(bracket.gap)
    gaps = np.array(gaps)
    print(
        f"relative gap over 30 cases: median {np.median(gaps):.3g}, "
        f"90% {np.quantile(gaps, 0.9):.3g}, max {gaps.max():.3g}"
    )
    assert gaps.max() < 0.5


def test_lower_bound_is_attained_by_its_theta(siso_world):
    """σ_max at the returned θ (an independent evaluation through freqresp) is ``lower``."""
    structure = MIMOARX(1, 1, 1, n_outputs=2, n_inputs=2, diagonal=True)
    theta = np.array([-0.5, 1.0, 0.2, -0.3, 0.1, 0.8])
    ellipsoid = oed.Ellipsoid.from_covariance(theta, np.eye(6) * 1e-3, 0.95)
    omega = np.array([0.2, 1.5])
    controller = np.broadcast_to(0.3 * np.eye(2), (2, 2, 2)).astype(complex)
    bracket = mimo_worst_case(
        structure,
        ellipsoid,
        controller,
        omega,
        transfer="sensitivity",
        settings=MIMOBracketSettings(samples=50, ascent_steps=5),
    )
    for f in range(omega.size):
        g = structure.freqresp(bracket.theta[f], omega[f : f + 1])[0][0]
        value = np.linalg.norm(np.linalg.inv(np.eye(2) + g @ controller[f]), 2)
        assert value == pytest.approx(bracket.lower[f], rel=1e-10)
        offset = bracket.theta[f] - theta
        assert offset @ ellipsoid.information @ offset <= ellipsoid.chi2 * (1 + 1e-9)


def test_robust_stability_bound_is_the_exact_siso_margin(siso_world):
    """One output: μ(ω) = 1/r(ω), r the smallest whitened radius with A + BC = 0 at e^{jω}.

    A + BC = (1 + a₁z) + (b₁z + b₂z²)C (z = e^{−jω}) is affine in θ = θ̂ + W x, so
    r(ω) is the minimum-norm solution of the two real equations Re = Im = 0; the
    bisection leaves a relative error below 1e-3.
    """
    _, structure, ellipsoid = siso_world
    response = _controller_response(OMEGA)
    stability = mimo_robust_stability(structure, ellipsoid, response[:, None, None], OMEGA)
    root = np.linalg.cholesky(ellipsoid.chi2 * np.linalg.inv(ellipsoid.information))
    z = np.exp(-1j * OMEGA)
    gradient = np.stack([z, z * response, z**2 * response], axis=1)  # ∂(A + BC)/∂θ
    value = 1.0 + gradient @ ellipsoid.center
    for f in range(OMEGA.size):
        rows = gradient[f] @ root
        system = np.vstack([rows.real, rows.imag])
        x = np.linalg.lstsq(system, -np.array([value[f].real, value[f].imag]), rcond=None)[0]
        assert stability.mu_upper[f] == pytest.approx(1.0 / np.linalg.norm(x), rel=1e-3)
    assert stability.certified
    big = oed.Ellipsoid(ellipsoid.center, ellipsoid.information, ellipsoid.chi2 * 100.0)
    assert not mimo_robust_stability(structure, big, response[:, None, None], OMEGA).certified


def test_certified_level_is_the_schur_complement_in_closed_form():
    """M = [[a, b], [b̄, c]], gain = diag(1, 0): least t is a − |b|²/c when c < 0, else none."""
    from casadi_oed.robustness.mimo_solve import certified_level

    gain = np.diag([1.0, 0.0]).astype(complex)
    constant = np.array([[0.7, 0.3 + 0.4j], [0.3 - 0.4j, -0.5]])
    level = certified_level(constant, gain, np.zeros((2, 2), complex))
    assert level == pytest.approx(0.7 - 0.25 / -0.5, rel=1e-12)
    matrix = constant - level * gain
    assert np.linalg.eigvalsh(matrix).max() == pytest.approx(0.0, abs=1e-12)
    assert certified_level(constant, gain, np.diag([0.0, 0.6]).astype(complex)) == np.inf
    full = certified_level(constant, np.diag([2.0, 4.0]).astype(complex), 0 * constant)
    generalised = np.linalg.eigvals(np.linalg.solve(np.diag([2.0, 4.0]), constant)).real.max()
    assert full == pytest.approx(generalised, rel=1e-12)
