"""Predictor-input selection: which measured nodes give a consistent estimate of G_ji.

Bombois (2013) §11.3 and the papers it cites (J.21, C.59, S.03: Van den Hof,
Dankers, Heuberger and Bombois). The estimate of the target module G_ji
(arrow w_i → w_j) is a MISO prediction-error estimate of w_j on the predictor
inputs D (i ∈ D, j ∉ D, the measured nodes are D ∪ {j}). Its limit is the
immersed module G̃_ji (:mod:`casadi_oed.network.immersion`), which equals G_ji
when

(a) *parallel paths*: every path from w_i to w_j other than the module G_ji
    passes through a node of D;
(b) *loops*: every loop through w_j passes through a node of D.

The direct method needs in addition

(c) *no confounding*: no unmeasured node u with a disturbance (v_u, or an
    excitation r_u the predictor does not use) reaches both w_j and a predictor
    input through unmeasured nodes only — its signal would sit in the output
    noise and in the regressor at once;
(d) a delay in every loop through w_j, and a full-order noise model.

The two-stage method projects the predictor inputs on the excitations r that
do not reach w_j through unmeasured nodes only (its instruments), so (a) and
(b) suffice. Both methods need informative data: the predictor inputs (and
w_j for the direct method) must be excited by independent sources at almost
every frequency.
"""

from __future__ import annotations

import enum
import itertools
from collections.abc import Iterable
from typing import Any

import numpy as np

from ..criteria import Criterion
from ..errors import InputError, InputTypeError, NotInformativeError
from .immersion import measured_nodes
from .model import Network, _known_node
from .paths import describe_path, path_through, simple_cycles

__all__ = [
    "Method",
    "check_predictor_inputs",
    "confounding",
    "graph_conditions_hold",
    "informativity_rank",
    "instruments",
    "loops_without_delay",
    "predictor_conditions",
]

# Frequencies (rad/sample) of the generic-rank test: irrational multiples of π
# so that no structured cancellation sits exactly on one of them.
RANK_FREQUENCIES = np.array([0.3141, 0.9273, 1.7321, 2.6458])


class Method(enum.Enum):
    """How the target module is estimated."""

    DIRECT = "direct"
    TWO_STAGE = "two-stage"


def _method(method: Any) -> Method:
    if not isinstance(method, Method):
        raise InputTypeError(
            f"method must be a Method ({', '.join(f'Method.{m.name}' for m in Method)}), "
            f"got {method!r}"
        )
    return method


def target_and_inputs(
    network: Network, source: Any, target: Any, predictor_inputs: Iterable[str]
) -> tuple[str, str, tuple[str, ...]]:
    """Checked (source, target, predictor inputs); the target module must exist."""
    inputs = measured_nodes(network, predictor_inputs, "predictor_inputs")
    network.module(source, target)
    if source not in inputs:
        raise InputError(f"predictor_inputs must contain the source {source!r}, got {list(inputs)}")
    if target in inputs:
        raise InputError(
            f"predictor_inputs must not contain the target {target!r} (it is the output)"
        )
    return source, target, inputs


def _unmeasured_path(
    network: Network, start: str, goals: Iterable[str], measured: tuple[str, ...]
) -> list[str] | None:
    return path_through(network.successors(), start, set(goals), lambda node: node not in measured)


def _is_source(network: Network, node: str) -> bool:
    return network.is_noisy(node) or node in network.excited


def confounding(
    network: Network, target: str, inputs: tuple[str, ...]
) -> tuple[str, list[str], list[str]] | None:
    """(u, path u ⇝ target, path u ⇝ input) through unmeasured nodes, or None."""
    measured = (*inputs, target)
    for node in network.nodes:
        if node in measured or not _is_source(network, node):
            continue
        to_target = _unmeasured_path(network, node, [target], measured)
        to_input = _unmeasured_path(network, node, inputs, measured)
        if to_target is not None and to_input is not None:
            return node, to_target, to_input
    return None


def graph_conditions_hold(
    network: Network, source: str, target: str, inputs: tuple[str, ...], method: Method
) -> bool:
    """(a), (b) and, for the direct method, (c) — reachability only, inputs already checked."""
    successors = network.successors()
    passable = lambda node: node not in inputs  # noqa: E731 — a one-line predicate
    if path_through(successors, source, {target}, passable, skip_edge=(source, target)):
        return False
    if path_through(successors, target, {target}, passable):
        return False
    return method is Method.TWO_STAGE or confounding(network, target, inputs) is None


def loops_without_delay(network: Network, target: str) -> list[list[str]]:
    """The loops through ``target`` in which no module has a delay."""
    measured_nodes(network, ())  # checks the network
    target = _known_node(target, "target", network.nodes)
    delayed = {(m.source, m.target) for m in network.modules if m.has_delay}
    found = []
    for loop in simple_cycles(network.successors(), through=target):
        closed = [*loop, loop[0]]
        if not any(edge in delayed for edge in itertools.pairwise(closed)):
            found.append(closed)
    return found


