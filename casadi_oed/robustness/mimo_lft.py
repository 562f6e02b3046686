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

The separation-of-graphs argument replaces the set of ξ by the quadratic
constraints ξᴴ Π ξ ≥ 0 that every ξ = [1; x] ⊗ v with ‖x‖ ≤ 1 satisfies:

* the D-multiplier Π_D = diag(X, −I_k ⊗ X), X = Xᴴ ⪰ 0 (the S-procedure for
  the ellipsoid: (1 − ‖x‖²) vᴴ X v ≥ 0);
* the G-multipliers: a Hermitian Π_G with zero diagonal blocks and skew-Hermitian
  off-diagonal blocks G_ab (a < b), for which ξᴴ Π_G ξ = Σ x_a x_b vᴴ(G_ab + G_abᴴ)v = 0
  because x is real.

With N a basis of the null space of the constraint, the LMI

    Nᴴ ( 𝒫ᴴ𝒫 − γ² J_yᴴ J_y + Σ_ab Ξ_aᴴ Π_ab Ξ_b ) N ⪯ 0                    (‡)

(𝒫 = [E₀ᴴ, R₀ᴴ, …, R_kᴴ], J_y and Ξ_a select y and ξ_a) is sufficient for
sup_U σ_max(T) ≤ γ; the least γ is the upper bound. It is the multiplier LMI of
Bombois (2013), J.09 (separation of graphs with Δ = I ⊗ θ), in the form of the
full-block S-procedure; for a single-input single-output structure with the
ellipsoid it is the S-lemma of (6.15)–(6.17) and is exact.

Robust non-singularity of D over U (the closed-loop characteristic matrix; robust
stability with a nominally stable loop): ξᴴ(𝒟ᴴ𝒟 − Π)ξ > 0 on the set certifies
D(x)ᴴ v ≠ 0; scaling the ball by r the structured singular value bound is the
least μ = 1/r for which Mᴴ X M + Ĝ ⪯ μ² (I_k ⊗ X) holds (M the LFT of D, §6.3
remarks on MIMO systems), computed here by bisection on μ.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import DimensionError, InputError, InputTypeError

__all__ = ["MIMO_TRANSFERS", "affine_arx", "transfer_fraction", "whitened"]

MIMO_TRANSFERS = ("sensitivity", "complementary_sensitivity", "four_block", "relative_error")


def affine_arx(structure: Any, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A(e^{jω}, θ), B(e^{jω}, θ) as affine stacks: index 0 at θ = 0, index 1 + i ∂/∂θ_i.

    Returns arrays of shape (k + 1, F, p, p) and (k + 1, F, p, m).
    """
    from ..multivariable import MIMOARX

    if not isinstance(structure, MIMOARX):
        raise InputTypeError(
            "structure must be a MIMOARX (A and B affine in θ), got "
            f"{type(structure).__name__}"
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


def whitened(stack: np.ndarray, center: np.ndarray, root: np.ndarray) -> np.ndarray:
    """An affine stack (k + 1, ...) re-expressed around θ̂ in x (θ = θ̂ + W x)."""
    value = stack[0] + np.tensordot(center, stack[1:], axes=(0, 0))
    directions = np.tensordot(root.T, stack[1:], axes=(1, 0))
    return np.concatenate([value[None], directions], axis=0)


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
        first = np.zeros(a.shape[0])
        first[0] = 1.0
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
    """σ_max of T at whitened points x (S, K − 1), every frequency: shape (S, F)."""
    weights = np.concatenate([np.ones((x.shape[0], 1)), x], axis=1)
    d_x = np.einsum("sk,kfij->sfij", weights, d)
    r_x = np.einsum("sk,kfij->sfij", weights, r)
    t = e0[None] + left[None] @ np.linalg.solve(d_x, r_x)
    return np.linalg.svd(t, compute_uv=False)[..., 0]


def lmi_blocks(
    e0: np.ndarray, left: np.ndarray, d: np.ndarray, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """At one frequency: 𝒫N (n_i, n), J_y N (n_o, n) and Ξ_a N (K, q, n) of (‡)."""
    n_o, q = left.shape
    k_plus = d.shape[0]
    constraint = np.hstack([-left.conj().T] + [d[a].conj().T for a in range(k_plus)])
    _, _, vh = np.linalg.svd(constraint)
    basis = vh[q:].conj().T
    perf = np.hstack([e0.conj().T] + [r[a].conj().T for a in range(k_plus)]) @ basis
    select_y = basis[:n_o]
    xi = basis[n_o:].reshape(k_plus, q, -1)
    return perf, select_y, xi
