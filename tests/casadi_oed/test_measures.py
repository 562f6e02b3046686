"""Tests of casadi_oed.measures: the quadratic-ratio form (∗) against direct formulas.

Each measure's rows are checked against its direct formula evaluated on
``structure.freqresp`` (CasADi), a path that shares nothing with
``plant_fraction`` or the rows; the four-block rank-one form against a full SVD.
"""

from __future__ import annotations

import json

import control
import numpy as np
import pytest

from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.measures import (
    ComplementarySensitivity,
    ControlSensitivity,
    FourBlock,
    ProcessSensitivity,
    QuadraticRatio,
    RelativeModelError,
    Sensitivity,
    weight_response,
)
from casadi_oed.polynomials import controller_response
from casadi_oed.structures import ARX, BJ, OE

OMEGA = np.linspace(0.01, 3.1, 23)
STRUCTURES = [
    (OE(nb=2, nf=2, nk=1), np.array([0.5, 0.2, -1.2, 0.5])),
    (ARX(na=2, nb=2, nk=0), np.array([-1.1, 0.4, 0.3, 0.2])),
    (BJ(nb=1, nc=1, nd=1, nf=1, nk=2), np.array([0.8, 0.3, -0.5, -0.6])),
]
CONTROLLER = control.tf([0.4, -0.3], [1.0, -0.5], True)
WEIGHT = control.tf([0.5, 0.1], [1.0, -0.8], True)


def _measures():
    return [
        Sensitivity(WEIGHT),
        ComplementarySensitivity(2.0),
        ProcessSensitivity(WEIGHT),
        ControlSensitivity(0.5 + 0.5j),
        FourBlock(left=(WEIGHT, 0.7), right=(1.3, WEIGHT)),
        FourBlock(),
        RelativeModelError(WEIGHT),
    ]


def _ratio(measure, structure, theta_hat, controller=CONTROLLER):
    fraction = structure.plant_fraction(OMEGA)
    nominal, _ = structure.freqresp(theta_hat, OMEGA)
    return measure.ratio(OMEGA, controller, fraction, nominal=nominal)


@pytest.mark.parametrize("measure", _measures(), ids=lambda m: type(m).__name__)
@pytest.mark.parametrize("structure, theta_hat", STRUCTURES, ids=lambda s: repr(s)[:12])
def test_ratio_matches_direct_formula(measure, structure, theta_hat):
    """J(θ) from the rows (∗) equals the direct formula on freqresp at random θ.

    Both are double-precision evaluations of the same rational function, so they
    agree to a few ulps relative (1e-10 allows for the conditioning of 1 + GC).
    """
    rng = np.random.default_rng(3)
    ratio = _ratio(measure, structure, theta_hat)
    nominal, _ = structure.freqresp(theta_hat, OMEGA)
    for _ in range(4):
        theta = theta_hat + 0.1 * rng.standard_normal(theta_hat.size)
        plant, _ = structure.freqresp(theta, OMEGA)
        if isinstance(measure, RelativeModelError):
            direct = measure.evaluate(plant, CONTROLLER, OMEGA, nominal=nominal)
        else:
            direct = measure.evaluate(plant, CONTROLLER, OMEGA)
        np.testing.assert_allclose(ratio.evaluate(theta), direct, rtol=1e-10)


@pytest.mark.parametrize("measure", _measures(), ids=lambda m: type(m).__name__)
def test_quadratic_forms_and_constraint_matrix(measure):
    """N, D reproduce J² and θ̃ᵀ(N − ζD)θ̃ ≤ 0 ⇔ J² ≤ ζ (the form (6.17) is built on)."""
    structure, theta_hat = STRUCTURES[0]
    ratio = _ratio(measure, structure, theta_hat)
    numerator, denominator = ratio.forms()
    assert np.allclose(numerator, numerator.transpose(0, 2, 1))
    assert np.all(np.linalg.eigvalsh(numerator) > -1e-12 * np.abs(numerator).max())
    assert np.all(np.linalg.matrix_rank(denominator, tol=1e-12) <= 2)  # |complex row|²
    rng = np.random.default_rng(4)
    for _ in range(5):
        theta = theta_hat + 0.2 * rng.standard_normal(theta_hat.size)
        tilde = np.r_[theta, 1.0]
        j2 = ratio.evaluate(theta) ** 2
        np.testing.assert_allclose(
            np.einsum("i,nij,j->n", tilde, numerator, tilde)
            / np.einsum("i,nij,j->n", tilde, denominator, tilde),
            j2,
            rtol=1e-10,
        )
        for factor in (0.9, 1.1):
            zeta = factor * j2
            form = np.einsum("i,nij,j->n", tilde, ratio.constraint_matrix(zeta), tilde)
            assert np.all((form <= 0) == (factor > 1))