def instruments(network: Network, target: str, predictor_inputs: Iterable[str]) -> tuple[str, ...]:
    """The excited nodes whose r the two-stage method projects on.

    An excitation at a measured node, or at an unmeasured node without a path
    to w_target through unmeasured nodes only (otherwise its r is part of the
    output's disturbance and would correlate with the projection).
    """
    inputs = measured_nodes(network, predictor_inputs, "predictor_inputs")
    measured = (*inputs, _known_node(target, "target", network.nodes))
    return tuple(
        node
        for node in network.excited
        if node in measured or _unmeasured_path(network, node, [target], measured) is None
    )


def informativity_rank(
    network: Network, target: str, predictor_inputs: Iterable[str], method: Method
) -> tuple[int, int]:
    """(generic rank, rank needed) of the transfer from the sources to the regressors.

    Direct method: from every disturbance e and excitation r to [w_j; w_D].
    Two-stage: from the instruments r to w_D. The rank is the largest numerical
    rank over a few frequencies.
    """
    method = _method(method)
    inputs = measured_nodes(network, predictor_inputs, "predictor_inputs")
    target = _known_node(target, "target", network.nodes)
    if method is Method.DIRECT:
        rows = (target, *inputs)
        noisy = [n for n in network.nodes if network.is_noisy(n)]
        columns = [*network.excited, *noisy]
    else:
        rows = inputs
        columns = list(instruments(network, target, inputs))
    if not columns:
        return 0, len(rows)
    closed = np.linalg.inv(
        np.eye(len(network.nodes)) - network.frequency_response(RANK_FREQUENCIES)
    )
    row_index = [network.nodes.index(n) for n in rows]
    col_index = [network.nodes.index(n) for n in columns]
    ranks = [
        np.linalg.matrix_rank(block[np.ix_(row_index, col_index)], tol=1e-9) for block in closed
    ]
    return int(max(ranks)), len(rows)


def predictor_conditions(
    network: Network,
    source: str,
    target: str,
    predictor_inputs: Iterable[str],
    *,
    method: Method = Method.DIRECT,
) -> tuple[Criterion, ...]:
    """Each consistency condition for the predictor inputs, passed or not, with its reason.

    Returns
    -------
    tuple of Criterion
        ``parallel paths``, ``loops through the output``, and for the direct
        method ``no confounding`` and ``delay in every loop``; then
        ``informative``. A failing criterion's detail names the path or loop.
    """
    method = _method(method)
    source, target, inputs = target_and_inputs(network, source, target, predictor_inputs)
    blocked = lambda node: node not in inputs  # noqa: E731 — a one-line predicate
    successors = network.successors()
    parallel = path_through(successors, source, {target}, blocked, skip_edge=(source, target))
    loop = path_through(successors, target, {target}, blocked)
    criteria = [
        Criterion(
            "parallel paths",
            parallel is None,
            "every path from the source other than the module meets a predictor input"
            if parallel is None
            else f"the parallel path {describe_path(parallel)} avoids every predictor input",
        ),
        Criterion(
            "loops through the output",
            loop is None,
            "every loop through the output meets a predictor input"
            if loop is None
            else f"the loop {describe_path(loop)} avoids every predictor input",
        ),
    ]
    if method is Method.DIRECT:
        criteria.extend(_direct_criteria(network, target, inputs))
    rank, needed = informativity_rank(network, target, inputs, method)
    criteria.append(
        Criterion(
            "informative",
            rank >= needed,
            f"generic rank {rank} of the excitation of the regressors, {needed} needed",
        )
    )
    return tuple(criteria)


def _direct_criteria(network: Network, target: str, inputs: tuple[str, ...]) -> list[Criterion]:
    confounded = confounding(network, target, inputs)
    undelayed = loops_without_delay(network, target)
    if confounded is None:
        detail = "no unmeasured disturbance reaches both the output and a predictor input"
    else:
        node, to_target, to_input = confounded
        detail = (
            f"the disturbance at the unmeasured node {node} reaches the output by "
            f"{describe_path(to_target)} and the predictor input {to_input[-1]} by "
            f"{describe_path(to_input)}, through unmeasured nodes only"
        )
    return [
        Criterion("no confounding", confounded is None, detail),
        Criterion(
            "delay in every loop",
            not undelayed,
            "every loop through the output has a delay"
            if not undelayed
            else f"the loop {describe_path(undelayed[0])} through the output has no delay",
        ),
    ]


def check_predictor_inputs(
    network: Network,
    source: str,
    target: str,
    predictor_inputs: Iterable[str],
    *,
    method: Method = Method.DIRECT,
) -> None:
    """Raise when the predictor inputs do not give a consistent estimate of G_target,source.

    Raises
    ------
    InputError
        Naming the first failing graph condition and the path or loop that breaks it.
    NotInformativeError
        When the conditions hold but the excitation does not reach the regressors.
    """
    _, _, inputs = target_and_inputs(network, source, target, predictor_inputs)
    for criterion in predictor_conditions(network, source, target, inputs, method=method):
        if criterion.passed:
            continue
        message = (
            f"predictor_inputs {list(inputs)} give no consistent {_method(method).value} "
            f"estimate of the module {source} → {target}: condition '{criterion.name}' fails — "
            f"{criterion.detail}"
        )
        if criterion.name == "informative":
            raise NotInformativeError(
                message + "; excite more nodes that reach the predictor inputs",
                np.zeros((0, 0)),
                [],
            )
        raise InputError(message)
