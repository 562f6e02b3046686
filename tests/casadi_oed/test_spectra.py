"""Spectra as decision variables: exact positivity, linear maps, realisations."""

import cvxpy as cp
import numpy as np
import pytest

from casadi_oed.errors import InputError
from casadi_oed.signals import crest_factor
from casadi_oed.spectra import MASpectrum, MultisineSpectrum, WhiteSpectrum


def autocorrelation(factor):
    """c_m = Σ_i L_i L_{i+m}: the MA spectrum |L(e^{jω})|² of an FIR filter L."""
    full = np.convolve(factor, factor[::-1])
    return full[factor.size - 1 :]


def trace_feasible(spectrum, coefficients):
    c = cp.Parameter(spectrum.n_coefficients, value=coefficients)
    problem = cp.Problem(cp.Minimize(0), spectrum.positivity(c))
    problem.solve(solver=cp.CLARABEL)
    return problem.status == "optimal"


def test_trace_parametrisation_is_exact_positivity():
    rng = np.random.default_rng(0)
    spectrum = MASpectrum(6)
    omega = np.linspace(0, np.pi, 4001)
    for _ in range(10):
        c = autocorrelation(rng.standard_normal(6))
        assert trace_feasible(spectrum, c)  # |L|² ≥ 0 by construction
        # Shift down so that the minimum over ω is −1 % of the peak: must be rejected.
        values = spectrum.values(c, omega)
        shifted = c.copy()
        shifted[0] -= values.min() + 0.01 * values.max()
        assert spectrum.values(shifted, omega).min() < 0
        assert not trace_feasible(spectrum, shifted)


def test_linear_map_integrates_against_the_basis():
    spectrum = MASpectrum(4)
    # (1/2π)∫ cos(2ω)·b_m dω = 1 for m = 2 (b_2 = 2cos 2ω), 0 otherwise.
    np.testing.assert_allclose(
        spectrum.linear_map(lambda w: np.cos(2 * w)), [0, 0, 1, 0], atol=1e-14
    )
    c = np.array([2.0, 0.5, -0.3, 0.1])
    assert spectrum.power(c) == pytest.approx(2.0)  # c0 is the variance
    lines = MultisineSpectrum([0.0, 1.0, np.pi])
    np.testing.assert_allclose(lines.linear_map(lambda w: np.cos(w)), [1, np.cos(1), -1])


def test_spectral_factor_is_minimum_phase_and_reproduces_the_spectrum():
    # A spectrum touching zero at ω = 2: L has a zero pair on the unit circle.
    factor = np.real(np.poly([np.exp(2j), np.exp(-2j), 0.5]))
    c = autocorrelation(factor)
    spectrum = MASpectrum(4)
    found = spectrum.spectral_factor(c)
    omega = np.linspace(0, np.pi, 500)
    response = np.polyval(found[::-1], np.exp(-1j * omega))
    np.testing.assert_allclose(np.abs(response) ** 2, spectrum.values(c, omega), atol=1e-6)
    assert np.abs(np.roots(found)).max() <= 1.0 + 1e-6


def test_ma_realisations():
    spectrum = MASpectrum(3)
    c = autocorrelation(np.array([1.0, 0.6, 0.2]))
    r = spectrum.realize(c, 400_000, rng=1)
    sample = [np.mean(r[m:] * r[: r.size - m]) for m in range(3)]
    # Standard error of a sample autocovariance is about c0/√N ≈ 0.0022.
    np.testing.assert_allclose(sample, c, atol=5 * c[0] / np.sqrt(r.size))
    periodic = spectrum.realize(c, 512, rng=2, periodic=True)
    periodogram = np.abs(np.fft.rfft(periodic)) ** 2 / 512
    np.testing.assert_allclose(periodogram, spectrum.values(c, 2 * np.pi * np.arange(257) / 512))


def test_multisine_keeps_powers_and_has_a_low_crest_factor():
    n = 1024
    frequencies = 2 * np.pi * np.arange(1, 21) / n * 8  # on the DFT grid
    powers = np.linspace(1.0, 2.0, 20)
    spectrum = MultisineSpectrum(frequencies)
    r = spectrum.realize(powers, n)
    lines = np.abs(np.fft.rfft(r)) ** 2 / n**2 * 2  # power of each real sinusoid
    np.testing.assert_allclose(lines[8 * np.arange(1, 21)], powers, rtol=1e-9)
    # Equal-phase lines would have crest √(2·20·…) ≈ 6; random phases ≈ 3.
    assert crest_factor(r) < 2.0
    assert np.mean(r**2) == pytest.approx(powers.sum(), rel=1e-9)


def test_bad_spectra():
    with pytest.raises(InputError, match="M must be"):
        MASpectrum(0)
    with pytest.raises(InputError, match=r"\[0, π\]"):
        MultisineSpectrum([4.0])
    with pytest.raises(InputError, match="distinct"):
        MultisineSpectrum([1.0, 1.0])
    with pytest.raises(InputError, match="3 entries"):
        MASpectrum(3).values([1.0, 0.0], [0.0])
    assert WhiteSpectrum().n_coefficients == 1
