"""Bad inputs to the data and signal modules get a casadi_oed.errors exception naming the argument.

:class:`~casadi_oed.Dataset`, the excitation signals, the spectra, ARX order and
delay selection, the non-parametric estimates, informativity, design weights and
the uncertainty ellipsoids. Each case asserts the exception class (a subclass of
:class:`~casadi_oed.errors.OEDError`, never a bare builtin) and the words its
message must contain: the argument and what is allowed.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed import signals
from casadi_oed.errors import (
    DimensionError,
    InputError,
    InputTypeError,
    NotInformativeError,
)
from casadi_oed.informativity import (
    excitation_points,
    is_informative,
    minimum_sinusoids,
    multisine_information,
    required_richness,
)
from casadi_oed.measures import weight_response
from casadi_oed.nonparametric import empirical_transfer_function, spectral_analysis
from casadi_oed.order_selection import arx_order_search, estimate_delay
from casadi_oed.spectra import DesignedSpectrum
from casadi_oed.uncertainty import chi2_quantile, information_margin
from tests.bad_input_tables import raises_named, table

ARX22 = oed.ARX(na=2, nb=2, nk=1)
THETA = np.array([-1.2, 0.5, 1.0, 0.5])
OE11 = oed.OE(1, 1, 1)


def make_world() -> SimpleNamespace:
    """Valid objects to spoil: ARX data, an experiment, an ellipsoid."""
    rng = np.random.default_rng(0)
    data = oed.simulate(oed.Plant(ARX22, THETA, 0.1), rng.standard_normal(300), rng=1)
    experiment = oed.Experiment(OE11, [0.5, -0.7], 0.1, 100, setting="open")
    ellipsoid = oed.Ellipsoid(THETA, np.eye(4) * 100.0, 9.49)
    return SimpleNamespace(data=data, experiment=experiment, ellipsoid=ellipsoid, rng=rng)


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    """The valid objects, built once for the module."""
    return make_world()


def _dataset(**changes: Any) -> oed.Dataset:
    return oed.Dataset(**{"u": np.ones(10), "y": np.ones(10), **changes})


def _zero_input(w: SimpleNamespace) -> oed.Dataset:
    return oed.Dataset(u=np.zeros(300), y=w.data.y)


def _variance(weight: Any, **changes: Any) -> oed.WeightedVarianceConstraint:
    omega = np.linspace(0.1, 3.0, 4)
    return oed.WeightedVarianceConstraint(
        **{"weight": weight, "gamma": 1.0, "omega": omega, **changes}
    )


def _region(w: SimpleNamespace) -> oed.UncertaintyRegion:
    return oed.UncertaintyRegion(w.ellipsoid, ARX22)


# (id, call on the world, exception class, words the message must contain)
CASES: list[tuple[str, Callable[[SimpleNamespace], Any], type, tuple[str, ...]]] = [
    # -- Dataset ---------------------------------------------------------------------------
    ("Dataset y nan", lambda w: _dataset(y=[1.0, np.nan]), InputError, ("y", "NaN")),
    ("Dataset u 3-D", lambda w: _dataset(u=np.ones((10, 2, 2))), DimensionError, ("u", "(N,")),
    ("Dataset r length", lambda w: _dataset(r=np.ones(3)), DimensionError, ("r",)),
    ("Dataset noise text", lambda w: _dataset(noise="e"), InputTypeError, ("noise",)),
    (
        "Dataset sampling_time text",
        lambda w: _dataset(sampling_time="0.1"),
        InputTypeError,
        ("sampling_time",),
    ),
    (
        "Dataset sampling_time bool",
        lambda w: _dataset(sampling_time=True),
        InputTypeError,
        ("sampling_time",),
    ),
    (
        "Dataset sampling_time negative",
        lambda w: _dataset(sampling_time=-1.0),
        InputError,
        ("sampling_time", "> 0"),
    ),
    (
        "Dataset noise_variance negative",
        lambda w: _dataset(noise_variance=-1.0),
        InputError,
        ("noise_variance", ">= 0"),
    ),
    (
        "Dataset noise_variance text",
        lambda w: _dataset(noise_variance="0.1"),
        InputTypeError,
        ("noise_variance",),
    ),
    ("Dataset names three", lambda w: _dataset(names=("u", "y", "r")), InputError, ("names",)),
    ("Dataset names text", lambda w: _dataset(names="uy"), InputError, ("names",)),
    ("Dataset units numbers", lambda w: _dataset(units=(1, 2)), InputTypeError, ("units",)),
    (
        "Dataset boundaries float",
        lambda w: _dataset(boundaries=(2.5,)),
        InputError,
        ("boundaries",),
    ),
    ("Dataset boundaries zero", lambda w: _dataset(boundaries=(0,)), InputError, ("boundaries",)),
    (
        "Dataset boundaries text",
        lambda w: _dataset(boundaries="5"),
        InputTypeError,
        ("boundaries",),
    ),
    ("Dataset metadata list", lambda w: _dataset(metadata=[1]), InputTypeError, ("metadata",)),
    (
        "Dataset unknown keyword",
        lambda w: _dataset(sampling=0.1),
        InputTypeError,
        ("sampling", "sampling_time"),
    ),
    (
        "Dataset controller text",
        lambda w: _dataset(controller="PI"),
        InputTypeError,
        ("controller",),
    ),
    ("Dataset split at 0", lambda w: w.data.split(0), InputError, ("at",)),
    ("Dataset split text", lambda w: w.data.split("half"), InputTypeError, ("at",)),
    ("Dataset detrend kind", lambda w: w.data.detrend("quadratic"), InputError, ("kind",)),
    ("Dataset merge empty", lambda w: oed.Dataset.merge(), InputTypeError, ("datasets",)),
    ("Dataset merge text", lambda w: oed.Dataset.merge(w.data, "x"), InputTypeError, ("datasets",)),
    # -- signals ---------------------------------------------------------------------------
    (
        "random_gaussian empty band",
        lambda w: signals.random_gaussian(10, band=(0.91, 0.95), rng=0),
        InputError,
        ("band", "(0.91, 0.95)", "no frequency"),
    ),
    (
        "random_binary empty band",
        lambda w: signals.random_binary(10, band=(0.91, 0.95), rng=0),
        InputError,
        ("band", "no frequency"),
    ),
    (
        "random_gaussian band order",
        lambda w: signals.random_gaussian(100, band=(0.5, 0.2)),
        InputError,
        ("band",),
    ),
    (
        "random_gaussian band text",
        lambda w: signals.random_gaussian(100, band="low"),
        InputTypeError,
        ("band",),
    ),
    (
        "random_gaussian band numbers as text",
        lambda w: signals.random_gaussian(100, band=("0", "0.5")),
        InputTypeError,
        ("band",),
    ),
    (
        "random_gaussian band nan",
        lambda w: signals.random_gaussian(100, band=(0.0, np.nan)),
        InputError,
        ("band",),
    ),
    (
        "random_gaussian rms text",
        lambda w: signals.random_gaussian(100, rms="1"),
        InputTypeError,
        ("rms",),
    ),
    (
        "random_gaussian rms bool",
        lambda w: signals.random_gaussian(100, rms=True),
        InputTypeError,
        ("rms",),
    ),
    (
        "random_gaussian rms negative",
        lambda w: signals.random_gaussian(100, rms=-1.0),
        InputError,
        ("rms", "> 0"),
    ),
    (
        "random_gaussian n_samples float",
        lambda w: signals.random_gaussian(100.0),
        InputTypeError,
        ("n_samples",),
    ),
    (
        "random_gaussian n_samples zero",
        lambda w: signals.random_gaussian(0),
        InputError,
        ("n_samples", "positive integer"),
    ),
    (
        "random_binary levels equal",
        lambda w: signals.random_binary(100, levels=(1.0, 1.0)),
        InputError,
        ("levels",),
    ),
    (
        "random_binary levels three",
        lambda w: signals.random_binary(100, levels=(0.0, 1.0, 2.0)),
        DimensionError,
        ("levels",),
    ),
    ("prbs band zero", lambda w: signals.prbs(100, band=0.0), InputError, ("band", "(0, 1]")),
    ("prbs band text", lambda w: signals.prbs(100, band="0.5"), InputTypeError, ("band",)),
    ("prbs band bool", lambda w: signals.prbs(100, band=True), InputTypeError, ("band",)),
    ("prbs n_samples bool", lambda w: signals.prbs(True), InputTypeError, ("n_samples",)),
    ("prbs order 40", lambda w: signals.prbs(100, order=40), InputError, ("order", "[2, 32]")),
    ("prbs order float", lambda w: signals.prbs(100, order=7.0), InputTypeError, ("order",)),
    ("prbs levels text", lambda w: signals.prbs(100, levels="ab"), InputTypeError, ("levels",)),
    (
        "multisine frequencies above pi",
        lambda w: signals.multisine(100, [0.5, 4.0]),
        InputError,
        ("frequencies", "[0, π]"),
    ),
    (
        "multisine frequencies text",
        lambda w: signals.multisine(100, "0.5"),
        InputTypeError,
        ("frequencies",),
    ),
    (
        "multisine amplitudes negative",
        lambda w: signals.multisine(100, [0.5, 1.0], [1.0, -1.0]),
        InputError,
        ("amplitudes", ">= 0"),
    ),
    (
        "multisine phases",
        lambda w: signals.multisine(100, [0.5], phases="flat"),
        InputError,
        ("phases", "'schroeder'"),
    ),
    (
        "multisine iterations negative",
        lambda w: signals.multisine(100, [0.5], iterations=-1),
        InputError,
        ("iterations", ">= 0"),
    ),
    (
        "multisine iterations float",
        lambda w: signals.multisine(100, [0.5], iterations=2.5),
        InputTypeError,
        ("iterations",),
    ),
    (
        "multisine rms text",
        lambda w: signals.multisine(100, [0.5], rms="1"),
        InputTypeError,
        ("rms",),
    ),
    ("crest_factor zeros", lambda w: signals.crest_factor(np.zeros(5)), InputError, ("signal",)),
    ("crest_factor text", lambda w: signals.crest_factor("x"), InputTypeError, ("signal",)),
    ("crest_factor empty", lambda w: signals.crest_factor([]), InputError, ("signal",)),
    # -- spectra ---------------------------------------------------------------------------
    ("MASpectrum M float", lambda w: oed.MASpectrum(2.5), InputTypeError, ("M",)),
    ("MASpectrum M bool", lambda w: oed.MASpectrum(True), InputTypeError, ("M",)),
    ("MASpectrum M text", lambda w: oed.MASpectrum("3"), InputTypeError, ("M",)),
    ("MASpectrum rtol text", lambda w: oed.MASpectrum(3, "1e-9"), InputTypeError, ("rtol",)),
    ("MASpectrum rtol zero", lambda w: oed.MASpectrum(3, 0.0), InputError, ("rtol", "> 0")),
    (
        "MASpectrum unknown keyword",
        lambda w: oed.MASpectrum(3, tol=1e-9),
        InputTypeError,
        ("tol", "rtol"),
    ),
    (
        "MultisineSpectrum duplicate",
        lambda w: oed.MultisineSpectrum([0.5, 0.5]),
        InputError,
        ("frequencies", "distinct"),
    ),
    (
        "MultisineSpectrum above pi",
        lambda w: oed.MultisineSpectrum([4.0]),
        InputError,
        ("frequencies", "[0, π]"),
    ),
    (
        "MultisineSpectrum text",
        lambda w: oed.MultisineSpectrum("0.5"),
        InputTypeError,
        ("frequencies",),
    ),
    (
        "DesignedSpectrum parametrization text",
        lambda w: DesignedSpectrum("MA", np.ones(2)),
        InputTypeError,
        ("parametrization",),
    ),
    (
        "DesignedSpectrum coefficients length",
        lambda w: DesignedSpectrum(oed.MASpectrum(3), np.ones(2)),
        DimensionError,
        ("coefficients",),
    ),
    (
        "DesignedSpectrum coefficients text",
        lambda w: DesignedSpectrum(oed.MASpectrum(1), "1"),
        InputTypeError,
        ("coefficients",),
    ),
    (
        "DesignedSpectrum realize n_samples",
        lambda w: DesignedSpectrum(oed.MASpectrum(1), np.ones(1)).realize(0),
        InputError,
        ("n_samples",),
    ),
    # -- order and delay selection ---------------------------------------------------------
    (
        "arx_order_search zero input",
        lambda w: arx_order_search(_zero_input(w), [1, 2], [1, 2]),
        NotInformativeError,
        ("data.u",),
    ),
    (
        "estimate_delay zero input",
        lambda w: estimate_delay(_zero_input(w), max_delay=3),
        NotInformativeError,
        ("data.u",),
    ),
    (
        "arx_order_search zero output",
        lambda w: arx_order_search(oed.Dataset(u=w.data.u, y=np.zeros(300)), [1], [1]),
        InputError,
        ("data.y",),
    ),
    (
        "arx_order_search na text",
        lambda w: arx_order_search(w.data, "12", [1]),
        InputTypeError,
        ("na",),
    ),
    (
        "arx_order_search na float",
        lambda w: arx_order_search(w.data, [1.5], [1]),
        InputTypeError,
        ("na",),
    ),
    (
        "arx_order_search na bool",
        lambda w: arx_order_search(w.data, [True], [1]),
        InputTypeError,
        ("na",),
    ),
    (
        "arx_order_search nb zero",
        lambda w: arx_order_search(w.data, [1], [0]),
        InputError,
        ("nb", ">= 1"),
    ),
    (
        "arx_order_search nk negative",
        lambda w: arx_order_search(w.data, [1], [1], [-1]),
        InputError,
        ("nk", ">= 0"),
    ),
    (
        "arx_order_search criterion",
        lambda w: arx_order_search(w.data, [1], [1], criterion="bic"),
        InputError,
        ("criterion", "'mdl'"),
    ),
    (
        "arx_order_search validation missing",
        lambda w: arx_order_search(w.data, [1], [1], criterion="validation"),
        InputError,
        ("validation",),
    ),
    (
        "arx_order_search validation tuple",
        lambda w: arx_order_search(w.data, [1], [1], validation=(1, 2)),
        InputTypeError,
        ("validation",),
    ),
    (
        "arx_order_search data tuple",
        lambda w: arx_order_search((w.data.u, w.data.y)),
        InputTypeError,
        ("data",),
    ),
    (
        "arx_order_search too few samples",
        lambda w: arx_order_search(_dataset(), [3], [3]),
        DimensionError,
        ("N=10",),
    ),
    (
        "estimate_delay max_delay negative",
        lambda w: estimate_delay(w.data, max_delay=-1),
        InputError,
        ("max_delay", ">= 0"),
    ),
    (
        "estimate_delay max_delay float",
        lambda w: estimate_delay(w.data, max_delay=2.0),
        InputTypeError,
        ("max_delay",),
    ),
    (
        "estimate_delay na text",
        lambda w: estimate_delay(w.data, na="2"),
        InputTypeError,
        ("na",),
    ),
    # -- non-parametric estimates ----------------------------------------------------------
    (
        "spectral_analysis lag_window float",
        lambda w: spectral_analysis(w.data, lag_window=10.0),
        InputTypeError,
        ("lag_window",),
    ),
    (
        "spectral_analysis lag_window too long",
        lambda w: spectral_analysis(w.data, lag_window=300),
        InputError,
        ("lag_window",),
    ),
    (
        "spectral_analysis zero input",
        lambda w: spectral_analysis(_zero_input(w)),
        NotInformativeError,
        ("data.u",),
    ),
    (
        "spectral_analysis instrument",
        lambda w: spectral_analysis(w.data, instrument="y"),
        InputError,
        ("instrument", "'u'"),
    ),
    (
        "spectral_analysis instrument r missing",
        lambda w: spectral_analysis(oed.Dataset(u=w.data.u, y=w.data.y), instrument="r"),
        InputError,
        ("data.r",),
    ),
    (
        "spectral_analysis omega text",
        lambda w: spectral_analysis(w.data, "log"),
        InputTypeError,
        ("omega",),
    ),
    (
        "empirical_transfer_function zero input",
        lambda w: empirical_transfer_function(_zero_input(w)),
        NotInformativeError,
        ("data.u",),
    ),
    (
        "empirical_transfer_function data tuple",
        lambda w: empirical_transfer_function((w.data.u, w.data.y)),
        InputTypeError,
        ("data",),
    ),
    # -- informativity ---------------------------------------------------------------------
    (
        "is_informative tolerance text",
        lambda w: is_informative(w.experiment, 1.0, tolerance="1e-8"),
        InputTypeError,
        ("tolerance",),
    ),
    (
        "is_informative tolerance one",
        lambda w: is_informative(w.experiment, 1.0, tolerance=1.0),
        InputError,
        ("tolerance", "(0, 1)"),
    ),
    (
        "is_informative spectrum missing",
        lambda w: is_informative(w.experiment, None),
        InputError,
        ("spectrum",),
    ),
    (
        "is_informative spectrum text",
        lambda w: is_informative(w.experiment, "white"),
        InputTypeError,
        ("spectrum",),
    ),
    (
        "is_informative powers without multisine",
        lambda w: is_informative(w.experiment, 1.0, powers=[1.0]),
        InputError,
        ("powers",),
    ),
    (
        "multisine_information powers negative",
        lambda w: multisine_information(w.experiment, [0.5, 1.0], [1.0, -1.0]),
        InputError,
        ("powers", ">= 0"),
    ),
    (
        "multisine_information MA spectrum",
        lambda w: multisine_information(w.experiment, oed.MASpectrum(2)),
        InputTypeError,
        ("spectrum", "MultisineSpectrum"),
    ),
    (
        "minimum_sinusoids method",
        lambda w: minimum_sinusoids(w.experiment, method="guess"),
        InputError,
        ("method",),
    ),
    (
        "required_richness setting",
        lambda w: required_richness(OE11, setting="loop"),
        InputError,
        ("setting",),
    ),
    (
        "required_richness structure text",
        lambda w: required_richness("OE"),
        InputTypeError,
        ("structure",),
    ),
    (
        "excitation_points frequencies text",
        lambda w: excitation_points("0.5"),
        InputTypeError,
        ("frequencies",),
    ),
    # -- design weights and costs ----------------------------------------------------------
    (
        "ExcitationCost beta_y text",
        lambda w: oed.ExcitationCost(beta_y="1"),
        InputTypeError,
        ("beta_y",),
    ),
    (
        "ExcitationCost beta_u negative",
        lambda w: oed.ExcitationCost(beta_u=-1.0),
        InputError,
        ("beta_u", ">= 0"),
    ),
    (
        "ExcitationCost beta_r bool",
        lambda w: oed.ExcitationCost(beta_r=True),
        InputTypeError,
        ("beta_r",),
    ),
    (
        "ExcitationCost all zero",
        lambda w: oed.ExcitationCost(0.0, 0.0, 0.0),
        InputError,
        ("not all 0",),
    ),
    (
        "ExcitationCost unknown keyword",
        lambda w: oed.ExcitationCost(beta=1.0),
        InputTypeError,
        ("beta", "beta_y"),
    ),
    (
        "PowerBound include_noise no",
        lambda w: oed.PowerBound("u", 1.0, include_noise="no"),
        InputTypeError,
        ("include_noise",),
    ),
    (
        "PowerBound unknown keyword",
        lambda w: oed.PowerBound("u", 1.0, upper_bound=2.0),
        InputTypeError,
        ("upper_bound",),
    ),
    (
        "ApplicationConstraint alpha above 1",
        lambda w: oed.ApplicationConstraint(np.eye(2), 1.0, alpha=95),
        InputError,
        ("alpha",),
    ),
    (
        "ApplicationConstraint alpha text",
        lambda w: oed.ApplicationConstraint(np.eye(2), 1.0, alpha="0.95"),
        InputTypeError,
        ("alpha",),
    ),
    (
        "WeightedVariance weight text",
        lambda w: _variance("flat"),
        InputTypeError,
        ("weight",),
    ),
    (
        "WeightedVariance weight negative",
        lambda w: _variance(-1.0),
        InputError,
        ("weight", ">= 0"),
    ),
    (
        "WeightedVariance weight length",
        lambda w: _variance(np.ones(3)),
        DimensionError,
        ("weight",),
    ),
    (
        "WeightedVariance gamma zero",
        lambda w: _variance(1.0, gamma=0.0),
        InputError,
        ("gamma", "> 0"),
    ),
    (
        "WeightedVariance weight nan",
        lambda w: _variance([1.0, np.nan, 1.0, 1.0]),
        InputError,
        ("weight",),
    ),
    (
        "WeightedVariance weight callable wrong length",
        lambda w: _variance(lambda omega: np.ones(2)),
        DimensionError,
        ("weight(omega)",),
    ),
    (
        "measure weight text",
        lambda w: oed.Sensitivity(weight="W").evaluate(np.ones(3), 0.5, [0.1, 0.2, 0.3]),
        InputTypeError,
        ("weight",),
    ),
    (
        "measure weight values length",
        lambda w: oed.Sensitivity(weight=np.ones(2)).evaluate(np.ones(3), 0.5, [0.1, 0.2, 0.3]),
        DimensionError,
        ("weight",),
    ),
    (
        "Sensitivity unknown keyword",
        lambda w: oed.Sensitivity(weigth=2.0),
        InputTypeError,
        ("weigth", "weight"),
    ),
    (
        "FourBlock unknown keyword",
        lambda w: oed.FourBlock(lefts=(1.0, 1.0)),
        InputTypeError,
        ("lefts", "left"),
    ),
    (
        "FourBlock left single",
        lambda w: oed.FourBlock(left=1.0),
        InputTypeError,
        ("left",),
    ),
    (
        "weight_response nan",
        lambda w: weight_response(np.nan, [0.1, 0.2]),
        InputError,
        ("weight",),
    ),
    # -- uncertainty -----------------------------------------------------------------------
    (
        "Ellipsoid chi2 bool",
        lambda w: oed.Ellipsoid(THETA, np.eye(4), True),
        InputTypeError,
        ("chi2",),
    ),
    (
        "Ellipsoid alpha above 1",
        lambda w: oed.Ellipsoid(THETA, np.eye(4), 9.49, alpha=95.0),
        InputError,
        ("alpha",),
    ),
    (
        "Ellipsoid alpha text",
        lambda w: oed.Ellipsoid(THETA, np.eye(4), 9.49, alpha="0.95"),
        InputTypeError,
        ("alpha",),
    ),
    (
        "Ellipsoid unknown keyword",
        lambda w: oed.Ellipsoid(THETA, np.eye(4), chi=9.49),
        InputTypeError,
        ("chi", "chi2"),
    ),
    (
        "Ellipsoid.sample n text",
        lambda w: w.ellipsoid.sample("10", rng=0),
        InputTypeError,
        ("n",),
    ),
    (
        "Ellipsoid.scaled factor negative",
        lambda w: w.ellipsoid.scaled(-2.0),
        InputError,
        ("factor", "> 0"),
    ),
    (
        "Ellipsoid.contains theta length",
        lambda w: w.ellipsoid.contains([0.1, 0.2]),
        DimensionError,
        ("theta",),
    ),
    (
        "from_covariance alpha text",
        lambda w: oed.Ellipsoid.from_covariance(THETA, np.eye(4), alpha="0.95"),
        InputTypeError,
        ("alpha",),
    ),
    (
        "UncertaintyRegion structure text",
        lambda w: oed.UncertaintyRegion(w.ellipsoid, "ARX"),
        InputTypeError,
        ("structure",),
    ),
    (
        "UncertaintyRegion ellipsoid text",
        lambda w: oed.UncertaintyRegion("U", ARX22),
        InputTypeError,
        ("ellipsoid",),
    ),
    (
        "UncertaintyRegion dimension",
        lambda w: oed.UncertaintyRegion(w.ellipsoid, OE11),
        DimensionError,
        ("ellipsoid",),
    ),
    (
        "frequency_envelope omega text",
        lambda w: _region(w).frequency_envelope("log"),
        InputTypeError,
        ("omega",),
    ),
    (
        "information_margin shapes",
        lambda w: information_margin(np.eye(3), np.eye(2)),
        DimensionError,
        ("requirement",),
    ),
    (
        "chi2_quantile dof zero",
        lambda w: chi2_quantile(0.95, 0),
        InputError,
        ("dof", ">= 1"),
    ),
    (
        "chi2_quantile alpha text",
        lambda w: chi2_quantile("0.95", 2),
        InputTypeError,
        ("alpha",),
    ),
]


def test_there_are_enough_cases():
    assert len(CASES) >= 100


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)
