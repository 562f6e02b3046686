"""Nominal and robust equalisers of an identified channel (Bombois (2013) chapter 12, J.13).

The Wiener filter is checked against the time-domain Wiener–Hopf equations (an
independent path), the robust filter against the nominal one by the frequency-wise
bound and by the exact FIR worst case, and the SDP's bound against the independent
worst-case computation of :func:`casadi_oed.h2_worst_case`.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import toeplitz

import casadi_oed as oed
from casadi_oed import channel as ch
from casadi_oed.errors import InputError, InputTypeError, OEDError

THETA = np.array([0.4, 1.0, 0.7, 0.3])
STRUCTURE = oed.FIR(nb=4, nk=0)


def _region(scale: float = 0.01 / 20) -> oed.UncertaintyRegion:
    ellipsoid = oed.Ellipsoid.from_covariance(THETA, scale * np.eye(4))
    return oed.UncertaintyRegion(ellipsoid, STRUCTURE)


def test_nominal_equaliser_solves_the_time_domain_wiener_hopf_equations():
    """E[ε y(t−i)] = 0: R_yy κ = r_uy with r_yy(τ) = σ_u² Σ g_j g_{j+τ} + σ_v² δ_τ and
    r_uy(i) = E[u(t−d) y(t−i)] = σ_u² g_{d−i} (FIR channel, exact on the grid)."""
    setting = ch.DeconvolutionSetting(delay=3, signal_variance=2.0, noise_variance=0.05, n_grid=32)
    n_taps = 7
    equaliser = ch.nominal_equaliser(STRUCTURE, THETA, setting, n_taps)
    g = THETA
    lags = np.array([np.sum(g[: g.size - t] * g[t:]) if t < g.size else 0.0 for t in range(n_taps)])
    covariance = toeplitz(2.0 * lags + 0.05 * (np.arange(n_taps) == 0))
    cross = np.array([2.0 * g[3 - i] if 0 <= 3 - i < g.size else 0.0 for i in range(n_taps)])
    np.testing.assert_allclose(equaliser.taps, np.linalg.solve(covariance, cross), rtol=1e-10)
    assert equaliser.delay == 3
    # Its error variance is the minimum of the quadratic, and matches h2_performance.
    variance = ch.equaliser_error(STRUCTURE, THETA, equaliser.taps, setting)
    assert variance == pytest.approx(2.0 - cross @ equaliser.taps, rel=1e-10)
    assert oed.h2_performance(STRUCTURE, THETA, equaliser, setting) ** 2 == pytest.approx(
        variance, rel=1e-10
    )
    # The time-domain filter reproduces the frequency response.
    impulse = equaliser.filter(np.r_[1.0, np.zeros(9)])
    np.testing.assert_allclose(impulse[:n_taps], equaliser.taps)
    response = equaliser.transfer_function()(np.exp(1j * 0.7))
    assert response == pytest.approx(equaliser.freqresp(0.7)[0], rel=1e-12)


def test_robust_equaliser_has_a_lower_worst_case_than_the_nominal_one():
    region = _region()
    design = ch.DeconvolutionSetting(delay=3, n_grid=48)
    robust = ch.robust_equaliser(region, design, 8)
    nominal = ch.nominal_equaliser(STRUCTURE, THETA, design, 8)
    assert robust.check_gap < 1e-4 and robust.solver == "CLARABEL"
    fine = ch.DeconvolutionSetting(delay=3, n_grid=256)
    robust_bound = oed.h2_worst_case(region, robust.equaliser, fine).bound
    nominal_bound = oed.h2_worst_case(region, nominal, fine).bound
    robust_exact = oed.fir_h2_worst_case(region, robust.equaliser, fine)
    nominal_exact = oed.fir_h2_worst_case(region, nominal, fine)
    assert robust_bound < 0.99 * nominal_bound
    assert robust_exact.value < nominal_exact.value
    # ... at the price of a worse error on the nominal model (the nominal filter is optimal there).
    assert robust_exact.nominal > nominal_exact.nominal
    # The SDP minimises the bound: perturbing its taps never lowers it on the design grid.
    rng = np.random.default_rng(0)
    for _ in range(5):
        taps = robust.equaliser.taps + 1e-2 * rng.standard_normal(8)
        assert oed.h2_worst_case(region, oed.Equaliser(taps, 3), design).bound >= robust.bound


def test_robust_equaliser_on_an_output_error_channel():
    structure = oed.OE(nb=2, nf=1, nk=0)
    theta = np.array([1.0, 0.5, -0.5])
    region = oed.UncertaintyRegion(
        oed.Ellipsoid.from_covariance(theta, 5e-4 * np.eye(3)), structure
    )
    setting = ch.DeconvolutionSetting(delay=2, noise_variance=0.02, n_grid=32)
    robust = ch.robust_equaliser(region, setting, 6)
    nominal = ch.nominal_equaliser(structure, theta, setting, 6)
    assert robust.check_gap < 1e-4
    assert robust.bound < oed.h2_worst_case(region, nominal, setting).bound


S = ch.DeconvolutionSetting()


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: ch.nominal_equaliser(STRUCTURE, THETA, S, 0), InputError, "n_taps"),
        (lambda: ch.nominal_equaliser(STRUCTURE, THETA, S, "8"), InputTypeError, "n_taps"),
        (lambda: ch.nominal_equaliser(STRUCTURE, THETA[:3], S, 4), OEDError, "theta"),
        (lambda: ch.nominal_equaliser(STRUCTURE, THETA, None, 4), InputTypeError, "setting"),
        (lambda: ch.robust_equaliser(_region().ellipsoid, S, 4), InputTypeError, "region"),
        (lambda: ch.equaliser_error(STRUCTURE, THETA, [[1.0]], S), InputError, "taps"),
        (lambda: ch.equaliser_error(STRUCTURE, THETA, [1.0, np.inf], S), InputError, "taps"),
    ],
)  # fmt: skip
def test_bad_inputs_are_named(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_robust_equaliser_matches_a_direct_minimisation_of_the_bound():
    """An independent path: the bound (∗) is convex in the taps (a supremum of convex
    quadratics, integrated), so a quasi-Newton search on h2_worst_case's bound from the
    nominal taps must reach the SDP's optimum, and never go below it."""
    from scipy.optimize import minimize

    region = _region(0.01 / 10)
    setting = ch.DeconvolutionSetting(delay=3, n_grid=24)
    robust = ch.robust_equaliser(region, setting, 6)
    start = ch.nominal_equaliser(STRUCTURE, THETA, setting, 6).taps

    def bound(taps):
        return oed.h2_worst_case(region, oed.Equaliser(taps, 3), setting).variance_bound

    result = minimize(bound, start, method="BFGS", options={"gtol": 1e-10})
    assert np.sqrt(result.fun) >= robust.bound * (1 - 1e-7)
    assert np.sqrt(result.fun) == pytest.approx(robust.bound, rel=1e-5)
    np.testing.assert_allclose(result.x, robust.equaliser.taps, atol=2e-3)
