"""Bad inputs to casadi_oed.network get a casadi_oed.errors exception naming the argument."""

from __future__ import annotations

from types import SimpleNamespace

import control
import numpy as np
import pytest

from casadi_oed.errors import (
    DimensionError,
    InputError,
    InputTypeError,
    NotInformativeError,
    UnstableModelError,
)
from casadi_oed.multivariable import MISOARX, MISOOE
from casadi_oed.network import (
    Method,
    Module,
    Network,
    NetworkData,
    TwoStageSettings,
    cheapest_set,
    check_predictor_inputs,
    consistent_sets,
    identify_module,
    immersed_module,
    immersed_modules,
    informativity_rank,
    instruments,
    loops_without_delay,
    plot_network,
    predictor_conditions,
    simulate_network,
)
from tests.bad_input_tables import raises_named, table
from tests.casadi_oed.network.examples import six_node_network

NODES = ["w1", "w2", "w3", "w4", "w5", "w6"]


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    network = six_node_network()
    data = simulate_network(network, 200, rng=0)
    batch = simulate_network(network, 50, runs=2, rng=0)
    return SimpleNamespace(network=network, modules=list(network.modules), data=data, batch=batch)


DIRECT_INPUTS = ("w1", "w3", "w5")
OE3 = MISOOE(nb=[1, 1, 1], nf=[1, 1, 0])


def _identify(world, **changes):
    arguments = {
        "network": world.network,
        "data": world.data,
        "structure": OE3,
        "source": "w1",
        "target": "w2",
        "predictor_inputs": DIRECT_INPUTS,
    }
    arguments.update(changes)
    network, data, structure = (arguments.pop(k) for k in ("network", "data", "structure"))
    return identify_module(network, data, structure, **arguments)


def _net(world, **changes):
    return six_node_network(**changes)


