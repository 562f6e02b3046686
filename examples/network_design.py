"""Least costly excitation of a network for one module: which nodes to excite, and how.

Run:  python examples/network_design.py [output-folder]

The six-node network with loops of examples/network_identification.py
(Bombois (2013) §11.3), target module G_21 (w1 → w2) estimated by the direct
method on the predictor inputs w1, w3, w5 with N = 1000 samples. The nodes
w1, w3, w4, w6 can carry an excitation r_k; the r_k are independent, each with
its own MA(9) spectrum. The design asks for Var Ĝ_21(e^{jω}) ≤ 10⁻³ on
[0.05, π] at the least total excitation power (chapter 7's least costly design
for a network). It prints the excited nodes and their powers, compares with
white noise of one common variance on every candidate node and with the
brute force over single excitation nodes, draws the graph with the excited
nodes, their spectra and the module's variance, and checks the design by a
short Monte Carlo of the identification. Ends with a self-check.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np

from casadi_oed.cases import SIX_NODES, six_node_network
from casadi_oed.multivariable import MISOOE
from casadi_oed.network import (
    ModuleExperiment,
    ModuleVarianceBound,
    Network,
    identify_module,
    least_costly_network_design,
    save_network_design_figure,
    simulate_network,
    single_node_designs,
    white_excitation_design,
)
from casadi_oed.spectra import MASpectrum

INPUTS = ("w1", "w3", "w5")
OMEGA = np.linspace(0.05, np.pi, 15)
VARIANCE = 1e-3


def build_network() -> Network:
    """The six-node network of :mod:`casadi_oed.cases.network`, unit noise on w2 and
    variance 0.1 on the other nodes."""
    variances = {node: 1.0 if node == "w2" else 0.1 for node in SIX_NODES}
    return six_node_network(noise_variances=variances, costs=None)


def experiment_for(network: Network) -> ModuleExperiment:
    """The direct MISO OE estimate of G_21, θ at the true modules (θ_init = θ0)."""
    structure = MISOOE(nb=[1, 1, 1], nf=[1, 1, 0])
    modules = [network.module(node, "w2") for node in INPUTS]
    theta = structure.theta_from_polynomials(
        b=[m.numerator for m in modules], f=[m.denominator for m in modules]
    )
    return ModuleExperiment(network, structure, theta, "w1", "w2", INPUTS, 1000)


def monte_carlo(design, runs: int = 40, seed: int = 2013) -> tuple[float, float]:
    """max_ω of E|Ĝ_21 − G_21|² / σ² over ``runs`` identifications, and its s.e."""
    experiment = design.experiment
    network = experiment.network
    truth = network.module("w1", "w2").frequency_response(OMEGA)
    generator = np.random.default_rng(seed)
    squared = []
    for _ in range(runs):
        r = design.excitation(experiment.n_samples, generator, periodic=True)
        data = simulate_network(network, experiment.n_samples, excitation=r, rng=generator)
        fit = identify_module(
            network, data, experiment.structure, source="w1", target="w2", predictor_inputs=INPUTS
        )
        squared.append(np.abs(fit.frequency_response(OMEGA) - truth) ** 2)
    squared = np.array(squared) / VARIANCE
    worst = int(np.argmax(squared.mean(axis=0)))
    return float(squared.mean(axis=0)[worst]), float(squared[:, worst].std(ddof=1) / np.sqrt(runs))


def main(output: Path) -> None:
    """Design, compare, draw, check."""
    output.mkdir(parents=True, exist_ok=True)
    experiment = experiment_for(build_network())
    bound = ModuleVarianceBound(VARIANCE, OMEGA)
    design = least_costly_network_design(experiment, bound, MASpectrum(10))
    print(f"least costly design excites {design.excited}; cost {design.cost:.4g}")
    for node, power in design.powers.items():
        print(f"  P_r({node}) = {power:.4g}")
    white = white_excitation_design(experiment, bound)
    print(
        f"white noise on every node: variance {white.powers['w1']:.4g} each, cost "
        f"{white.cost:.4g} ({white.cost / design.cost:.2f} x the design)"
    )
    brute = single_node_designs(experiment, bound, MASpectrum(10))
    for node, single in brute.designs.items():
        print(f"  only {node} excited: cost {single.cost:.4g}")
    best = brute.designs[brute.best]
    print(f"best single node {brute.best}: {best.cost / design.cost:.2f} x the design's cost")
    figure = save_network_design_figure(
        design, output / "network_design.png", bound=bound, reference=white
    )
    print("figure:", figure)
    ratio, se = monte_carlo(design)
    print(f"Monte Carlo (40 runs): worst E|Ĝ_21 − G_21|²/σ² = {ratio:.3f} ± {se:.3f}")
    if not (
        design.passed
        and design.cost < white.cost
        and design.cost <= best.cost * (1 + 1e-6)
        and ratio <= 1.0 + 3.0 * se
    ):
        raise SystemExit("self-check FAILED")
    print(
        "self-check passed: the design meets its bound (dense grid and Monte Carlo within "
        "3 s.e.), costs less than white noise on every node and than the best single node"
    )


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "example-output"))
