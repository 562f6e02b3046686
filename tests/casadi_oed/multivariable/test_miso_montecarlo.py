"""Monte Carlo check of the asymptotic theory for MISO OE and BJ with two inputs.

Each study simulates n records of N samples of a system in the model set
(white unit-variance inputs, white noise), identifies each record through
:func:`casadi_oed.identify` and compares the n estimates with P_θ, the inverse of
the information (6.6) of :func:`casadi_oed.multivariable.information.multivariable_information`
at θ0 (with Φ_u = I):

* bias: |mean θ̂ − θ0| < 3 standard errors of the mean, per parameter;
* covariance: every generalised eigenvalue λ_j of (S, P_θ), S the sample covariance,
  within 15 % of 1;
* coverage: the fraction of runs whose own 95 % ellipsoid (6.8) contains θ0 within
  3 binomial standard errors √(0.95 · 0.05 / n) of 0.95.

Run count. If θ̂ were exactly N(θ0, P_θ), (n − 1) P_θ^{-1/2} S P_θ^{-1/2} would be a
standard Wishart matrix with n − 1 degrees of freedom, whose eigenvalues spread
over (1 ± √(k/n))² (Marchenko–Pastur): the largest deviation max_j |λ_j − 1| is
the statistic. Its 99.73 % quantile (the two-sided 3σ level), from Bartlett's
construction of the Wishart matrix (:func:`deviation_quantile`, 20000 draws), is 0.46
for k = 4 at n = 200 — 200 runs cannot resolve 15 % — and is 0.138 at n = 2000 for
k = 4 (OE) and at n = 2500 for k = 6 (BJ), the run counts used (asserted in the
test, so that a failure of the 15 % bound means more than a 0.27 % chance event).
The O(1/N) difference between the finite-N covariance and P_θ is a few % here,
inside the margin between 0.138 and 0.15 only because the typical deviation is
about half the quantile (0.07–0.09).

Record length. The bias of θ̂ is O(1/N) while the standard error of the mean of
n runs is O(1/√(nN)), so bias/s.e. = κ √(n/N) grows with n. The noise-model
coefficients of BJ have κ ≈ 3 (bias ≈ 0.065 standard deviations measured at
N = 2000 with C = 1 + 0.5 q⁻¹, D = 1 − 0.2 q⁻¹; stronger noise dynamics are worse,
D = 1 − 0.7 q⁻¹ at N = 1000 gave 6 s.e. at n = 2500): BJ uses N = 6000, where the
expected bias is ≈ 1.9 s.e. of the 2500-run mean, leaving about one standard
normal deviation of margin below 3. OE (no noise model) is far less biased
(≤ 1.1 s.e. at N = 1000, n = 2000).

Cost: the records are generated for a whole chunk of runs at once (one filter
call per chunk), the chunks run in two processes through
:func:`casadi_oed.montecarlo.run_monte_carlo`. Each estimate starts at θ0 with the
convergence tolerance 1e-8 on the predicted decrease of the criterion: the study
measures the estimator, not the linear start (tested with the structures); a
predicted decrease δᵀ P_θ⁻¹ δ / N below 1e-8 leaves the iterate within
√(1e-8 · N) ≈ 0.003 standard deviations of the minimum, invisible in these statistics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.montecarlo import run_monte_carlo
from casadi_oed.multivariable.information import multivariable_information
from casadi_oed.multivariable.miso import MISOBJ, MISOOE, MISOPolynomial

CHUNK = 100
SETTINGS = oed.IdentificationSettings(tolerance=1e-8)


def deviation_quantile(k: int, n_runs: int, probability: float, draws: int = 20000) -> float:
    """Quantile of max_j |λ_j − 1| for the eigenvalues of a standard Wishart(n − 1)/(n − 1).

    Bartlett: W = A Aᵀ with A lower triangular, A_ii² ~ χ²(n − 1 − i), A_ij ~ N(0, 1).
    """
    rng = np.random.default_rng(0)
    dof = n_runs - 1
    factor = np.tril(rng.standard_normal((draws, k, k)), -1)
    index = np.arange(k)
    factor[:, index, index] = np.sqrt(rng.chisquare(dof - index, size=(draws, k)))
    values = np.linalg.eigvalsh(factor @ factor.transpose(0, 2, 1) / dof)
    return float(np.quantile(np.abs(values - 1.0).max(axis=1), probability))


@dataclass(frozen=True)
class Study:
    """CHUNK runs of y = Σ B_i/F_i u_i + C/D e per call (a picklable Monte Carlo trial)."""

    structure: MISOPolynomial
    theta: tuple[float, ...]
    n_samples: int = 1000
    noise_variance: float = 0.25

    def __call__(self, rng: np.random.Generator, index: int) -> dict:
        polys = self.structure.polynomials(self.theta)
        u = rng.standard_normal((CHUNK, 2, self.n_samples))
        e = np.sqrt(self.noise_variance) * rng.standard_normal((CHUNK, self.n_samples))
        y = lfilter(polys["c"], polys["d"], e)
        for i in range(2):
            y += lfilter(polys["b"][i], polys["f"][i], u[:, i])
        thetas, inside = [], []
        for run in range(CHUNK):
            data = oed.Dataset(u[run].T, y[run])
            estimate = oed.identify(
                self.structure, data, theta_init=np.array(self.theta), settings=SETTINGS
            )
            thetas.append(estimate.theta)
            inside.append(float(estimate.ellipsoid(0.95).contains(np.array(self.theta))))
        return {"theta": np.array(thetas), "inside": np.array(inside)}


OE_STUDY = Study(MISOOE(nb=[1, 1], nf=[1, 1], nk=[1, 2]), (1.0, 0.5, -0.8, -0.6))
BJ_STUDY = Study(
    MISOBJ(nb=[1, 1], nc=1, nd=1, nf=[1, 1], nk=[1, 0]),
    (1.0, 0.5, 0.5, -0.2, -0.8, -0.6),
    n_samples=6000,
)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("study", "n_runs"), [(OE_STUDY, 2000), (BJ_STUDY, 2500)], ids=["OE", "BJ"]
)
def test_monte_carlo_agrees_with_the_asymptotic_covariance(study, n_runs):
    k = study.structure.n_params
    assert deviation_quantile(k, 200, 0.9973, draws=2000) > 0.3  # 200 runs cannot resolve 15 %
    assert deviation_quantile(k, n_runs, 0.9973) < 0.14
    result = run_monte_carlo(study, n_runs // CHUNK, seed=2026, n_jobs=2, progress=False)
    assert not result.failures
    thetas = result.stack("theta").reshape(n_runs, k)
    theta0 = np.array(study.theta)
    asymptotic = np.linalg.inv(
        multivariable_information(
            study.structure, theta0, study.noise_variance, study.n_samples, 1.0
        )
    )
    sample = np.cov(thetas, rowvar=False)
    ratios = eigh(sample, asymptotic, eigvals_only=True)
    assert np.abs(ratios - 1.0).max() < 0.15, ratios
    standard_error = np.sqrt(np.diag(sample) / n_runs)
    assert np.all(np.abs(thetas.mean(axis=0) - theta0) < 3 * standard_error)
    coverage = result.stack("inside").mean()
    assert abs(coverage - 0.95) < 3 * np.sqrt(0.95 * 0.05 / n_runs)
