"""The least costly training sequence with a guaranteed equalisation (Bombois (2013) (9.8)–(9.9)).

The guarantee P_θ⁻¹ ⪰ χ²_α(k)/(2γ) V'' is checked on the designed information, the
white-noise power that meets it in closed form, and the guarantee itself — V(θ̂) ≤ γ
with probability ≥ α — in a Monte Carlo study with fixed seeds.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed import channel as ch
from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.uncertainty import chi2_quantile, information_margin

THETA = np.array([0.3, 1.0, 0.9, 0.2])
STRUCTURE = oed.FIR(nb=4, nk=0)
SETTING = ch.DeconvolutionSetting(delay=3, noise_variance=0.003, n_grid=64)
REQUIREMENT = ch.DegradationRequirement(gamma=1e-3, alpha=0.95)


@pytest.fixture(scope="module")
def cheapest() -> ch.LeastCostlyTraining:
    return ch.least_costly_training(
        STRUCTURE, THETA, SETTING, 10, REQUIREMENT, ch.TrainingSetting(n_samples=100)
    )


def test_the_guarantee_holds_on_the_designed_information(cheapest):
    required = chi2_quantile(0.95, 4) / (2 * 1e-3) * cheapest.hessian
    assert cheapest.design.passed
    assert information_margin(cheapest.design.information, required) > -1e-6
    # FIR channel: P⁻¹ = (N/σ²) Toeplitz(c), so the designed power is c_0.
    assert cheapest.power == pytest.approx(cheapest.coefficients[0], rel=1e-9)
    assert cheapest.training.power == cheapest.power


def test_white_noise_needs_the_closed_form_power_and_more_than_the_design(cheapest):
    """White noise: P⁻¹ = p N/σ² I ⪰ R ⇔ p ≥ λ_max(R) σ²/N."""
    required = chi2_quantile(0.95, 4) / (2 * 1e-3) * cheapest.hessian
    closed = np.linalg.eigvalsh(required).max() * 0.003 / 100
    assert cheapest.white_power == pytest.approx(closed, rel=1e-9)
    assert cheapest.saving > 1.5
    white = cheapest.white_power * 100 / 0.003 * np.eye(4)
    assert information_margin(white, required) == pytest.approx(0.0, abs=1e-6)


def test_monte_carlo_guarantee_of_the_cheapest_sequence_against_white_noise_of_its_power(cheapest):
    """1000 runs each (fixed seeds). The fraction of runs with V(θ̂) ≤ γ estimates a
    probability q with standard error sqrt(q(1 − q)/n). The design guarantees
    q ≥ α = 0.95 to first order (V ≈ ½δᵀV''δ ≤ γ δᵀP⁻¹δ/χ² on U): its fraction must not
    fall below α by more than 3 s.e. White noise of the same power misses the
    guarantee; the two fractions must differ by more than 3 s.e. of the difference
    (independent runs: sqrt(q_d(1 − q_d)/n + q_w(1 − q_w)/n)). The guarantee is only
    sufficient, so white noise comes close: 2000 runs of the benchmark give 0.9905 and
    0.954, a gap of about 5 s.e. at n = 1000 (3 s.e. at n = 400, too few).
    """
    n = 1000
    fractions = []
    for coefficients, seed in ((None, 3), (cheapest.white_coefficients, 4)):
        trial = functools.partial(ch.degradation_trial, design=cheapest, coefficients=coefficients)
        result = oed.run_monte_carlo(trial, n, seed=seed, n_jobs=1, progress=False)
        fractions.append(np.mean(result.stack("degradation") <= REQUIREMENT.gamma))
    designed, white = fractions
    assert designed >= 0.95 - 3 * np.sqrt(0.95 * 0.05 / n)
    error = np.sqrt(designed * (1 - designed) / n + white * (1 - white) / n)
    assert designed - white > 3 * error


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: ch.DegradationRequirement(gamma=0.0), InputError, "gamma"),
        (lambda: ch.DegradationRequirement(alpha=1.0), InputError, "alpha"),
        (lambda: ch.DegradationRequirement(gama=1.0), InputTypeError, "gamma"),
        (lambda: ch.least_costly_training(STRUCTURE, THETA, SETTING, 10, 1e-3),
         InputTypeError, "requirement"),
        (lambda: ch.least_costly_training(STRUCTURE, THETA, SETTING, 10, None, 100),
         InputTypeError, "training"),
    ],
)  # fmt: skip
def test_bad_inputs_are_named(call, error, match):
    with pytest.raises(error, match=match):
        call()
