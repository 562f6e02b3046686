"""Bad inputs to the finite-sample tools get a casadi_oed.errors exception naming the argument."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed import finite_sample as fs
from casadi_oed.errors import DimensionError, InputError, InputTypeError, NotInformativeError
from tests.bad_input_tables import raises_named, table

FIR2 = oed.FIR(nb=2)
ARX11 = oed.ARX(na=1, nb=1)


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    """A design with its criterion, FIR/ARX records and regions, built once."""
    structure, theta = oed.OE(nb=1, nf=1), np.array([0.36, -0.7])
    omega = np.linspace(1e-3, np.pi, 10)
    g, _ = structure.freqresp(theta, omega)
    constraint = oed.RobustPerformanceConstraint(
        oed.ComplementarySensitivity(), 1.0, 1.05 * np.abs(g / (1 + g)), omega
    )
    design = oed.least_costly_design(
        oed.Experiment(structure, theta, 0.1, 500, setting="open"),
        [constraint],
        spectrum=oed.MASpectrum(2),
        cost=oed.ExcitationCost.input_power(),
    )
    u = np.random.default_rng(0).standard_normal(30)
    fir_data = oed.simulate(oed.Plant(FIR2, [1.0, 0.5], 1.0), u, rng=1)
    arx_data = oed.simulate(oed.Plant(ARX11, [-0.7, 0.5], 1.0), u, rng=1)
    return SimpleNamespace(
        design=design,
        constraint=constraint,
        fir_data=fir_data,
        arx_data=arx_data,
        u=u,
        fir=fs.sps_region(FIR2, fir_data, rng=0),
        arx=fs.sps_region(ARX11, arx_data, rng=0),
        oe_data=oed.simulate(oed.Plant(structure, theta, 0.1), u, rng=1),
        probability=fs.ValidationProbability(5, 10, 0.95, (0.2, 0.8)),
    )


CASES = [
    # validation_probability / short_data_design / scale_design
    (
        "design text",
        lambda w: fs.validation_probability("design", w.constraint),
        InputTypeError,
        ("design", "Design"),
    ),
    (
        "constraint wrong kind",
        lambda w: fs.validation_probability(w.design, oed.PowerBound("u", 1.0)),
        InputTypeError,
        ("constraint", "RobustPerformanceConstraint"),
    ),
    (
        "prior not ellipsoid",
        lambda w: fs.validation_probability(w.design, w.constraint, prior=[0.3, -0.7]),
        InputTypeError,
        ("prior", "Ellipsoid"),
    ),
    (
        "prior wrong dimension",
        lambda w: fs.validation_probability(
            w.design, w.constraint, prior=oed.Ellipsoid(np.zeros(3), np.eye(3), 1.0)
        ),
        DimensionError,
        ("prior", "dimension 2"),
    ),
    (
        "settings wrong kind",
        lambda w: fs.validation_probability(w.design, w.constraint, settings={"n_runs": 5}),
        InputTypeError,
        ("settings", "RunSettings"),
    ),
    ("runs zero", lambda w: fs.RunSettings(n_runs=0), InputError, ("n_runs", ">= 1")),
    ("runs bool", lambda w: fs.RunSettings(n_runs=True), InputTypeError, ("n_runs", "integer")),
    ("runs text", lambda w: fs.RunSettings(n_runs="300"), InputTypeError, ("n_runs", "integer")),
    ("confidence one", lambda w: fs.RunSettings(confidence=1.0), InputError, ("confidence",)),
    (
        "confidence nan",
        lambda w: fs.RunSettings(confidence=float("nan")),
        InputError,
        ("confidence",),
    ),
    ("seed negative", lambda w: fs.RunSettings(seed=-1), InputError, ("seed", ">= 0")),
    ("n_jobs zero", lambda w: fs.RunSettings(n_jobs=0), InputError, ("n_jobs", ">= 1")),
    ("progress text", lambda w: fs.RunSettings(progress="no"), InputTypeError, ("progress",)),
    ("run settings typo", lambda w: fs.RunSettings(n_run=10), InputTypeError, ("n_run", "n_runs")),
    (
        "by unknown",
        lambda w: fs.ScalingSettings(by="energy"),
        InputError,
        ("by", "power", "samples"),
    ),
    ("by number", lambda w: fs.ScalingSettings(by=2), InputTypeError, ("by", "ScaleBy")),
    ("growth one", lambda w: fs.ScalingSettings(growth=1.0), InputError, ("growth", "> 1")),
    ("rtol zero", lambda w: fs.ScalingSettings(rtol=0.0), InputError, ("rtol", "> 0")),
    (
        "max_scale inf",
        lambda w: fs.ScalingSettings(max_scale=float("inf")),
        InputError,
        ("max_scale",),
    ),
    (
        "max_runs negative",
        lambda w: fs.ScalingSettings(max_runs=-4),
        InputError,
        ("max_runs", ">= 1"),
    ),
    ("alpha above one", lambda w: fs.ScalingSettings(alpha=1.5), InputError, ("alpha",)),
    ("scaling typo", lambda w: fs.ScalingSettings(alfa=0.9), InputTypeError, ("alfa", "alpha")),
    (
        "loop settings wrong kind",
        lambda w: fs.short_data_design(w.design, w.constraint, settings=fs.RunSettings()),
        InputTypeError,
        ("settings", "ScalingSettings"),
    ),
    (
        "loop runs wrong kind",
        lambda w: fs.short_data_design(w.design, w.constraint, runs=fs.ScalingSettings()),
        InputTypeError,
        ("runs", "RunSettings"),
    ),
    (
        "loop design text",
        lambda w: fs.short_data_design("d", w.constraint),
        InputTypeError,
        ("design", "Design"),
    ),
    ("scale negative", lambda w: fs.scale_design(w.design, -2.0), InputError, ("scale",)),
    ("scale text", lambda w: fs.scale_design(w.design, "2"), InputTypeError, ("scale",)),
    (
        "scale by unknown",
        lambda w: fs.scale_design(w.design, 2.0, by="duration"),
        InputError,
        ("by", "samples"),
    ),
    ("scale design text", lambda w: fs.scale_design("d", 2.0), InputTypeError, ("design",)),
    (
        "successes above trials",
        lambda w: fs.binomial_interval(5, 3),
        InputError,
        ("successes", "trials"),
    ),
    ("trials zero", lambda w: fs.binomial_interval(0, 0), InputError, ("trials", ">= 1")),
    (
        "successes float",
        lambda w: fs.binomial_interval(2.5, 3),
        InputTypeError,
        ("successes", "integer"),
    ),
    ("decision alpha", lambda w: w.probability.decision(2.0), InputError, ("alpha",)),
    # SPS
    (
        "sps structure OE",
        lambda w: fs.sps_region(oed.OE(1, 1), w.oe_data),
        InputTypeError,
        ("structure", "ARX or FIR"),
    ),
    ("sps data array", lambda w: fs.sps_region(FIR2, w.u), InputTypeError, ("data", "Dataset")),
    (
        "sps settings dict",
        lambda w: fs.sps_region(FIR2, w.fir_data, settings={"n_sums": 10}),
        InputTypeError,
        ("settings", "SPSSettings"),
    ),
    (
        "sps rng text",
        lambda w: fs.sps_region(FIR2, w.fir_data, rng="seed"),
        InputTypeError,
        ("rng",),
    ),
    ("sps rng bool", lambda w: fs.sps_region(FIR2, w.fir_data, rng=True), InputTypeError, ("rng",)),
    (
        "sps too short",
        lambda w: fs.sps_region(oed.FIR(nb=30), w.fir_data),
        DimensionError,
        ("data", "usable samples"),
    ),
    (
        "sps not exciting",
        lambda w: fs.sps_region(FIR2, oed.Dataset(u=np.zeros(30), y=w.fir_data.y)),
        NotInformativeError,
        ("excite", "richer input"),
    ),
    ("n_sums one", lambda w: fs.SPSSettings(n_sums=1), InputError, ("n_sums", ">= 2")),
    ("n_excluded zero", lambda w: fs.SPSSettings(n_excluded=0), InputError, ("n_excluded", ">= 1")),
    (
        "n_excluded too large",
        lambda w: fs.SPSSettings(n_sums=10, n_excluded=10),
        InputError,
        ("n_excluded", "< n_sums"),
    ),
    ("from_rest text", lambda w: fs.SPSSettings(from_rest="no"), InputTypeError, ("from_rest",)),
    ("sps settings typo", lambda w: fs.SPSSettings(n_sum=50), InputTypeError, ("n_sum", "n_sums")),
    (
        "contains wrong width",
        lambda w: w.fir.contains([1.0, 2.0, 3.0]),
        DimensionError,
        ("theta", "2 entries"),
    ),
    ("contains nan", lambda w: w.fir.contains([np.nan, 1.0]), InputError, ("theta", "NaN")),
    ("contains text", lambda w: w.fir.contains("theta"), InputTypeError, ("theta",)),
    (
        "ranks 3-D",
        lambda w: w.arx.ranks(np.zeros((2, 2, 2))),
        DimensionError,
        ("theta", "2-dimensional"),
    ),
    (
        "bounding ARX",
        lambda w: w.arx.bounding_ellipsoid(),
        InputError,
        ("bounding_ellipsoid", "FIR"),
    ),
    ("box ARX", lambda w: w.arx.bounding_box(), InputError, ("bounding_ellipsoid", "FIR")),
    # coverage
    (
        "coverage plant text",
        lambda w: fs.sps_coverage("plant", w.u),
        InputTypeError,
        ("plant", "Plant"),
    ),
    (
        "coverage plant OE",
        lambda w: fs.sps_coverage(oed.Plant(oed.OE(1, 1), [0.3, -0.5], 1.0), w.u),
        InputTypeError,
        ("structure", "ARX or FIR"),
    ),
    (
        "coverage r short",
        lambda w: fs.sps_coverage(oed.Plant(FIR2, [1.0, 0.5], 1.0), [1.0, 2.0]),
        DimensionError,
        ("r", "more than 2"),
    ),
    (
        "coverage r nan",
        lambda w: fs.sps_coverage(oed.Plant(FIR2, [1.0, 0.5], 1.0), [1.0, np.nan, 2.0]),
        InputError,
        ("r", "NaN"),
    ),
    (
        "coverage runs wrong kind",
        lambda w: fs.sps_coverage(oed.Plant(FIR2, [1.0, 0.5], 1.0), w.u, runs=5),
        InputTypeError,
        ("runs", "RunSettings"),
    ),
    (
        "coverage interval name",
        lambda w: fs.CoverageResult(10, 0.95, 9, 8, 9, 10, 0.95).interval("box"),
        InputError,
        ("name", "sps"),
    ),
    # plot
    (
        "plot region text",
        lambda w: fs.plot_sps_region("region"),
        InputTypeError,
        ("region", "SPSRegion"),
    ),
    (
        "plot three parameters",
        lambda w: fs.plot_sps_region(fs.sps_region(oed.FIR(3), w.fir_data, rng=0)),
        DimensionError,
        ("region", "2 parameters"),
    ),
    (
        "plot limits shape",
        lambda w: fs.plot_sps_region(w.fir, limits=[0.0, 1.0]),
        DimensionError,
        ("limits",),
    ),
    (
        "plot limits reversed",
        lambda w: fs.plot_sps_region(w.fir, limits=[[1.0, 0.0], [0.0, 1.0]]),
        DimensionError,
        ("limits", "min < max"),
    ),
    (
        "plot ARX without size",
        lambda w: fs.plot_sps_region(w.arx),
        InputTypeError,
        ("limits", "ellipsoid"),
    ),
    (
        "plot ellipsoid text",
        lambda w: fs.plot_sps_region(w.fir, ellipsoid="U"),
        InputTypeError,
        ("ellipsoid", "Ellipsoid"),
    ),
    (
        "plot grid too small",
        lambda w: fs.plot_sps_region(w.fir, grid_points=3),
        InputError,
        ("grid_points", ">= 10"),
    ),
]


@table(CASES)
def test_bad_input_is_named(world, call, error, words):
    raises_named(world, call, error, words)
