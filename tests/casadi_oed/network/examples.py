"""Networks shared by the network tests: a 6-node network with loops, worked by hand."""

from __future__ import annotations

import numpy as np

from casadi_oed.cases import six_node_network
from casadi_oed.errors import SolverError
from casadi_oed.multivariable import MISOOE
from casadi_oed.network import (
    Method,
    NetworkData,
    identify_module,
    immersed_module,
    simulate_network,
)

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


# The design scenario: six_node_network() with unit noise on the target w2 and
# noise of variance 0.1 on the other nodes, so that the excitation (not the
# disturbances) must carry the information; G_21 by the direct method on
# w1, w3, w5 with a MISO OE at the true orders; a variance bound on Ĝ_21.
DESIGN_INPUTS = ("w1", "w3", "w5")
DESIGN_OMEGA = np.linspace(0.05, np.pi, 15)
DESIGN_VARIANCE = 1e-3


def design_experiment(n_samples: int = 1000):
    """The ModuleExperiment of the design scenario, θ the true modules."""
    from casadi_oed.network import ModuleExperiment

    quiet = dict.fromkeys(["w1", "w3", "w4", "w5", "w6"], 0.1)
    network = six_node_network(noise_variances={**quiet, "w2": 1.0})
    structure = MISOOE(nk=1, nb=[1, 1, 1], nf=[1, 1, 0])
    modules = [network.module(node, "w2") for node in DESIGN_INPUTS]
    theta = structure.theta_from_polynomials(
        b=[m.numerator for m in modules], f=[m.denominator for m in modules]
    )
    return ModuleExperiment(network, structure, theta, "w1", "w2", DESIGN_INPUTS, n_samples)


def designed_fits(design, runs: int, seed: int, *, periodic: bool = True):
    """The module fits of ``runs`` experiments with the designed excitation, one by one.

    Each run draws its own excitation (``periodic`` as in NetworkDesign.excitation)
    and noise; a run whose iteration stalls raises (none is left out silently).
    """
    experiment = design.experiment
    network, n = experiment.network, experiment.n_samples
    generator = np.random.default_rng(seed)
    for _ in range(runs):
        excitation = design.excitation(n, generator, periodic=periodic)
        data = simulate_network(network, n, excitation=excitation, rng=generator)
        yield identify_module(
            network,
            data,
            experiment.structure,
            source="w1",
            target="w2",
            predictor_inputs=experiment.predictor_inputs,
        )


def design_monte_carlo(design, runs: int, seed: int, *, periodic: bool = True) -> np.ndarray:
    """Ĝ_21 − G_21 on DESIGN_OMEGA over ``runs`` experiments (:func:`designed_fits`)."""
    truth = design.experiment.network.module("w1", "w2").frequency_response(DESIGN_OMEGA)
    fits = designed_fits(design, runs, seed, periodic=periodic)
    return np.array([fit.frequency_response(DESIGN_OMEGA) - truth for fit in fits])
