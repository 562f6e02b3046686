"""Which nodes to measure to identify one module inside a dynamic network.

Run:  python examples/network_identification.py [output-folder]

A six-node network with loops (Bombois (2013) §11.3): the target is the module
G_21 (w1 → w2). The script draws the graph, lists the consistent sets of
predictor inputs for the direct and the two-stage methods and the cheapest one
under the per-node measurement costs, and shows the module one converges to
when a needed node is left out (the immersed module). Ends with a self-check:
the cheapest sets' immersed module is G_21 and a set without w3 is not.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np

from casadi_oed.network import (
    Method,
    Module,
    Network,
    cheapest_set,
    consistent_sets,
    immersed_module,
    predictor_conditions,
    save_network_figure,
)

OMEGA = np.array([0.1, 0.5, 1.0, 2.0])


def delayed(b, a=()):
    """z⁻¹ B / A in the (numerator, denominator) convention of the toolbox."""
    return [0.0, *b], [1.0, *a]


def build_network() -> Network:
    """Target G_21 with the parallel path w1 → w3 → w2 and three loops through w2."""
    modules = [
        Module("w1", "w2", delayed([0.8], (-0.5,))),
        Module("w1", "w3", delayed([0.6])),
        Module("w3", "w2", delayed([0.5], (-0.3,))),
        Module("w2", "w4", delayed([0.5])),
        Module("w4", "w5", delayed([0.5], (-0.2,))),
        Module("w5", "w2", delayed([-0.3])),
        Module("w4", "w1", delayed([0.2])),
        Module("w6", "w3", delayed([0.5])),
        Module("w6", "w5", delayed([0.4])),
        Module("w5", "w6", delayed([0.3])),
    ]
    return Network(
        ["w1", "w2", "w3", "w4", "w5", "w6"],
        modules,
        excited=["w1", "w3", "w4", "w6"],
        costs={"w1": 1, "w2": 1, "w3": 3, "w4": 1, "w5": 2, "w6": 1},
    )


def select(network: Network) -> dict:
    """The consistent sets and the cheapest one, per method."""
    chosen = {}
    for method in Method:
        sets = consistent_sets(network, "w1", "w2", method=method)
        chosen[method] = cheapest_set(network, "w1", "w2", method=method)
        print(f"{method.value}: {len(sets)} consistent sets, cheapest {chosen[method]}")
    return chosen


def immersion_report(network: Network, chosen: dict) -> float:
    """|G̃_21 − G_21| for the cheapest sets (0) and for a set without w3 (> 0)."""
    true_module = network.module("w1", "w2").frequency_response(OMEGA)
    for method, selection in chosen.items():
        immersed = immersed_module(network, "w1", "w2", selection.predictor_inputs, OMEGA)
        print(f"{method.value}: max |G̃_21 − G_21| = {np.max(np.abs(immersed - true_module)):.2e}")
    missing = ("w1", "w4")
    for criterion in predictor_conditions(network, "w1", "w2", missing):
        print(f"  without w3: {criterion.name}: {criterion.passed} ({criterion.detail})")
    immersed = immersed_module(network, "w1", "w2", missing, OMEGA)
    gap = float(np.max(np.abs(immersed - true_module)))
    print(f"predictor inputs {missing}: G̃_21 differs from G_21 by up to {gap:.3f}")
    return gap


def main(output: Path) -> None:
    """Draw, select, immerse, check."""
    output.mkdir(parents=True, exist_ok=True)
    network = build_network()
    chosen = select(network)
    measured = chosen[Method.DIRECT].measured
    print(
        "figure:",
        save_network_figure(
            network, output / "network_graph.png", measured=measured, target=("w1", "w2")
        ),
    )
    gap = immersion_report(network, chosen)
    exact = all(
        np.allclose(
            immersed_module(network, "w1", "w2", s.predictor_inputs, OMEGA),
            network.module("w1", "w2").frequency_response(OMEGA),
        )
        for s in chosen.values()
    )
    if not exact or gap < 0.05:
        raise SystemExit("self-check FAILED: the immersion does not separate the sets")
    print("self-check passed: the cheapest sets see G_21, the set without w3 does not")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "example-output"))
