"""The Network: well-posedness, stability, simulation, immersion and the selection on a
network worked by hand (Bombois (2013) §11.3)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from casadi_oed.errors import InputError, NotInformativeError, UnstableModelError
from casadi_oed.network import (
    Method,
    Module,
    Network,
    cheapest_set,
    check_predictor_inputs,
    consistent_sets,
    immersed_module,
    immersed_modules,
    plot_network,
    predictor_conditions,
    save_network_figure,
    simulate_network,
)
from tests.casadi_oed.network.examples import six_node_network

OMEGA = np.array([0.2, 0.9, 2.2])


def _response(num, den, omega=OMEGA):
    z = np.exp(-1j * omega)
    return np.polyval(num[::-1], z) / np.polyval(den[::-1], z)


def test_an_algebraic_loop_with_unit_gain_is_ill_posed_and_named():
    with pytest.raises(InputError, match=r"ill-posed.*w1 → w2 → w1"):
        Network(["w1", "w2"], [Module("w1", "w2", 2.0), Module("w2", "w1", 0.5)])
    # The same loop with a gain product other than one is well-posed.
    Network(["w1", "w2"], [Module("w1", "w2", 2.0), Module("w2", "w1", 0.25)])


def test_an_unstable_loop_is_named_and_an_unstable_module_stabilised_by_a_loop_is_accepted():
    with pytest.raises(UnstableModelError, match=r"1\.414.*w1 → w2 → w1"):
        Network(
            ["w1", "w2"], [Module("w1", "w2", ([0, 2.0], [1])), Module("w2", "w1", ([0, 1.0], [1]))]
        )
    with pytest.raises(UnstableModelError, match=r"G_w2,w1.*outside every loop.*1.2"):
        Network(["w1", "w2"], [Module("w1", "w2", ([0, 1.0], [1, -1.2]))])
    # 1 − G12 G21 = (1 − 1.2 z⁻¹ + 0.5 z⁻²)/(1 − 1.2 z⁻¹): poles of modulus √0.5.
    Network(
        ["w1", "w2"],
        [Module("w1", "w2", ([0, 1.0], [1, -1.2])), Module("w2", "w1", ([0, -0.5], [1]))],
    )


def test_the_simulation_solves_the_node_equations_and_the_noise_is_h_times_white():
    network = six_node_network(
        noise_models={"w2": ([1.0, 0.5], [1.0, -0.6])}, noise_variances={"w2": 0.5, "w4": 2.0}
    )
    data = simulate_network(network, 4000, rng=7)
    residual = data.w - data.r
    for module in network.modules:
        j, k = network.nodes.index(module.target), network.nodes.index(module.source)
        residual[:, j] -= lfilter(module.numerator, module.denominator, data.w[:, k])
    # v_j = H_j e_j: H_j⁻¹ v_j is white with variance λ_j; rel. s.e. of a variance √(2/N) = 0.022.
    e2 = lfilter([1.0, -0.6], [1.0, 0.5], residual[:, 1])
    assert abs(np.var(e2) / 0.5 - 1) < 5 * np.sqrt(2 / 4000)
    assert abs(np.corrcoef(e2[1:], e2[:-1])[0, 1]) < 4 / np.sqrt(4000)
    assert abs(np.var(residual[:, 3]) / 2.0 - 1) < 5 * np.sqrt(2 / 4000)
    quiet = six_node_network(noise_variances={n: 0.0 for n in "w1 w2 w3 w4 w5 w6".split()})
    data = simulate_network(quiet, 300, rng=1)
    residual = data.w - data.r
    for module in quiet.modules:
        j, k = quiet.nodes.index(module.target), quiet.nodes.index(module.source)
        residual[:, j] -= lfilter(module.numerator, module.denominator, data.w[:, k])
    assert np.max(np.abs(residual)) < 1e-12 * np.max(np.abs(data.w))
    runs = simulate_network(network, 50, runs=3, rng=2)
    assert runs.w.shape == (3, 50, 6) and not np.allclose(runs.w[0], runs.w[1])


def test_the_immersion_of_a_parallel_path_and_of_a_loop_by_hand():
    g21, g32, g31, g23 = (
        ([0, 0.5], [1, -0.4]),
        ([0, 0.7], [1]),
        ([0, 0.3], [1, 0.2]),
        ([0, -0.6], [1]),
    )
    chain = Network(
        ["w1", "w2", "w3"],
        [Module("w1", "w2", g21), Module("w2", "w3", g32), Module("w1", "w3", g31)],
    )
    expected = _response(*g31) + _response(*g32) * _response(*g21)
    assert np.allclose(immersed_module(chain, "w1", "w3", ["w1"], OMEGA), expected)
    assert np.allclose(immersed_modules(chain, ["w1", "w3"], OMEGA)[:, 1, 0], expected)
    loop = Network(
        ["w1", "w2", "w3"],
        [Module("w1", "w2", g21), Module("w2", "w3", g32), Module("w3", "w2", g23)],
    )
    expected = _response(*g21) / (1 - _response(*g23) * _response(*g32))
    assert np.allclose(immersed_module(loop, "w1", "w2", ["w1"], OMEGA), expected)
    assert np.allclose(immersed_module(loop, "w1", "w2", ["w1", "w3"], OMEGA), _response(*g21))


def test_the_consistent_and_cheapest_sets_of_the_six_node_network_by_hand():
    network = six_node_network()
    # w3 blocks the parallel path; w4 or w5 the loop w2 → w4 → w5 → w2.
    assert consistent_sets(network, "w1", "w2", method=Method.TWO_STAGE) == (
        ("w1", "w3", "w4"),
        ("w1", "w3", "w5"),
        ("w1", "w3", "w4", "w6"),
        ("w1", "w3", "w4", "w5"),
        ("w1", "w3", "w5", "w6"),
        ("w1", "w3", "w4", "w5", "w6"),
    )
    # Direct: with w5 unmeasured its noise reaches w2 (w5 → w2) and w3 (w5 → w6 → w3).
    assert set(consistent_sets(network, "w1", "w2", method=Method.DIRECT)) == {
        ("w1", "w3", "w5"),
        ("w1", "w3", "w4", "w5"),
        ("w1", "w3", "w5", "w6"),
        ("w1", "w3", "w4", "w5", "w6"),
    }
    two_stage = cheapest_set(network, "w1", "w2", method=Method.TWO_STAGE)
    direct = cheapest_set(network, "w1", "w2", method=Method.DIRECT)
    assert (two_stage.predictor_inputs, two_stage.cost) == (("w1", "w3", "w4"), 6.0)
    assert (direct.predictor_inputs, direct.cost) == (("w1", "w3", "w5"), 7.0)
    assert direct.measured == ("w1", "w3", "w5", "w2")


def test_every_failing_condition_is_named_with_its_path():
    network = six_node_network()
    named = {c.name: c for c in predictor_conditions(network, "w1", "w2", ["w1"])}
    assert not named["parallel paths"].passed and "w1 → w3 → w2" in named["parallel paths"].detail
    assert "w2 → w4 → w5 → w2" in named["loops through the output"].detail
    assert "w4 → w5 → w2" in named["no confounding"].detail
    with pytest.raises(InputError, match=r"'parallel paths'.*w1 → w3 → w2"):
        check_predictor_inputs(network, "w1", "w2", ["w1", "w4"])
    with pytest.raises(InputError, match=r"'no confounding'.*w5"):
        check_predictor_inputs(network, "w1", "w2", ["w1", "w3", "w4"])
    check_predictor_inputs(network, "w1", "w2", ["w1", "w3", "w4"], method=Method.TWO_STAGE)


def test_no_consistent_set_among_the_measurable_nodes_names_the_blocking_path():
    network = six_node_network(measurable=["w1", "w2", "w4", "w5"], costs={})
    with pytest.raises(InputError, match=r"no set of measurable.*'parallel paths'.*w1 → w3 → w2"):
        cheapest_set(network, "w1", "w2", method=Method.TWO_STAGE)


def test_a_loop_without_delay_through_the_output_stops_the_direct_method():
    static = {("w2", "w4"): 0.5, ("w4", "w5"): 0.5, ("w5", "w2"): -0.3}
    modules = [
        Module(m.source, m.target, static.get((m.source, m.target), m.system))
        for m in six_node_network().modules
    ]
    network = six_node_network(modules=modules)
    with pytest.raises(InputError, match=r"delay in every loop.*w2 → w4 → w5 → w2"):
        consistent_sets(network, "w1", "w2", method=Method.DIRECT)
    assert consistent_sets(network, "w1", "w2", method=Method.TWO_STAGE)
    named = {c.name: c for c in predictor_conditions(network, "w1", "w2", ["w1", "w3", "w5"])}
    assert not named["delay in every loop"].passed


def test_the_two_stage_method_needs_excitation_reaching_the_predictor_inputs():
    network = six_node_network(excited=["w1"])
    with pytest.raises(NotInformativeError, match=r"not informative.*two-stage"):
        cheapest_set(network, "w1", "w2", method=Method.TWO_STAGE)
    with pytest.raises(NotInformativeError, match=r"'informative'.*rank 1.*3 needed"):
        check_predictor_inputs(network, "w1", "w2", ["w1", "w3", "w4"], method=Method.TWO_STAGE)
    # The direct method is excited by the disturbances as well.
    assert cheapest_set(network, "w1", "w2", method=Method.DIRECT).cost == 7.0


def test_the_drawing_has_one_arrow_per_module_and_marks_the_measured_nodes(tmp_path):
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, FancyArrowPatch

    network = six_node_network()
    ax = plot_network(network, measured=["w1", "w2", "w3", "w5"], target=("w1", "w2"))
    arrows = [p for p in ax.patches if isinstance(p, FancyArrowPatch)]
    assert len(arrows) == len(network.modules) + len(network.excited)
    filled = [p for p in ax.patches if isinstance(p, Circle) and p.get_facecolor()[:3] != (1, 1, 1)]
    assert len(filled) == 4
    plt.close(ax.figure)
    name = save_network_figure(network, tmp_path / "network.png", target=("w1", "w2"))
    assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
