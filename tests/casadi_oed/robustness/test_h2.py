"""Worst-case H2 performance of a deconvolution filter over D (Bombois (2013) (6.14), J.13).

Every bound is checked against dense sampling of U (the sampled maximum never
exceeds it), the FIR exact worst case against an independent S-lemma LMI of the
integrated quadratic form in cvxpy, the two per-frequency paths against each
other, and a one-parameter channel against its closed form.
"""

from __future__ import annotations

import json

import cvxpy as cp
import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import (
    DimensionError,
    InputError,
    InputTypeError,
    OEDError,
    UnstableModelError,
)
from casadi_oed.robustness import error_spectrum_ratio


def _fir_case(scale: float = 0.01 / 20):
    structure = oed.FIR(nb=4, nk=0)
    theta = np.array([0.4, 1.0, 0.7, 0.3])
    covariance = scale * np.array(
        [[1.0, 0.3, 0.0, 0.0], [0.3, 1.0, 0.3, 0.0], [0.0, 0.3, 1.0, 0.3], [0.0, 0.0, 0.3, 1.0]]
    )
    region = oed.UncertaintyRegion(oed.Ellipsoid.from_covariance(theta, covariance), structure)
    equaliser = oed.Equaliser([0.1, 0.2, -0.3, 0.8, 0.1, -0.1], delay=3)
    return structure, region, equaliser, oed.DeconvolutionSetting(delay=3, n_grid=128)


def test_fir_bound_dominates_exact_which_dominates_dense_sampling():
    structure, region, equaliser, setting = _fir_case()
    bound = oed.h2_worst_case(region, equaliser, setting)
    exact = oed.fir_h2_worst_case(region, equaliser, setting)
    rng = np.random.default_rng(3)
    samples = np.vstack([region.sample(20_000, rng, surface=True), region.sample(5_000, rng)])
    sampled = oed.h2_performance(structure, samples, equaliser, setting)
    assert sampled.max() <= exact.value * (1 + 1e-12)
    assert exact.value <= bound.bound * (1 + 1e-12)
    # The exact maximiser is attained (on the boundary of U) and sampling gets close to it.
    assert region.ellipsoid.distance(exact.theta)[0] == pytest.approx(1.0, abs=1e-9)
    assert oed.h2_performance(structure, exact.theta, equaliser, setting) == pytest.approx(
        exact.value, rel=1e-12
    )
    assert sampled.max() >= exact.value * (1 - 2e-3)
    # The frequency-wise bound is strictly conservative here (gap printed for the record).
    gap = bound.bound / exact.value - 1
    assert 1e-3 < gap < 0.1, gap
    assert bound.nominal == pytest.approx(exact.nominal, rel=1e-12)
    assert bound.nominal == pytest.approx(
        oed.h2_performance(structure, region.ellipsoid.center, equaliser, setting), rel=1e-12
    )


def test_frequency_bound_dominates_sampled_spectra_at_every_frequency():
    structure, region, equaliser, setting = _fir_case(scale=0.01 / 5)
    bound = oed.h2_worst_case(region, equaliser, setting)
    ratio = error_spectrum_ratio(structure, equaliser, setting)
    samples = region.sample(4_000, np.random.default_rng(5), surface=True)
    spectra = np.array([np.divide(*ratio.squared_parts(theta)) for theta in samples])
    assert np.all(spectra.max(axis=0) <= bound.frequency_bound * (1 + 1e-10))
    # The maximiser of each frequency is in U and attains ζ(ω).
    attained = np.array(
        [np.divide(*ratio.squared_parts(bound.theta[i]))[i] for i in range(setting.n_grid)]
    )
    np.testing.assert_allclose(attained, bound.frequency_bound, rtol=1e-10)
    assert np.all(region.ellipsoid.distance(bound.theta) <= 1 + 1e-9)


