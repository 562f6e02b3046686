"""A state-space realisation of a network w = G w + s (s = r + v): the map s ↦ w.

Each module G_jk = N(z⁻¹)/D(z⁻¹) gets its controllable canonical realisation
(x⁺ = A x + B w_k, y = C x + D w_k); the interconnection w = T y + s with
y the module outputs closes as w = (I − G(∞))⁻¹ (T C x + s), G(∞) = T D S the
feedthrough matrix. The eigenvalues of the closed A are the poles of
(I − G)⁻¹ together with the poles of the modules no loop cancels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["LoopRealisation", "module_realisation", "realise"]


def module_realisation(
    numerator: np.ndarray, denominator: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(A, B, C, D) of N/D in z⁻¹ (D monic), controllable canonical form."""
    size = max(numerator.size, denominator.size)
    num = np.pad(numerator, (0, size - numerator.size))
    den = np.pad(denominator, (0, size - denominator.size))
    order = size - 1
    a = np.zeros((order, order))
    if order:
        a[0, :] = -den[1:]
        a[1:, :-1] = np.eye(order - 1)
    b = np.zeros(order)
    if order:
        b[0] = 1.0
    c = num[1:] - num[0] * den[1:]
    return a, b, c, float(num[0])


@dataclass(frozen=True)
class LoopRealisation:
    """x⁺ = a x + b s, w = c x + d s for the nodes in order (s = r + v per node)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray

    def spectral_radius(self) -> float:
        """Largest pole modulus (0 without states)."""
        if self.a.size == 0:
            return 0.0
        return float(np.max(np.abs(np.linalg.eigvals(self.a))))

    def simulate(self, s: np.ndarray) -> np.ndarray:
        """w for the node inputs ``s`` of shape (N, L) or (N, L, R), from rest."""
        x = np.zeros((self.a.shape[0], *s.shape[2:]))
        w = np.empty_like(s)
        for t in range(s.shape[0]):
            w[t] = self.c @ x + self.d @ s[t]
            x = self.a @ x + self.b @ s[t]
        return w


def realise(
    nodes: Sequence[str],
    modules: Sequence[tuple[str, str, np.ndarray, np.ndarray]],
) -> LoopRealisation:
    """Realisation of the sub-network of ``nodes`` and ``modules`` (source, target, N, D).

    Assumes I − G(∞) invertible (checked by the caller, which names the loop).
    """
    index = {node: k for k, node in enumerate(nodes)}
    parts = [module_realisation(num, den) for _, _, num, den in modules]
    n_states = sum(part[0].shape[0] for part in parts)
    n_nodes, n_modules = len(nodes), len(modules)
    a = np.zeros((n_states, n_states))
    b_in = np.zeros((n_states, n_modules))  # module input k → its states
    c_out = np.zeros((n_modules, n_states))  # states → module output
    d_mod = np.zeros(n_modules)
    select = np.zeros((n_modules, n_nodes))  # S: node → module input
    total = np.zeros((n_nodes, n_modules))  # T: module output → node
    offset = 0
    for m, ((source, target, _, _), (am, bm, cm, dm)) in enumerate(
        zip(modules, parts, strict=True)
    ):
        order = am.shape[0]
        a[offset : offset + order, offset : offset + order] = am
        b_in[offset : offset + order, m] = bm
        c_out[m, offset : offset + order] = cm
        d_mod[m] = dm
        select[m, index[source]] = 1.0
        total[index[target], m] = 1.0
        offset += order
    feedthrough = total @ np.diag(d_mod) @ select
    solve = np.linalg.inv(np.eye(n_nodes) - feedthrough)
    c = solve @ total @ c_out
    b_nodes = b_in @ select  # states driven by the node values w
    return LoopRealisation(a=a + b_nodes @ c, b=b_nodes @ solve, c=c, d=solve)
