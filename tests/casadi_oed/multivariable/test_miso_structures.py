"""MISO polynomial structures: θ layout, exact ε/ψ/G/H gradients, the SISO special case.

The one-input structures perform the operations of the SISO structures in the
same order, so their ε and ψ are bit-for-bit those of casadi_oed.structures and
an estimate through :func:`casadi_oed.identify` reproduces the SISO estimate
(θ̂ and P_θ to 1e-10, relative). With two inputs, ψ = −∂ε/∂θ and ∂G/∂θ, ∂H/∂θ
are checked against central differences (step 1e-6: truncation ~1e-12,
rounding ~1e-10 of the values; asserted 1e-7 relative).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.identifiability import steady_state_start
from casadi_oed.models import model_from_dict
from casadi_oed.multivariable.miso import (
    MISOARMAX,
    MISOARX,
    MISOBJ,
    MISOOE,
    MISOPolynomial,
)

SISO_PAIRS = [
    (MISOBJ([2], 1, 1, [2], [1]), oed.BJ(2, 1, 1, 2, 1), [1.0, 0.5, 0.3, -0.5, -1.5, 0.7]),
    (MISOOE([2], [2], [1]), oed.OE(2, 2, 1), [1.0, 0.5, -1.2, 0.5]),
    (MISOOE([2], [1], [0]), oed.OE(2, 1, 0), [1.0, 0.5, -0.6]),
    (MISOARX(2, [2], [1]), oed.ARX(2, 2, 1), [-1.2, 0.5, 1.0, 0.3]),
    (MISOARMAX(1, [1], 1, [2]), oed.ARMAX(1, 1, 1, 2), [-0.7, 1.0, 0.4]),
]
SISO_IDS = ["BJ", "OE", "OE-nk0", "ARX", "ARMAX"]

TWO_INPUTS = [
    (MISOBJ([2, 1], 1, 2, [1, 2], [1, 0]), [1.0, 0.5, 0.7, 0.3, -0.5, 0.2, -0.6, -1.2, 0.5]),
    (MISOARMAX(2, [1, 2], 1, [2, 1]), [-1.2, 0.5, 1.0, 0.3, -0.2, 0.4]),
    (MISOOE([1, 1], [2, 1], [1, 3]), [1.0, 0.6, -1.2, 0.5, -0.7]),
    (
        MISOPolynomial(na=1, nb=[1, 1], nc=1, nd=1, nf=[1, 0], nk=[1, 1]),
        [-0.5, 1.0, 0.3, 0.4, -0.3, -0.6],
    ),
]
TWO_IDS = ["BJ", "ARMAX", "OE", "general"]


@pytest.mark.parametrize(("miso", "siso", "theta"), SISO_PAIRS, ids=SISO_IDS)
def test_one_input_gives_the_siso_errors_gradients_and_start_bit_for_bit(miso, siso, theta):
    rng = np.random.default_rng(1)
    u, y = rng.standard_normal(400), rng.standard_normal(400)
    eps, psi = miso.prediction_error_and_gradient(theta, u, y)
    siso_eps, siso_psi = siso.prediction_error_and_gradient(theta, u, y)
    assert eps.shape == (400, 1) and psi.shape == (400, 1, siso.n_params)
    assert np.array_equal(eps[:, 0], siso_eps) and np.array_equal(psi[:, 0], siso_psi)
    assert np.array_equal(miso.prediction_error(theta, u, y)[:, 0], siso_eps)
    assert np.array_equal(miso.initial_theta(u, y), oed.initialisation.initial_estimate(siso, u, y))
    omega = np.linspace(0.0, np.pi, 9)
    g, h = miso.freqresp(theta, omega)
    dg, dh = miso.gradients(theta, omega)
    siso_g, siso_h = siso.freqresp(theta, omega)
    siso_dg, siso_dh = siso.gradients(theta, omega)
    assert np.allclose(g[:, 0, 0], siso_g, rtol=1e-12) and np.allclose(
        h[:, 0, 0], siso_h, rtol=1e-12
    )
    assert np.allclose(dg[:, :, 0, 0].T, siso_dg, rtol=1e-12, atol=1e-13)
    assert np.allclose(dh[:, :, 0, 0].T, siso_dh, rtol=1e-12, atol=1e-13)
    assert miso.transient_length(theta) == steady_state_start(siso, theta)
    assert miso.parameter_names == [
        name + "[u1]" if name[0] in "bf" else name for name in siso.parameter_names
    ]


@pytest.mark.parametrize(("miso", "siso", "theta"), SISO_PAIRS[:4], ids=SISO_IDS[:4])
def test_the_siso_special_case_reproduces_the_siso_estimate(miso, siso, theta):
    rng = np.random.default_rng(7)
    data = oed.simulate(oed.Plant(siso, theta, 0.1), rng.standard_normal(1500), rng=rng)
    expected = oed.identify(siso, data)
    estimate = oed.identify(miso, data)
    assert np.abs(estimate.theta - expected.theta).max() <= 1e-10 * np.abs(expected.theta).max()
    spread = np.abs(expected.covariance).max()
    assert np.abs(estimate.covariance - expected.covariance).max() <= 1e-10 * spread
    assert estimate.noise_covariance[0, 0] == pytest.approx(expected.noise_variance, rel=1e-10)


def central_differences(function, theta, step=1e-6):
    theta = np.asarray(theta, dtype=float)
    columns = []
    for k in range(theta.size):
        up, down = theta.copy(), theta.copy()
        up[k] += step
        down[k] -= step
        columns.append((function(up) - function(down)) / (2 * step))
    return np.stack(columns, axis=-1)


@pytest.mark.parametrize(("structure", "theta"), TWO_INPUTS, ids=TWO_IDS)
def test_two_input_gradients_are_the_derivatives(structure, theta):
    rng = np.random.default_rng(2)
    u, y = rng.standard_normal((300, 2)), rng.standard_normal(300)
    _, psi = structure.prediction_error_and_gradient(theta, u, y)
    numeric = -central_differences(lambda t: structure.prediction_error(t, u, y), theta)
    assert np.abs(psi - numeric).max() < 1e-7 * np.abs(psi).max()
    omega = np.linspace(0.01, 3.1, 7)
    dg, dh = structure.gradients(theta, omega)
    numeric_g = central_differences(lambda t: structure.freqresp(t, omega)[0], theta)
    numeric_h = central_differences(lambda t: structure.freqresp(t, omega)[1], theta)
    assert np.abs(dg - np.moveaxis(numeric_g, -1, 0)).max() < 1e-7 * np.abs(dg).max()
    assert np.abs(dh - np.moveaxis(numeric_h, -1, 0)).max() < 1e-7 * max(np.abs(dh).max(), 1)


@pytest.mark.parametrize(("structure", "theta"), TWO_INPUTS, ids=TWO_IDS)
def test_simulation_and_frequency_response_are_one_model(structure, theta):
    """y = Σ G_i u_i gives ε = H⁻¹(y − G u) = 0, and G is the DFT of the impulse response."""
    rng = np.random.default_rng(4)
    u = rng.standard_normal((200, 2))
    assert np.abs(structure.prediction_error(theta, u, structure.simulate(theta, u))).max() < 1e-12
    length = 2048
    omega = 2 * np.pi * np.arange(5) / length
    g, _ = structure.freqresp(theta, omega)
    for i in range(2):
        impulse = np.zeros((length, 2))
        impulse[0, i] = 1.0
        response = structure.simulate(theta, impulse)[:, 0]
        dft = np.exp(-1j * np.outer(omega, np.arange(length))) @ response
        assert np.allclose(dft, g[:, 0, i], atol=1e-10)


def test_each_input_has_its_own_delay_and_coefficients():
    structure = MISOOE(nb=[2, 1], nf=[1, 1], nk=[1, 3])
    theta = structure.theta_from_polynomials(
        b=[[0, 1.0, 0.5], [0, 0, 0, 2.0]], f=[[1, -0.5], [1, 0.2]]
    )
    assert structure.parameter_names == ["b1[u1]", "b2[u1]", "b1[u2]", "f1[u1]", "f1[u2]"]
    assert np.array_equal(theta, [1.0, 0.5, 2.0, -0.5, 0.2])
    for i, (delay, first) in enumerate([(1, 1.0), (3, 2.0)]):
        impulse = np.zeros((8, 2))
        impulse[0, i] = 1.0
        response = structure.simulate(theta, impulse)[:, 0]
        assert np.flatnonzero(response)[0] == delay and response[delay] == first
    assert structure.longest_lag == 4
    polys = structure.polynomials(theta)
    assert np.array_equal(structure.theta_from_polynomials(b=polys["b"], f=polys["f"]), theta)


def test_theta_layout_follows_idpoly():
    structure = MISOBJ(nb=[1, 2], nc=1, nd=2, nf=[2, 1], nk=[0, 1])
    assert structure.parameter_names == [
        "b1[u1]", "b1[u2]", "b2[u2]", "c1", "d1", "d2", "f1[u1]", "f2[u1]", "f1[u2]",
    ]  # fmt: skip
    assert structure.input_of_parameter() == [0, 1, 1, None, None, None, 0, 0, 1]


@pytest.mark.parametrize(("structure", "theta"), TWO_INPUTS, ids=TWO_IDS)
def test_scaling_channels_rescales_theta(structure, theta):
    rng = np.random.default_rng(6)
    u, y = rng.standard_normal((100, 2)), rng.standard_normal(100)
    s_u, s_y = np.array([4.0, 0.25]), np.array([8.0])
    scaled = np.asarray(theta) / structure.theta_scale(s_u, s_y)
    eps = structure.prediction_error(theta, u, y)
    assert np.allclose(structure.prediction_error(scaled, u / s_u, y / s_y[0]), eps / s_y[0])


@pytest.mark.parametrize(("structure", "theta"), TWO_INPUTS, ids=TWO_IDS)
def test_json_description_rebuilds_the_structure(structure, theta):
    import json

    rebuilt = model_from_dict(json.loads(json.dumps(structure.to_dict())))
    assert rebuilt == structure and type(rebuilt) is type(structure)
    assert repr(rebuilt) == repr(structure)


def test_the_linear_start_is_close_on_long_low_noise_records():
    rng = np.random.default_rng(8)
    n = 5000
    u = rng.standard_normal((n, 2))
    for structure, theta in TWO_INPUTS[:3]:  # the named structures (not A and F together)
        polys = structure.polynomials(theta)
        noise = lfilter(polys["c"], np.convolve(polys["a"], polys["d"]), rng.standard_normal(n))
        y = structure.simulate(theta, u)[:, 0] + 0.05 * noise
        start = structure.initial_theta(u, y)
        assert structure.predictor_is_stable(start)
        plant = [i for i, name in enumerate(structure.parameter_names) if name[0] in "abf"]
        assert np.abs(start[plant] - np.asarray(theta)[plant]).max() < 0.05, structure


def test_a_miso_estimate_predicts_as_the_siso_one_and_survives_a_file(tmp_path):
    miso, siso, theta = SISO_PAIRS[0]
    rng = np.random.default_rng(9)
    data = oed.simulate(oed.Plant(siso, theta, 0.1), rng.standard_normal(600), rng=rng)
    estimate, expected = oed.identify(miso, data), oed.identify(siso, data)
    for horizon, siso_horizon in [(None, np.inf), (1, 1), (3, 3)]:
        predicted = estimate.predict(data, horizon)[:, 0]
        reference = oed.predict(expected, data, siso_horizon)
        assert np.abs(predicted - reference).max() < 1e-9 * np.abs(reference).max()
    loaded = type(estimate).load(estimate.save(tmp_path / "miso.json"))
    assert loaded.structure == miso and np.array_equal(loaded.theta, estimate.theta)
    assert np.array_equal(loaded.covariance, estimate.covariance)
