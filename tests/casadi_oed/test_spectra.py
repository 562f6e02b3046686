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


def test_ma_minimum_agrees_with_a_closed_form_and_a_refined_grid():
    from scipy.optimize import minimize_scalar

    # MA(1): Φ = c0 + 2 c1 cos ω has its minimum c0 − 2|c1| at ω = π (c1 > 0) or 0.
    assert MASpectrum(2).minimum([1.0, 0.3]) == pytest.approx(0.4, abs=1e-14)
    assert MASpectrum(2).minimum([1.0, -0.3]) == pytest.approx(0.4, abs=1e-14)
    rng = np.random.default_rng(5)
    for _ in range(20):
        spectrum = MASpectrum(int(rng.integers(3, 21)))
        c = rng.normal(size=spectrum.M)
        omega = np.linspace(0.0, np.pi, 20001)
        values = spectrum.values(c, omega)
        # An independent path: every local minimum of the grid polished by a bounded
        # scalar search between its neighbours.
        interior = np.flatnonzero((values[1:-1] <= values[:-2]) & (values[1:-1] <= values[2:])) + 1
        polished = min(
            values[0],
            values[-1],
            *(
                minimize_scalar(
                    lambda w, s=spectrum, c=c: s.values(c, w)[0],
                    bounds=(omega[i - 1], omega[i + 1]),
                    method="bounded",
                    options={"xatol": 1e-12},
                ).fun
                for i in interior
            ),
        )
        assert spectrum.minimum(c) == pytest.approx(polished, abs=1e-10 * np.abs(c).sum())


def test_nonnegative_lifts_only_the_constant_term_by_the_deficit():
    # A spectrum touching zero at ω = 2 (|1 − 0.9 e^{−2j}|²·…) pushed below it by 1e-9.
    factor = np.array([1.0, -2 * np.cos(2.0), 1.0])
    c = autocorrelation(factor)
    c[0] -= 1e-9
    spectrum = MASpectrum(3)
    assert spectrum.minimum(c) == pytest.approx(-1e-9, abs=1e-14)
    lifted = spectrum.nonnegative(c)
    np.testing.assert_array_equal(lifted[1:], c[1:])
    assert lifted[0] - c[0] == pytest.approx(1e-9, abs=1e-14)
    assert spectrum.values(lifted, np.linspace(0, np.pi, 100001)).min() >= -1e-15
    # A spectrum that is nonnegative is returned unchanged; lines and white noise clip.
    np.testing.assert_array_equal(spectrum.nonnegative(autocorrelation(np.ones(3))), [3, 2, 1])
    lines = MultisineSpectrum([0.5, 1.0])
    np.testing.assert_array_equal(lines.nonnegative([-1e-12, 2.0]), [0.0, 2.0])
    np.testing.assert_array_equal(WhiteSpectrum().nonnegative([-1e-12]), [0.0])


def test_a_design_solution_negative_beyond_the_tolerance_is_a_solver_error():
    from casadi_oed.design.solvers import LIFT_TOLERANCE, nonnegative_solution
    from casadi_oed.errors import SolverError

    spectrum = MASpectrum(3)
    touching = autocorrelation(np.array([1.0, -2 * np.cos(2.0), 1.0]))
    residual = touching - np.array([0.5 * LIFT_TOLERANCE, 0.0, 0.0])
    coefficients, lift = nonnegative_solution(spectrum, residual, "CLARABEL")
    assert lift == pytest.approx(0.5 * LIFT_TOLERANCE, rel=1e-6)
    assert spectrum.minimum(coefficients) >= -1e-15
    with pytest.raises(SolverError, match="CLARABEL returned a spectrum that is negative"):
        nonnegative_solution(
            spectrum, touching - [2 * LIFT_TOLERANCE * touching.max(), 0, 0], "CLARABEL"
        )
