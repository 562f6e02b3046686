"""Which nodes to measure to identify one module inside a dynamic network.

Run:  python examples/network_identification.py [output-folder]

A six-node network with loops (Bombois (2013) §11.3): the target is the module
G_21 (w1 → w2). The script draws the graph, lists the consistent sets of
predictor inputs for the direct and the two-stage methods and the cheapest one
under the per-node measurement costs, and shows the module one converges to
when a needed node is left out (the immersed module); then estimates G_21 by the
direct method from one simulated experiment. Ends with a self-check: the
cheapest sets' immersed module is G_21, a set without w3's is not, and the
estimate lies within 4 standard errors of the true coefficients.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np

from casadi_oed.multivariable import MISOOE
from casadi_oed.network import (
    Method,
    Module,
    Network,
    cheapest_set,
    consistent_sets,
    identify_module,
    immersed_module,
    predictor_conditions,
    save_network_figure,
    simulate_network,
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
        Module("w3", "w2", delayed([0.5], (0.3,))),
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


def estimate(network: Network, inputs: tuple) -> float:
    """Direct-method estimate of G_21 = 0.8 z⁻¹/(1 − 0.5 z⁻¹); the largest error in s.e."""
    data = simulate_network(network, 2000, rng=2013)
    # One B/F per predictor input (w1, w3, w5); G_25 is a pure gain-delay (no F).
    structure = MISOOE(nb=[1, 1, 1], nf=[1, 1, 0])
    fit = identify_module(
        network, data, structure, source="w1", target="w2", predictor_inputs=inputs
    )
    theta = fit.estimate.theta[fit.module_parameters]
    se = np.sqrt(np.diag(fit.covariance))
    print(
        f"direct estimate of G_21: b1 = {theta[0]:.4f} ± {se[0]:.4f} (0.8), "
        f"f1 = {theta[1]:.4f} ± {se[1]:.4f} (−0.5)"
    )
    return float(np.max(np.abs(theta - [0.8, -0.5]) / se))


def main(output: Path) -> None:
    """Draw, select, immerse, estimate, check."""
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
    error = estimate(network, chosen[Method.DIRECT].predictor_inputs)
    if not exact or gap < 0.05 or error > 4.0:
        raise SystemExit("self-check FAILED: the immersion does not separate the sets")
    print(
        "self-check passed: the cheapest sets see G_21, the set without w3 does not, "
        f"the estimate is {error:.2f} s.e. from G_21"
    )


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "example-output"))
