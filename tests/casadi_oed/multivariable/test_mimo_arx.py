"""MIMOARX: the θ layout, the predictor and its exact gradients, simulation and saving."""

from __future__ import annotations

import control
import numpy as np
import pytest

from casadi_oed.models import model_from_dict
from casadi_oed.multivariable import MIMOARX, MultivariableStructure
from tests.casadi_oed.multivariable import _systems as system

# Per-channel orders as MATLAB's arx(data, [na nb nk]): p = 2 outputs, m = 2 inputs.
MIXED = MIMOARX([[2, 1], [0, 1]], [[1, 2], [0, 1]], [[1, 0], [2, 1]])


def test_theta_layout_follows_the_documented_order():
    assert MIXED.parameter_names == [
        "a(1,1)_1", "a(1,1)_2", "a(1,2)_1", "b(1,1)_1", "b(1,2)_1", "b(1,2)_2",
        "a(2,2)_1", "b(2,2)_1",
    ]  # fmt: skip
    assert (MIXED.n_outputs, MIXED.n_inputs, MIXED.n_params) == (2, 2, 8)
    # b(1,2) has nk = 0 and two coefficients: lags 0 and 1; a(1,1) reaches lag 2.
    assert MIXED.longest_lag == 2
    theta = np.arange(1.0, 9.0)
    a, b = MIXED.matrix_polynomials(theta)
    assert np.array_equal(a[0], np.eye(2))
    assert (a[1, 0, 0], a[2, 0, 0], a[1, 0, 1], a[1, 1, 1]) == (1.0, 2.0, 3.0, 7.0)
    assert a[1, 1, 0] == 0.0 and a[2, 0, 1] == 0.0
    assert (b[1, 0, 0], b[0, 0, 1], b[1, 0, 1], b[1, 1, 1]) == (4.0, 5.0, 6.0, 8.0)
    assert np.count_nonzero(b) == 4


def test_scalar_orders_give_a_full_or_a_diagonal_a():
    full = MIMOARX(2, 1, n_outputs=2, n_inputs=3)
    assert full.na.tolist() == [[2, 2], [2, 2]] and full.nb.shape == (2, 3)
    diagonal = MIMOARX(2, 1, n_outputs=2, n_inputs=3, diagonal=True)
    assert diagonal.na.tolist() == [[2, 0], [0, 2]]
    assert diagonal.n_params == full.n_params - 4


def test_prediction_error_gradient_is_exact():
    rng = np.random.default_rng(0)
    theta = 0.2 * rng.standard_normal(MIXED.n_params)
    u, y = rng.standard_normal((200, 2)), rng.standard_normal((200, 2))
    eps, psi = MIXED.prediction_error_and_gradient(theta, u, y)
    assert psi.shape == (200, 2, 8)
    # ε is affine in θ for ARX: a difference quotient of any step is exact up to rounding.
    for k in range(MIXED.n_params):
        step = np.eye(MIXED.n_params)[k]
        moved = MIXED.prediction_error(theta + step, u, y)
        assert np.allclose(eps - moved, psi[:, :, k], atol=1e-12)
    assert np.allclose(eps, MIXED.prediction_error(theta, u, y))


@pytest.mark.parametrize("structure", [MIXED, MIMOARX(2, 2, 1, n_outputs=2, n_inputs=3)])
def test_frequency_gradients_match_central_differences(structure):
    rng = np.random.default_rng(1)
    theta = 0.2 * rng.standard_normal(structure.n_params)
    omega = np.linspace(0.05, 3.0, 9)
    d_g, d_h = structure.gradients(theta, omega)
    h = 1e-6
    for k in range(structure.n_params):
        step = h * np.eye(structure.n_params)[k]
        g_plus, h_plus = structure.freqresp(theta + step, omega)
        g_minus, h_minus = structure.freqresp(theta - step, omega)
        assert np.allclose((g_plus - g_minus) / (2 * h), d_g[k], atol=1e-8)
        assert np.allclose((h_plus - h_minus) / (2 * h), d_h[k], atol=1e-8)


@pytest.mark.parametrize("diagonal", [False, True])
def test_simulation_is_the_frequency_response(diagonal):
    """The impulse responses of simulate (a recursion, or lfilter when A is diagonal) have
    the DFT G(e^{jω}) on the DFT grid (the responses decay far below 1e-12 in 2048 samples)."""
    structure = MIMOARX(2, 2, 1, n_outputs=2, n_inputs=2, diagonal=diagonal)
    theta = 0.25 * np.random.default_rng(2).standard_normal(structure.n_params)
    n = 2048
    omega = 2 * np.pi * np.arange(8) / n
    response = structure.freqresp(theta, omega)[0]
    for j in range(2):
        impulse = np.zeros((n, 2))
        impulse[0, j] = 1.0
        spectrum = np.fft.fft(structure.simulate(theta, impulse), axis=0)[:8]
        assert np.allclose(spectrum, response[:, :, j], atol=1e-12)


def test_true_model_predicts_up_to_the_noise():
    """On closed-loop data simulated without MIMOARX, ε(θ0) is the noise realisation."""
    rng = np.random.default_rng(3)
    e = system.noise(1, 300, rng)
    u, y, _ = system.closed_loop(1, 300, rng, e)
    assert np.allclose(system.STRUCTURE.prediction_error(system.THETA0, u[0], y[0]), e[0])
    free = system.STRUCTURE.simulate(system.THETA0, u[0])
    assert np.allclose(system.STRUCTURE.prediction_error(system.THETA0, u[0], free), 0.0)


def test_description_round_trips_and_defines_equality():
    copy = model_from_dict(MIXED.to_dict())
    assert isinstance(copy, MultivariableStructure) and copy == MIXED
    assert hash(copy) == hash(MIXED)
    assert copy != MIMOARX(1, 1, 1, n_outputs=2, n_inputs=2)
    assert repr(copy) == repr(MIXED)


def test_closed_loop_simulator_agrees_with_python_control():
    """The test's own closed-loop recursion (u = r − C_id y) against python-control's
    feedback interconnection, noise-free; the loop is stable."""
    rng = np.random.default_rng(4)
    u, y, r = system.closed_loop(1, 200, rng, np.zeros((1, 200, 2)))
    loop = control.feedback(system.plant(), system.CONTROLLER)
    assert np.max(np.abs(loop.poles())) < 1.0
    response = control.forced_response(loop, U=r[0].T)
    assert np.allclose(response.outputs.T, y[0], atol=1e-12)
    assert np.allclose(system.STRUCTURE.simulate(system.THETA0, u[0]), y[0], atol=1e-12)
