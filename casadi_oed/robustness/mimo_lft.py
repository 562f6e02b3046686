"""Multivariable performance transfers as fractions affine in θ, and their multiplier LMI.

A MIMO ARX model A(q, θ) y = B(q, θ) u + e has A(e^{jω}, θ) and B(e^{jω}, θ)
affine in θ. With a controller C(e^{jω}) (m × p, u = −C y) every transfer of the
loop used for validation is

    T(θ) = E₀ + L D(θ)⁻¹ R(θ),    D, R affine in θ,                       (†)

* output sensitivity S = (I + GC)⁻¹ = (A + BC)⁻¹ A: E₀ = 0, L = I, D = A + BC, R = A;
* complementary sensitivity GC(I + GC)⁻¹ = (A + BC)⁻¹ BC: R = BC;
* four-block [G; I](I + CG)⁻¹[C, I] = I + [−I; C](A + BC)⁻¹ [A, −B];
* relative model error G⁻¹(G − G₀) = B⁻¹(B − A G₀) (square plants): D = B.

In the whitened coordinates θ = θ̂ + W x (W Wᵀ = χ P_θ, U the unit ball ‖x‖ ≤ 1)
D(x) = D₀ + Σ_j x_j D_j. Then σ_max(T) ≤ γ for all x in the ball if and only if
‖Tᴴ y‖² ≤ γ² ‖y‖² for every y; with v = D⁻ᴴ Lᴴ y and ξ = [v; x ⊗ v] — the
uncertainty Δ = x ⊗ I (the "I ⊗ θ" structure of Bombois (2013), J.09) acting on v —
this reads: for all ζ = [y; ξ] with the linear constraint [−Lᴴ, D₀ᴴ, …, D_kᴴ] ζ = 0,

    ‖E₀ᴴ y + Σ_a R_aᴴ ξ_a‖² − γ² ‖y‖² ≤ 0.

The separation-of-graphs argument replaces the set of ξ by quadratic constraints
ξᴴ Π ξ ≥ 0 that every ξ = [1; x] ⊗ v with ‖x‖ ≤ 1 satisfies: the D-multiplier
Π_D = diag(X, −I_k ⊗ X), X ⪰ 0 (the S-procedure for the ellipsoid), and the
G-multipliers, Hermitian with zero diagonal blocks and skew-Hermitian off-diagonal
blocks (ξᴴ Π_G ξ = 0 because x is real). This module uses the subclass in which X
is diagonal, X = diag(x_s), one scalar per output row s of [A, B], and G acts
within a row. The parameters of a MIMO ARX model enter one row each, so in the
unwhitened coordinates D_j has one non-zero row r(j) and only the entries
w̃_j = δ_j v_r(j) of x ⊗ v reach the loop; with X diagonal the other entries of
x ⊗ v are eliminated exactly (a Schur complement in the ellipsoid's matrix), which
leaves, for row s, the projection of U on that row's parameters,
δ_sᵀ (χ P_ss)⁻¹ δ_s ≤ 1, whitened to ‖x_s‖ ≤ 1. With ζ = [y; v; w̃], the linear
constraint D(δ)ᴴ v = Lᴴ y written as [−Lᴴ, D₀ᴴ, C_w] ζ = 0 and N a basis of its
null space, the LMI is

    Nᴴ ( 𝒫ᴴ𝒫 − γ² J_yᴴ J_y + Σ_s Φ_sᴴ (x_s diag(1, −I) + i S_s) Φ_s ) N ⪯ 0,   (‡)

x_s ≥ 0, S_s real antisymmetric, Φ_s selecting [v_s; w̃_s]; the least γ is an
upper bound of sup_U σ_max(T) (Bombois (2013), J.09: separation of graphs with
Δ = I ⊗ θ, in the form of the full-block S-procedure). For one output row
(single-input single-output) it is the S-lemma LMI (6.15)–(6.17) and exact; for
several rows it ignores the correlation between the rows' parameters, which the
sampled lower bound does not, so the bracket's gap measures that price.

Robust non-singularity of D over U (with a nominally stable loop: robust
stability, Bombois (2013) §6.3): on the ball scaled by r = 1/μ the multiplier
x_s(|v_s|² − μ² ‖w̃_s‖²) is valid, and Σ_s Φ_sᴴ(x_s diag(1, −μ² I) + i S_s)Φ_s ≺ 0
on the null space of [D₀ᴴ, C_w] certifies D(δ)ᴴ v ≠ 0; the least such μ (a
generalised-eigenvalue problem in μ², solved by a level iteration) is the
structured-singular-value bound, and μ < 1 the sufficient condition.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import DimensionError, InputError, InputTypeError

__all__ = [
    "MIMO_TRANSFERS",
    "affine_arx",
    "centred",
    "lmi_blocks",
    "parameter_rows",
    "row_whitened",
    "transfer_fraction",
    "transfer_value",
]

MIMO_TRANSFERS = ("sensitivity", "complementary_sensitivity", "four_block", "relative_error")


def affine_arx(structure: Any, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A(e^{jω}, θ), B(e^{jω}, θ) as affine stacks: index 0 at θ = 0, index 1 + i ∂/∂θ_i.

    Returns arrays of shape (k + 1, F, p, p) and (k + 1, F, p, m).
    """
    from ..multivariable import MIMOARX

    if not isinstance(structure, MIMOARX):
        raise InputTypeError(
            f"structure must be a MIMOARX (A and B affine in θ), got {type(structure).__name__}"
        )
    k = structure.n_params
    basis = np.vstack([np.zeros(k), np.eye(k)])
    stacks_a, stacks_b = [], []
    for row, theta in enumerate(basis):
        a, b = structure.matrix_polynomials(theta)
        za = np.exp(-1j * np.outer(omega, np.arange(a.shape[0])))
        zb = np.exp(-1j * np.outer(omega, np.arange(b.shape[0])))
        a_w = np.einsum("fl,lij->fij", za, a)
        b_w = np.einsum("fl,lij->fij", zb, b)
        if row > 0:
            a_w, b_w = a_w - stacks_a[0], b_w - stacks_b[0]
        stacks_a.append(a_w)
        stacks_b.append(b_w)
    return np.array(stacks_a), np.array(stacks_b)


