"""Networks shared by the network tests: a 6-node network with loops, worked by hand."""

from __future__ import annotations

import numpy as np

from casadi_oed.errors import SolverError
from casadi_oed.multivariable import MISOOE
from casadi_oed.network import (
    Method,
    Module,
    Network,
    NetworkData,
    identify_module,
    immersed_module,
    simulate_network,
)


def _delayed(b: list[float], a: tuple[float, ...] = ()) -> tuple[list[float], list[float]]:
    """z⁻¹ B / A with B = b, A = 1 + a1 z⁻¹ + ... ."""
    return [0.0, *b], [1.0, *a]


def six_node_network(**changes) -> Network:
    """Target G_21 (w1 → w2) with the parallel path w1 → w3 → w2 and the loops
    w2 → w4 → w5 → w2, w2 → w4 → w1 → w2 and w2 → w4 → w5 → w6 → w3 → w2."""
    modules = [
        Module("w1", "w2", _delayed([0.8], (-0.5,))),
        Module("w1", "w3", _delayed([0.6])),
        Module("w3", "w2", _delayed([0.5], (0.3,))),
        Module("w2", "w4", _delayed([0.5])),
        Module("w4", "w5", _delayed([0.5], (-0.2,))),
        Module("w5", "w2", _delayed([-0.3])),
        Module("w4", "w1", _delayed([0.2])),
        Module("w6", "w3", _delayed([0.5])),
        Module("w6", "w5", _delayed([0.4])),
        Module("w5", "w6", _delayed([0.3])),
    ]
    settings = {
        "nodes": ["w1", "w2", "w3", "w4", "w5", "w6"],
        "modules": modules,
        "excited": ["w1", "w3", "w4", "w6"],
        "costs": {"w1": 1, "w2": 1, "w3": 3, "w4": 1, "w5": 2, "w6": 1},
    }
    settings.update(changes)
    return Network(**settings)


# The module-estimation scenarios on six_node_network(): (method, predictor inputs, MISO
# orders and changes to the experiment). With w1, w3, w5 measured every immersed module
# G̃_2k is G_2k and the output disturbance is e_2 (white); the two-stage method projects on
# r1, r3, r4 and r6. Without w3 (the parallel path w1 → w3 → w2 open) the immersed
# modules, worked out by hand, are
#   G̃_21 = G_21 + G_23 G_31 = (0.8 z⁻¹ + 0.54 z⁻² − 0.15 z⁻³)/(1 − 0.2 z⁻¹ − 0.15 z⁻²),
#   G̃_25 = G_25 + G_23 G_36 G_65 = (−0.3 z⁻¹ − 0.09 z⁻² + 0.075 z⁻³)/(1 + 0.3 z⁻¹);
# only w1 and w4 are excited there (variance 4), the instruments of the two-stage method:
# r3 and r6 would reach w2 through the unmeasured w3 and only add to its disturbance.
SCENARIOS = {
    "direct": (Method.DIRECT, ("w1", "w3", "w5"), {"nb": [1, 1, 1], "nf": [1, 1, 0]}),
    "two-stage": (Method.TWO_STAGE, ("w1", "w3", "w5"), {"nb": [1, 1, 1], "nf": [1, 1, 0]}),
    "two-stage without w3": (
        Method.TWO_STAGE,
        ("w1", "w5"),
        {
            "nb": [3, 3],
            "nf": [2, 1],
            "network": {"excited": ["w1", "w4"]},
            "excitation_variance": 4.0,
        },
    ),
}


def monte_carlo(name: str, runs: int, n_samples: int, omega, seed: int = 0) -> dict:
    """Ĝ_21 on ``omega`` over ``runs`` experiments of one scenario, with predictions.

    Returns ``estimates`` (runs, F), ``predicted_variance`` (runs, F, 2) (Var Re,
    Var Im from each run's P_θ), the true module, the immersed module and the
    number of ``failures`` (runs whose iteration did not converge, left out).
    """
    method, inputs, orders = SCENARIOS[name]
    network = six_node_network(**orders.get("network", {}))
    structure = MISOOE(nk=orders.get("nk", 1), nb=orders["nb"], nf=orders["nf"])
    variance = orders.get("excitation_variance", 1.0)
    batch = simulate_network(network, n_samples, runs=runs, rng=seed, excitation_variance=variance)
    estimates, variances, failures = [], [], 0
    for run in range(runs):
        data = NetworkData(nodes=batch.nodes, w=batch.w[run], r=batch.r)
        try:
            fit = identify_module(
                network,
                data,
                structure,
                source="w1",
                target="w2",
                predictor_inputs=inputs,
                method=method,
                require_consistency=name != "two-stage without w3",
            )
        except SolverError:  # counted and reported: a run whose Gauss–Newton stalled
            failures += 1
            continue
        estimates.append(fit.frequency_response(omega))
        variances.append(fit.frequency_variance(omega))
    return {
        "estimates": np.array(estimates),
        "failures": failures,
        "predicted_variance": np.array(variances),
        "true": network.module("w1", "w2").frequency_response(omega),
        "immersed": immersed_module(network, "w1", "w2", inputs, omega),
    }
