"""A 2 x 2 ARX system of known order and batched simulators that do not use MIMOARX.

y(t) + A1 y(t−1) = B1 u(t−1) + e(t), e white with covariance LAMBDA. The open-loop
simulator filters through adj(A)/det(A) with scipy's lfilter; the closed-loop one
runs the difference equations with the controller C_id (a python-control state
space) sample by sample, all runs at once.
"""

from __future__ import annotations

import control
import numpy as np
from scipy.signal import lfilter

from casadi_oed.multivariable import MIMOARX

A1 = np.array([[-0.5, 0.2], [0.1, -0.4]])
B1 = np.array([[1.0, 0.5], [0.3, 0.8]])
LAMBDA = np.array([[0.0036, 0.0012], [0.0012, 0.0025]])
STRUCTURE = MIMOARX(1, 1, 1, n_outputs=2, n_inputs=2)
THETA0 = np.r_[A1[0], B1[0], A1[1], B1[1]]
"""θ0 in MIMOARX's layout: a(1,1), a(1,2), b(1,1), b(1,2), then the row of output 2."""

# C_id: x_c(t+1) = 0.5 x_c(t) + y(t), u(t) = r(t) − (0.1 x_c(t) + D_c y(t)).
CONTROLLER = control.ss(
    0.5 * np.eye(2), np.eye(2), 0.1 * np.eye(2), np.array([[0.3, 0.1], [0.0, 0.25]]), True
)


def plant() -> control.StateSpace:
    """G0 = (zI + A1)⁻¹ B1 as a python-control state space."""
    return control.ss(-A1, B1, np.eye(2), np.zeros((2, 2)), True)


def noise(runs: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """e of shape (runs, n, 2) with covariance LAMBDA."""
    return rng.standard_normal((runs, n, 2)) @ np.linalg.cholesky(LAMBDA).T


def open_loop(runs: int, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """u white (unit variance) and y, shapes (runs, n, 2), from rest."""
    u = rng.standard_normal((runs, n, 2))
    w = noise(runs, n, rng)
    w[:, 1:] += u[:, :-1] @ B1.T
    # A(q)⁻¹ = adj(A(q)) / det(A(q)) for A(q) = I + A1 q⁻¹.
    adjugate = np.array([[A1[1, 1], -A1[0, 1]], [-A1[1, 0], A1[0, 0]]])
    v = w.copy()
    v[:, 1:] += w[:, :-1] @ adjugate.T
    return u, lfilter([1.0], [1.0, np.trace(A1), np.linalg.det(A1)], v, axis=1)


def closed_loop(
    runs: int, n: int, rng: np.random.Generator, e: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r white (unit variance) through the loop u = r − C_id y; u, y, r of shape (runs, n, 2)."""
    r = rng.standard_normal((runs, n, 2))
    e = noise(runs, n, rng) if e is None else e
    a_c, b_c, c_c, d_c = (
        np.asarray(m) for m in (CONTROLLER.A, CONTROLLER.B, CONTROLLER.C, CONTROLLER.D)
    )
    u, y = np.zeros_like(r), np.zeros_like(r)
    state = np.zeros((runs, 2))
    previous_y, previous_u = np.zeros((runs, 2)), np.zeros((runs, 2))
    for t in range(n):
        y[:, t] = -previous_y @ A1.T + previous_u @ B1.T + e[:, t]
        u[:, t] = r[:, t] - state @ c_c.T - y[:, t] @ d_c.T
        state = state @ a_c.T + y[:, t] @ b_c.T
        previous_y, previous_u = y[:, t], u[:, t]
    return u, y, r


def plant_response(a1: np.ndarray, b1: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """G(e^{jω}) = (e^{jω} I + A1)⁻¹ B1 for A1, B1 of shape (..., 2, 2): (..., F, 2, 2)."""
    z = np.exp(1j * omega)[:, None, None]
    return np.linalg.solve(z * np.eye(2) + a1[..., None, :, :], b1[..., None, :, :])


def batched_least_squares(u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row-wise least squares of every run and P = Λ̂ ⊗ (ΦᵀΦ)⁻¹, in MIMOARX's θ layout."""
    runs, n, _ = u.shape
    phi = np.zeros((runs, n, 4))
    phi[:, 1:, :2] = -y[:, :-1]
    phi[:, 1:, 2:] = u[:, :-1]
    gram = phi.transpose(0, 2, 1) @ phi
    theta = np.linalg.solve(gram, phi.transpose(0, 2, 1) @ y).transpose(0, 2, 1)  # (R, 2, 4)
    eps = y - phi @ theta.transpose(0, 2, 1)
    noise_covariance = eps.transpose(0, 2, 1) @ eps / n
    covariance = np.einsum("rpq,rij->rpiqj", noise_covariance, np.linalg.inv(gram))
    return theta.reshape(runs, 8), covariance.reshape(runs, 8, 8)


def split_theta(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A1 and B1 (..., 2, 2) from θ (..., 8) in MIMOARX's layout."""
    rows = theta.reshape(*theta.shape[:-1], 2, 4)
    return rows[..., :2], rows[..., 2:]
