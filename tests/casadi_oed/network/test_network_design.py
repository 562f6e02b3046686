"""Least costly excitation of a network for one module (Bombois (2013) §11.3 with chapter 7).

Numbers are checked two ways: the frequency-domain information against the
time-domain Σ ψ ψᵀ / λ of simulated records, the design's bound against a Monte
Carlo of the identification, its cost against the white-noise reference and the
brute force over single excitation nodes.
"""

from __future__ import annotations

import numpy as np
import pytest

from casadi_oed.errors import InputError, InputTypeError, NotInformativeError
from casadi_oed.multivariable import MISOOE, multivariable_information_from_data
from casadi_oed.network import (
    Module,
    ModuleApplicationBound,
    ModuleExperiment,
    ModuleVarianceBound,
    Network,
    NetworkCost,
    induced_node_powers,
    least_costly_network_design,
    module_information,
    module_information_terms,
    simulate_network,
    single_node_designs,
    white_excitation_design,
)
from casadi_oed.spectra import DesignedSpectrum, MASpectrum, WhiteSpectrum
from casadi_oed.uncertainty import chi2_quantile
from tests.casadi_oed.network.examples import (
    DESIGN_OMEGA,
    DESIGN_VARIANCE,
    design_experiment,
    design_monte_carlo,
)

BOUND = ModuleVarianceBound(DESIGN_VARIANCE, DESIGN_OMEGA)


@pytest.fixture(scope="module")
def experiment():
    return design_experiment()


@pytest.fixture(scope="module")
def design(experiment):
    return least_costly_network_design(experiment, BOUND)


def test_the_information_is_affine_in_the_spectra_and_matches_the_time_domain(experiment):
    """Frequency domain vs Σ_t ψ_t ψ_tᵀ / λ of R simulated records (independent path).

    The records use periodic (random-phase multisine) excitation with the MA
    spectra below, so each record's information scatters only through the
    noise: the mean of R = 12 records has standard error s/√R per entry (s
    their sample sd); 4 s.e. plus 2 % for the start-up transient from rest
    (a few samples of N = 2000 enter ψ before it is stationary) bound the gap.
    """
    spectra = {
        "w1": DesignedSpectrum(MASpectrum(3), [2.0, 0.8, 0.3]),
        "w4": DesignedSpectrum(MASpectrum(3), [1.0, -0.4, 0.0]),
    }
    terms = module_information_terms(
        experiment, {"w1": MASpectrum(3), "w4": MASpectrum(3)}, ["w1", "w4"]
    )
    one = terms.information({"w1": [2.0, 0.8, 0.3]})
    other = terms.information({"w4": [1.0, -0.4, 0.0]})
    both = module_information(experiment, spectra)
    np.testing.assert_allclose(both, one + other - terms.noise, rtol=1e-9)

    network, structure, n = experiment.network, experiment.structure, 2000
    generator = np.random.default_rng(7)
    records = []
    for _ in range(12):
        r = np.zeros((n, len(network.excited)))
        for node, spectrum in spectra.items():
            column = network.excited.index(node)
            r[:, column] = spectrum.realize(n, generator, periodic=True)
        data = simulate_network(network, n, excitation=r, rng=generator)
        u, y = data.w[:, [0, 2, 4]], data.w[:, 1]
        records.append(multivariable_information_from_data(structure, experiment.theta, u, y, 1.0))
    records = np.array(records) * experiment.n_samples / n
    mean, se = records.mean(axis=0), records.std(axis=0, ddof=1) / np.sqrt(len(records))
    assert np.all(np.abs(mean - both) <= 4 * se + 0.02 * np.abs(both).max())
    # The excitation matters: the noise alone gives clearly less.
    assert np.linalg.eigvalsh(both - terms.noise).max() > 0.5 * np.abs(terms.noise).max()


def test_the_design_meets_the_bound_and_beats_white_noise_and_every_single_node(experiment, design):
    """The optimum excites w1, w3 and w6 (cost 5.96) where white noise on every node
    needs 23.9 and the best single node, w1, 20.0 (benchmarks/bench_network_design.py)."""
    assert design.passed and design.checks[0].ratio <= 1.0 + 1e-6
    # The bound is active: a cheaper design would break it.
    assert design.checks[0].ratio > 0.99
    assert design.excited == ("w1", "w3", "w6")
    assert design.cost == pytest.approx(sum(design.powers.values()), rel=1e-6)
    white = white_excitation_design(experiment, BOUND)
    assert white.excited == experiment.network.excited and white.passed
    assert len({round(p, 9) for p in white.powers.values()}) == 1
    assert design.cost < 0.5 * white.cost
    brute = single_node_designs(experiment, BOUND)
    assert set(brute.designs) == set(experiment.network.excited) and not brute.failures
    assert brute.best == "w1"
    assert all(
        single.passed and single.excited == (node,) for node, single in brute.designs.items()
    )
    assert design.cost <= brute.designs[brute.best].cost * (1 + 1e-6)
    assert design.cost < 0.5 * brute.designs["w1"].cost