def test_fir_exact_matches_an_independent_s_lemma_lmi():
    """max θ̃ᵀMθ̃ over U: min ζ s.t. ζ e eᵀ − M_w + τ diag(I, −1) ⪰ 0 in cvxpy (exact, S-lemma)."""
    _, region, equaliser, setting = _fir_case()
    exact = oed.fir_h2_worst_case(region, equaliser, setting)
    transform = region.ellipsoid.whitening().transform
    form = transform.T @ exact.form @ transform
    k1 = form.shape[0]
    corner = np.zeros((k1, k1))
    corner[-1, -1] = 1.0
    zeta, tau = cp.Variable(), cp.Variable(nonneg=True)
    ball = np.diag(np.r_[np.ones(k1 - 1), -1.0])
    problem = cp.Problem(cp.Minimize(zeta), [zeta * corner - form + tau * ball >> 0])
    problem.solve(solver="CLARABEL")
    assert problem.status == cp.OPTIMAL
    assert np.sqrt(zeta.value) == pytest.approx(exact.value, rel=1e-6)


def test_exact_and_lmi_paths_of_the_bound_agree():
    _, region, equaliser, _ = _fir_case()
    setting = oed.DeconvolutionSetting(delay=3, n_grid=12)
    fast = oed.h2_worst_case(region, equaliser, setting)
    reference = oed.h2_worst_case(region, equaliser, setting, method="lmi")
    np.testing.assert_allclose(fast.frequency_bound, reference.frequency_bound, rtol=1e-6)
    assert reference.method == "lmi" and fast.method == "exact"


def test_one_parameter_channel_against_its_closed_form():
    """G = θ, K = κ, d = 0: Φ_ε = σ_u²(1 − κθ)² + σ_v²κ² is flat in ω, so the bound is exact:
    J_WC² = σ_u² max(1 − κ(θ̂ ± r))² + σ_v²κ², r = sqrt(χ² P)."""
    structure = oed.FIR(nb=1, nk=0)
    variance, kappa = 0.01, 0.8
    ellipsoid = oed.Ellipsoid.from_covariance([1.1], [[variance]])
    region = oed.UncertaintyRegion(ellipsoid, structure)
    setting = oed.DeconvolutionSetting(signal_variance=2.0, noise_variance=0.05, n_grid=8)
    radius = np.sqrt(ellipsoid.chi2 * variance)
    worst = max((1 - kappa * (1.1 + s * radius)) ** 2 for s in (-1.0, 1.0))
    closed = np.sqrt(2.0 * worst + 0.05 * kappa**2)
    bound = oed.h2_worst_case(region, kappa, setting)
    exact = oed.fir_h2_worst_case(region, kappa, setting)
    assert bound.bound == pytest.approx(closed, rel=1e-10)
    assert exact.value == pytest.approx(closed, rel=1e-10)
    assert exact.theta[0] == pytest.approx(1.1 - radius, rel=1e-10)  # 1 − κθ largest


def test_output_error_channel_bound_dominates_dense_sampling():
    """A rational channel G = b z⁻¹/(1 + f z⁻¹): the ratio path (Dinkelbach), no closed form."""
    structure = oed.OE(nb=2, nf=1, nk=0)
    theta = np.array([1.0, 0.5, -0.5])
    region = oed.UncertaintyRegion(
        oed.Ellipsoid.from_covariance(theta, 2e-4 * np.eye(3)), structure
    )
    setting = oed.DeconvolutionSetting(delay=2, noise_variance=0.02, n_grid=96)
    equaliser = oed.Equaliser([0.2, -0.1, 0.9, -0.4, 0.1], delay=2)
    bound = oed.h2_worst_case(region, equaliser, setting)
    samples = region.sample(20_000, np.random.default_rng(11), surface=True)
    sampled = oed.h2_performance(structure, samples, equaliser, setting)
    assert bound.channel_robustly_stable
    assert sampled.max() <= bound.bound
    assert sampled.max() >= bound.bound * 0.9  # the bound is not wildly loose
    lmi = oed.h2_worst_case(
        region, equaliser, oed.DeconvolutionSetting(delay=2, noise_variance=0.02, n_grid=6), "lmi"
    )
    fast = oed.h2_worst_case(
        region, equaliser, oed.DeconvolutionSetting(delay=2, noise_variance=0.02, n_grid=6)
    )
    np.testing.assert_allclose(fast.frequency_bound, lmi.frequency_bound, rtol=1e-6)


