"""Simulation of a network from rest: w = (I − G)⁻¹ (r + v), v_j = H_j e_j."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import lfilter

from ..checks import as_count, as_float_array, as_number
from ..errors import DimensionError, InputTypeError
from .model import Network, _as_tuple
from .realisation import realise

__all__ = ["NetworkData", "simulate_network"]


@dataclass(frozen=True)
class NetworkData:
    """Node signals and excitations of a simulated (or measured) network experiment.

    Attributes
    ----------
    nodes : tuple of str
        Node names, the column order of ``w`` and ``r``.
    w : numpy.ndarray, shape (N, L) or (runs, N, L)
        Node signals.
    r : numpy.ndarray, shape (N, L)
        External excitations (zero on the nodes that are not excited).
    """

    nodes: tuple[str, ...]
    w: np.ndarray
    r: np.ndarray

    @property
    def n_samples(self) -> int:
        """N."""
        return int(self.r.shape[0])

    def column(self, node: str) -> int:
        """Column of ``node`` in ``w`` and ``r``."""
        if node not in self.nodes:
            from ..errors import InputError

            raise InputError(f"node {node!r} is not in the data; nodes: {list(self.nodes)}")
        return self.nodes.index(node)


def _rng(rng: Any) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, int | np.integer) and not isinstance(rng, bool)):
        return np.random.default_rng(rng)
    raise InputTypeError(f"rng must be None, an integer seed or a numpy Generator, got {rng!r}")


def _excitation(
    network: Network, excitation: Any, n_samples: int, variance: float, generator: Any
) -> np.ndarray:
    r = np.zeros((n_samples, len(network.nodes)))
    columns = [network.nodes.index(node) for node in network.excited]
    if excitation is None:
        r[:, columns] = np.sqrt(variance) * generator.standard_normal((n_samples, len(columns)))
        return r
    given = as_float_array(excitation, "excitation", ndim=None)
    given = given.reshape(-1, 1) if given.ndim == 1 else given
    if given.shape != (n_samples, len(columns)):
        raise DimensionError(
            f"excitation must have shape (n_samples, number of excited nodes) = "
            f"({n_samples}, {len(columns)}) for the excited nodes {list(network.excited)}, "
            f"got {given.shape}"
        )
    r[:, columns] = given
    return r


def simulate_network(
    network: Network,
    n_samples: int,
    *,
    excitation: Any = None,
    excitation_variance: float = 1.0,
    runs: int | None = None,
    rng: Any = None,
) -> NetworkData:
    """Simulate the node signals w from rest for N samples.

    Parameters
    ----------
    network : Network
    n_samples : int
        N ≥ 1.
    excitation : array_like, shape (N, number of excited nodes), optional
        r on :attr:`Network.excited`, in that order; default white Gaussian
        noise of variance ``excitation_variance``.
    excitation_variance : float
        Variance of the default white excitation (> 0).
    runs : int, optional
        Independent noise realisations with the same excitation: ``w`` gets a
        leading axis of that size.
    rng : None, int or numpy.random.Generator
        Seed of the excitation (when drawn) and of the noise e.

    Returns
    -------
    NetworkData
    """
    if not isinstance(network, Network):
        raise InputTypeError(f"network must be a Network, got {type(network).__name__}")
    n_samples = as_count(n_samples, "n_samples", 1)
    variance = as_number(excitation_variance, "excitation_variance", lower=0.0, lower_open=True)
    n_runs = 1 if runs is None else as_count(runs, "runs", 1)
    generator = _rng(rng)
    r = _excitation(network, excitation, n_samples, variance, generator)
    s = np.repeat(r[:, :, None], n_runs, axis=2)
    for j, node in enumerate(network.nodes):
        if not network.is_noisy(node):
            continue
        e = np.sqrt(network.noise_variances[node]) * generator.standard_normal((n_samples, n_runs))
        numerator, denominator = network.noise_polynomials(node)
        s[:, j, :] += lfilter(numerator, denominator, e, axis=0)
    loop = realise(network.nodes, [_as_tuple(m) for m in network.modules])
    w = np.moveaxis(loop.simulate(s), 2, 0)
    return NetworkData(nodes=network.nodes, w=w[0] if runs is None else w, r=r)
