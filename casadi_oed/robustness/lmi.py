"""The reference path of the worst-case performance: the S-lemma LMI (6.15)–(6.17).

In whitened coordinates x̃ = [x; 1] (U is the unit ball, whose quadratic form is
E = diag(I_k, −1)), with a measure's forms J² = x̃ᵀ N x̃ / x̃ᵀ D x̃ at one ω,

    ζ_opt = min ζ   s.t.   ζ D + τ E − N ⪰ 0,   τ ≥ 0                     (6.17)

which is exact by the S-lemma (U has an interior point). The dual is
max tr(N Z) s.t. tr(D Z) = 1, tr(E Z) ≤ 0, Z ⪰ 0; a maximiser x is recovered
from the optimal Z by a rank-one decomposition (Sturm & Zhang): a vector z in the
range of Z with zᵀ E z = 0 is a worst case, x = z[:k]/z[k]. The problem is built
once as a DPP-compliant cvxpy problem with N and D as parameters and re-solved at
every frequency with Clarabel (SCS only as a fallback, docs/conventions.rst, "Numerics").
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from ..errors import SolverError

__all__ = ["WorstCaseLMI"]

_ACCEPTED = (cp.OPTIMAL,)


class WorstCaseLMI:
    """The LMI (6.17) for k parameters, compiled once, solved per frequency.

    Parameters
    ----------
    n_params : int
        k.
    """

    def __init__(self, n_params: int) -> None:
        k = int(n_params)
        self.k = k
        self.ball = np.diag(np.r_[np.ones(k), -1.0])
        self.numerator = cp.Parameter((k + 1, k + 1), symmetric=True)
        self.denominator = cp.Parameter((k + 1, k + 1), symmetric=True)
        self.zeta = cp.Variable()
        self.tau = cp.Variable(nonneg=True)
        matrix = self.zeta * self.denominator + self.tau * self.ball - self.numerator
        self.constraint = matrix >> 0
        self.problem = cp.Problem(cp.Minimize(self.zeta), [self.constraint])

    def _solve(self) -> str:
        attempts = (
            ("CLARABEL", {}),
            ("SCS", {"eps": 1e-10, "max_iters": 200_000}),
        )
        statuses = []
        for solver, options in attempts:
            try:
                self.problem.solve(solver=solver, **options)
            except cp.error.SolverError as error:
                statuses.append(f"{solver}: {error}")
                continue
            if self.problem.status in _ACCEPTED:
                return solver
            statuses.append(f"{solver}: {self.problem.status}")
        raise SolverError(
            "the worst-case LMI (6.17) was not solved: " + "; ".join(statuses),
            solver="+".join(name for name, _ in attempts),
            status=str(self.problem.status),
        )

    def solve(
        self, numerator: np.ndarray, denominator: np.ndarray, omega: float = float("nan")
    ) -> tuple[float, np.ndarray]:
        """ζ_opt and a maximiser x (‖x‖ ≤ 1) for one frequency.

        Parameters
        ----------
        numerator, denominator : numpy.ndarray, shape (k+1, k+1)
            N and D in whitened coordinates, D positive on the unit ball.
        omega : float
            For error messages.

        Returns
        -------
        zeta : float
        x : numpy.ndarray, shape (k,)
        """
        # Normalise: D has unit norm after the caller's row scaling; N to unit norm.
        scale = float(np.linalg.norm(numerator, 2))
        scale = scale if scale > 0 else 1.0
        self.numerator.value = 0.5 * (numerator + numerator.T) / scale
        self.denominator.value = 0.5 * (denominator + denominator.T)
        try:
            self._solve()
        except SolverError as error:
            raise SolverError(
                f"{error} (at omega = {omega})", solver=error.solver, status=error.status
            ) from error
        dual = np.asarray(self.constraint.dual_value, dtype=float)
        return float(self.zeta.value) * scale, self._maximiser(dual)

    def _maximiser(self, dual: np.ndarray) -> np.ndarray:
        """A worst-case x from the optimal dual Z (rank-one decomposition)."""
        k, ball = self.k, self.ball
        values, vectors = np.linalg.eigh(0.5 * (dual + dual.T))
        keep = values > 1e-7 * values[-1]
        factors = vectors[:, keep] * np.sqrt(values[keep])  # Z ≈ Σ p_i p_iᵀ
        signs = np.einsum("ji,jk,ki->i", factors, ball, factors)  # p_iᵀ E p_i
        order = np.argsort(-values[keep])
        z = factors[:, order[0]]
        first = signs[order[0]]
        opposite = [i for i in order if signs[i] * first < 0]
        if opposite and abs(first) > 1e-9 * (z @ z):
            # (p + α q)ᵀ E (p + α q) = 0 has a real root since the signs differ.
            p, q = z, factors[:, opposite[0]]
            a, b, c = q @ ball @ q, 2 * p @ ball @ q, p @ ball @ p
            roots = np.roots([a, b, c])
            alpha = float(np.real(roots[np.argmin(np.abs(roots.imag))]))
            z = p + alpha * q
        if abs(z[k]) <= 1e-12 * np.linalg.norm(z):
            raise SolverError(
                "could not recover a worst-case parameter from the LMI dual (the "
                "dual's range has no point with a nonzero last coordinate)",
                solver="rank-one decomposition",
                status="degenerate_dual",
            )
        x = z[:k] / z[k]
        norm = np.linalg.norm(x)
        return x / norm if (norm > 1.0 or self.tau.value > 1e-7) else x
