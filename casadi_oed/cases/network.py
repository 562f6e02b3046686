"""The six-node network with loops of the network examples and tests (Bombois (2013) §11.3).

Target module G_21 (w1 → w2), with the parallel path w1 → w3 → w2 and the loops
w2 → w4 → w5 → w2, w2 → w4 → w1 → w2 and w2 → w4 → w5 → w6 → w3 → w2; every
module a first-order transfer z⁻¹ B / A with one delay, so every loop has one.
The nodes w1, w3, w4, w6 can be excited; measuring a node costs 1, except w3
(3) and w5 (2).
"""

from __future__ import annotations

from typing import Any

from ..network import Module, Network

__all__ = ["SIX_NODES", "six_node_network"]

#: The node names, in the network's order.
SIX_NODES = ("w1", "w2", "w3", "w4", "w5", "w6")


def _delayed(b: list[float], a: tuple[float, ...] = ()) -> tuple[list[float], list[float]]:
    """z⁻¹ B / A with B = b, A = 1 + a1 z⁻¹ + ... (the toolbox's (numerator, denominator))."""
    return [0.0, *b], [1.0, *a]


def six_node_network(**changes: Any) -> Network:
    """The network, with any :class:`~casadi_oed.network.Network` argument replaced.

    Parameters
    ----------
    **changes
        Keyword arguments of :class:`~casadi_oed.network.Network` that replace
        the defaults (``nodes``, ``modules``, ``excited``, ``costs``, or
        e.g. ``noise_variances``).

    Returns
    -------
    Network
    """
    modules = [
        Module("w1", "w2", _delayed([0.8], (-0.5,))),
        Module("w1", "w3", _delayed([0.6])),
        Module("w3", "w2", _delayed([0.5], (0.3,))),
        Module("w2", "w4", _delayed([0.5])),
        Module("w4", "w5", _delayed([0.5], (-0.2,))),
        Module("w5", "w2", _delayed([-0.3])),
        Module("w4", "w1", _delayed([0.2])),
        Module("w6", "w3", _delayed([0.5])),
        Module("w6", "w5", _delayed([0.4])),
        Module("w5", "w6", _delayed([0.3])),
    ]
    settings: dict[str, Any] = {
        "nodes": list(SIX_NODES),
        "modules": modules,
        "excited": ["w1", "w3", "w4", "w6"],
        "costs": {"w1": 1, "w2": 1, "w3": 3, "w4": 1, "w5": 2, "w6": 1},
    }
    settings.update(changes)
    return Network(**settings)
