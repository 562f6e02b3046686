"""Model structures: frequency responses, AD gradients, ψ, interchange with control."""

import control
import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from tests.structure_examples import EXAMPLES

OMEGA = np.linspace(0.0, np.pi, 37)


def reference_response(structure, theta, omega):
    """G and H evaluated directly from the polynomials (independent of CasADi)."""
    p = structure.polynomials(theta)
    z_inv = np.exp(-1j * omega)

    def ev(c):
        return np.polyval(np.asarray(c)[::-1], z_inv)

    return ev(p["b"]) / (ev(p["a"]) * ev(p["f"])), ev(p["c"]) / (ev(p["a"]) * ev(p["d"]))


@pytest.mark.parametrize("name", EXAMPLES)
def test_freqresp_matches_polynomial_evaluation(name):
    structure, theta = EXAMPLES[name]
    g, h = structure.freqresp(theta, OMEGA)
    g_ref, h_ref = reference_response(structure, theta, OMEGA)
    np.testing.assert_allclose(g, g_ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(h, h_ref, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("name", EXAMPLES)
def test_gradients_match_central_differences(name):
    structure, theta = EXAMPLES[name]
    theta = np.asarray(theta, float)
    dg, dh = structure.gradients(theta, OMEGA)
    step = 1e-6
    for i in range(theta.size):
        delta = np.zeros_like(theta)
        delta[i] = step
        g_plus, h_plus = reference_response(structure, theta + delta, OMEGA)
        g_minus, h_minus = reference_response(structure, theta - delta, OMEGA)
        # Central differences are accurate to O(step²) ~ 1e-12 times the curvature.
        np.testing.assert_allclose(dg[:, i], (g_plus - g_minus) / (2 * step), atol=1e-7)
        np.testing.assert_allclose(dh[:, i], (h_plus - h_minus) / (2 * step), atol=1e-7)


@pytest.mark.parametrize("name", EXAMPLES)
def test_psi_is_minus_the_derivative_of_the_prediction_error(name):
    structure, theta = EXAMPLES[name]
    theta = np.asarray(theta, float)
    rng = np.random.default_rng(0)
    u, y = rng.standard_normal(400), rng.standard_normal(400)
    eps, psi = structure.prediction_error_and_gradient(theta, u, y)
    step = 1e-6
    for i in range(theta.size):
        delta = np.zeros_like(theta)
        delta[i] = step
        numeric = (
            structure.prediction_error(theta + delta, u, y)
            - structure.prediction_error(theta - delta, u, y)
        ) / (2 * step)
        np.testing.assert_allclose(psi[:, i], -numeric, atol=1e-6)
    np.testing.assert_allclose(eps, structure.prediction_error(theta, u, y))


@pytest.mark.parametrize("name", EXAMPLES)
def test_prediction_error_of_true_system_is_the_noise(name):
    structure, theta = EXAMPLES[name]
    plant = oed.Plant(structure, theta, 0.3)
    rng = np.random.default_rng(1)
    data = oed.simulate(plant, rng.standard_normal(500), rng=rng)
    np.testing.assert_allclose(
        structure.prediction_error(theta, data.u, data.y), data.noise, atol=1e-12
    )


@pytest.mark.parametrize("name", EXAMPLES)
def test_transfer_function_round_trip(name):
    structure, theta = EXAMPLES[name]
    plant_tf, noise_tf = structure.transfer_functions(theta)
    assert plant_tf.dt is True or plant_tf.dt == 1
    g, h = structure.freqresp(theta, OMEGA)
    np.testing.assert_allclose(plant_tf(np.exp(1j * OMEGA)), g, atol=1e-12)
    np.testing.assert_allclose(noise_tf(np.exp(1j * OMEGA)), h, atol=1e-12)
    noise = None if name in ("OE", "FIR") else noise_tf
    np.testing.assert_allclose(
        structure.theta_from_transfer_functions(plant_tf, noise), theta, atol=1e-12
    )


def test_plant_fraction_reproduces_g():
    for name in ("ARX", "OE", "BJ", "FIR", "ARMAX"):
        structure, theta = EXAMPLES[name]
        numerator, denominator = structure.plant_fraction(OMEGA)
        g, _ = structure.freqresp(theta, OMEGA)
        np.testing.assert_allclose(numerator @ theta / (1 + denominator @ theta), g, atol=1e-13)


def test_parameter_order_follows_idpoly():
    assert oed.BJ(nb=2, nc=1, nd=1, nf=2, nk=3).parameter_names == [
        "b1",
        "b2",
        "c1",
        "d1",
        "f1",
        "f2",
    ]
    structure = oed.ARX(na=1, nb=2, nk=3)
    p = structure.polynomials([0.5, 2.0, 3.0])
    np.testing.assert_array_equal(p["b"], [0, 0, 0, 2.0, 3.0])
    np.testing.assert_array_equal(p["a"], [1.0, 0.5])


def test_structure_dict_round_trip_and_equality():
    for structure, _ in EXAMPLES.values():
        assert oed.structure_from_dict(structure.to_dict()) == structure
    assert oed.OE(1, 1) != oed.OE(1, 2)


def test_long_records_of_a_million_samples():
    # On 10^6 samples the prediction error of the true BJ system is still exactly the
    # noise (no drift from the recursive filters) and ψ is finite throughout.
    structure, theta = EXAMPLES["BJ"]
    rng = np.random.default_rng(2)
    data = oed.simulate(oed.Plant(structure, theta, 1.0), rng.standard_normal(10**6), rng=rng)
    eps, psi = structure.prediction_error_and_gradient(theta, data.u, data.y)
    np.testing.assert_allclose(eps, data.noise, atol=1e-9)
    assert psi.shape == (10**6, 6) and np.all(np.isfinite(psi))


def test_bad_orders_and_theta_are_rejected():
    with pytest.raises(InputError, match="nb"):
        oed.OE(nb=0, nf=1)
    with pytest.raises(InputError, match="nk"):
        oed.ARX(na=1, nb=1, nk=-1)
    with pytest.raises(InputTypeError, match="na"):
        oed.ARX(na=1.5, nb=1)
    with pytest.raises(DimensionError, match="4 entries"):
        oed.OE(2, 2).freqresp([1.0, 2.0], OMEGA)
    with pytest.raises(InputError, match="NaN"):
        oed.OE(1, 1).freqresp([1.0, np.nan], OMEGA)


def test_controller_conversion_from_z_to_z_inverse():
    # C(z) = (2z - 1)/(z - 0.5) = (2 - z⁻¹)/(1 - 0.5 z⁻¹)
    from casadi_oed.polynomials import tf_to_polynomials

    numerator, denominator = tf_to_polynomials(control.tf([2, -1], [1, -0.5], True))
    np.testing.assert_allclose(numerator, [2, -1])
    np.testing.assert_allclose(denominator, [1, -0.5])
    # strictly proper 1/(z - 0.5) = z⁻¹/(1 - 0.5 z⁻¹)
    numerator, _ = tf_to_polynomials(control.tf([1], [1, -0.5], True))
    np.testing.assert_allclose(numerator, [0, 1])
    with pytest.raises(InputError, match="discrete"):
        tf_to_polynomials(control.tf([1], [1, 1]), "controller")
