"""Bad inputs to the bias package get a casadi_oed.errors exception naming the argument."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed import bias
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from tests.bad_input_tables import raises_named, table

SCENARIO = bias.undermodelled_oe_scenario()
OE22 = SCENARIO.structure


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    rng = np.random.default_rng(0)
    data = oed.simulate(SCENARIO.plant, rng.standard_normal(400), rng=rng)
    model = bias.asymptotic_model(OE22, SCENARIO.plant, 1.0)
    u, y = np.vstack([data.u, data.u]), np.vstack([data.y, data.y])
    return SimpleNamespace(
        plant=SCENARIO.plant,
        requirement=SCENARIO.requirement,
        data=data,
        estimate=oed.identify(OE22, data),
        model=model,
        u=u,
        y=y,
        white=oed.DesignedSpectrum(oed.MASpectrum(2), [1.0, 0.2]),
    )


def _asymptotic(w, **changes):
    arguments = {"structure": OE22, "plant": w.plant, "spectrum": 1.0, **changes}
    structure, plant, spectrum = (arguments.pop(k) for k in ("structure", "plant", "spectrum"))
    return bias.asymptotic_model(structure, plant, spectrum, **arguments)


def _design(w, **changes):
    arguments = {"requirement": w.requirement, "n_samples": 1000, **changes}
    requirement, n = arguments.pop("requirement"), arguments.pop("n_samples")
    return bias.bias_aware_design(OE22, w.plant, requirement, n, **arguments)


def _requirement(**changes):
    arguments = {"measure": oed.RelativeModelError(3.0), "omega": [0.2, 0.5], **changes}
    return bias.Requirement(**arguments)


MULTISINE = oed.DesignedSpectrum(oed.MultisineSpectrum([0.5]), [1.0])
CASES = [
    ("asym-structure-text", lambda w: _asymptotic(w, structure="OE"), InputTypeError,
     ("structure",)),
    ("asym-plant-text", lambda w: _asymptotic(w, plant="G0"), InputTypeError, ("plant",)),
    ("asym-plant-noiseless", lambda w: _asymptotic(w, plant=oed.Plant(
        w.plant.structure, w.plant.theta, 0.0)), InputError, ("plant.noise_variance", "> 0")),
    ("asym-spectrum-text", lambda w: _asymptotic(w, spectrum="white"), InputTypeError,
     ("spectrum",)),
    ("asym-spectrum-bool", lambda w: _asymptotic(w, spectrum=True), InputTypeError,
     ("spectrum",)),
    ("asym-spectrum-nan", lambda w: _asymptotic(w, spectrum=float("nan")), InputError,
     ("spectrum", "NaN")),
    ("asym-spectrum-negative", lambda w: _asymptotic(w, spectrum=-1.0), InputError,
     ("spectrum", ">= 0")),
    ("asym-spectrum-zero", lambda w: _asymptotic(w, spectrum=0.0), InputError,
     ("spectrum", "zero")),
    ("asym-spectrum-multisine", lambda w: _asymptotic(w, spectrum=MULTISINE), InputError,
     ("spectrum", "multisine")),
    ("asym-theta-init-length", lambda w: _asymptotic(w, theta_init=[0.1, 0.2]), DimensionError,
     ("theta_init", "4")),
    ("asym-settings-type", lambda w: _asymptotic(w, settings={"grid_points": 64}),
     InputTypeError, ("settings", "AsymptoticSettings")),
    ("asym-settings-grid-small", lambda w: bias.AsymptoticSettings(grid_points=4), InputError,
     ("grid_points", "16")),
    ("asym-settings-grid-text", lambda w: bias.AsymptoticSettings(grid_points="64"),
     InputTypeError, ("grid_points",)),
    ("asym-settings-typo", lambda w: bias.AsymptoticSettings(gridpoints=64), InputTypeError,
     ("gridpoints",)),
    ("model-covariance-zero", lambda w: w.model.covariance(0), InputError, ("n_samples",)),
    ("model-covariance-float", lambda w: w.model.covariance(1.5), InputTypeError,
     ("n_samples",)),
    ("model-spread-alpha", lambda w: w.model.measure_spread(
        oed.RelativeModelError(1.0), 1.0, [0.5], 100, alpha=1.5), InputError, ("alpha",)),
    ("model-bias-measure-text", lambda w: w.model.measure_bias("relative", 1.0, [0.5]),
     InputTypeError, ("measure",)),
    ("batch-structure-text", lambda w: bias.identify_batch("OE", w.u, w.y, w.model.theta),
     InputTypeError, ("structure",)),
    ("batch-u-1d", lambda w: bias.identify_batch(OE22, w.u[0], w.y, w.model.theta),
     DimensionError, ("u", "2-dimensional")),
    ("batch-shapes", lambda w: bias.identify_batch(OE22, w.u, w.y[:, :300], w.model.theta),
     DimensionError, ("same shape",)),
    ("batch-y-nan", lambda w: bias.identify_batch(
        OE22, w.u, np.where(w.u > 2, np.nan, w.y), w.model.theta), InputError, ("y", "NaN")),
    ("batch-theta-length", lambda w: bias.identify_batch(OE22, w.u, w.y, [0.1]),
     DimensionError, ("theta_init", "4")),
    ("batch-theta-unstable", lambda w: bias.identify_batch(
        OE22, w.u, w.y, [0.1, 0.2, -2.5, 1.5]), InputError, ("theta_init", "unstable")),
    ("batch-too-short", lambda w: bias.identify_batch(OE22, w.u[:, :8], w.y[:, :8],
     w.model.theta), DimensionError, ("N=8", "too short")),
    ("batch-settings", lambda w: bias.identify_batch(OE22, w.u, w.y, w.model.theta,
     settings={"tolerance": 1e-9}), InputTypeError, ("settings",)),
    ("req-measure-text", lambda w: _requirement(measure="relative"), InputTypeError,
     ("measure",)),
    ("req-omega-negative", lambda w: _requirement(omega=[-0.1, 0.5]), InputError, ("omega",)),
    ("req-omega-nan", lambda w: _requirement(omega=[np.nan, 0.5]), InputError, ("omega",)),
    ("req-gamma-count", lambda w: _requirement(gamma=[1.0, 1.0, 1.0]), InputError,
     ("gamma", "2 values")),
    ("req-gamma-text", lambda w: _requirement(gamma="1"), InputTypeError, ("gamma",)),
    ("req-gamma-zero", lambda w: _requirement(gamma=0.0), InputError, ("gamma", "> 0")),
    ("req-alpha-bool", lambda w: _requirement(alpha=True), InputTypeError, ("alpha",)),
    ("req-alpha-one", lambda w: _requirement(alpha=1.0), InputError, ("alpha", "< 1")),
    ("settings-rounds-zero", lambda w: bias.BiasDesignSettings(max_rounds=0), InputError,
     ("max_rounds",)),
    ("settings-floor-one", lambda w: bias.BiasDesignSettings(spectrum_floor=1.0), InputError,
     ("spectrum_floor",)),
    ("settings-tolerance-text", lambda w: bias.BiasDesignSettings(tolerance="1e-9"),
     InputTypeError, ("tolerance",)),
    ("settings-typo", lambda w: bias.BiasDesignSettings(max_round=3), InputTypeError,
     ("max_round",)),
    ("design-requirement-text", lambda w: _design(w, requirement="J <= 1"), InputTypeError,
     ("requirement",)),
    ("design-spectrum-multisine", lambda w: _design(w, spectrum=oed.MultisineSpectrum([0.5])),
     InputTypeError, ("spectrum", "MASpectrum")),
    ("design-cost-text", lambda w: _design(w, cost="power"), InputTypeError, ("cost",)),
    ("design-n-zero", lambda w: _design(w, n_samples=0), InputError, ("n_samples",)),
    ("design-n-float", lambda w: _design(w, n_samples=1000.0), InputTypeError, ("n_samples",)),
    ("design-power-negative", lambda w: _design(w, initial_power=-1.0), InputError,
     ("initial_power",)),
    ("design-settings-dict", lambda w: _design(w, settings={"max_rounds": 2}), InputTypeError,
     ("settings", "BiasDesignSettings")),
    ("design-two-row-measure", lambda w: _design(w, requirement=_requirement(
        measure=oed.FourBlock())), InputError, ("single-row", "FourBlock")),
    ("variance-only-theta", lambda w: bias.variance_only_design(
        OE22, [0.1], w.plant, w.requirement, 1000), DimensionError, ("theta_init",)),
    ("variance-only-arx", lambda w: bias.variance_only_design(
        oed.ARX(2, 2), [-1.5, 0.7, 0.1, 0.1], w.plant, w.requirement, 1000), InputError,
     ("noise polynomials",)),
    ("variance-only-plant", lambda w: bias.variance_only_design(
        OE22, w.model.theta, "G0", w.requirement, 1000), InputTypeError, ("plant",)),
    ("validation-runs", lambda w: bias.validation_rate(
        OE22, w.plant, w.white, w.requirement, 200, n_runs=1), InputError, ("n_runs",)),
    ("validation-seed-text", lambda w: bias.validation_rate(
        OE22, w.plant, w.white, w.requirement, 200, seed="1"), InputTypeError, ("seed",)),
    ("validation-spectrum-number", lambda w: bias.validation_rate(
        OE22, w.plant, 1.0, w.requirement, 200), InputTypeError,
     ("spectrum", "DesignedSpectrum")),
    ("validation-requirement", lambda w: bias.validation_rate(
        OE22, w.plant, w.white, None, 200), InputTypeError, ("requirement",)),
    ("check-estimate-text", lambda w: bias.undermodelling_check("model", w.data),
     InputTypeError, ("estimate",)),
    ("check-data-text", lambda w: bias.undermodelling_check(w.estimate, "data"),
     InputTypeError, ("data",)),
    ("check-extra-zero", lambda w: bias.undermodelling_check(w.estimate, w.data, extra=0),
     InputError, ("extra",)),
    ("check-alpha", lambda w: bias.undermodelling_check(w.estimate, w.data, alpha=2.0),
     InputError, ("alpha",)),
    ("check-max-lag", lambda w: bias.undermodelling_check(w.estimate, w.data, max_lag=0),
     InputError, ("max_lag",)),
    ("plot-empty", lambda w: bias.plot_bias_design({}), InputTypeError, ("designs",)),
    ("plot-not-design", lambda w: bias.plot_bias_design({"a": 1}), InputTypeError,
     ("designs['a']",)),
]  # fmt: skip


@table(CASES)
def test_bad_input_is_refused_by_name(world, call, error, words):
    raises_named(world, call, error, words)
