"""Networks shared by the network tests: a 6-node network with loops, worked by hand."""

from __future__ import annotations

from casadi_oed.network import Module, Network


def _delayed(b: list[float], a: tuple[float, ...] = ()) -> tuple[list[float], list[float]]:
    """z⁻¹ B / A with B = b, A = 1 + a1 z⁻¹ + ... ."""
    return [0.0, *b], [1.0, *a]


def six_node_network(**changes) -> Network:
    """Target G_21 (w1 → w2) with the parallel path w1 → w3 → w2 and the loops
    w2 → w4 → w5 → w2, w2 → w4 → w1 → w2 and w2 → w4 → w5 → w6 → w3 → w2."""
    modules = [
        Module("w1", "w2", _delayed([0.8], (-0.5,))),
        Module("w1", "w3", _delayed([0.6])),
        Module("w3", "w2", _delayed([0.5], (-0.3,))),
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
