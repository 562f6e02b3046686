"""The immersed network: the modules seen between measured nodes when the others are not.

Eliminating the unmeasured nodes U from w = G w + s (Dankers et al., C.59 and
S.03 of Bombois (2013)) gives, between the measured nodes M,

    w_M = Ĝ w_M + s̃,   Ĝ = G_MM + G_MU (I − G_UU)⁻¹ G_UM,

and a loop that leaves a measured node w_m and returns to it through
unmeasured nodes only becomes a self-loop Ĝ_mm. A prediction-error estimate of
the module G_mk regresses w_m on the other measured nodes, so it converges to
the immersed module with the self-loop divided out,

    G̃_mk = Ĝ_mk / (1 − Ĝ_mm)   (k ≠ m),   G̃_mm = 0.

Everything is evaluated on the unit circle (frequency responses).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from ..checks import as_frequencies
from ..errors import InputError, InputTypeError
from .model import Network, _known_node

__all__ = ["immersed_module", "immersed_modules", "measured_nodes"]


def measured_nodes(
    network: Network, nodes: Iterable[str], name: str = "measured"
) -> tuple[str, ...]:
    """The named nodes, checked, without repetition, in the network's node order."""
    if not isinstance(network, Network):
        raise InputTypeError(f"network must be a Network, got {type(network).__name__}")
    if isinstance(nodes, str) or not isinstance(nodes, Iterable):
        raise InputTypeError(f"{name} must be a collection of node names, got {nodes!r}")
    chosen = {_known_node(node, f"{name} entry", network.nodes) for node in nodes}
    return tuple(node for node in network.nodes if node in chosen)


def immersed_modules(network: Network, measured: Iterable[str], omega: Any) -> np.ndarray:
    """G̃(e^{jω}) between the measured nodes, (F, M, M), in the network's node order.

    Parameters
    ----------
    network : Network
    measured : collection of str
        The measured nodes M (at least two).
    omega : array_like
        Frequencies in rad/sample.
    """
    kept = measured_nodes(network, measured)
    if len(kept) < 2:
        raise InputError(f"measured must name at least 2 nodes, got {list(kept)}")
    omega = as_frequencies(omega)
    response = network.frequency_response(omega)
    m_index = [network.nodes.index(node) for node in kept]
    u_index = [k for k in range(len(network.nodes)) if k not in m_index]
    g_mm = response[:, m_index][:, :, m_index]
    if u_index:
        g_mu = response[:, m_index][:, :, u_index]
        g_um = response[:, u_index][:, :, m_index]
        g_uu = response[:, u_index][:, :, u_index]
        loop = np.eye(len(u_index)) - g_uu
        g_mm = g_mm + g_mu @ np.linalg.solve(loop, g_um)
    self_loop = np.diagonal(g_mm, axis1=1, axis2=2)
    immersed = g_mm / (1.0 - self_loop)[:, :, None]
    diagonal = np.arange(len(kept))
    immersed[:, diagonal, diagonal] = 0.0
    return immersed


def immersed_module(
    network: Network, source: str, target: str, predictor_inputs: Iterable[str], omega: Any
) -> np.ndarray:
    """G̃_ji(e^{jω}), (F,): the module a MISO estimate of w_target on the predictor inputs sees.

    ``predictor_inputs`` must contain ``source`` and not ``target``; the
    measured nodes are the predictor inputs and the target.
    """
    inputs = measured_nodes(network, predictor_inputs, "predictor_inputs")
    source = _known_node(source, "source", network.nodes)
    target = _known_node(target, "target", network.nodes)
    if source not in inputs:
        raise InputError(f"predictor_inputs must contain the source {source!r}, got {list(inputs)}")
    if target in inputs:
        raise InputError(f"predictor_inputs must not contain the target {target!r}")
    kept = measured_nodes(network, (*inputs, target))
    immersed = immersed_modules(network, kept, omega)
    return immersed[:, kept.index(target), kept.index(source)]
