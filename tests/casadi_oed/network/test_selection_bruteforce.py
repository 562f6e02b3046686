"""The predictor-input selection against brute force on random graphs.

For each of 60 random networks (4 to 6 nodes, fixed seed) and every subset D
of the measurable nodes containing the source, the conditions are judged here
by enumerating every simple path and every simple loop with a depth-first
search written for this test (no code of the package), and separately by the
immersion: D gives G̃_ji = G_ji at three frequencies iff the parallel paths and
the loops through the output are blocked (a genuinely different computation —
matrix elimination of the unmeasured nodes in the frequency domain).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from casadi_oed.errors import UnstableModelError
from casadi_oed.network import (
    Method,
    Module,
    Network,
    cheapest_set,
    consistent_sets,
    immersed_module,
    informativity_rank,
)

OMEGA = np.array([0.37, 1.21, 2.53])
N_GRAPHS = 60


def _all_simple_paths(edges: set[tuple[str, str]], start: str, end: str) -> list[list[str]]:
    """Every simple path start → ... → end (a loop when start == end), by recursion."""
    found: list[list[str]] = []

    def extend(path: list[str]) -> None:
        for a, b in sorted(edges):
            if a != path[-1]:
                continue
            if b == end:
                found.append([*path, b])
            elif b not in path:
                extend([*path, b])

    extend([start])
    return found


def _brute_conditions(edges, source, target, inputs, sources_of_disturbance):
    """(parallel paths and loops blocked, no confounding), from explicit path lists."""
    interior_hits = lambda path: any(node in inputs for node in path[1:-1])  # noqa: E731
    parallel = [p for p in _all_simple_paths(edges, source, target) if p != [source, target]]
    loops = _all_simple_paths(edges, target, target)
    blocked = all(interior_hits(p) for p in parallel) and all(interior_hits(p) for p in loops)
    measured = set(inputs) | {target}
    nodes = {a for a, _ in edges} | {b for _, b in edges}
    confounded = False
    for u in sorted(sources_of_disturbance - measured):
        free = lambda path: not any(n in measured for n in path[1:-1])  # noqa: E731
        reaches_target = any(free(p) for p in _all_simple_paths(edges, u, target))
        reaches_input = any(
            free(p) for k in inputs if k in nodes for p in _all_simple_paths(edges, u, k)
        )
        confounded |= reaches_target and reaches_input
    return blocked, not confounded


def _random_network(rng: np.random.Generator) -> Network:
    while True:
        size = int(rng.integers(4, 7))
        nodes = [f"w{k + 1}" for k in range(size)]
        pairs = [(a, b) for a in nodes for b in nodes if a != b]
        chosen = [p for p in pairs if rng.random() < 0.3 or p == ("w1", "w2")]
        modules = [
            Module(a, b, ([0.0, rng.uniform(-0.6, 0.6)], [1.0, rng.uniform(-0.5, 0.5)]))
            for a, b in chosen
        ]
        measurable = ["w1", "w2", *[n for n in nodes[2:] if rng.random() < 0.8]]
        try:
            return Network(
                nodes,
                modules,
                noise_variances={n: float(rng.random() < 0.7) for n in nodes},
                excited=[n for n in nodes if rng.random() < 0.6],
                measurable=measurable,
                costs={n: float(rng.integers(1, 5)) for n in measurable},
            )
        except UnstableModelError:
            continue


@pytest.fixture(scope="module")
def graphs() -> list[Network]:
    rng = np.random.default_rng(20130611)
    return [_random_network(rng) for _ in range(N_GRAPHS)]


def _subsets(network: Network):
    others = [n for n in network.measurable if n not in ("w1", "w2")]
    for size in range(len(others) + 1):
        for extra in itertools.combinations(others, size):
            yield tuple(n for n in network.nodes if n in {"w1", *extra})


def test_the_consistent_sets_are_those_of_the_brute_force(graphs):
    nontrivial = 0
    for network in graphs:
        edges = {(m.source, m.target) for m in network.modules}
        disturbed = {n for n in network.nodes if network.is_noisy(n) or n in network.excited}
        brute = {Method.TWO_STAGE: set(), Method.DIRECT: set()}
        for inputs in _subsets(network):
            blocked, unconfounded = _brute_conditions(edges, "w1", "w2", inputs, disturbed)
            if blocked:
                brute[Method.TWO_STAGE].add(inputs)
            if blocked and unconfounded:
                brute[Method.DIRECT].add(inputs)
        for method, expected in brute.items():
            assert set(consistent_sets(network, "w1", "w2", method=method)) == expected
        nontrivial += len(brute[Method.DIRECT]) < len(brute[Method.TWO_STAGE])
        nontrivial += len(brute[Method.TWO_STAGE]) < 2 ** (len(network.measurable) - 2)
    # The random graphs exercise every condition: many have blocked paths or confounding.
    assert nontrivial >= 30


def test_a_set_blocks_paths_and_loops_iff_the_immersed_module_is_the_module(graphs):
    checked = 0
    for network in graphs:
        true_module = network.module("w1", "w2").frequency_response(OMEGA)
        blocking = set(consistent_sets(network, "w1", "w2", method=Method.TWO_STAGE))
        for inputs in _subsets(network):
            immersed = immersed_module(network, "w1", "w2", inputs, OMEGA)
            equal = np.allclose(immersed, true_module, rtol=1e-9, atol=1e-12)
            assert equal == (inputs in blocking), (network.successors(), inputs)
            checked += 1
    assert checked >= 300


def test_the_cheapest_set_costs_the_least_among_the_informative_consistent_sets(graphs):
    compared = 0
    for network in graphs:
        for method in Method:
            sets = consistent_sets(network, "w1", "w2", method=method)
            informative = [
                s for s in sets if np.subtract(*informativity_rank(network, "w2", s, method)) >= 0
            ]
            if not informative:
                continue
            best = min(sum(network.costs[n] for n in (*s, "w2")) for s in informative)
            choice = cheapest_set(network, "w1", "w2", method=method)
            assert choice.cost == best
            assert choice.predictor_inputs in informative
            compared += 1
    assert compared >= 60