def test_a_region_reaching_an_unstable_channel_has_an_infinite_bound():
    structure = oed.OE(nb=1, nf=1, nk=0)
    theta = np.array([1.0, -0.95])
    region = oed.UncertaintyRegion(
        oed.Ellipsoid.from_covariance(theta, 1e-3 * np.eye(2)), structure
    )
    result = oed.h2_worst_case(region, 0.5, oed.DeconvolutionSetting(n_grid=16))
    assert not result.channel_robustly_stable and result.bound == np.inf
    assert np.isfinite(result.nominal)
    content = json.loads(json.dumps(result.to_dict()))
    assert content["bound"] is None and content["channel_robustly_stable"] is False
    np.testing.assert_array_equal(content["frequency_bound"], result.frequency_bound)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda r, e, s: oed.h2_worst_case(r.ellipsoid, e, s), InputTypeError, "region"),
        (lambda r, e, s: oed.h2_worst_case(r, e, "setting"), InputTypeError, "setting"),
        (lambda r, e, s: oed.h2_worst_case(r, e, s, method="Exact"), InputError, "method"),
        (lambda r, e, s: oed.h2_worst_case(r, e, s, method=1), InputError, "method"),
        (lambda r, e, s: oed.h2_worst_case(r, ([1.0], [1.0, -1.5]), s),
         UnstableModelError, "equaliser"),
        (lambda r, e, s: oed.h2_worst_case(r, True, s), InputTypeError, "equaliser"),
        (lambda r, e, s: oed.h2_performance(r.structure, [1.0, 2.0], e, s),
         DimensionError, r"\(2,\)"),
        (lambda r, e, s: oed.h2_performance(r.structure, [np.nan] * 4, e, s), InputError, "theta"),
        (lambda r, e, s: oed.fir_h2_worst_case(
            oed.UncertaintyRegion(oed.Ellipsoid.from_covariance([1.0, -0.5], np.eye(2)),
                                  oed.OE(nb=1, nf=1)), e, s), InputError, "FIR"),
        (lambda r, e, s: oed.Equaliser([1.0, np.nan]), InputError, "taps"),
        (lambda r, e, s: oed.Equaliser([1.0], delay=-1), InputError, "delay"),
        (lambda r, e, s: oed.Equaliser("abc"), OEDError, "taps"),
        (lambda r, e, s: oed.Equaliser([1.0], delay=True), InputTypeError, "delay"),
        (lambda r, e, s: oed.h2_performance(r.structure, "x", e, s), OEDError, "theta"),
        (lambda r, e, s: oed.DeconvolutionSetting(n_grid=2), InputError, "n_grid"),
        (lambda r, e, s: oed.DeconvolutionSetting(noise_variance=0.0),
         InputError, "noise_variance"),
        (lambda r, e, s: oed.DeconvolutionSetting(signal_varience=1.0),
         InputTypeError, "signal_variance"),
    ],
)  # fmt: skip
def test_bad_inputs_are_named(call, error, match):
    _, region, equaliser, setting = _fir_case()
    with pytest.raises(error, match=match) as raised:
        call(region, equaliser, setting)
    assert isinstance(raised.value, OEDError)


def test_an_unstable_nominal_channel_is_refused():
    structure = oed.OE(nb=1, nf=1, nk=0)
    region = oed.UncertaintyRegion(
        oed.Ellipsoid.from_covariance([1.0, -1.2], 1e-4 * np.eye(2)), structure
    )
    with pytest.raises(UnstableModelError, match="channel"):
        oed.h2_worst_case(region, 0.5, oed.DeconvolutionSetting(n_grid=16))
