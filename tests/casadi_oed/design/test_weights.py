"""A weight given as a complex frequency response means its modulus |W(e^{jω})|.

Everywhere a weight (or a frequency-wise bound) can arrive as complex values — the
design constraints, the performance measures, the worst case over an ellipsoid and
the admissible set of a diagnosis — a complex W gives the answer of |W|, with no
``ComplexWarning`` (which would mean the imaginary part had been dropped).
"""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.design import WeightedVarianceConstraint
from casadi_oed.diagnosis import AdmissibleSet
from casadi_oed.measures import weight_response
from casadi_oed.robustness import worst_case_performance

OMEGA = np.linspace(0.05, 3.0, 12)
#: The frequency response of a first-order filter: complex, |W| between 0.6 and 3.3.
FILTER = control.tf([1.0, 0.5], [1.0, -0.7], True)
COMPLEX_W = weight_response(FILTER, OMEGA)


@pytest.fixture
def no_complex_warning():
    """Turn a ComplexWarning (an imaginary part discarded) into a failure."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", np.exceptions.ComplexWarning)
        yield


def _variance_design(weight):
    structure, theta = oed.OE(1, 1), np.array([0.5, -0.7])
    return oed.least_costly_design(
        oed.Experiment(structure, theta, 0.1, 500, setting="open"),
        [WeightedVarianceConstraint(weight, 0.3, OMEGA)],
        spectrum=oed.MASpectrum(3),
        cost=oed.ExcitationCost.input_power(),
    )


def test_the_weight_values_are_really_complex():
    assert np.abs(COMPLEX_W.imag).max() > 0.3
    assert np.ptp(np.abs(COMPLEX_W)) > 1.0


def test_complex_weight_values_give_the_design_of_their_modulus(no_complex_warning):
    complex_design = _variance_design(COMPLEX_W)
    modulus_design = _variance_design(np.abs(COMPLEX_W))
    assert complex_design.passed and modulus_design.passed
    np.testing.assert_allclose(
        complex_design.spectrum.coefficients, modulus_design.spectrum.coefficients, rtol=1e-9
    )
    # The real part alone (what a silent cast keeps) asks for a different experiment.
    real_design = _variance_design(np.abs(COMPLEX_W.real))
    assert abs(real_design.cost - modulus_design.cost) > 1e-3 * modulus_design.cost


def test_a_complex_callable_weight_and_a_complex_bound_mean_their_modulus(no_complex_warning):
    constraint = WeightedVarianceConstraint(
        lambda omega: weight_response(FILTER, omega), 0.3 * np.exp(1j * OMEGA), OMEGA
    )
    weight, gamma = constraint._functions()
    fine = np.linspace(0.05, 3.0, 37)
    np.testing.assert_allclose(weight.on(fine), np.abs(weight_response(FILTER, fine)))
    np.testing.assert_allclose(gamma.on(OMEGA), np.full(OMEGA.size, 0.3))


def test_complex_measure_weights_give_the_bound_of_their_modulus(no_complex_warning):
    structure, theta = oed.OE(1, 1), np.array([0.5, -0.7])
    information = np.diag([2000.0, 3000.0])
    region = oed.UncertaintyRegion(oed.Ellipsoid(theta, information, 5.99), structure)
    bounds = {}
    for name, weight in (("complex", COMPLEX_W), ("modulus", np.abs(COMPLEX_W))):
        measure = oed.Sensitivity(weight=weight)
        bounds[name] = worst_case_performance(region, 0.4, OMEGA, measure=measure).value
        plant, _ = structure.freqresp(theta, OMEGA)
        bounds[name + " nominal"] = measure.evaluate(plant, 0.4, OMEGA)
    np.testing.assert_allclose(bounds["complex"], bounds["modulus"], rtol=1e-9)
    np.testing.assert_allclose(bounds["complex nominal"], bounds["modulus nominal"], rtol=1e-12)
    assert np.all(bounds["complex"] >= bounds["complex nominal"] * (1 - 1e-9))


def test_complex_four_block_weights_give_the_admissible_set_of_their_modulus(
    no_complex_warning,
):
    structure, theta = oed.OE(1, 1), np.array([0.5, -0.7])
    sets = [
        AdmissibleSet(
            structure,
            0.4,
            oed.FourBlock(left=(w, w), right=(1.0, 1.0)),
            omega=OMEGA,
            threshold=20.0,
        )
        for w in (0.3 * COMPLEX_W, 0.3 * np.abs(COMPLEX_W))
    ]
    np.testing.assert_allclose(sets[0].lower_bound(), sets[1].lower_bound(), rtol=1e-12)
    np.testing.assert_allclose(
        sets[0].performance_curve(theta), sets[1].performance_curve(theta), rtol=1e-12
    )