def test_the_design_meets_its_bound_in_monte_carlo(design):
    """E|Ĝ_21 − G_21|² over R = 40 identifications ≤ σ² within 3 standard errors.

    At each frequency the sample mean of |error|² has standard error
    sd(|error|²)/√R; the design's predicted variance is at most σ² (active near
    ω = 0.3), so the empirical mean exceeds σ² by more than 3 s.e. with
    probability ~0.1 % per frequency if the design holds. The empirical and
    predicted variances also agree within 3 s.e. (both ways).
    """
    errors = design_monte_carlo(design, runs=40, seed=2013)
    squared = np.abs(errors) ** 2
    mean = squared.mean(axis=0)
    se = squared.std(axis=0, ddof=1) / np.sqrt(squared.shape[0])
    assert np.all(mean <= DESIGN_VARIANCE + 3 * se)
    predicted = design.module_variance(DESIGN_OMEGA)
    assert np.all(np.abs(mean - predicted) <= 3 * se)
    assert predicted.max() == pytest.approx(DESIGN_VARIANCE, rel=2e-3)


def test_the_application_bound_holds_on_the_module_block_only(experiment):
    """M ⪰ χ²(k)/(2γ) Eᵀ V'' E ⇔ the worst ½ δ_Gᵀ V'' δ_G on the ellipsoid,
    χ²(k)/2 · λ_max(V''^½ P_GG V''^½), is γ (computed from P = M⁻¹ directly)."""
    hessian = np.array([[2.0, 0.3], [0.3, 1.0]])
    bound = ModuleApplicationBound(hessian, gamma=1e-3, alpha=0.9)
    design = least_costly_network_design(experiment, bound, MASpectrum(5))
    assert design.passed
    root = np.linalg.cholesky(hessian)
    worst = (
        0.5 * chi2_quantile(0.9, 5) * np.linalg.eigvalsh(root.T @ design.module_covariance @ root)
    )
    assert worst.max() == pytest.approx(1e-3, rel=1e-4)


def test_the_cost_can_weigh_the_power_induced_in_the_nodes(experiment):
    """With J = the power the excitation induces in w2, the design's cost equals
    induced_node_powers()["w2"] (the same integral by another route)."""
    cost = NetworkCost(nodes={"w2": 1.0})
    design = least_costly_network_design(experiment, BOUND, MASpectrum(5), cost)
    assert design.passed
    assert design.cost == pytest.approx(induced_node_powers(design)["w2"], rel=1e-6)
    plain = least_costly_network_design(experiment, BOUND, MASpectrum(5))
    assert induced_node_powers(design)["w2"] <= induced_node_powers(plain)["w2"] * (1 + 1e-6)


def _two_input_network() -> Network:
    """w1 → w2 ← w3, both excitable, no noise on the inputs."""
    return Network(
        ["w1", "w2", "w3"],
        [Module("w1", "w2", ([0.0, 0.5], [1.0])), Module("w3", "w2", ([0.0, 0.4], [1.0]))],
        noise_variances={"w1": 0.0, "w3": 0.0},
        excited=["w1", "w3"],
    )


def test_an_excitation_that_misses_a_predictor_input_is_not_informative():
    network = _two_input_network()
    structure = MISOOE(nb=[1, 1], nf=[0, 0])
    experiment = ModuleExperiment(network, structure, [0.5, 0.4], "w1", "w2", ["w1", "w3"], 500)
    with pytest.raises(NotInformativeError, match="w3 lacks excitation"):
        least_costly_network_design(
            experiment, ModuleVarianceBound(0.01, [0.5]), WhiteSpectrum(), candidates=["w1"]
        )
    brute = single_node_designs(experiment, ModuleVarianceBound(0.01, [0.5]), WhiteSpectrum())
    assert not brute.designs and set(brute.failures) == {"w1", "w3"}


