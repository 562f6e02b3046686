"""Graph algorithms on the topology of a dynamic network (no dynamics, no estimation).

The graph is given by its successor lists ``{node: (successor, ...)}``; an arrow
w_k → w_j is a module G_jk. Every function here is a plain directed-graph
algorithm: reachability through allowed nodes (with the path that reaches),
strongly connected components (Tarjan) and the simple cycles through a node.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence

Successors = Mapping[str, Sequence[str]]

__all__ = ["describe_path", "path_through", "simple_cycles", "strongly_connected_components"]


def describe_path(path: Sequence[str]) -> str:
    """``w1 → w2 → w3`` for the node sequence of a path or a loop."""
    return " → ".join(path)


def path_through(
    successors: Successors,
    start: str,
    goals: Collection[str],
    passable: Callable[[str], bool],
    *,
    skip_edge: tuple[str, str] | None = None,
) -> list[str] | None:
    """A shortest path from ``start`` to a node of ``goals`` whose interior nodes are passable.

    Breadth-first search: the start and the reached goal need not be passable,
    every node strictly between them must. ``skip_edge`` = (source, target) is
    an arrow that may not be used (the target module when looking for parallel
    paths). A goal equal to ``start`` asks for a loop through ``start``.

    Returns
    -------
    list of str or None
        The nodes of the path, start and goal included, or None when every such
        path is blocked.
    """
    parent: dict[str, str] = {}
    queue: deque[str] = deque([start])
    seen = {start}
    while queue:
        node = queue.popleft()
        for nxt in successors.get(node, ()):
            if (node, nxt) == skip_edge:
                continue
            if nxt in goals:
                path = [nxt, node]
                while path[-1] != start:
                    path.append(parent[path[-1]])
                return path[::-1]
            if nxt in seen or not passable(nxt):
                continue
            seen.add(nxt)
            parent[nxt] = node
            queue.append(nxt)
    return None


def strongly_connected_components(successors: Successors) -> list[list[str]]:
    """The strongly connected components (Tarjan), each in the order of the node list."""
    order = {node: position for position, node in enumerate(successors)}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in successors.get(node, ()):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            components.append(sorted(component, key=order.__getitem__))

    for node in successors:
        if node not in index:
            visit(node)
    return components


def simple_cycles(successors: Successors, through: str | None = None) -> list[list[str]]:
    """Every simple cycle of the graph (or only those through ``through``), each once.

    A cycle is listed from its first node in the node order (from ``through``
    when given), without repeating it at the end. Depth-first enumeration: the
    number of cycles grows exponentially with the graph, which is meant for the
    small graphs of module selection.
    """
    nodes = list(successors)
    position = {node: k for k, node in enumerate(nodes)}
    starts: Iterable[str] = nodes if through is None else [through]
    cycles: list[list[str]] = []
    for start in starts:
        # through=None: a cycle is found from its smallest node only, so once.
        allowed = (
            (lambda node, s=start: position[node] > position[s])
            if through is None
            else (lambda node: True)
        )
        stack: list[tuple[str, list[str]]] = [(start, [start])]
        while stack:
            node, path = stack.pop()
            for nxt in successors.get(node, ()):
                if nxt == start:
                    cycles.append(list(path))
                elif nxt not in path and allowed(nxt):
                    stack.append((nxt, [*path, nxt]))
    return cycles
