"""Monte Carlo of the network module estimates on the six-node network with loops.

Tolerances from the sample size: over R runs the mean of Re Ĝ_21 (or Im) has
standard error s/√R (s the sample sd), so a consistent estimate has
|mean − G_21| < 3 s/√R (the O(1/N) bias of the PEM is far below s/√R at
N = 1000); the sample variance of R Gaussian values has relative standard error
√(2/(R − 1)), so the empirical-to-predicted variance ratio lies in
1 ± 3 √(2/(R − 1)). The 200-run version is benchmarks/bench_network_montecarlo.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from casadi_oed.errors import InputError
from casadi_oed.multivariable import MISOBJ, MISOOE
from casadi_oed.network import Method, TwoStageSettings, identify_module, simulate_network
from tests.casadi_oed.network.examples import monte_carlo, six_node_network

OMEGA = np.array([0.3, 1.0, 2.0])
N_SAMPLES = 1000


def _parts(values: np.ndarray) -> np.ndarray:
    """(..., F) complex → (..., F, 2) real: Re and Im."""
    return np.stack([values.real, values.imag], axis=-1)


def _t_values(result: dict, reference: np.ndarray) -> np.ndarray:
    parts = _parts(result["estimates"])
    runs = parts.shape[0]
    return (parts.mean(axis=0) - _parts(reference)) / (parts.std(axis=0, ddof=1) / np.sqrt(runs))


@pytest.mark.slow
@pytest.mark.parametrize(("name", "runs"), [("direct", 20), ("two-stage", 12)])
def test_both_methods_are_unbiased_with_the_predicted_covariance(name, runs):
    result = monte_carlo(name, runs, N_SAMPLES, OMEGA, seed=11)
    assert result["failures"] == 0
    assert np.max(np.abs(_t_values(result, result["true"]))) < 3.0
    empirical = _parts(result["estimates"]).var(axis=0, ddof=1)
    ratio = empirical / result["predicted_variance"].mean(axis=0)
    assert np.all(np.abs(ratio - 1.0) < 3.0 * np.sqrt(2.0 / (runs - 1))), ratio


@pytest.mark.slow
def test_leaving_out_a_needed_node_converges_to_the_immersed_module():
    result = monte_carlo("two-stage without w3", 12, 2 * N_SAMPLES, OMEGA, seed=5)
    assert result["failures"] == 0
    assert np.max(np.abs(_t_values(result, result["immersed"]))) < 3.0
    assert np.max(np.abs(_t_values(result, result["true"]))) > 10.0


def test_the_estimate_refuses_inconsistent_inputs_and_a_noise_model_too_small():
    network = six_node_network(noise_models={"w2": ([1.0, 0.5], [1.0])})
    data = simulate_network(network, 300, rng=0)
    oe = MISOOE(nb=[1, 1], nf=[1, 1])
    with pytest.raises(InputError, match=r"'parallel paths'.*w1 → w3 → w2"):
        identify_module(network, data, oe, source="w1", target="w2", predictor_inputs=["w1", "w4"])
    structure = MISOOE(nb=[1, 1, 1], nf=[1, 1, 0])
    with pytest.raises(InputError, match=r"full-order noise model.*numerator order 1.*nc = 0"):
        identify_module(
            network, data, structure, source="w1", target="w2", predictor_inputs=["w1", "w3", "w5"]
        )
    # The same data with a Box–Jenkins noise model C/D of the right order is accepted.
    fit = identify_module(
        network,
        data,
        MISOBJ(nb=[1, 1, 1], nc=1, nd=0, nf=[1, 1, 0]),
        source="w1",
        target="w2",
        predictor_inputs=["w1", "w3", "w5"],
    )
    assert fit.module_parameters.tolist() == [0, 4]  # b1[u1] and f1[u1]
    assert fit.covariance.shape == (2, 2)
    with pytest.raises(InputError, match="projection_taps"):
        identify_module(
            network,
            data,
            MISOOE(nb=[1, 1, 1], nf=[1, 1, 3], nk=[1, 1, 2]),
            source="w1",
            target="w2",
            predictor_inputs=["w1", "w3", "w4"],
            method=Method.TWO_STAGE,
            settings=TwoStageSettings(projection_taps=120),
        )