def design_for(experiment):
    """A cheap design (white spectra) for the argument checks of NetworkDesign."""
    return least_costly_network_design(experiment, BOUND, WhiteSpectrum())


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (lambda e: least_costly_network_design("e", BOUND), InputTypeError, "experiment must"),
        (lambda e: least_costly_network_design(e, "var"), InputTypeError, "constraints must"),
        (lambda e: least_costly_network_design(e, []), InputError, "constraints must name"),
        (lambda e: least_costly_network_design(e, BOUND, candidates=["w2"]), InputError,
         r"candidates \['w2'\] carry no excitation"),
        (lambda e: least_costly_network_design(e, BOUND, candidates="w1"), InputTypeError,
         "candidates must be a collection"),
        (lambda e: least_costly_network_design(e, BOUND, spectrum=3), InputTypeError,
         "spectrum must be a Spectrum"),
        (lambda e: least_costly_network_design(e, BOUND, spectrum={"w1": MASpectrum(2)}),
         InputError, "missing"),
        (lambda e: least_costly_network_design(e, BOUND, cost=NetworkCost({"w7": 1.0})),
         InputError, "cost.excitation has unknown key"),
        (lambda e: least_costly_network_design(e, BOUND, cost=NetworkCost({"w1": -1.0})),
         InputError, r"cost.excitation\['w1'\]"),
        (lambda e: least_costly_network_design(e, BOUND, cost=NetworkCost({"w1": 1.0})),
         InputError, "no weight"),
        (lambda e: least_costly_network_design(e, BOUND, cost="power"), InputTypeError,
         "cost must be a NetworkCost"),
        (lambda e: least_costly_network_design(e, BOUND, max_refinements=True), InputTypeError,
         "max_refinements"),
        (lambda e: ModuleVarianceBound(-1.0, [0.5]), InputError, "variance"),
        (lambda e: ModuleVarianceBound(float("nan"), [0.5]), InputError, "variance"),
        (lambda e: ModuleVarianceBound(0.1, [4.0]), InputError, "omega"),
        (lambda e: ModuleVarianceBound(lambda w: [1.0, 2.0], [0.1, 0.2, 0.3]), InputError,
         r"variance\(omega\) must return 3 numbers"),
        (lambda e: ModuleVarianceBound(lambda w: -w, [0.1, 0.2]), InputError, "must be > 0"),
        (lambda e: ModuleApplicationBound(np.eye(2), gamma=1.0, alpha=1.5), InputError, "alpha"),
        (lambda e: design_for(e).excitation(10, rng="seed"), InputTypeError, "rng"),
        (lambda e: design_for(e).excitation(0), InputError, "n_samples"),
        (lambda e: ModuleApplicationBound(np.eye(2), gamma=0.0), InputError, "gamma"),
        (lambda e: least_costly_network_design(e, ModuleApplicationBound(np.eye(3), 1.0)),
         InputError, r"hessian must be 2 x 2 .*b1\[u1\]"),
        (lambda e: ModuleExperiment(e.network, e.structure, e.theta, "w1", "w2",
                                    ["w1", "w5"], 100), InputTypeError, "with 2 inputs"),
        (lambda e: ModuleExperiment(e.network, MISOOE(nb=[1, 1], nf=[1, 1]), [0.8, 0.5, -0.5, 0.3],
                                    "w1", "w2", ["w1", "w4"], 100), InputError, "parallel paths"),
        (lambda e: ModuleExperiment(e.network, e.structure, e.theta, "w1", "w2",
                                    e.predictor_inputs, 0), InputError, "n_samples"),
        (lambda e: ModuleExperiment(e.network, e.structure, e.theta[:2], "w1", "w2",
                                    e.predictor_inputs, 10), InputError, "theta"),
        (lambda e: module_information(e, {"w1": MASpectrum(2)}), InputTypeError,
         r"spectra\['w1'\] must be a DesignedSpectrum"),
    ],
)  # fmt: skip
def test_bad_inputs_name_the_argument(experiment, call, error, message):
    with pytest.raises(error, match=message):
        call(experiment)


def test_a_noise_free_target_is_refused():
    """With r2 the graph's informativity holds, but ε at θ0 is zero: the module's
    variance would be zero for any excitation, so no design is attempted."""
    network = _two_input_network()
    network = Network(
        network.nodes, network.modules, noise_variances={"w2": 0.0}, excited=["w1", "w2", "w3"]
    )
    with pytest.raises(InputError, match="noise-free"):
        ModuleExperiment(
            network, MISOOE(nb=[1, 1], nf=[0, 0]), [0.5, 0.4], "w1", "w2", ["w1", "w3"], 100
        )


def test_the_figure_names_the_excited_nodes(design):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from casadi_oed.network import plot_network_design

    figure = plot_network_design(design, bound=BOUND)
    assert len(figure.axes) == 3
    assert figure.axes[0].get_title().startswith("excited: w1, w3, w6")
    assert [line.get_label() for line in figure.axes[1].get_lines()] == ["w1", "w3", "w6"]
    plt.close(figure)
    with pytest.raises(InputTypeError, match="reference must be a NetworkDesign"):
        plot_network_design(design, reference="white")