CASES = [
    (
        "identify-structure-inputs",
        lambda w: _identify(w, structure=MISOOE(nb=[1, 1], nf=[1, 1])),
        InputTypeError,
        ("structure", "3 inputs"),
    ),
    (
        "identify-structure-not-miso",
        lambda w: _identify(w, structure="oe"),
        InputTypeError,
        ("structure", "MISO"),
    ),
    (
        "identify-arx-direct",
        lambda w: _identify(w, structure=MISOARX(na=1, nb=[1, 1, 1])),
        InputError,
        ("MISOBJ", "MISOOE"),
    ),
    (
        "identify-noise-not-full-order",
        lambda w: _identify(w, network=_net(w, noise_models={"w2": ([1.0, 0.5], [1.0])})),
        InputError,
        ("full-order noise model", "nc = 0"),
    ),
    ("identify-data-type", lambda w: _identify(w, data=w.data.w), InputTypeError, ("data",)),
    (
        "identify-data-runs",
        lambda w: _identify(w, data=w.batch),
        DimensionError,
        ("data.w", "one run"),
    ),
    (
        "identify-method-text",
        lambda w: _identify(w, method="two-stage"),
        InputTypeError,
        ("method",),
    ),
    (
        "identify-settings-type",
        lambda w: _identify(w, method=Method.TWO_STAGE, settings={}),
        InputTypeError,
        ("settings", "TwoStageSettings"),
    ),
    (
        "identify-flag-text",
        lambda w: _identify(w, require_consistency="yes"),
        InputTypeError,
        ("require_consistency",),
    ),
    (
        "identify-inconsistent",
        lambda w: _identify(
            w, predictor_inputs=["w1", "w4"], structure=MISOOE(nb=[1, 1], nf=[1, 1])
        ),
        InputError,
        ("parallel paths", "w1 → w3 → w2"),
    ),
    (
        "identify-not-informative",
        lambda w: _identify(w, network=_net(w, excited=[]), method=Method.TWO_STAGE),
        NotInformativeError,
        ("informative",),
    ),
    (
        "identify-no-instrument",
        lambda w: _identify(
            w, network=_net(w, excited=[]), method=Method.TWO_STAGE, require_consistency=False
        ),
        InputError,
        ("no instrument",),
    ),
    (
        "identify-unknown-node",
        lambda w: _identify(w, predictor_inputs=["w1", "w3", "w7"]),
        InputError,
        ("predictor_inputs", "w7"),
    ),
    ("data-unknown-node", lambda w: w.data.column("w8"), InputError, ("w8",)),
    (
        "two-stage-taps-zero",
        lambda w: TwoStageSettings(projection_taps=0),
        InputError,
        ("projection_taps",),
    ),
    (
        "two-stage-lags-text",
        lambda w: TwoStageSettings(covariance_lags="ten"),
        InputTypeError,
        ("covariance_lags",),
    ),
    (
        "two-stage-typo",
        lambda w: TwoStageSettings(projection_tap=10),
        InputTypeError,
        ("projection_tap", "projection_taps"),
    ),
    (
        "network-data-not-network",
        lambda w: NetworkData(("w1",), np.zeros((2, 1)), np.zeros((2, 1))).column("w2"),
        InputError,
        ("w2",),
    ),
    ("module-source-text", lambda w: Module(3, "w2", 0.5), InputTypeError, ("source", "str")),
    ("module-self-loop", lambda w: Module("w1", "w1", 0.5), InputError, ("self-loop",)),
    (
        "module-den-zero-lead",
        lambda w: Module("w1", "w2", ([1.0], [0.0, 1.0])),
        InputError,
        ("G_w2,w1",),
    ),
    (
        "module-continuous",
        lambda w: Module("w1", "w2", control.tf([1], [1, 1])),
        InputError,
        ("G_w2,w1", "discrete"),
    ),
    ("module-nan", lambda w: Module("w1", "w2", float("nan")), InputError, ("G_w2,w1", "finite")),
    (
        "module-typo",
        lambda w: Module(source="w1", traget="w2", system=1.0),
        InputTypeError,
        ("traget", "target"),
    ),
    ("nodes-text", lambda w: Network("w1w2", w.modules), InputTypeError, ("nodes",)),
    ("nodes-duplicate", lambda w: Network(["w1", "w1"], []), InputError, ("distinct",)),
    ("nodes-one", lambda w: Network(["w1"], []), InputError, ("at least 2",)),
    (
        "module-unknown-node",
        lambda w: Network(["w1", "w2"], [Module("w1", "w9", 0.5)]),
        InputError,
        ("w9", "not a node"),
    ),
    (
        "module-twice",
        lambda w: Network(["w1", "w2"], [Module("w1", "w2", 0.5)] * 2),
        InputError,
        ("two modules",),
    ),
    (
        "modules-not-module",
        lambda w: Network(["w1", "w2"], [("w1", "w2", 0.5)]),
        InputTypeError,
        ("modules entries", "Module"),
    ),
    (
        "ill-posed",
        lambda w: Network(["w1", "w2"], [Module("w1", "w2", 2.0), Module("w2", "w1", 0.5)]),
        InputError,
        ("ill-posed", "w1 → w2 → w1"),
    ),
    (
        "unstable-loop",
        lambda w: Network(
            ["w1", "w2"], [Module("w1", "w2", ([0, 2.0], [1])), Module("w2", "w1", ([0, 1.0], [1]))]
        ),
        UnstableModelError,
        ("unstable", "w1 → w2 → w1"),
    ),
    ("noise-typo", lambda w: _net(w, noise_models={"w7": 1.0}), InputError, ("noise_models",)),
    (
        "noise-not-monic",
        lambda w: _net(w, noise_models={"w2": ([2.0, 0.5], [1.0])}),
        InputError,
        ("noise_models['w2']", "monic"),
    ),
    (
        "noise-unstable",
        lambda w: _net(w, noise_models={"w2": ([1.0], [1.0, -1.5])}),
        UnstableModelError,
        ("noise_models['w2']", "stable"),
    ),
    (
        "noise-nonminimum-phase",
        lambda w: _net(w, noise_models={"w2": ([1.0, 2.0], [1.0])}),
        UnstableModelError,
        ("noise_models['w2']", "inversely"),
    ),
    (
        "variance-negative",
        lambda w: _net(w, noise_variances={"w2": -1.0}),
        InputError,
        ("noise_variances['w2']",),
    ),
    (
        "variance-nan",
        lambda w: _net(w, noise_variances={"w2": float("nan")}),
        InputError,
        ("noise_variances['w2']",),
    ),
    (
        "variance-text",
        lambda w: _net(w, noise_variances={"w2": "one"}),
        InputTypeError,
        ("noise_variances['w2']",),
    ),
    ("excited-unknown", lambda w: _net(w, excited=["w9"]), InputError, ("excited", "w9")),
    ("excited-text", lambda w: _net(w, excited="w1"), InputTypeError, ("excited",)),
    (
        "measurable-twice",
        lambda w: _net(w, measurable=["w1", "w1"]),
        InputError,
        ("measurable", "twice"),
    ),
    ("cost-negative", lambda w: _net(w, costs={"w3": -1.0}), InputError, ("costs['w3']",)),
    ("cost-nan", lambda w: _net(w, costs={"w3": float("nan")}), InputError, ("costs['w3']",)),
    ("cost-text", lambda w: _net(w, costs={"w3": "cheap"}), InputTypeError, ("costs['w3']",)),
    ("cost-bool", lambda w: _net(w, costs={"w3": True}), InputTypeError, ("costs['w3']",)),
    ("cost-typo", lambda w: _net(w, costs={"w33": 1.0}), InputError, ("costs", "w33")),
    (
        "cost-unmeasurable",
        lambda w: _net(w, measurable=["w1", "w2"], costs={"w3": 1.0}),
        InputError,
        ("costs", "w3"),
    ),
    (
        "network-typo",
        lambda w: Network(nodes=NODES, modules=w.modules, exited=["w1"]),
        InputTypeError,
        ("exited", "excited"),
    ),
    ("module-missing", lambda w: w.network.module("w2", "w1"), InputError, ("no module",)),
    ("simulate-samples-zero", lambda w: simulate_network(w.network, 0), InputError, ("n_samples",)),
    (
        "simulate-samples-text",
        lambda w: simulate_network(w.network, "100"),
        InputTypeError,
        ("n_samples",),
    ),
    ("simulate-not-network", lambda w: simulate_network("net", 10), InputTypeError, ("network",)),
    (
        "simulate-excitation-shape",
        lambda w: simulate_network(w.network, 10, excitation=np.zeros((10, 2))),
        DimensionError,
        ("excitation", "(10, 4)"),
    ),
    (
        "simulate-excitation-nan",
        lambda w: simulate_network(w.network, 2, excitation=np.full((2, 4), np.nan)),
        InputError,
        ("excitation",),
    ),
    (
        "simulate-variance-zero",
        lambda w: simulate_network(w.network, 10, excitation_variance=0),
        InputError,
        ("excitation_variance",),
    ),
    (
        "simulate-runs-negative",
        lambda w: simulate_network(w.network, 10, runs=-1),
        InputError,
        ("runs",),
    ),
    (
        "simulate-rng-text",
        lambda w: simulate_network(w.network, 10, rng="seed"),
        InputTypeError,
        ("rng",),
    ),
    (
        "immersed-source-not-input",
        lambda w: immersed_module(w.network, "w1", "w2", ["w3"], [0.1]),
        InputError,
        ("predictor_inputs", "source"),
    ),
    (
        "immersed-target-input",
        lambda w: immersed_module(w.network, "w1", "w2", ["w1", "w2"], [0.1]),
        InputError,
        ("predictor_inputs", "target"),
    ),
    (
        "immersed-unknown-node",
        lambda w: immersed_module(w.network, "w1", "w2", ["w1", "w8"], [0.1]),
        InputError,
        ("predictor_inputs", "w8"),
    ),
    (
        "immersed-omega-nan",
        lambda w: immersed_modules(w.network, ["w1", "w2"], [np.nan]),
        InputError,
        ("omega",),
    ),
    (
        "immersed-one-node",
        lambda w: immersed_modules(w.network, ["w1"], [0.1]),
        InputError,
        ("measured", "at least 2"),
    ),
    (
        "measured-text",
        lambda w: immersed_modules(w.network, "w1w2", [0.1]),
        InputTypeError,
        ("measured",),
    ),
    (
        "sets-method-text",
        lambda w: consistent_sets(w.network, "w1", "w2", method="direct"),
        InputTypeError,
        ("method", "Method.DIRECT"),
    ),
    (
        "sets-no-module",
        lambda w: consistent_sets(w.network, "w2", "w1"),
        InputError,
        ("no module", "'w2' → 'w1'"),
    ),
    (
        "sets-unknown-source",
        lambda w: consistent_sets(w.network, "w0", "w2"),
        InputError,
        ("source", "w0"),
    ),
    (
        "sets-source-unmeasurable",
        lambda w: consistent_sets(_net(w, measurable=["w2", "w3"], costs={}), "w1", "w2"),
        InputError,
        ("source", "measurable"),
    ),
    (
        "cheapest-none-consistent",
        lambda w: cheapest_set(_net(w, measurable=["w1", "w2", "w4"], costs={}), "w1", "w2"),
        InputError,
        ("no set of measurable", "parallel paths", "w1 → w3 → w2"),
    ),
    (
        "cheapest-not-informative",
        lambda w: cheapest_set(_net(w, excited=[]), "w1", "w2", method=Method.TWO_STAGE),
        NotInformativeError,
        ("not informative", "two-stage"),
    ),
    (
        "check-inputs-text",
        lambda w: check_predictor_inputs(w.network, "w1", "w2", "w1w3"),
        InputTypeError,
        ("predictor_inputs",),
    ),
    (
        "check-inputs-fail",
        lambda w: check_predictor_inputs(w.network, "w1", "w2", ["w1"]),
        InputError,
        ("parallel paths", "w1 → w3 → w2"),
    ),
    (
        "conditions-method",
        lambda w: predictor_conditions(w.network, "w1", "w2", ["w1"], method=1),
        InputTypeError,
        ("method",),
    ),
    (
        "rank-method",
        lambda w: informativity_rank(w.network, "w2", ["w1"], "direct"),
        InputTypeError,
        ("method",),
    ),
    (
        "rank-unknown-target",
        lambda w: informativity_rank(w.network, "w9", ["w1"], Method.DIRECT),
        InputError,
        ("target", "w9"),
    ),
    (
        "instruments-unknown",
        lambda w: instruments(w.network, "w9", ["w1"]),
        InputError,
        ("target", "w9"),
    ),
    ("loops-unknown", lambda w: loops_without_delay(w.network, "w9"), InputError, ("target", "w9")),
    ("loops-not-network", lambda w: loops_without_delay(None, "w2"), InputTypeError, ("network",)),
    (
        "plot-target-text",
        lambda w: plot_network(w.network, target="w1w2"),
        InputError,
        ("target", "pair"),
    ),
    (
        "plot-target-absent",
        lambda w: plot_network(w.network, target=("w2", "w1")),
        InputError,
        ("no module",),
    ),
    (
        "plot-measured-unknown",
        lambda w: plot_network(w.network, measured=["w0"]),
        InputError,
        ("measured", "w0"),
    ),
]


def test_there_are_enough_cases():
    assert len(CASES) >= 50


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)
