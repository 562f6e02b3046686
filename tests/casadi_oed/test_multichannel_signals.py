"""Excitation for several inputs: shifted PRBS, zippered multisines, matrix MA spectra."""

import numpy as np
import pytest

from casadi_oed import MASpectrum, prbs
from casadi_oed.errors import DimensionError, InputError, InputTypeError, SolverError
from casadi_oed.multichannel_signals import (
    MatrixMASpectrum,
    MultisineLayout,
    multisine_channels,
    prbs_channels,
)
from tests.bad_input_tables import raises_named, table


def _circular_cross(x, y):
    """c(τ) = (1/N) Σ_t x(t) y(t − τ), circularly, for every lag τ."""
    return np.real(np.fft.ifft(np.fft.fft(x) * np.conj(np.fft.fft(y)))) / x.size


def test_shifted_prbs_channels_are_uncorrelated_up_to_the_shift():
    period, m = 127, 3
    u = prbs_channels(period, m, order=7)
    assert u.shape == (period, m)
    np.testing.assert_array_equal(u[:, 0], prbs(period, order=7))  # channel 0 is the PRBS
    shift = period // m
    lags = np.r_[0:shift, period - shift + 1 : period]  # |τ| < shift, circularly
    for i in range(m):
        for j in range(i + 1, m):
            cross = _circular_cross(u[:, i], u[:, j])
            # An m-sequence's circular correlation is −1/P off its own shift.
            np.testing.assert_allclose(cross[lags], -1.0 / period, atol=1e-12)
    np.testing.assert_allclose(_circular_cross(u[:, 1], u[:, 1])[1:], -1.0 / period, atol=1e-12)