def centred(stack: np.ndarray, center: np.ndarray) -> np.ndarray:
    """An affine stack (k + 1, ...) re-expressed around θ̂: index 0 the value at θ̂."""
    value = stack[0] + np.tensordot(center, stack[1:], axes=(0, 0))
    return np.concatenate([value[None], stack[1:]], axis=0)


def transfer_fraction(
    transfer: str,
    a: np.ndarray,
    b: np.ndarray,
    controller: np.ndarray,
    reference: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """E₀ (F, n_o, n_i), L (F, n_o, q), D (K, F, q, q), R (K, F, q, n_i) of (†).

    ``a`` (K, F, p, p) and ``b`` (K, F, p, m) are affine stacks (index 0 the
    constant), ``controller`` (F, m, p); ``reference`` G₀ (F, p, m) for the
    relative error.
    """
    n_f, p, m = a.shape[1], a.shape[2], b.shape[3]
    eye_p = np.broadcast_to(np.eye(p), (n_f, p, p))
    if transfer == "relative_error":
        if p != m:
            raise DimensionError(
                f"the relative model error G⁻¹(G − G₀) needs a square plant, got {p} outputs "
                f"and {m} inputs"
            )
        d = b
        r = b - np.einsum("kfij,fjl->kfil", a, reference)
        return np.zeros((n_f, p, p), complex), eye_p.astype(complex), d, r
    bc = np.einsum("kfij,fjl->kfil", b, controller)
    d = a + bc
    if transfer == "sensitivity":
        return np.zeros((n_f, p, p), complex), eye_p.astype(complex), d, a
    if transfer == "complementary_sensitivity":
        return np.zeros((n_f, p, p), complex), eye_p.astype(complex), d, bc
    if transfer == "four_block":
        e0 = np.broadcast_to(np.eye(p + m), (n_f, p + m, p + m)).astype(complex)
        left = np.concatenate([-eye_p, controller], axis=1).astype(complex)
        right = np.concatenate([a, -b], axis=3)
        return e0, left, d, right
    raise InputError(f"transfer must be one of {', '.join(MIMO_TRANSFERS)}, got {transfer!r}")


def transfer_value(
    e0: np.ndarray, left: np.ndarray, d: np.ndarray, r: np.ndarray, x: np.ndarray
) -> np.ndarray:
    """σ_max of T at parameter offsets δ (S, k) from a centred stack: shape (S, F)."""
    weights = np.concatenate([np.ones((x.shape[0], 1)), x], axis=1)
    d_x = np.einsum("sk,kfij->sfij", weights, d)
    r_x = np.einsum("sk,kfij->sfij", weights, r)
    t = e0[None] + left[None] @ np.linalg.solve(d_x, r_x)
    return np.linalg.svd(t, compute_uv=False)[..., 0]


def parameter_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The output row r(j) of [A, B] each parameter enters (one row per parameter)."""
    size = np.abs(a[1:]).sum(axis=(1, 3)) + np.abs(b[1:]).sum(axis=(1, 3))
    touched = size > 0
    if np.any(touched.sum(axis=1) != 1):
        raise InputError("every parameter must enter exactly one row of [A, B] (MIMO ARX)")
    return np.argmax(touched, axis=1)


def row_whitened(
    stack: np.ndarray, covariance: np.ndarray, chi2: float, rows: np.ndarray
) -> np.ndarray:
    """Directions of a centred affine stack re-expressed in each row's whitened x_s.

    The parameters of row s are ordered as in θ; δ_s = W_s x_s with
    W_s W_sᵀ = χ P_ss (the projection of U on the row's parameters).
    """
    out = [stack[0]]
    for row in np.unique(rows):
        index = np.flatnonzero(rows == row)
        root = np.linalg.cholesky(chi2 * covariance[np.ix_(index, index)])
        out.extend(np.tensordot(root.T, stack[1 + index], axes=(1, 0)))
    return np.array(out)


def lmi_blocks(
    e0: np.ndarray, left: np.ndarray, d: np.ndarray, r: np.ndarray, rows: np.ndarray
) -> tuple[np.ndarray | None, np.ndarray | None, list[np.ndarray]]:
    """At one frequency: 𝒫N (n_i, n), J_y N (n_o, n) and Φ_s N per row of (‡).

    ``rows`` (k,) is the row of each (row-whitened, row-sorted) direction; with
    ``e0`` None the blocks of the non-singularity test (ζ = [v; w̃]).
    """
    q = d.shape[1]
    rows = np.asarray(rows)
    columns = np.array([d[1 + j, rows[j], :].conj() for j in range(rows.size)]).T
    n_o = 0 if e0 is None else left.shape[0]
    parts = [d[0].conj().T, columns] if e0 is None else [-left.conj().T, d[0].conj().T, columns]
    _, _, vh = np.linalg.svd(np.hstack(parts))
    basis = vh[q:].conj().T
    phis = []
    for row in range(q):
        index = [n_o + row, *(n_o + q + np.flatnonzero(rows == row))]
        phis.append(basis[index])
    if e0 is None:
        return None, None, phis
    perf_w = np.array([r[1 + j, rows[j], :].conj() for j in range(rows.size)]).T
    perf = np.hstack([e0.conj().T, r[0].conj().T, perf_w]) @ basis
    return perf, basis[:n_o], phis
