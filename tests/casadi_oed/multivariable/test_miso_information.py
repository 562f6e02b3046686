"""The multivariable information matrix (6.6) against the time domain and the SISO routine.

Time domain: with every signal periodic, the sample information over whole
periods of the steady state equals (6.6) up to the start-up transient (dropped)
and the aliasing of a trapezoidal rule (ρ^P for a period of P samples, far below
rounding here). The excitation r is a multisine on the odd bins of a 4P-sample
period, with cross-spectra between the inputs; the noise e is deterministic too:
each channel is a multisine of unit power on every bin of one residue class
(≡ 0 or ≡ 2 mod 4), so its periodic autocorrelation is white and the channels
and r are orthogonal over the period. The time-domain mean of ψ_tᵀ Λ⁻¹ ψ_t is
then (1/2π)∫ Re tr[Λ⁻¹ F_e Λ F_eᴴ] by the P-point trapezoidal rule plus the exact
line sum of the multisine: the comparison holds to rounding (asserted 1e-9).
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.errors import NotInformativeError
from casadi_oed.information import information_matrix
from casadi_oed.multivariable import MIMOARX
from casadi_oed.multivariable.information import (
    LineSpectrum,
    check_channels_informative,
    multivariable_information,
    multivariable_information_from_data,
)
from casadi_oed.multivariable.miso import MISOARX, MISOBJ, MISOOE
from casadi_oed.polynomials import add_polynomials

PERIOD = 1024  # the 4P-sample period of every signal
LINES = np.array([3, 11, 25, 61, 127, 301])  # odd bins: r is orthogonal to e


def flat_multisine(rng: np.random.Generator, residue: int) -> np.ndarray:
    """Unit-power multisine on every bin ≡ residue (mod 4) of the period, random phases."""
    spectrum = np.zeros(PERIOD, complex)
    bins = [k for k in range(PERIOD) if k % 4 == residue]
    for k in bins:
        if 2 * k % PERIOD == 0:
            spectrum[k] = rng.choice([-1.0, 1.0])
        elif k < PERIOD // 2:
            spectrum[k] = np.exp(2j * np.pi * rng.random())
            spectrum[PERIOD - k] = spectrum[k].conj()
    return np.fft.ifft(spectrum).real * PERIOD / np.sqrt(len(bins))


def multisine(amplitudes: np.ndarray) -> tuple[np.ndarray, LineSpectrum]:
    """r(t) = Σ_l Re(a_l e^{jω_l t}) over one period and its line spectrum."""
    omega = 2 * np.pi * LINES / PERIOD
    t = np.arange(PERIOD)
    r = np.real(amplitudes[None] * np.exp(1j * omega[None, :, None] * t[:, None, None])).sum(1)
    return r, LineSpectrum.from_amplitudes(omega, amplitudes)


def cross_correlated_amplitudes(rng: np.random.Generator) -> np.ndarray:
    first = rng.standard_normal(LINES.size) + 1j * rng.standard_normal(LINES.size)
    second = 0.7 * first * np.exp(0.4j) + 0.5 * rng.standard_normal(LINES.size)
    return np.stack([first, second], axis=1)


def _product(polynomials: list[np.ndarray]) -> np.ndarray:
    out = np.ones(1)
    for polynomial in polynomials:
        out = np.convolve(out, polynomial)
    return out


def miso_closed_loop(structure, theta, controller, r, e):
    """u, y of the loop u_i = r_i − (X_i/Y_i) y around a MISO model, from rest.

    With G_i = B_i/(A F_i): y = Σ_i B_i Y_i Π_{j≠i}(F_j Y_j)/P_c r_i + C Π(F_j Y_j)/(D P_c) e,
    P_c = A Π(F_j Y_j) + Σ_i B_i X_i Π_{j≠i}(F_j Y_j).
    """
    p = structure.polynomials(theta)
    m = structure.n_inputs
    fy = [np.convolve(p["f"][i], controller[i][1]) for i in range(m)]
    others = [_product([fy[j] for j in range(m) if j != i]) for i in range(m)]
    characteristic = np.convolve(p["a"], _product(fy))
    for i in range(m):
        loop = np.convolve(np.convolve(p["b"][i], controller[i][0]), others[i])
        characteristic = add_polynomials(characteristic, loop)
    assert np.abs(np.roots(characteristic)).max() < 0.9  # the loop is stable
    y = lfilter(np.convolve(p["c"], _product(fy)), np.convolve(p["d"], characteristic), e)
    for i in range(m):
        numerator = np.convolve(np.convolve(p["b"][i], controller[i][1]), others[i])
        y += lfilter(numerator, characteristic, r[:, i])
    u = np.stack([r[:, i] - lfilter(*controller[i], y) for i in range(m)], axis=1)
    return u, y


def steady_information(structure, theta, u, y, noise_covariance, periods):
    """Mean of ψ_tᵀ Λ⁻¹ ψ_t over the last ``periods`` periods (the first two dropped)."""
    _, psi = structure.prediction_error_and_gradient(theta, u, y)
    steady = psi[2 * PERIOD : (2 + periods) * PERIOD]
    weight = np.linalg.inv(np.atleast_2d(noise_covariance))
    return np.einsum("tik,ij,tjl->kl", steady, weight, steady) / steady.shape[0]


MISO_BJ = MISOBJ(nb=[2, 1], nc=1, nd=1, nf=[1, 2], nk=[1, 2])
MISO_BJ_THETA = np.array([1.0, 0.5, 0.7, 0.3, -0.5, -0.6, -1.2, 0.5])
CONTROLLER = [(np.array([0.2]), np.array([1.0, -0.5])), (np.array([-0.1, 0.05]), np.array([1.0]))]


def controller_response(omega: np.ndarray) -> np.ndarray:
    """C_id(e^{jω}) of CONTROLLER as (F, 2, 1)."""
    z = np.exp(-1j * omega)
    response = np.zeros((omega.size, 2, 1), complex)
    for i, (numerator, denominator) in enumerate(CONTROLLER):
        response[:, i, 0] = np.polyval(numerator[::-1], z) / np.polyval(denominator[::-1], z)
    return response


@pytest.mark.parametrize("closed", [False, True], ids=["open", "closed"])
def test_miso_information_is_the_steady_time_domain_information(closed):
    rng = np.random.default_rng(3)
    r, lines = multisine(cross_correlated_amplitudes(rng))
    variance, periods = 0.3, 3
    e = np.sqrt(variance) * flat_multisine(rng, 0)
    r, e = np.tile(r, (periods + 2, 1)), np.tile(e, periods + 2)
    if closed:
        u, y = miso_closed_loop(MISO_BJ, MISO_BJ_THETA, CONTROLLER, r, e)
    else:
        u, y = miso_closed_loop(MISO_BJ, MISO_BJ_THETA, [(np.zeros(1), np.ones(1))] * 2, r, e)
    measured = steady_information(MISO_BJ, MISO_BJ_THETA, u, y, variance, periods)
    controller = controller_response if closed else None
    expected = multivariable_information(
        MISO_BJ, MISO_BJ_THETA, variance, 1, lines, controller=controller
    )
    check_channels_informative(MISO_BJ, MISO_BJ_THETA, expected)  # a full-rank comparison
    assert np.abs(measured - expected).max() < 1e-9 * np.abs(expected).max()


def mimo_arx_closed_loop(structure, theta, gain, r, e):
    """A(q) y = B(q) u + e with u = r − K y (nk ≥ 1), sample by sample from rest."""
    a, b = structure.matrix_polynomials(theta)
    n, p = e.shape
    y, u = np.zeros((n, p)), np.zeros((n, r.shape[1]))
    for t in range(n):
        value = e[t].copy()
        for lag in range(1, a.shape[0]):
            if t >= lag:
                value -= a[lag] @ y[t - lag]
        for lag in range(1, b.shape[0]):
            if t >= lag:
                value += b[lag] @ u[t - lag]
        y[t] = value
        u[t] = r[t] - gain @ y[t]
    return u, y


@pytest.mark.parametrize("closed", [False, True], ids=["open", "closed"])
def test_mimo_information_weighs_correlated_noise_by_the_inverse_covariance(closed):
    structure = MIMOARX(na=1, nb=1, nk=1, n_outputs=2, n_inputs=2)
    theta = np.array([-0.5, 0.2, 1.0, 0.3, 0.1, -0.6, -0.4, 0.8])
    covariance = np.array([[0.5, 0.3], [0.3, 0.4]])
    rng = np.random.default_rng(5)
    r, lines = multisine(cross_correlated_amplitudes(rng))
    white = np.stack([flat_multisine(rng, 0), flat_multisine(rng, 2)], axis=1)
    e = white @ np.linalg.cholesky(covariance).T
    periods = 2
    r, e = np.tile(r, (periods + 2, 1)), np.tile(e, (periods + 2, 1))
    gain = np.array([[0.3, -0.1], [0.2, 0.25]]) if closed else np.zeros((2, 2))
    u, y = mimo_arx_closed_loop(structure, theta, gain, r, e)
    measured = steady_information(structure, theta, u, y, covariance, periods)
    expected = multivariable_information(
        structure, theta, covariance, 1, lines, controller=gain if closed else None
    )
    assert np.abs(measured - expected).max() < 1e-9 * np.abs(expected).max()
    # Not the same as weighing with the diagonal of Λ only: the cross term matters.
    diagonal = multivariable_information(
        structure, theta, np.diag(np.diag(covariance)), 1, lines, controller=None
    )
    assert np.abs(diagonal - expected).max() > 1e-2 * np.abs(expected).max()


@pytest.mark.parametrize("closed", [None, "tf", "pair"])
@pytest.mark.parametrize("spectrum", ["white", "coloured"])
@pytest.mark.parametrize(
    ("miso", "siso", "theta"),
    [
        (MISOBJ([2], 1, 1, [2], [1]), oed.BJ(2, 1, 1, 2, 1), [1.0, 0.5, 0.3, -0.5, -1.5, 0.7]),
        (MISOOE([2], [2], [1]), oed.OE(2, 2, 1), [1.0, 0.5, -1.2, 0.5]),
        (MISOARX(2, [2], [1]), oed.ARX(2, 2, 1), [-1.2, 0.5, 1.0, 0.3]),
    ],
    ids=["BJ", "OE", "ARX"],
)
def test_one_input_one_output_is_the_siso_information(miso, siso, theta, spectrum, closed):
    controller = {
        None: None,
        "tf": control.tf([0.3, -0.1], [1, -0.5], True),
        "pair": (np.array([0.3, -0.1]), np.array([1.0, -0.5])),  # the same C_id in z⁻¹
    }[closed]
    phi = 2.0 if spectrum == "white" else (lambda omega: 1.0 + 0.8 * np.cos(omega))
    experiment = oed.Experiment(siso, theta, 0.1, 1000, controller_id=controller)
    expected = information_matrix(experiment, phi)
    computed = multivariable_information(miso, theta, 0.1, 1000, phi, controller=controller)
    assert np.abs(computed - expected).max() < 1e-10 * np.abs(expected).max()


def test_information_is_affine_in_the_spectrum_and_the_data_twin_agrees():
    theta = MISO_BJ_THETA
    first = np.array([[1.0, 0.3 + 0.2j], [0.3 - 0.2j, 0.5]])

    def second(omega):
        shape = 1.0 + 0.5 * np.cos(omega)
        return np.einsum("w,ij->wij", shape, np.array([[0.2, 0.0], [0.0, 1.0]]))

    def both(omega):
        return first[None] + second(omega)

    noise_only = multivariable_information(MISO_BJ, theta, 0.2, 500, np.zeros((2, 2)))
    parts = [
        multivariable_information(MISO_BJ, theta, 0.2, 500, spectrum) - noise_only
        for spectrum in (first, second)
    ]
    total = multivariable_information(MISO_BJ, theta, 0.2, 500, both) - noise_only
    assert np.abs(total - parts[0] - parts[1]).max() < 1e-9 * np.abs(total).max()
    rng = np.random.default_rng(0)
    u = rng.standard_normal((300, 2))
    y = rng.standard_normal(300)
    _, psi = MISO_BJ.prediction_error_and_gradient(theta, u, y)
    twin = multivariable_information_from_data(MISO_BJ, theta, u, y, 0.2)
    assert np.allclose(twin, psi[:, 0].T @ psi[:, 0] / 0.2, rtol=1e-12)


OE2 = MISOOE(nb=[2, 1], nf=[1, 1], nk=[1, 2])
OE2_THETA = np.array([1.0, 0.5, 0.8, -0.7, -0.6])


def test_an_unexcited_input_is_named_with_its_directions():
    information = multivariable_information(OE2, OE2_THETA, 0.1, 1000, np.diag([1.0, 0.0]))
    with pytest.raises(NotInformativeError) as caught:
        check_channels_informative(OE2, OE2_THETA, information, input_names=["heater", "valve"])
    message = str(caught.value)
    assert "valve" in message and "heater" not in message
    assert "b1[u2]" in message and "f1[u2]" in message
    directions = caught.value.directions
    assert directions.shape == (5, 2)
    assert np.abs(directions[[0, 1, 3]]).max() < 1e-8  # only b1[u2] and f1[u2] move


def test_one_sinusoid_on_an_input_with_three_parameters_misses_one_direction():
    amplitudes = np.array([[1.0, 0.0], [0.5, 0.0], [0.3, 1.0]])
    omega = np.array([0.3, 1.1, 2.0])
    lines = LineSpectrum.from_amplitudes(omega, amplitudes)
    structure = MISOOE(nb=[1, 2], nf=[1, 1], nk=[1, 1])
    theta = np.array([1.0, 0.5, 0.2, -0.6, -0.4])
    information = multivariable_information(structure, theta, 0.1, 1000, lines)
    with pytest.raises(
        NotInformativeError, match=r"input channel u2 lacks excitation along 1 direction"
    ) as caught:
        check_channels_informative(structure, theta, information)
    assert caught.value.directions.shape[1] == 1
    assert "u1" not in str(caught.value)
    two_lines = LineSpectrum.from_amplitudes(omega, np.abs(amplitudes) + 0.5)
    informative = multivariable_information(structure, theta, 0.1, 1000, two_lines)
    check_channels_informative(structure, theta, informative)


def test_noise_alone_excites_nothing_in_open_loop_and_everything_through_a_controller():
    silent = np.zeros((2, 2))
    open_loop = multivariable_information(OE2, OE2_THETA, 0.1, 1000, silent)
    with pytest.raises(NotInformativeError) as caught:
        check_channels_informative(OE2, OE2_THETA, open_loop)
    assert caught.value.directions.shape[1] == OE2.n_params
    message = str(caught.value)
    assert "input channel u1 lacks excitation along 3 direction(s)" in message
    assert "input channel u2 lacks excitation along 2 direction(s)" in message
    # In closed loop the noise reaches both inputs through C_id: as for SISO OE
    # (Bombois (2013) §11.2), no excitation is needed.
    closed_loop = multivariable_information(
        OE2, OE2_THETA, 0.1, 1000, silent, controller=controller_response
    )
    check_channels_informative(OE2, OE2_THETA, closed_loop)