def test_zippered_multisine_channels_share_no_line():
    n, m = 256, 3
    bins = np.arange(1, 40)
    amplitudes = 1.0 + 0.01 * bins
    u = multisine_channels(n, 2 * np.pi * bins / n, m, amplitudes=amplitudes)
    spectrum = np.abs(np.fft.rfft(u, axis=0)) * 2 / n
    for channel in range(m):
        own = bins[channel::m]
        np.testing.assert_allclose(spectrum[own, channel], amplitudes[channel::m], rtol=1e-10)
        others = np.setdiff1d(np.arange(n // 2 + 1), own)
        assert np.max(spectrum[others, channel]) < 1e-12
    for i in range(m):
        for j in range(i + 1, m):
            assert np.max(np.abs(_circular_cross(u[:, i], u[:, j]))) < 1e-12


def test_random_phase_multisine_channels_carry_every_line():
    n = 128
    bins = np.arange(2, 20)
    u = multisine_channels(n, 2 * np.pi * bins / n, 2, layout=MultisineLayout.RANDOM_PHASES, rng=3)
    spectrum = np.abs(np.fft.rfft(u, axis=0)) * 2 / n
    np.testing.assert_allclose(spectrum[bins], 1.0, rtol=1e-10)
    assert not np.allclose(u[:, 0], u[:, 1])


@pytest.fixture(scope="module")
def factor_taps():
    """A minimum-phase 2 × 2 MA(1) filter with cross-coupling."""
    return np.array([[[1.0, 0.0], [0.5, 1.0]], [[0.3, -0.2], [0.4, 0.1]]])


def _covariances(taps):
    lags = taps.shape[0]
    return np.array(
        [sum(taps[i + tau] @ taps[i].T for i in range(lags - tau)) for tau in range(lags)]
    )


def test_matrix_spectral_factor_reproduces_the_spectrum(factor_taps):
    spectrum = MatrixMASpectrum(_covariances(factor_taps))
    taps = spectrum.spectral_factor()
    omega = np.linspace(0, np.pi, 41)
    response = np.einsum("ft,tij->fij", np.exp(-1j * np.outer(omega, [0, 1])), taps)
    product = response @ np.conj(np.swapaxes(response, 1, 2))
    np.testing.assert_allclose(product, spectrum.values(omega), atol=1e-10)
    # The factor is minimum phase: det L(z) = det(L_0 + L_1 z⁻¹) has its zeros inside.
    zeros = np.linalg.eigvals(-np.linalg.solve(taps[0], taps[1]))
    assert np.max(np.abs(zeros)) < 1.0
    # The given filter is minimum phase too, so both are the same up to L_0's rotation:
    # L_0 L_0ᵀ is the innovation covariance of either.
    np.testing.assert_allclose(taps[0] @ taps[0].T, factor_taps[0] @ factor_taps[0].T, atol=1e-10)


def test_scalar_case_is_the_scalar_ma_factor():
    coefficients = np.array([2.0, 0.6, -0.3])
    ours = MatrixMASpectrum(coefficients).spectral_factor()[:, 0, 0]
    theirs = MASpectrum(3).spectral_factor(coefficients)
    np.testing.assert_allclose(ours, theirs, atol=1e-10)


def test_realisation_has_the_covariances(factor_taps):
    """Sample covariances of N = 2·10⁵ samples: each entry's standard error is below
    ~ sqrt(Σ_τ R_τ² ) / sqrt(N) ≈ 2e-3 here; 5 s.e. is 0.012."""
    covariances = _covariances(factor_taps)
    r = MatrixMASpectrum(covariances).realize(200_000, rng=11)
    for tau in range(3):
        sample = r[tau:].T @ r[: r.shape[0] - tau] / r.shape[0]
        expected = covariances[tau] if tau < 2 else np.zeros((2, 2))
        np.testing.assert_allclose(sample, expected, atol=0.012)


CASES = [
    ("prbs channels text", lambda w: prbs_channels(100, "2"), InputTypeError, ("n_inputs",)),
    ("prbs channels zero", lambda w: prbs_channels(100, 0), InputError, ("n_inputs",)),
    ("prbs channels bool", lambda w: prbs_channels(100, True), InputTypeError, ("n_inputs",)),
    ("prbs short period", lambda w: prbs_channels(10, 5, order=2), InputError, ("order", "5")),
    ("prbs band", lambda w: prbs_channels(10, 2, band=1.5), InputError, ("band",)),
    (
        "zipper too few lines",
        lambda w: multisine_channels(64, [0.5], 2),
        InputError,
        ("zippered", "n_inputs = 2"),
    ),
    (
        "multisine layout text",
        lambda w: multisine_channels(64, [0.5, 1.0], 2, layout="zippered"),
        InputTypeError,
        ("layout", "ZIPPERED"),
    ),
    (
        "multisine amplitudes",
        lambda w: multisine_channels(64, [0.5, 1.0], 2, amplitudes=[1.0]),
        DimensionError,
        ("amplitudes", "2 lines"),
    ),
    (
        "multisine nan",
        lambda w: multisine_channels(64, [0.5, np.nan], 2),
        InputError,
        ("frequencies", "NaN"),
    ),
    (
        "ma shape",
        lambda w: MatrixMASpectrum(np.ones((2, 2, 3))),
        DimensionError,
        ("covariances", "(M, m, m)"),
    ),
    (
        "ma asymmetric",
        lambda w: MatrixMASpectrum(np.array([[[1.0, 0.5], [0.0, 1.0]]])),
        InputError,
        ("R_0", "symmetric"),
    ),
    (
        "ma negative",
        lambda w: MatrixMASpectrum(np.array([np.eye(2), 2 * np.eye(2)])).spectral_factor(),
        InputError,
        ("positive definite",),
    ),
    (
        "ma singular",
        lambda w: MatrixMASpectrum(np.array([2.0, 1.0])).spectral_factor(max_iterations=50),
        SolverError,
        ("converge",),
    ),
    ("ma text", lambda w: MatrixMASpectrum("R"), InputTypeError, ("covariances",)),
    ("realize count", lambda w: MatrixMASpectrum([1.0]).realize(-3), InputError, ("N",)),
]


@table(CASES)
def test_bad_input(call, error, words):
    raises_named(None, call, error, words)
