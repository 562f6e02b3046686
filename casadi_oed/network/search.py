"""The consistent predictor-input sets among the measurable nodes, and the cheapest one."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from ..errors import InputError, NotInformativeError
from .model import Network
from .paths import describe_path
from .selection import (
    Method,
    _method,
    graph_conditions_hold,
    informativity_rank,
    loops_without_delay,
    predictor_conditions,
)

__all__ = ["PredictorSelection", "cheapest_set", "consistent_sets"]

# 2**16 candidate subsets, each a few breadth-first searches: well under a second.
MAX_CANDIDATES = 16


@dataclass(frozen=True)
class PredictorSelection:
    """The cheapest consistent choice of measured nodes for one target module.

    Attributes
    ----------
    source, target : str
        The target module's arrow w_source → w_target.
    method : Method
    predictor_inputs : tuple of str
        D (source included), in node order; the measured nodes are D and the target.
    cost : float
        Sum of the measurement costs of D and the target.
    """

    source: str
    target: str
    method: Method
    predictor_inputs: tuple[str, ...]
    cost: float

    @property
    def measured(self) -> tuple[str, ...]:
        """The predictor inputs and the target."""
        return (*self.predictor_inputs, self.target)


def _candidates(network: Network, source: str, target: str) -> list[str]:
    network.module(source, target)
    for role, node in (("source", source), ("target", target)):
        if node not in network.measurable:
            raise InputError(
                f"the {role} {node!r} of the target module must be measurable; measurable "
                f"nodes: {list(network.measurable)}"
            )
    candidates = [n for n in network.measurable if n not in (source, target)]
    if len(candidates) > MAX_CANDIDATES:
        raise InputError(
            f"{len(candidates)} measurable nodes besides the module's ends; the exhaustive "
            f"selection handles at most {MAX_CANDIDATES} (restrict measurable)"
        )
    return candidates


def _require_delays(network: Network, target: str, method: Method) -> None:
    undelayed = loops_without_delay(network, target)
    if method is Method.DIRECT and undelayed:
        raise InputError(
            f"the direct method needs a delay in every loop through the output {target!r}; "
            f"no module of the loop {describe_path(undelayed[0])} has one"
        )


def consistent_sets(
    network: Network, source: str, target: str, *, method: Method = Method.DIRECT
) -> tuple[tuple[str, ...], ...]:
    """Every set of predictor inputs among the measurable nodes meeting the graph conditions.

    The conditions of :mod:`casadi_oed.network.selection` — parallel paths
    and loops through the output blocked, and for the direct method no
    confounding — judged by reachability on every subset of the measurable
    nodes (the source always included, the target never).

    Returns
    -------
    tuple of tuple of str
        The predictor-input sets, by increasing cost, then size, then node order.

    Raises
    ------
    InputError
        Unknown nodes, a missing target module, an unmeasurable source or target,
        or (direct method) a loop through the output without delay, named.
    """
    method = _method(method)
    candidates = _candidates(network, source, target)
    _require_delays(network, target, method)
    found = []
    for size in range(len(candidates) + 1):
        for extra in itertools.combinations(candidates, size):
            chosen = {source, *extra}
            inputs = tuple(n for n in network.nodes if n in chosen)
            if graph_conditions_hold(network, source, target, inputs, method):
                found.append(inputs)
    order = {node: k for k, node in enumerate(network.nodes)}
    return tuple(
        sorted(
            found,
            key=lambda s: (
                sum(network.costs[n] for n in s),
                len(s),
                [order[n] for n in s],
            ),
        )
    )


def cheapest_set(
    network: Network, source: str, target: str, *, method: Method = Method.DIRECT
) -> PredictorSelection:
    """The least costly consistent and informative predictor inputs for G_target,source.

    Raises
    ------
    InputError
        When no set of measurable nodes is consistent: the message names the
        condition that fails with every measurable node measured, and its path.
    NotInformativeError
        When consistent sets exist but the excitation reaches none of them enough.
    """
    method = _method(method)
    sets = consistent_sets(network, source, target, method=method)
    if not sets:
        everything = (source, *_candidates(network, source, target))
        failing = [
            c
            for c in predictor_conditions(network, source, target, everything, method=method)
            if not c.passed and c.name != "informative"
        ]
        reason = f"'{failing[0].name}' — {failing[0].detail}" if failing else "none named"
        raise InputError(
            f"no set of measurable nodes {list(network.measurable)} gives a consistent "
            f"{method.value} estimate of the module {source} → {target}; with all of them "
            f"measured the condition {reason}"
        )
    for inputs in sets:
        rank, needed = informativity_rank(network, target, inputs, method)
        if rank >= needed:
            cost = sum(network.costs[n] for n in (*inputs, target))
            return PredictorSelection(source, target, method, inputs, float(cost))
    raise NotInformativeError(
        f"the {len(sets)} consistent predictor-input sets for the module {source} → {target} "
        f"are not informative with the excited nodes {list(network.excited)} "
        f"({method.value} method): excite more nodes that reach the predictor inputs",
        directions=[],
        parameter_names=[],
    )
