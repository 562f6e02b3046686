"""Tests of casadi_oed.loops on loops with closed-form answers.

The Landau loop (case C1) is tested in ``tests/test_cases.py``; here the first
order plant of case C2, G = b z⁻¹/(1 − a z⁻¹) under a static gain k, whose
closed-loop pole a − k b, gain margin (1 + a)/(k b) and crossover are known in
closed form, and the controller forms accepted besides TransferFunctions.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from casadi_oed import loops, polynomials
from casadi_oed.errors import InputError, InputTypeError, UnstableModelError

A_POLE, B_GAIN = 0.7, 0.36  # case C2: G0 = 0.36 z⁻¹/(1 − 0.7 z⁻¹)
F, B, NK = (1.0, -A_POLE), (B_GAIN,), 1


def _loop_gain(k, w):
    z_inv = np.exp(-1j * np.asarray(w, dtype=float))
    return k * B_GAIN * z_inv / (1.0 - A_POLE * z_inv)


def test_controller_forms_agree():
    """A TransferFunction, its (num, den) pair in z⁻¹ and a gain give the same polynomials."""
    tf_num, tf_den = polynomials.controller_polynomials(
        polynomials.transfer_function([0.5, 0.2], [2.0, -1.0])
    )
    np.testing.assert_allclose(tf_num, [0.25, 0.1])
    np.testing.assert_allclose(tf_den, [1.0, -0.5])
    pair_num, pair_den = polynomials.controller_polynomials(([0.5, 0.2], [2.0, -1.0]))
    np.testing.assert_array_equal(pair_num, tf_num)
    np.testing.assert_array_equal(pair_den, tf_den)
    # Pairs of unequal length are padded to equal length (FIR: poles at z = 0).
    num, den = polynomials.controller_polynomials(([1.0, 0.5, 0.25], [1.0]))
    np.testing.assert_array_equal(den, [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(num, [1.0, 0.5, 0.25])
    num, den = polynomials.controller_polynomials(2.5)
    np.testing.assert_array_equal(num, [2.5])
    np.testing.assert_array_equal(den, [1.0])
    with pytest.raises(InputTypeError):
        polynomials.controller_polynomials("pid")


def test_first_order_loop_poles_and_sensitivity_peak():
    """C2 plant, C = k: the only pole is a − k b; ‖S‖∞ equals a dense-grid maximum."""
    for k in (0.5, 1.0, 3.0):
        for controller in (k, control.tf([k], [1.0], True), ([k], [1.0])):
            poles = loops.closed_loop_poles(F, B, NK, controller)
            np.testing.assert_allclose(poles, [A_POLE - k * B_GAIN], atol=1e-14)
        w = np.linspace(0.0, np.pi, 2**18)
        grid_peak = np.abs(1.0 / (1.0 + _loop_gain(k, w))).max()
        assert loops.sensitivity_peak(F, B, NK, k) == pytest.approx(grid_peak, rel=1e-9)


def test_first_order_loop_margins_closed_form():
    """C2 plant, C = 1: gm = (1 + a)/b at ω = π, no lower gm, pm and dm at |L| = 1."""
    m = loops.loop_margins(F, B, NK, 1.0, sampling_time=0.1)
    assert m.gain_margin == pytest.approx((1.0 + A_POLE) / B_GAIN, rel=1e-12)
    assert m.gain_margin_frequency == pytest.approx(math.pi)
    assert m.lower_gain_margin == 0.0
    # |L| = 1  <=>  1 + a² − 2a cos ω = b².
    w_c = math.acos((1.0 + A_POLE**2 - B_GAIN**2) / (2.0 * A_POLE))
    assert m.gain_crossover_frequencies == pytest.approx((w_c,), rel=1e-10)
    loop_c = complex(_loop_gain(1.0, w_c))
    pm = 180.0 - abs(math.degrees(np.angle(loop_c)))
    assert m.phase_margin == pytest.approx(pm, rel=1e-10)
    assert loop_c * np.exp(-1j * w_c * m.delay_margin) == pytest.approx(-1.0, abs=1e-10)
    assert m.delay_margin_seconds == pytest.approx(0.1 * m.delay_margin)
    assert m.closed_loop_pole_moduli == pytest.approx((A_POLE - B_GAIN,), abs=1e-14)
    assert m.controller_pole_moduli == ()
    assert not m.integral_action
    # Stability is lost at the gain margin (control.stability_margins misses
    # this phase crossover at ω = π and reports gm = inf).
    for factor, stable in ((1.0 - 1e-9, True), (1.0 + 1e-9, False)):
        pole = loops.closed_loop_poles(F, B, NK, m.gain_margin * factor)
        assert bool(np.abs(pole).max() < 1.0) is stable
    _, pm_ctrl, sm, *_ = control.stability_margins(
        polynomials.transfer_function(B, F, NK), method="poly"
    )
    assert m.phase_margin == pytest.approx(pm_ctrl, rel=1e-8)
    assert m.modulus_margin == pytest.approx(sm, rel=1e-6)


def test_transfer_function_normalises_and_delays():
    """transfer_function divides by D[0] and puts the nk delays in front of N."""
    tf = polynomials.transfer_function([2.0], [2.0, -1.0], nk=2)
    np.testing.assert_allclose(tf.num[0][0], [1.0])  # z⁻²/(1 − 0.5 z⁻¹) = 1/(z² − 0.5 z)
    np.testing.assert_allclose(tf.den[0][0], [1.0, -0.5, 0.0])
    assert tf.dt is True


def test_loop_errors():
    """Ill-posed, unstable and malformed loops raise the toolbox's errors."""
    with pytest.raises(InputError, match="ill-posed"):
        loops.closed_loop_poles([1.0], [1.0], 0, -1.0)  # 1 + C G = 0 identically at ∞
    with pytest.raises(UnstableModelError):
        loops.loop_margins(F, B, NK, 5.0)  # pole a − 5b = −1.1
    with pytest.raises(InputError):
        loops.closed_loop_poles([], B, NK, 1.0)
    with pytest.raises(InputError):
        loops.closed_loop_poles([1.0, math.nan], B, NK, 1.0)
    with pytest.raises(InputTypeError):
        loops.closed_loop_poles(F, B, 1.5, 1.0)
    with pytest.raises(InputTypeError):
        loops.sensitivity_peak(F, B, NK, 1.0, n_grid=100.0)
    with pytest.raises(InputError):
        loops.loop_margins(F, B, NK, 1.0, sampling_time=0.0)
