"""Identification of one module inside a dynamic network (Bombois (2013) §11.3).

A :class:`Network` of nodes w_j = Σ_k G_jk(q) w_k + r_j + v_j with a known
topology; its simulation; the graph analysis that says which nodes to measure
for a consistent estimate of a target module G_ji (predictor-input selection)
and the immersed module one converges to otherwise; the MISO estimate of the
module by the direct and the two-stage methods, with its covariance.
"""

from __future__ import annotations

from .drawing import plot_network, save_network_figure
from .estimation import ModuleEstimate, TwoStageSettings, identify_module
from .immersion import immersed_module, immersed_modules
from .model import Module, Network
from .search import PredictorSelection, cheapest_set, consistent_sets
from .selection import (
    Method,
    check_predictor_inputs,
    informativity_rank,
    instruments,
    loops_without_delay,
    predictor_conditions,
)
from .simulation import NetworkData, simulate_network

__all__ = [
    "Method",
    "Module",
    "ModuleEstimate",
    "Network",
    "NetworkData",
    "PredictorSelection",
    "TwoStageSettings",
    "cheapest_set",
    "check_predictor_inputs",
    "consistent_sets",
    "identify_module",
    "immersed_module",
    "immersed_modules",
    "informativity_rank",
    "instruments",
    "loops_without_delay",
    "plot_network",
    "predictor_conditions",
    "save_network_figure",
    "simulate_network",
]