def test_four_block_is_rank_one_and_sigma_max():
    """σ_max of the full 2×2 matrix (6.11) equals ‖W_l[G;1]‖‖[C 1]W_r‖/|1+GC| (6.12)."""
    measure = FourBlock(left=(WEIGHT, 0.7), right=(1.3, WEIGHT))
    structure, theta = STRUCTURES[0]
    plant, _ = structure.freqresp(theta, OMEGA)
    c = controller_response(CONTROLLER, OMEGA)
    c = c[0] / c[1]
    wl1, wr2 = weight_response(WEIGHT, OMEGA), weight_response(WEIGHT, OMEGA)
    closed = (
        np.sqrt(np.abs(wl1 * plant) ** 2 + 0.49)
        * np.sqrt(np.abs(1.3 * c) ** 2 + np.abs(wr2) ** 2)
        / np.abs(1 + plant * c)
    )
    np.testing.assert_allclose(measure.evaluate(plant, CONTROLLER, OMEGA), closed, rtol=1e-12)
    # The default (unit weights) bounds each of the four closed-loop functions.
    default = FourBlock().evaluate(plant, CONTROLLER, OMEGA)
    for scalar in (Sensitivity(), ComplementarySensitivity(), ProcessSensitivity()):
        assert np.all(scalar.evaluate(plant, CONTROLLER, OMEGA) <= default * (1 + 1e-12))


def test_integrating_controller_is_finite_at_zero_frequency():
    """With C = 1/(1 − z⁻¹) the rows use C_den, so |S| = 0 and |T| = 1 at ω = 0."""
    structure, theta = STRUCTURES[0]
    integrator = control.tf([0.1, 0.0], [1.0, -1.0], True)
    omega = np.array([0.0, 0.5])
    fraction = structure.plant_fraction(omega)
    s = Sensitivity().ratio(omega, integrator, fraction).evaluate(theta)
    t = ComplementarySensitivity().ratio(omega, integrator, fraction).evaluate(theta)
    assert s[0] == pytest.approx(0.0, abs=1e-15)
    assert t[0] == pytest.approx(1.0, rel=1e-14)
    plant, _ = structure.freqresp(theta, omega[1:])
    direct = Sensitivity().evaluate(plant, integrator, omega[1:])
    np.testing.assert_allclose(s[1:], direct, rtol=1e-12)


def test_relative_model_error_reference_and_nominal():
    """G0 defaults to the nominal response; a given reference replaces it; J(θ̂) = 0."""
    structure, theta = STRUCTURES[0]
    fraction = structure.plant_fraction(OMEGA)
    nominal, _ = structure.freqresp(theta, OMEGA)
    ratio = RelativeModelError(2.0).ratio(OMEGA, CONTROLLER, fraction, nominal=nominal)
    assert np.max(ratio.evaluate(theta)) < 1e-14
    g0_tf = structure.transfer_functions(theta)[0]
    given = RelativeModelError(2.0, reference=g0_tf).ratio(OMEGA, CONTROLLER, fraction)
    np.testing.assert_allclose(given.numerator, ratio.numerator, atol=1e-12)
    with pytest.raises(InputError, match="nominal"):
        RelativeModelError().ratio(OMEGA, CONTROLLER, fraction)


def test_weight_forms_are_equivalent():
    """A TransferFunction, its (num, den) pair in z⁻¹ and its values give the same rows."""
    structure, _theta = STRUCTURES[1]
    fraction = structure.plant_fraction(OMEGA)
    values = np.asarray(control.frequency_response(WEIGHT, OMEGA).complex).ravel()
    rows = [
        Sensitivity(w).ratio(OMEGA, CONTROLLER, fraction).numerator
        for w in (WEIGHT, ([0.5, 0.1], [1.0, -0.8]), values, list(values))
    ]
    for other in rows[1:]:
        np.testing.assert_allclose(other, rows[0], rtol=1e-12)


def test_bad_weights_and_arguments():
    """Weights of the wrong shape or type, NaN, bad fractions: clear errors."""
    structure, _ = STRUCTURES[0]
    fraction = structure.plant_fraction(OMEGA)
    with pytest.raises(DimensionError, match=r"one entry per frequency.*\(23,\).*\(5,\)"):
        Sensitivity(np.ones(5)).ratio(OMEGA, CONTROLLER, fraction)
    with pytest.raises(DimensionError, match="left"):
        FourBlock(left=(np.ones(3), 1.0)).ratio(OMEGA, CONTROLLER, fraction)
    with pytest.raises(InputTypeError, match="weight must be"):
        Sensitivity("big").ratio(OMEGA, CONTROLLER, fraction)
    with pytest.raises(InputError, match="NaN"):
        Sensitivity(np.full(OMEGA.size, np.nan)).ratio(OMEGA, CONTROLLER, fraction)
    with pytest.raises(InputTypeError, match="pair"):
        FourBlock(left=1.0)
    with pytest.raises(DimensionError, match="fraction"):
        Sensitivity().ratio(OMEGA, CONTROLLER, (fraction[0][:3], fraction[1][:3]))
    with pytest.raises(DimensionError, match="theta"):
        Sensitivity().ratio(OMEGA, CONTROLLER, fraction).evaluate(np.ones(3))


def test_congruence_and_to_dict():
    """A change of coordinates θ̃ = T x̃ leaves J unchanged; to_dict is JSON."""
    structure, theta = STRUCTURES[0]
    ratio = _ratio(FourBlock(left=(WEIGHT, 1.0)), structure, theta)
    rng = np.random.default_rng(5)
    transform = np.eye(5)
    transform[:4, :4] = rng.standard_normal((4, 4))
    transform[:4, 4] = theta
    x = rng.standard_normal(4) * 0.1
    moved = ratio.congruence(transform)
    assert isinstance(moved, QuadraticRatio)
    np.testing.assert_allclose(
        moved.evaluate(x), ratio.evaluate(theta + transform[:4, :4] @ x), rtol=1e-12
    )
    text = json.dumps(FourBlock(left=(WEIGHT, 1.0)).to_dict())
    assert "FourBlock" in text and "numerator" in text
