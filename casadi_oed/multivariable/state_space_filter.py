"""Fast state-space recursions for the innovations predictor and its sensitivities.

The one-step-ahead predictor of the innovations form (Bombois (2013) §6.1, (6.4)
written in state space) and the derivative of its state with respect to every
parameter obey the same linear recursion

    X(t+1) = F X(t) + W(t),   X(0) = 0,   F = A − K C,

with different drives W (one column per signal). :func:`run_recursion` runs it
for all columns at once: with the real Schur form F = Q T Qᵀ (Q orthogonal, T
quasi-upper-triangular) the modes z = Qᵀ X are solved block by block from the
last to the first, each 1 × 1 block a first-order and each 2 × 2 block (a
complex pole pair) a pair of second-order real filters run by
:func:`scipy.signal.lfilter` over every column in one call. The orthogonal change
of basis keeps the recursion as well conditioned as F itself (no eigenvector
matrix is inverted), and the loop over time runs in compiled code.

The sensitivities S_j = ∂x̂/∂θ_j of the k parameters obey S_j(t+1) = F S_j + V_j s(t)
with the n + m + p source signals s = [x̂; u; y] and constant matrices V_j (the
parametrisation of :class:`~casadi_oed.multivariable.StateSpaceStructure` is
affine, so every ∂M/∂θ_j is a constant matrix). Up to order
``_ADJUGATE_MAX_ORDER`` they are computed through the adjugate of qI − F: the
n + m + p sources are filtered once by 1/det(qI − F) (second-order sections) and
every C S_j is a combination of n delayed copies — one matrix product for all k,
instead of k recursions (a finite-difference Jacobian also costs k recursions).
Above that order, where the combinations could cancel digits, each parameter
gets its own modal recursion.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.signal

__all__ = ["modal_recursion", "predictor_with_sensitivities", "run_recursion"]

# Orders up to this, with characteristic coefficients up to the bound below, take the
# adjugate form of the sensitivities (exact, and k/(n + m + p) times fewer filters);
# beyond, the sums of delayed copies could cancel digits, and each parameter gets its
# own modal recursion.
_ADJUGATE_MAX_ORDER = 6
_ADJUGATE_MAX_COEFFICIENT = 1e3


def run_recursion(
    f: np.ndarray, drive: np.ndarray, schur: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """States X(t), t = 0 … N−1, of X(t+1) = F X(t) + W(t) from X(0) = 0.

    Parameters
    ----------
    f : numpy.ndarray, shape (n, n)
        The real state matrix F.
    drive : numpy.ndarray, shape (n, c, N)
        The real W(t) for c columns driven at once, time along the last axis.
    schur : tuple or None
        The real Schur form (T, Q) of F when already computed.

    Returns
    -------
    numpy.ndarray, shape (n, c, N)
        X(t).
    """
    upper, basis = scipy.linalg.schur(f, output="real") if schur is None else schur
    return _small_product(basis, modal_recursion(upper, _small_product(basis.T, drive)))


def modal_recursion(upper: np.ndarray, modal: np.ndarray) -> np.ndarray:
    """Z(t+1) = T Z(t) + D(t) from rest for T quasi-upper-triangular (a real Schur form).

    The blocks are solved from the last to the first; each one's forcing gains
    the coupling T[block, later] Z[later] of the modes already known.
    """
    n = upper.shape[0]
    states = np.empty_like(modal)
    i = n
    while i > 0:
        size = 2 if i >= 2 and upper[i - 1, i - 2] != 0.0 else 1
        block = slice(i - size, i)
        forcing = modal[block]
        if i < n:
            forcing = forcing + _small_product(upper[block, i:], states[i:])
        states[block] = _block_filter(upper[block, block], forcing)
        i -= size
    return states


def _small_product(matrix: np.ndarray, array: np.ndarray) -> np.ndarray:
    """Σ_b M[a, b] X[b, …]: a few axpy passes, free of the threading overhead of BLAS.

    BLAS is slow on these shapes (inner dimension n, the order, against an outer
    dimension of c·N) when the machine is loaded; n² vector passes are not.
    """
    result = np.zeros((matrix.shape[0], *array.shape[1:]))
    for a in range(matrix.shape[0]):
        for b in range(matrix.shape[1]):
            if matrix[a, b] != 0.0:
                result[a] += matrix[a, b] * array[b]
    return result


def _block_filter(block: np.ndarray, forcing: np.ndarray) -> np.ndarray:
    """z(t+1) = T z(t) + d(t) from rest for a 1 × 1 or 2 × 2 diagonal block T of the Schur form.

    A 2 × 2 block (a complex pair) is (qI − T)⁻¹ = adj(qI − T) / det(qI − T): each
    component is one second-order real filter of a combination of the forcings.
    """
    if block.shape[0] == 1:
        return scipy.signal.lfilter([0.0, 1.0], [1.0, -block[0, 0]], forcing, axis=-1)
    (a, b), (c, d) = block
    denominator = [1.0, -(a + d), a * d - b * c]
    first, second = forcing[0].copy(), forcing[1].copy()
    # (q − d) d₁ + b d₂ and c d₁ + (q − a) d₂, over q² det: the one-sample shifts.
    first[..., 1:] += (b * forcing[1] - d * forcing[0])[..., :-1]
    second[..., 1:] += (c * forcing[0] - a * forcing[1])[..., :-1]
    numerator = [0.0, 1.0]
    return np.stack(
        [
            scipy.signal.lfilter(numerator, denominator, first, axis=-1),
            scipy.signal.lfilter(numerator, denominator, second, axis=-1),
        ]
    )


def predictor_with_sensitivities(
    matrices: dict[str, np.ndarray],
    jacobians: dict[str, np.ndarray],
    u: np.ndarray,
    y: np.ndarray,
    *,
    gradient: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """ε(t) and ψ(t) = ∂ŷ(t | t−1)/∂θ of the innovations predictor, from rest.

    The predictor is x̂(t+1) = (A − KC) x̂ + (B − KD) u + K y, ŷ = C x̂ + D u,
    and its sensitivity S_j = ∂x̂/∂θ_j obeys
    S_j(t+1) = F S_j + ∂F_j x̂ + ∂(B − KD)_j u + ∂K_j y, ψ_j = ∂C_j x̂ + C S_j + ∂D_j u,
    with ∂F_j = ∂A_j − ∂K_j C − K ∂C_j (the product rule on the affine matrices).

    Parameters
    ----------
    matrices : dict
        "A", "B", "C", "D", "K" at θ.
    jacobians : dict
        The same keys, each of shape (k, rows, columns): ∂M/∂θ_j.
    u, y : numpy.ndarray
        (N, m) and (N, p).
    gradient : bool
        Also compute ψ (``False``: ε only, ψ is ``None``).

    Returns
    -------
    tuple
        ε of shape (N, p) and ψ of shape (N, p, k) (or ``None``).
    """
    a, b, c, d, k = (matrices[key] for key in "ABCDK")
    f = a - k @ c
    signals = np.vstack([u.T, y.T])  # (m + p, N): time along the last axis
    gain = np.hstack([b - k @ d, k])
    upper, basis = scipy.linalg.schur(f, output="real")
    # The recursions run on the modes z = Qᵀ x̂; Qᵀ folds into the (small) input weights.
    modes = modal_recursion(upper, (basis.T @ gain @ signals)[:, None, :])[:, 0, :]
    states = basis @ modes  # (n, N)
    eps = y - (c @ states).T - u @ d.T
    if not gradient:
        return eps, None
    ja, jb, jc, jd, jk = (jacobians[key] for key in "ABCDK")
    n_params = ja.shape[0]
    # S_j(t+1) = F S_j + V_j s(t) with the sources s = [x̂; u; y] and V_j = [∂F_j, ∂gain_j].
    coupling = np.concatenate([ja - jk @ c - k @ jc, jb - jk @ d - k @ jd, jk], axis=2)
    sources = np.vstack([states, signals])
    characteristic = np.poly(f).real
    if (
        f.shape[0] <= _ADJUGATE_MAX_ORDER
        and np.max(np.abs(characteristic)) <= _ADJUGATE_MAX_COEFFICIENT
    ):
        psi = _adjugate_outputs(f, c, characteristic, coupling, sources)
    else:
        psi = _modal_outputs(upper, basis, c, coupling, sources)
    direct = np.concatenate([jc, jd], axis=2).transpose(1, 0, 2).reshape(c.shape[0] * n_params, -1)
    psi += (direct @ np.vstack([states, u.T])).reshape(psi.shape)
    psi = np.ascontiguousarray(psi.transpose(2, 0, 1))
    return eps, psi


def _modal_outputs(
    upper: np.ndarray, basis: np.ndarray, c: np.ndarray, coupling: np.ndarray, sources: np.ndarray
) -> np.ndarray:
    """C S_j for every j, (p, k, N): one modal recursion per parameter (any order)."""
    n, n_params = upper.shape[0], coupling.shape[0]
    weights = np.einsum("ba,jbc->ajc", basis, coupling)  # Qᵀ V_j
    drive = (weights.reshape(n * n_params, -1) @ sources).reshape(n, n_params, -1)
    return _small_product(c @ basis, modal_recursion(upper, drive))


def _adjugate_outputs(
    f: np.ndarray,
    c: np.ndarray,
    characteristic: np.ndarray,
    coupling: np.ndarray,
    sources: np.ndarray,
) -> np.ndarray:
    """C S_j for every j, (p, k, N), through one filter per source signal.

    (qI − F)⁻¹ = adj(qI − F)/χ(q) with adj(qI − F) = Σ_{l<n} q^{n−1−l} B_l, B_0 = I,
    B_l = F B_{l−1} + c_l I (χ(q) = qⁿ + c_1 qⁿ⁻¹ + … + c_n). With s̃ = q^{n−1}/χ(q) s —
    the n + m + p sources filtered once, by second-order sections — every sensitivity is
    a combination of delayed copies, S_j(t) = Σ_l B_l V_j s̃(t − l), and C S_j for all j is
    one matrix product. The cost no longer grows with k times the order.
    """
    n = f.shape[0]
    powers = [np.eye(n)]
    for coefficient in characteristic[1:n]:
        powers.append(f @ powers[-1] + coefficient * np.eye(n))
    combined = np.einsum("pa,lab,jbs->pjls", c, np.array(powers), coupling)
    sections = scipy.signal.zpk2sos([], np.linalg.eigvals(f), 1.0)
    filtered = np.zeros_like(sources)
    filtered[:, 1:] = scipy.signal.sosfilt(sections, sources, axis=-1)[:, :-1]
    delayed = np.zeros((n, *sources.shape))
    for lag in range(n):
        delayed[lag, :, lag:] = filtered[:, : filtered.shape[1] - lag]
    p, n_params = c.shape[0], coupling.shape[0]
    return (combined.reshape(p * n_params, -1) @ delayed.reshape(-1, sources.shape[1])).reshape(
        p, n_params, -1
    )
