"""Bias-aware least costly design against the full-order (variance-only) design.

The reference problem (:func:`~casadi_oed.bias.undermodelled_oe_scenario`): OE(2, 2)
of a fourth-order plant, |3 (G − G0)/G| ≤ 1 on 0.2..1.0 rad/sample with α = 0.95,
N = 1000. Both designs are run R = 400 times on the true plant. The validation
rate p̂ has standard error √(p̂(1 − p̂)/R) (≤ 0.025); "≥ α within 3 s.e." is
p̂ + 3 s.e. ≥ α, and "fails" is p̂ + 3 s.e. < α.
"""

from __future__ import annotations

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed import bias

SCENARIO = bias.undermodelled_oe_scenario()
SPECTRUM = oed.MASpectrum(8)


@pytest.fixture(scope="module")
def designs():
    structure, plant = SCENARIO.structure, SCENARIO.plant
    requirement, n = SCENARIO.requirement, SCENARIO.n_samples
    pilot = bias.asymptotic_model(structure, plant, 1.0)
    full = bias.variance_only_design(
        structure, pilot.theta, plant, requirement, n, spectrum=SPECTRUM
    )
    aware = bias.bias_aware_design(structure, plant, requirement, n, spectrum=SPECTRUM)
    return {"aware": aware, "full": full, "full on plant": full.on_plant(plant)}


def _rate(design):
    return bias.validation_rate(
        SCENARIO.structure,
        SCENARIO.plant,
        design.spectrum,
        SCENARIO.requirement,
        SCENARIO.n_samples,
        n_runs=400,
        seed=11,
    )


@pytest.mark.slow
def test_designs_meet_their_own_constraint_and_the_variance_only_one_breaks_on_the_plant(designs):
    aware, full, judged = designs["aware"], designs["full"], designs["full on plant"]
    assert aware.margin <= 1.0 + 1e-6
    assert full.margin <= 1.0 + 1e-6
    # The full-order designer sees no bias; on the true plant bias + spread exceeds γ.
    np.testing.assert_allclose(full.bias, 0.0, atol=1e-8)
    assert judged.margin > 1.5
    assert judged.bias.max() > 0.5
    # The NLP's θ is the asymptotic model of its spectrum (checked independently).
    fresh = bias.asymptotic_model(SCENARIO.structure, SCENARIO.plant, aware.spectrum)
    np.testing.assert_allclose(fresh.theta, aware.model.theta, rtol=1e-6)


@pytest.mark.slow
def test_bias_aware_design_validates_at_alpha_where_the_variance_only_design_fails(designs):
    alpha = SCENARIO.requirement.alpha
    aware, full = _rate(designs["aware"]), _rate(designs["full"])
    assert aware.rate + 3 * aware.standard_error >= alpha, aware.criterion().describe()
    assert full.rate + 3 * full.standard_error < alpha, full.criterion().describe()
    assert aware.criterion().passed and not full.criterion().passed
    # The price: the bias-aware design excites more (measured ≈ 3.4 times the power).
    assert designs["aware"].cost > designs["full"].cost


@pytest.mark.slow
def test_bias_aware_spectrum_moves_energy_to_the_upper_band_edge(designs):
    # Where the bias hurts: near 1 rad/sample the resonance bends G0; the full-order
    # design concentrates on the middle of the band.
    omega = np.linspace(0.0, np.pi, 2001)
    shares = {}
    for key in ("aware", "full"):
        values = designs[key].spectrum(omega)
        shares[key] = values[omega >= 0.8].sum() / values.sum()
    assert shares["aware"] > 0.6
    assert shares["full"] < 0.4
    peak = {key: omega[np.argmax(designs[key].spectrum(omega))] for key in ("aware", "full")}
    assert peak["aware"] > 0.9 > 0.7 > peak["full"]
