"""Excitation signals: PRBS, random binary/Gaussian, multisines (idinput's set).

References: the closed-form autocorrelation of a maximum-length sequence
(R(0) = 1, R(τ) = −1/P off the peak over one period P = 2ⁿ − 1), the DFT of a
band-limited signal, Schroeder's phase formula and its known crest factor.
"""

import numpy as np
import pytest

from casadi_oed import MultisineSpectrum
from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.signals import crest_factor, multisine, prbs, random_binary, random_gaussian


@pytest.mark.parametrize("order", [3, 5, 8, 10, 13])
def test_prbs_is_a_maximum_length_sequence(order):
    period = 2**order - 1
    x = prbs(period, order=order)
    assert set(np.unique(x)) == {-1.0, 1.0}
    # Two periods: it repeats exactly after P and not before (every state visited once).
    twice = prbs(2 * period, order=order)
    np.testing.assert_array_equal(twice[:period], twice[period:])
    circular = np.array([np.mean(x * np.roll(x, lag)) for lag in range(period)])
    assert circular[0] == 1.0
    np.testing.assert_allclose(circular[1:], -1.0 / period, atol=1e-12)
    # Balance: one more +1 than −1 in a period (the all-zero state never occurs).
    assert np.sum(x) == 1.0


def test_prbs_band_holds_bits_and_levels():
    x = prbs(600, band=0.25, levels=(0.0, 5.0))
    assert set(np.unique(x)) == {0.0, 5.0}
    changes = np.flatnonzero(np.diff(x)) + 1
    assert np.all(changes % 4 == 0)  # each bit held round(1/0.25) = 4 samples
    # Most of the power below the band edge 0.25 π.
    power = np.abs(np.fft.rfft(x - x.mean())) ** 2
    frequency = np.arange(power.size) / (x.size / 2)
    assert power[frequency <= 0.25].sum() / power.sum() > 0.75


def test_band_limited_random_signals():
    rng = np.random.default_rng(4)
    x = random_gaussian(4096, band=(0.1, 0.4), rms=2.5, rng=rng)
    assert np.sqrt(np.mean(x**2)) == pytest.approx(2.5, rel=1e-12)
    power = np.abs(np.fft.rfft(x)) ** 2
    frequency = np.arange(power.size) / 2048
    outside = (frequency < 0.1) | (frequency > 0.4)
    assert power[outside].sum() < 1e-20 * power.sum()
    b = random_binary(4096, band=(0.0, 0.3), levels=(-2.0, 3.0), rng=5)
    assert set(np.unique(b)) == {-2.0, 3.0}
    assert crest_factor(random_binary(100, rng=1)) == pytest.approx(1.0)
    # Same seed, same signal; another seed, another signal.
    np.testing.assert_array_equal(random_binary(64, rng=7), random_binary(64, rng=7))
    assert not np.array_equal(random_binary(64, rng=7), random_binary(64, rng=8))


@pytest.mark.parametrize("lines", [16, 31, 64, 128])
def test_low_crest_multisine_with_many_lines(lines):
    n = 1024
    omega = 2 * np.pi * np.arange(1, lines + 1) / n
    x = multisine(n, omega)
    # The lines are exactly the prescribed ones: DFT amplitude N/2 at each, 0 elsewhere.
    spectrum = np.abs(np.fft.rfft(x))
    np.testing.assert_allclose(spectrum[1 : lines + 1], n / 2, rtol=1e-9)
    assert spectrum[lines + 1 :].max() < 1e-8 * n
    assert crest_factor(x) <= 1.5
    assert crest_factor(x) <= crest_factor(multisine(n, omega, phases="schroeder")) + 1e-12
    # Off the DFT grid the least-squares projection gives the same kind of result.
    off_grid = multisine(n, omega * 1.001, iterations=100)
    assert crest_factor(off_grid) <= crest_factor(multisine(n, omega * 1.001, phases="schroeder"))


def test_schroeder_phases_beat_random_phases_and_rms_scaling():
    n, lines = 2048, 32
    omega = 2 * np.pi * np.arange(1, lines + 1) / n
    schroeder = multisine(n, omega, phases="schroeder", rms=0.5)
    assert np.sqrt(np.mean(schroeder**2)) == pytest.approx(0.5)
    random = [crest_factor(multisine(n, omega, phases="random", rng=s)) for s in range(10)]
    assert crest_factor(schroeder) < np.median(random)
    # Schroeder's flat multisine: crest factor ≈ 1.7 or below for many lines.
    assert crest_factor(schroeder) < 1.8


def test_designed_multisine_is_realised_by_the_signals_module():
    spectrum = MultisineSpectrum([0.3, 0.9, 2.0])
    coefficients = np.array([1.0, 0.5, 2.0])
    np.testing.assert_array_equal(
        spectrum.realize(coefficients, 400),
        multisine(400, spectrum.frequencies, spectrum.amplitudes(coefficients)),
    )


def test_signal_errors_name_the_argument():
    with pytest.raises(InputError, match="N must be a positive integer"):
        prbs(0)
    with pytest.raises(InputError, match="band must be in"):
        prbs(10, band=1.5)
    with pytest.raises(InputError, match="order must be an integer in"):
        prbs(10, order=40)
    with pytest.raises(InputError, match="levels must be"):
        random_binary(10, levels=(1.0, 1.0))
    with pytest.raises(InputError, match="band must satisfy"):
        random_gaussian(10, band=(0.5, 0.2))
    with pytest.raises(InputTypeError, match="band must be"):
        random_gaussian(10, band=0.3)
    with pytest.raises(InputError, match="frequencies must be"):
        multisine(10, [4.0])
    with pytest.raises(InputError, match="phases must be"):
        multisine(10, [1.0], phases="best")
    with pytest.raises(InputError, match="identically zero"):
        crest_factor(np.zeros(4))
