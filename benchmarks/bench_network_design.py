"""Least costly network excitation for one module: Monte Carlo of the bound, brute force.

What is measured
----------------
The design scenario of the network tests (tests/casadi_oed/network/examples.py):
the six-node network with loops, unit noise on w2 and 0.1 on the other nodes,
target G_21 by the direct method on w1, w3, w5 (MISO OE), N = 1000, the nodes
w1, w3, w4, w6 excitable with independent MA(10) spectra.

1. Designs under Var Ĝ_21(e^{jω}) ≤ 10⁻³ on 15 frequencies in [0.05, π]
   (cost: total excitation power): the least costly design, white noise of one
   common variance on every candidate, and the brute force over single
   excitation nodes — cost, excited nodes, powers, CPU time of each
   (``time.process_time``, one run each, in that order); then the same with
   the cost the power the excitation induces in w2, and in all nodes.
2. Monte Carlo of the least costly design: ``--runs`` identifications (fixed
   seed), each with its own excitation realisation and noise, periodic
   (random-phase multisine with periodogram Φ_k) and, separately, filtered
   white noise. Per frequency E|Ĝ_21 − G_21|² / σ² with its standard error
   sd(|error|²/σ²)/√R; the bound is met when the ratio is ≤ 1 within 2 s.e.
   (the design's own predicted ratio is ≤ 1, = 1 where it is active).
3. An application bound on the module only: ½ δ_Gᵀ V'' δ_G ≤ γ on the 90 %
   ellipsoid (V'' = [[2, 0.3], [0.3, 1]] on b1[u1], f1[u1], γ = 10⁻³); the
   Monte Carlo satisfaction rate of ½ δ̂_Gᵀ V'' δ̂_G ≤ γ against α = 0.9
   (s.e. √(p(1 − p)/R)) and against its asymptotic value from the design's
   P_θ, and the same for the white reference of that bound;
   the brute force over single nodes for that bound (the optimum excites one
   node there: it must be the brute-force best, at the same cost).

Run:  OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/bench_network_design.py [--runs 200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from casadi_oed.network import (
    ModuleApplicationBound,
    ModuleVarianceBound,
    NetworkCost,
    least_costly_network_design,
    single_node_designs,
    white_excitation_design,
)
from casadi_oed.spectra import MASpectrum
from tests.casadi_oed.network.examples import (
    DESIGN_OMEGA,
    DESIGN_VARIANCE,
    design_experiment,
    design_monte_carlo,
    designed_fits,
)

HESSIAN = np.array([[2.0, 0.3], [0.3, 1.0]])


def timed(function, *args, **kwargs):
    """(result, CPU seconds)."""
    start = time.process_time()
    result = function(*args, **kwargs)
    return result, time.process_time() - start


def describe(label: str, design, seconds: float) -> None:
    """One line per design."""
    powers = ", ".join(f"{node} {power:.3g}" for node, power in design.powers.items())
    print(
        f"  {label}: cost {design.cost:.4g}, excited {design.excited}, powers [{powers}], "
        f"check ratio {design.checks[0].ratio:.4f}, {seconds:.2f} s CPU"
    )


def designs(experiment, bound, cost=None, label: str = "total excitation power") -> tuple:
    """Part 1: least costly, white on every node, every single node, for one cost."""
    print(f"1. designs under Var Ĝ_21 <= 1e-3 on 15 frequencies, cost: {label}")
    design, seconds = timed(least_costly_network_design, experiment, bound, MASpectrum(10), cost)
    describe("least costly", design, seconds)
    white, seconds = timed(white_excitation_design, experiment, bound, cost)
    describe("white on every node", white, seconds)
    brute, seconds = timed(single_node_designs, experiment, bound, MASpectrum(10), cost)
    for node, single in brute.designs.items():
        describe(f"only {node}", single, seconds / len(brute.designs))
    for node, reason in brute.failures.items():
        print(f"  only {node}: no design ({reason})")
    best = brute.designs[brute.best]
    print(
        f"  white / least costly = {white.cost / design.cost:.3f}; best single node "
        f"{brute.best}: {best.cost / design.cost:.3f} x; the optimum excites "
        f"{len(design.excited)} node(s)"
    )
    return design, white


def variance_monte_carlo(design, runs: int) -> None:
    """Part 2: E|Ĝ − G|²/σ² per frequency, periodic and random realisations."""
    predicted = design.module_variance(DESIGN_OMEGA) / DESIGN_VARIANCE
    print(f"2. Monte Carlo, {runs} runs, N = {design.experiment.n_samples}")
    print(f"  ω                 {np.round(DESIGN_OMEGA, 2)}")
    print(f"  predicted/σ²      {np.round(predicted, 3)}")
    for periodic in (True, False):
        errors, seconds = timed(design_monte_carlo, design, runs, 2013, periodic=periodic)
        ratio = np.abs(errors) ** 2 / DESIGN_VARIANCE
        mean, se = ratio.mean(axis=0), ratio.std(axis=0, ddof=1) / np.sqrt(runs)
        met = int(np.sum(mean <= 1.0 + 2.0 * se))
        label = "periodic" if periodic else "random  "
        print(f"  {label} emp/σ²   {np.round(mean, 3)}")
        print(f"           s.e.     {np.round(se, 3)}")
        print(
            f"  {label}: bound met within 2 s.e. at {met}/{mean.size} frequencies; worst "
            f"{mean.max():.3f} ± {se[np.argmax(mean)]:.3f}; emp/pred "
            f"{np.round(mean / predicted, 3).min()}–{np.round(mean / predicted, 3).max()}; "
            f"{seconds:.0f} s CPU"
        )


def application_monte_carlo(experiment, runs: int) -> None:
    """Part 3: the satisfaction rate of the application bound, design and white reference."""
    bound = ModuleApplicationBound(HESSIAN, gamma=1e-3, alpha=0.9)
    print(f"3. application bound on G_21 only (γ = 1e-3, α = 0.9), {runs} runs")
    design = least_costly_network_design(experiment, bound, MASpectrum(10))
    white = white_excitation_design(experiment, bound)
    for label, chosen in (("least costly", design), ("white on every node", white)):
        errors = _module_errors(chosen, runs)
        value = 0.5 * np.einsum("ri,ij,rj->r", errors, HESSIAN, errors)
        rate = float(np.mean(value <= 1e-3))
        se = np.sqrt(rate * (1 - rate) / runs)
        print(
            f"  {label}: cost {chosen.cost:.4g}, excited {chosen.excited}; "
            f"P(V <= γ) = {rate:.3f} ± {se:.3f} (required >= 0.9, asymptotic "
            f"{_predicted_rate(chosen.module_covariance):.4f})"
        )
    print(f"  white / least costly = {white.cost / design.cost:.3f}")
    brute = single_node_designs(experiment, bound, MASpectrum(10))
    costs = ", ".join(f"{node} {single.cost:.4g}" for node, single in brute.designs.items())
    print(
        f"  single nodes: {costs}; best {brute.best} "
        f"({brute.designs[brute.best].cost / design.cost:.6f} x the least costly design)"
    )


def _predicted_rate(covariance: np.ndarray) -> float:
    """P(½ δᵀ V'' δ ≤ γ) for δ ~ N(0, P_GG): Σ λ_i z_i² ≤ 1, λ = eig(½ V''^½ P V''^½)/γ,
    by 10⁶ Gaussian draws (seed 0; s.e. < 1e-4 near 0.99). It is at least
    P(χ²(2) ≤ χ²_0.9(5)) = 0.990 whenever the bound holds (λ_i ≤ 1/χ²_0.9(5)),
    above α = 0.9 because the ellipsoid has k = 5 dimensions and V two."""
    root = np.linalg.cholesky(HESSIAN)
    scales = np.linalg.eigvalsh(0.5 * root.T @ covariance @ root) / 1e-3
    draws = np.random.default_rng(0).standard_normal((1_000_000, scales.size))
    return float(np.mean(draws**2 @ scales <= 1.0))


def _module_errors(design, runs: int) -> np.ndarray:
    """θ̂_G − θ0_G of the module's (b, f) over ``runs`` identifications (periodic r)."""
    theta = design.experiment.theta
    fits = designed_fits(design, runs, seed=7)
    return np.array(
        [fit.estimate.theta[fit.module_parameters] - theta[fit.module_parameters] for fit in fits]
    )


def main() -> None:
    """All parts, in turn."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    arguments = parser.parse_args()
    experiment = design_experiment()
    bound = ModuleVarianceBound(DESIGN_VARIANCE, DESIGN_OMEGA)
    design, _ = designs(experiment, bound)
    designs(experiment, bound, NetworkCost(nodes={"w2": 1.0}), "power r induces in w2")
    every = NetworkCost(nodes=dict.fromkeys(experiment.network.nodes, 1.0))
    designs(experiment, bound, every, "power r induces in all nodes")
    variance_monte_carlo(design, arguments.runs)
    application_monte_carlo(experiment, arguments.runs)


if __name__ == "__main__":
    main()
