"""Monte Carlo check of the multivariable prediction-error method on a 2 x 2 ARX system.

The system (``_systems``) is y(t) + A1 y(t−1) = B1 u(t−1) + e(t) with correlated
noise (Λ has correlation 0.4), identified with MIMOARX(1, 1, 1) — its true order,
k = 8 — from N = 1000 samples, in open loop (u white) and in closed loop with a
dynamic 2 x 2 controller C_id (r white, direct method). Every estimate comes from
``casadi_oed.identify``; the data are simulated by paths that do not use MIMOARX.

Run counts and tolerances (fixed seeds):

* Sample covariance. For R runs of an unbiased Gaussian estimator with covariance
  P, (R − 1) S is Wishart, and the generalised eigenvalues of (S, P) fill the
  Marchenko–Pastur interval [(1 − √(k/R))², (1 + √(k/R))²]; its extremes fluctuate
  on the Tracy–Widom scale σ_TW ≈ R^(−2/3) (1 + √(k/R)) (1 + √(R/k))^(1/3). At the
  R = 200 of the usual study (k = 8) the interval is [0.64, 1.43]: a 15 % bound
  cannot be resolved. At R = 4000 it is [0.913, 1.091] with σ_TW ≈ 0.012, so
  [0.85, 1.15] lies five σ_TW beyond either edge: R = 4000 in open loop. The
  closed loop runs R = 2000 (to stay within the test time budget): interval
  [0.877, 1.130], σ_TW ≈ 0.017, and the bound is the interval widened by
  three σ_TW, [0.82, 1.18].
* Bias: |mean θ̂ − θ0| ≤ 3 standard errors of the R-run mean (sd/√R). The
  small-sample bias of least squares is O(1/N) while that standard error is
  O(1/√(NR)); with unit noise (Λ × 25) a batched study put it at 1.1 standard errors
  of a 4000-run mean at N = 1000, with the small noise used here (signal-to-noise
  ratio ≈ 25 per output) below 0.9 ± 0.45 (20 000 batched runs).
* Coverage of U (6.8) at α = 0.95 within 3 binomial standard errors,
  3 √(0.95 · 0.05 / R) = 0.010 at R = 4000 (0.015 at R = 2000). The coverage is itself a finite-N
  quantity (Λ̂ = εᵀε/N and the F rather than χ² law of the quadratic form make U
  slightly small): 20 000 batched runs gave 0.944 at N = 400, 1.6 bounds' worth of
  margin too little, and 0.950 (open loop) and 0.947 (closed loop) at N = 1000,
  the N used.
* Mean of the data-based P_θ against the frequency-domain information: the
  systematic difference is O(k_i/N) (Λ̂ = εᵀε/N is low by k_i/N = 1 %, the mean of
  (ΦᵀΦ)⁻¹ exceeds the inverse of the mean by ≈ (k_i + 1)/N), and the Monte Carlo
  error of the mean is ≈ √(2/N)/√R = 0.1 %: bound 3 %.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.stats import chi2

import casadi_oed as oed
from tests.casadi_oed.multivariable import _systems as system

RUNS = 4000
CLOSED_LOOP_RUNS = 2000
FREQUENCY_RUNS = 1000
CHI2 = chi2.ppf(0.95, 8)
N = 1000
OMEGA = np.array([0.2, 1.0, 2.5])
ALPHA = 0.95

pytestmark = pytest.mark.slow


@dataclass(frozen=True)
class Study:
    u: np.ndarray
    y: np.ndarray
    theta: np.ndarray  # (R, 8)
    covariance: np.ndarray  # (R, 8, 8)
    covered: np.ndarray  # (R,)
    response_covariance: np.ndarray  # (FREQUENCY_RUNS, F, 2, 2, 2, 2)
    band: np.ndarray  # (FREQUENCY_RUNS, 2, F, 2, 2): low, high


def _study(u: np.ndarray, y: np.ndarray) -> Study:
    thetas, covariances, covered, spreads, bands = [], [], [], [], []
    for run in range(u.shape[0]):
        estimate = oed.identify(system.STRUCTURE, oed.Dataset(u[run], y[run]))
        thetas.append(estimate.theta)
        covariances.append(estimate.covariance)
        offset = estimate.theta - system.THETA0
        covered.append(bool(offset @ estimate.information @ offset <= CHI2))
        if run >= FREQUENCY_RUNS:
            continue
        uncertainty = estimate.frequency_uncertainty(OMEGA, ALPHA)
        spreads.append(uncertainty.covariance)
        bands.append([uncertainty.magnitude_low, uncertainty.magnitude_high])
    return Study(
        u, y, np.array(thetas), np.array(covariances), np.array(covered),
        np.array(spreads), np.array(bands),
    )  # fmt: skip


@pytest.fixture(scope="module")
def open_loop() -> Study:
    return _study(*system.open_loop(RUNS, N, np.random.default_rng(20)))


@pytest.fixture(scope="module")
def closed_loop() -> Study:
    u, y, _ = system.closed_loop(CLOSED_LOOP_RUNS, N, np.random.default_rng(21))
    return _study(u, y)


def _generalised_eigenvalues(sample: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    return eigh(sample, predicted, eigvals_only=True)


def _check_asymptotics(study: Study, bounds: tuple[float, float]) -> None:
    runs = study.theta.shape[0]
    offset = study.theta - system.THETA0
    sample = np.cov(offset.T)
    standard_error = np.sqrt(np.diag(sample) / runs)
    assert np.all(np.abs(offset.mean(axis=0)) <= 3 * standard_error), (
        offset.mean(axis=0) / standard_error
    )
    ratios = _generalised_eigenvalues(sample, study.covariance.mean(axis=0))
    assert bounds[0] <= ratios.min() and ratios.max() <= bounds[1], ratios
    coverage = study.covered.mean()
    assert abs(coverage - ALPHA) <= 3 * np.sqrt(ALPHA * (1 - ALPHA) / runs), coverage


def test_open_loop_estimates_are_least_squares(open_loop):
    """ARX: the prediction-error optimum is the row-wise least-squares estimate, and
    P_θ = (Σ ψ Λ̂⁻¹ ψᵀ)⁻¹ = Λ̂ ⊗ (ΦᵀΦ)⁻¹ (a batched computation that shares no code)."""
    theta, covariance = system.batched_least_squares(open_loop.u, open_loop.y)
    scale = np.abs(theta).max(axis=1, keepdims=True)
    assert np.all(np.abs(open_loop.theta - theta) <= 1e-10 * scale)
    spread = np.abs(covariance).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(open_loop.covariance - covariance) <= 1e-9 * spread)


def test_open_loop_bias_covariance_and_coverage(open_loop):
    _check_asymptotics(open_loop, (0.85, 1.15))


def test_closed_loop_bias_covariance_and_coverage(closed_loop):
    _check_asymptotics(closed_loop, (0.82, 1.18))


@pytest.mark.parametrize("which", ["open", "closed"])
def test_frequency_uncertainty_against_monte_carlo(open_loop, closed_loop, which):
    """The per-channel covariance of (Re G_ij, Im G_ij) against the spread of G_ij(θ̂) over
    the runs (G from θ̂ in closed form), and the coverage of the |G_ij| band.

    A 2 x 2 sample covariance of R = 4000 (2000) runs has generalised eigenvalues within
    (1 ± √(2/R))² = [0.956, 1.046] ([0.938, 1.065]) of the truth; the first-order
    prediction, averaged over the first 1000 runs, is held to 15 %. The α = 0.95 band of
    each |G_ij(e^{jω})| (12 of them), computed in those 1000 runs, must cover |G0_ij| in a
    fraction within 3 binomial standard errors (0.021) of 0.95.
    """
    study = open_loop if which == "open" else closed_loop
    response = system.plant_response(*system.split_theta(study.theta), OMEGA)  # (R, F, 2, 2)
    truth = system.plant_response(system.A1, system.B1, OMEGA)
    pairs = np.stack([response.real, response.imag], axis=-1)
    predicted = study.response_covariance.mean(axis=0)
    for f in range(OMEGA.size):
        for i in range(2):
            for j in range(2):
                sample = np.cov(pairs[:, f, i, j].T)
                ratios = _generalised_eigenvalues(sample, predicted[f, i, j])
                assert 0.85 <= ratios.min() and ratios.max() <= 1.15, (f, i, j, ratios)
    low, high = study.band[:, 0], study.band[:, 1]
    inside = (low <= np.abs(truth)) & (np.abs(truth) <= high)
    coverage = inside.mean(axis=0)
    bound = 3 * np.sqrt(ALPHA * (1 - ALPHA) / FREQUENCY_RUNS)
    assert np.all(np.abs(coverage - ALPHA) <= bound), coverage


def _frequency_domain_information(closed: bool, n_grid: int = 4096) -> np.ndarray:
    """N ⟨Σ_t ψ Λ⁻¹ ψᵀ⟩/N from the spectra: (N/2π) ∫ Re tr(Λ⁻¹ T_k Φ T_lᴴ) dω.

    For ARX, ψ_k = −∂ε/∂θ_k = F_k u + E_k e with F_k = ∂B_k − ∂A_k G and
    E_k = −∂A_k H (H = A⁻¹); in closed loop u = (I − C S G) r − C S H e with
    S = (I + G C)⁻¹. r and u are white with unit variance.
    """
    omega = 2 * np.pi * np.arange(n_grid) / n_grid
    z = np.exp(1j * omega)[:, None, None]
    h = np.linalg.inv(np.eye(2) + system.A1 / z)
    g = h @ system.B1 / z
    a_c, b_c, c_c, d_c = (
        np.asarray(m) for m in (system.CONTROLLER.A, system.CONTROLLER.B,
                                system.CONTROLLER.C, system.CONTROLLER.D)
    )  # fmt: skip
    if closed:
        controller = c_c @ np.linalg.solve(z * np.eye(2) - a_c, b_c) + d_c
        s = np.linalg.inv(np.eye(2) + g @ controller)
        from_r = np.eye(2) - controller @ s @ g
        from_e = -controller @ s @ h
    else:
        from_r, from_e = np.broadcast_to(np.eye(2), g.shape), np.zeros_like(g)
    weight = np.linalg.inv(system.LAMBDA)
    transfers = []  # per parameter: (transfer from r, transfer from e), each (F, 2, 2)
    for i in range(2):
        for kind in ("a", "a", "b", "b"):
            j = len(transfers) % 2
            unit = np.zeros((2, 2))
            unit[i, j] = 1.0
            d_a, d_b = (unit / z, 0 * unit / z) if kind == "a" else (0 * unit / z, unit / z)
            f_k = d_b - d_a @ g
            transfers.append((f_k @ from_r, f_k @ from_e - d_a @ h))
    k = len(transfers)
    information = np.empty((k, k))
    for row in range(k):
        for column in range(k):
            r_part = transfers[row][0] @ np.conj(transfers[column][0]).transpose(0, 2, 1)
            e_part = (
                transfers[row][1] @ system.LAMBDA @ np.conj(transfers[column][1]).transpose(0, 2, 1)
            )
            information[row, column] = np.mean(
                np.trace(weight @ (r_part + e_part), axis1=1, axis2=2).real
            )
    return N * information


@pytest.mark.parametrize("which", ["open", "closed"])
def test_covariance_matches_frequency_domain_information(open_loop, closed_loop, which):
    study = open_loop if which == "open" else closed_loop
    predicted = np.linalg.inv(_frequency_domain_information(which == "closed"))
    ratios = _generalised_eigenvalues(study.covariance.mean(axis=0), predicted)
    assert 0.97 <= ratios.min() and ratios.max() <= 1.03, ratios
