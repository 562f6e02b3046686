"""A dynamic network of known topology: w_j = Σ_k G_jk(q) w_k + r_j + v_j.

Bombois (2013) §11.3 (Figure 11.1): every node signal w_j is the sum of the
outputs of the modules G_jk pointing at it, an external excitation r_j (on the
excited nodes only) and a disturbance v_j = H_j(q) e_j, e_j white with
variance λ_j, independent across nodes. Modules and noise models follow the
polynomial conventions of :mod:`casadi_oed.polynomials` (a
``control.TransferFunction`` with ``dt=True``, a ``(numerator, denominator)``
pair in z⁻¹ ascending, or a static gain).

Well-posedness: I − G(∞) must be invertible (a loop of modules without delay
whose gains multiply to one has no solution). Stability: (I − G)⁻¹ must be
stable; an unstable network names the loop (or the module outside every loop)
that carries the unstable pole.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ..checks import as_frequencies, as_number, check_keys, known_fields
from ..errors import InputError, InputTypeError, UnstableModelError
from ..polynomials import max_root_modulus, polynomial_on_circle, tf_to_polynomials
from .paths import describe_path, simple_cycles, strongly_connected_components
from .realisation import realise

__all__ = ["Module", "Network"]

# A pole this close to the unit circle counts as unstable (a marginal loop).
STABILITY_MARGIN = 1e-9


def _node_name(value: Any, name: str) -> str:
    if not isinstance(value, str) or not value:
        raise InputTypeError(f"{name} must be a non-empty node name (str), got {value!r}")
    return value


def _known_node(value: Any, name: str, nodes: Sequence[str]) -> str:
    node = _node_name(value, name)
    if node not in nodes:
        raise InputError(f"{name} {node!r} is not a node of the network; nodes: {list(nodes)}")
    return node


def _node_tuple(value: Any, name: str, nodes: Sequence[str]) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence | set | frozenset):
        raise InputTypeError(f"{name} must be a sequence of node names, got {value!r}")
    chosen = tuple(_known_node(item, f"{name} entry", nodes) for item in value)
    if len(set(chosen)) != len(chosen):
        raise InputError(f"{name} lists a node twice: {list(chosen)}")
    return tuple(node for node in nodes if node in chosen)


@known_fields
@dataclass(frozen=True)
class Module:
    """The module G_jk of the arrow w_k → w_j (``source`` = k, ``target`` = j).

    Parameters
    ----------
    source, target : str
        Node names: the module reads w_source and adds to w_target.
    system : control.TransferFunction, (numerator, denominator) or float
        Proper, discrete; stored as z⁻¹ polynomials ``numerator`` and
        ``denominator`` (monic).
    """

    source: str
    target: str
    system: Any
    numerator: np.ndarray = field(init=False, repr=False, compare=False)
    denominator: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _node_name(self.source, "Module source")
        _node_name(self.target, "Module target")
        if self.source == self.target:
            raise InputError(
                f"Module {self.source!r} → {self.target!r} is a self-loop; a node's own dynamics "
                "belong in its modules and noise model"
            )
        label = f"module G_{self.target},{self.source}"
        numerator, denominator = tf_to_polynomials(self.system, label)
        object.__setattr__(self, "numerator", numerator)
        object.__setattr__(self, "denominator", denominator)

    @property
    def feedthrough(self) -> float:
        """G(∞): zero when the module has a delay."""
        return float(self.numerator[0])

    @property
    def has_delay(self) -> bool:
        """True when the module is strictly proper (at least one sample of delay)."""
        return self.feedthrough == 0.0

    def frequency_response(self, omega: np.ndarray) -> np.ndarray:
        """G(e^{jω}) on ``omega`` (rad/sample)."""
        return polynomial_on_circle(self.numerator, omega) / polynomial_on_circle(
            self.denominator, omega
        )


def _noise_model(system: Any, node: str) -> tuple[np.ndarray, np.ndarray]:
    numerator, denominator = tf_to_polynomials(system, f"noise_models[{node!r}]")
    if not math.isclose(numerator[0], 1.0, rel_tol=0, abs_tol=1e-12):
        raise InputError(
            f"noise_models[{node!r}] must be monic (H(∞) = 1, the variance goes in "
            f"noise_variances), got H(∞) = {numerator[0]:g}"
        )
    for label, poly in (("pole", denominator), ("zero", numerator)):
        radius = max_root_modulus(poly)
        if radius >= 1.0 - STABILITY_MARGIN:
            raise UnstableModelError(
                f"noise_models[{node!r}] must be stable and inversely stable; a {label} has "
                f"modulus {radius:.4g} >= 1"
            )
    return numerator, denominator


@known_fields
@dataclass(frozen=True)
class Network:
    """Nodes, modules, disturbances, excitations and measurement costs of a network.

    Parameters
    ----------
    nodes : sequence of str
        Node names w_1, ..., w_L, in the order every array of the package uses.
    modules : sequence of Module
        One module per arrow; at most one per (source, target) pair.
    noise_models : mapping node → system, optional
        Monic, stable and inversely stable H_j; a node left out has H_j = 1.
    noise_variances : mapping node → float, optional
        λ_j ≥ 0 of e_j (default 1); 0 makes the node noise-free.
    excited : sequence of str
        The nodes with an external excitation r_j.
    measurable : sequence of str, optional
        The nodes that can be measured (default: every node).
    costs : mapping node → float, optional
        Cost ≥ 0 of measuring each measurable node (default 1 each).

    Raises
    ------
    InputError
        Ill-posed network (I − G(∞) singular), naming the loop without delay.
    UnstableModelError
        (I − G)⁻¹ unstable, naming the loop or the module that carries the pole.
    """

    nodes: Sequence[str]
    modules: Sequence[Module]
    noise_models: Mapping[str, Any] | None = None
    noise_variances: Mapping[str, float] | None = None
    excited: Sequence[str] = ()
    measurable: Sequence[str] | None = None
    costs: Mapping[str, float] | None = None

    def __post_init__(self) -> None:
        nodes = self._check_nodes()
        modules = self._check_modules(nodes)
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "modules", modules)
        self._check_noise(nodes)
        object.__setattr__(self, "excited", _node_tuple(self.excited, "excited", nodes))
        measurable = nodes if self.measurable is None else self.measurable
        measurable = _node_tuple(measurable, "measurable", nodes)
        object.__setattr__(self, "measurable", measurable)
        costs = check_keys({} if self.costs is None else self.costs, "costs", measurable)
        checked = {
            node: as_number(costs.get(node, 1.0), f"costs[{node!r}]", lower=0.0)
            for node in measurable
        }
        object.__setattr__(self, "costs", MappingProxyType(checked))
        self._check_well_posed()
        self._check_stable()

    def _check_nodes(self) -> tuple[str, ...]:
        if isinstance(self.nodes, str) or not isinstance(self.nodes, Sequence):
            raise InputTypeError(f"nodes must be a sequence of node names, got {self.nodes!r}")
        nodes = tuple(_node_name(node, "nodes entry") for node in self.nodes)
        if len(nodes) < 2:
            raise InputError(f"nodes must name at least 2 nodes, got {list(nodes)}")
        if len(set(nodes)) != len(nodes):
            raise InputError(f"nodes must be distinct, got {list(nodes)}")
        return nodes

    def _check_modules(self, nodes: tuple[str, ...]) -> tuple[Module, ...]:
        if not isinstance(self.modules, Sequence) or isinstance(self.modules, str):
            raise InputTypeError(f"modules must be a sequence of Module, got {self.modules!r}")
        seen: set[tuple[str, str]] = set()
        for module in self.modules:
            if not isinstance(module, Module):
                raise InputTypeError(f"modules entries must be Module, got {module!r}")
            _known_node(module.source, "Module source", nodes)
            _known_node(module.target, "Module target", nodes)
            if (module.source, module.target) in seen:
                raise InputError(
                    f"modules has two modules {module.source!r} → {module.target!r}; "
                    "add their transfer functions into one"
                )
            seen.add((module.source, module.target))
        return tuple(self.modules)

    def _check_noise(self, nodes: tuple[str, ...]) -> None:
        models = check_keys(
            {} if self.noise_models is None else self.noise_models, "noise_models", nodes
        )
        polynomials = {
            node: _noise_model(models[node], node) if node in models else (np.ones(1), np.ones(1))
            for node in nodes
        }
        object.__setattr__(self, "_noise_polynomials", MappingProxyType(polynomials))
        object.__setattr__(self, "noise_models", MappingProxyType(dict(models)))
        variances = check_keys(
            {} if self.noise_variances is None else self.noise_variances, "noise_variances", nodes
        )
        checked = {
            node: as_number(variances.get(node, 1.0), f"noise_variances[{node!r}]", lower=0.0)
            for node in nodes
        }
        object.__setattr__(self, "noise_variances", MappingProxyType(checked))

    def _check_well_posed(self) -> None:
        matrix = np.eye(len(self.nodes)) - self.feedthrough_matrix()
        if np.linalg.cond(matrix) < 1e12:
            return
        instant = {
            node: tuple(m.target for m in self.modules if m.source == node and not m.has_delay)
            for node in self.nodes
        }
        loops = [describe_path([*loop, loop[0]]) for loop in simple_cycles(instant)]
        raise InputError(
            "the network is ill-posed: I − G(∞) is singular, so the node signals have no "
            f"unique solution; loops without delay: {'; '.join(loops) or 'none'} — add a "
            "delay to one module of the loop"
        )

    def _check_stable(self) -> None:
        for component in strongly_connected_components(self.successors()):
            inside = [m for m in self.modules if m.source in component and m.target in component]
            if not inside:
                continue
            radius = realise(component, [_as_tuple(m) for m in inside]).spectral_radius()
            if radius >= 1.0 - STABILITY_MARGIN:
                sub = {node: [m.target for m in inside if m.source == node] for node in component}
                loops = [describe_path([*loop, loop[0]]) for loop in simple_cycles(sub)]
                raise UnstableModelError(
                    f"the network is unstable: (I − G)⁻¹ has a pole of modulus {radius:.4g} "
                    f"in the loop(s) {'; '.join(loops)}"
                )
        for module in self.modules:
            radius = max_root_modulus(module.denominator)
            if radius >= 1.0 - STABILITY_MARGIN and not self._in_loop(module):
                raise UnstableModelError(
                    f"the network is unstable: module G_{module.target},{module.source} "
                    f"({module.source} → {module.target}) is outside every loop and has a "
                    f"pole of modulus {radius:.4g}"
                )

    def _in_loop(self, module: Module) -> bool:
        return any(
            module.source in component and module.target in component
            for component in strongly_connected_components(self.successors())
        )

    # --- queries -------------------------------------------------------------

    def successors(self) -> dict[str, tuple[str, ...]]:
        """{node: the targets of its modules}, in node order."""
        return {
            node: tuple(m.target for m in self.modules if m.source == node) for node in self.nodes
        }

    def module(self, source: str, target: str) -> Module:
        """The module of the arrow ``source`` → ``target`` (InputError when absent)."""
        _known_node(source, "source", self.nodes)
        _known_node(target, "target", self.nodes)
        for module in self.modules:
            if (module.source, module.target) == (source, target):
                return module
        raise InputError(
            f"there is no module {source!r} → {target!r}; modules: "
            f"{[f'{m.source} → {m.target}' for m in self.modules]}"
        )

    def index(self, node: str, name: str = "node") -> int:
        """Position of ``node`` in :attr:`nodes`."""
        return self.nodes.index(_known_node(node, name, self.nodes))

    def feedthrough_matrix(self) -> np.ndarray:
        """G(∞), (L, L): entry (j, k) the feedthrough of G_jk."""
        matrix = np.zeros((len(self.nodes), len(self.nodes)))
        for module in self.modules:
            matrix[self.nodes.index(module.target), self.nodes.index(module.source)] = (
                module.feedthrough
            )
        return matrix

    def frequency_response(self, omega: Any) -> np.ndarray:
        """G(e^{jω}), (F, L, L): entry (j, k) the module G_jk (0 without module)."""
        omega = as_frequencies(omega)
        response = np.zeros((omega.size, len(self.nodes), len(self.nodes)), dtype=complex)
        for module in self.modules:
            j, k = self.nodes.index(module.target), self.nodes.index(module.source)
            response[:, j, k] = module.frequency_response(omega)
        return response

    def noise_response(self, omega: Any) -> np.ndarray:
        """H_j(e^{jω}), (F, L), for every node."""
        omega = as_frequencies(omega)
        return np.stack(
            [
                polynomial_on_circle(n, omega) / polynomial_on_circle(d, omega)
                for n, d in (self.noise_polynomials(node) for node in self.nodes)
            ],
            axis=1,
        )

    def noise_polynomials(self, node: str) -> tuple[np.ndarray, np.ndarray]:
        """(numerator, denominator) in z⁻¹ of H_node."""
        return self._noise_polynomials[_known_node(node, "node", self.nodes)]  # type: ignore[attr-defined]

    def is_noisy(self, node: str) -> bool:
        """True when v_node is not identically zero."""
        return self.noise_variances[node] > 0.0


def _as_tuple(module: Module) -> tuple[str, str, np.ndarray, np.ndarray]:
    return module.source, module.target, module.numerator, module.denominator