def test_when_the_optimum_excites_one_node_it_is_the_brute_force_best(experiment):
    """Under the application bound the optimum excites w1 alone: the single-node
    brute force finds the same node at the same cost (to the solver's accuracy)."""
    bound = ModuleApplicationBound(np.array([[2.0, 0.3], [0.3, 1.0]]), gamma=1e-3, alpha=0.9)
    design = least_costly_network_design(experiment, bound, MASpectrum(5))
    brute = single_node_designs(experiment, bound, MASpectrum(5))
    assert design.excited == ("w1",)
    assert brute.best == "w1"
    assert design.cost == pytest.approx(brute.designs["w1"].cost, rel=1e-4)
    assert all(brute.designs[node].cost > 10 * design.cost for node in ("w3", "w4", "w6"))


def test_weighted_excitation_costs_move_the_optimum_and_keep_it_below_every_single_node(
    experiment,
):
    """β_w1 = 50: w1's excitation is dear, so the optimum leans on the others; still
    J(optimum) ≤ J(best single node), and J = Σ β_k P_k (the cost two ways)."""
    cost = NetworkCost(excitation={"w1": 50.0, "w3": 1.0, "w4": 1.0, "w6": 1.0})
    design = least_costly_network_design(experiment, BOUND, MASpectrum(5), cost)
    brute = single_node_designs(experiment, BOUND, MASpectrum(5), cost)
    weights = {"w1": 50.0, "w3": 1.0, "w4": 1.0, "w6": 1.0}
    assert design.cost == pytest.approx(
        sum(weights[n] * p for n, p in design.powers.items()), rel=1e-6
    )
    assert design.passed and all(single.passed for single in brute.designs.values())
    assert design.cost <= min(single.cost for single in brute.designs.values()) * (1 + 1e-6)
    plain = least_costly_network_design(experiment, BOUND, MASpectrum(5))
    assert design.powers["w1"] < plain.powers["w1"]


def test_without_loops_the_information_is_the_open_loop_miso_one():
    """w1 → w2 ← w3 with w1 = r1 + e1, w3 = r3 + e3: the inputs are open loop with the
    diagonal spectrum Φ_u = diag(Φ_1 + λ_1, Φ_3 + λ_3), so M must equal
    multivariable_information of the MISO structure with that spectrum (the
    multivariable (6.6), computed by another module)."""
    from casadi_oed.multivariable import multivariable_information

    network = Network(
        ["w1", "w2", "w3"],
        [
            Module("w1", "w2", ([0.0, 0.5], [1.0, -0.6])),
            Module("w3", "w2", ([0.0, 0.4], [1.0])),
        ],
        noise_variances={"w1": 0.3, "w2": 2.0, "w3": 0.5},
        excited=["w1", "w3"],
    )
    structure = MISOOE(nb=[1, 1], nf=[1, 0])
    theta = [0.5, 0.4, -0.6]
    experiment = ModuleExperiment(network, structure, theta, "w1", "w2", ["w1", "w3"], 700)
    spectra = {
        "w1": DesignedSpectrum(MASpectrum(2), [1.5, 0.6]),
        "w3": DesignedSpectrum(MASpectrum(2), [0.8, -0.3]),
    }
    ours = module_information(experiment, spectra)

    def input_spectrum(omega):
        values = np.zeros((omega.size, 2, 2))
        values[:, 0, 0] = spectra["w1"](omega) + 0.3
        values[:, 1, 1] = spectra["w3"](omega) + 0.5
        return values

    reference = multivariable_information(structure, theta, 2.0, 700, input_spectrum)
    np.testing.assert_allclose(ours, reference, rtol=1e-8, atol=1e-10 * np.abs(reference).max())
    assert experiment.noise_variance == pytest.approx(2.0, rel=1e-10)


def test_richer_spectrum_families_never_cost_more(experiment, design):
    """Nested feasible sets give ordered optima: MA(10) on every node ≤ MA(10) on w1 and
    white elsewhere ≤ independent white on every node ≤ one common white variance."""
    white = WhiteSpectrum()
    mixed = least_costly_network_design(
        experiment, BOUND, {"w1": MASpectrum(10), "w3": white, "w4": white, "w6": white}
    )
    independent = least_costly_network_design(experiment, BOUND, white)
    common = white_excitation_design(experiment, BOUND)
    tolerance = 1 + 1e-5
    assert design.cost <= mixed.cost * tolerance
    assert mixed.cost <= independent.cost * tolerance
    assert independent.cost <= common.cost * tolerance
    assert all(d.passed for d in (mixed, independent, common))
    assert isinstance(mixed.spectra["w3"].parametrization, WhiteSpectrum)
