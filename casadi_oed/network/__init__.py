"""Identification of one module inside a dynamic network (Bombois (2013) §11.3).

A :class:`Network` of nodes w_j = Σ_k G_jk(q) w_k + r_j + v_j with a known
topology; its simulation; the graph analysis that says which nodes to measure
for a consistent estimate of a target module G_ji (predictor-input selection)
and the immersed module one converges to otherwise; the MISO estimate of the
module by the direct and the two-stage methods, with its covariance; and the
least costly excitation of the network for that module (which nodes to excite,
with which spectra), the information of the direct estimate being affine in the
excitation spectra.
"""

from __future__ import annotations

from .bounds import ModuleApplicationBound, ModuleVarianceBound, NetworkCost
from .design import (
    NetworkDesign,
    SingleNodeDesigns,
    induced_node_powers,
    least_costly_network_design,
    single_node_designs,
    white_excitation_design,
)
from .design_plots import plot_network_design, save_network_design_figure
from .drawing import plot_network, save_network_figure
from .estimation import ModuleEstimate, TwoStageSettings, identify_module
from .immersion import immersed_module, immersed_modules
from .information import (
    InformationTerms,
    ModuleExperiment,
    module_information,
    module_information_terms,
)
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
    "InformationTerms",
    "Method",
    "Module",
    "ModuleApplicationBound",
    "ModuleEstimate",
    "ModuleExperiment",
    "ModuleVarianceBound",
    "Network",
    "NetworkCost",
    "NetworkData",
    "NetworkDesign",
    "PredictorSelection",
    "SingleNodeDesigns",
    "TwoStageSettings",
    "cheapest_set",
    "check_predictor_inputs",
    "consistent_sets",
    "identify_module",
    "immersed_module",
    "immersed_modules",
    "induced_node_powers",
    "informativity_rank",
    "instruments",
    "least_costly_network_design",
    "loops_without_delay",
    "module_information",
    "module_information_terms",
    "plot_network",
    "plot_network_design",
    "predictor_conditions",
    "save_network_design_figure",
    "save_network_figure",
    "simulate_network",
    "single_node_designs",
    "white_excitation_design",
]
