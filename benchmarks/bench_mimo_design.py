"""The alternating MIMO least costly design, validated a posteriori and by closed-loop Monte Carlo.

What is measured
----------------
A 2 × 2 ARX plant with diagonal A (6 parameters) under the diagonal static
controller C = diag(0.4, 0.5), the loop u = r − C y used for identification
(N samples, Λ = 0.1 I) and validated: sup_D σ_max(S) ≤ γ(ω) = 1.1 σ_max(S(θ0))
on a grid of ``--frequencies`` points. :func:`casadi_oed.design.mimo_least_costly_design`
alternates the multipliers and the matrix MA spectrum; printed:

* the cost sequence tr R_0 per iteration (non-increasing) and the stopping rule;
* the a-posteriori bracket max upper/γ on the design grid and on a 10× denser
  grid (:func:`casadi_oed.mimo_worst_case`, the row-wise LMI: an independent path);
* the affine information model against :func:`casadi_oed.multivariable.multivariable_information`
  at the final spectrum;
* a closed-loop Monte Carlo of ``--runs`` experiments with r realised from the
  design: the fraction of runs with σ_max(S(θ̂_N)) ≤ γ on the dense grid (the
  validation rate, ≥ α expected: θ̂_N ∈ U(θ0) with probability α and the design
  makes every θ of U meet the bound), its standard error √(p̂(1 − p̂)/R), and the
  coverage of θ0 by the identified 95 % ellipsoid.

    PYTHONPATH=. python benchmarks/bench_mimo_design.py [--runs 200] [--frequencies 8]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import casadi_oed as oed
from casadi_oed.design.mimo import MIMODesignSettings, MIMORequirement, mimo_least_costly_design
from casadi_oed.multivariable import MIMOARX, identify_multivariable, multivariable_information
from casadi_oed.robustness import mimo_worst_case

STRUCTURE = MIMOARX(1, 1, 1, n_outputs=2, n_inputs=2, diagonal=True)
THETA0 = np.array([-0.7, 0.6, 0.2, -0.5, 0.15, 0.5])
GAIN = np.diag([0.4, 0.5])
NOISE = 0.1 * np.eye(2)


def controller(omega):
    """C(e^{jω}) of the static diagonal controller, (F, 2, 2)."""
    return np.broadcast_to(GAIN, (np.size(omega), 2, 2)).astype(complex)


def bound(omega):
    """γ(ω) = 1.1 σ_max(S(θ0, ω))."""
    plant = STRUCTURE.freqresp(THETA0, omega)[0]
    sensitivity = np.linalg.inv(np.eye(2) + plant @ controller(omega))
    return 1.1 * np.linalg.svd(sensitivity, compute_uv=False)[:, 0]


def sigma_max(theta, omega):
    plant = STRUCTURE.freqresp(theta, omega)[0]
    sensitivity = np.linalg.inv(np.eye(2) + plant @ controller(omega))
    return np.linalg.svd(sensitivity, compute_uv=False)[:, 0]


def closed_loop(r, rng):
    """y_i(t) = −a_i y_i(t−1) + Σ_j b_ij u_j(t−1) + e_i(t), u = r − C y."""
    n = r.shape[0]
    a, b = STRUCTURE.matrix_polynomials(THETA0)
    e = rng.standard_normal((n, 2)) @ np.linalg.cholesky(NOISE).T
    y, u = np.zeros((n, 2)), np.zeros((n, 2))
    for t in range(n):
        y[t] = e[t] + (-a[1] @ y[t - 1] + b[1] @ u[t - 1] if t else 0.0)
        u[t] = r[t] - GAIN @ y[t]
    return oed.Dataset(u, y)


def monte_carlo(design, n_samples, runs, dense, alpha):
    rng = np.random.default_rng(2013)
    gamma = bound(dense)
    passed = covered = 0
    for _ in range(runs):
        data = closed_loop(design.realize(n_samples, rng), rng)
        estimate = identify_multivariable(STRUCTURE, data)
        passed += bool(np.all(sigma_max(estimate.theta, dense) <= gamma))
        covered += estimate.ellipsoid(alpha).contains(THETA0)
    return passed / runs, covered / runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--frequencies", type=int, default=8)
    parser.add_argument("--samples", type=int, default=500)
    args = parser.parse_args()
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    omega = np.geomspace(0.05, 3.0, args.frequencies)
    dense = np.geomspace(0.05, 3.0, 10 * args.frequencies)
    requirement = MIMORequirement(controller, omega, bound(omega))
    settings = MIMODesignSettings(n_lags=2, max_iterations=6)
    start = time.process_time()
    design = mimo_least_costly_design(STRUCTURE, THETA0, NOISE, args.samples, requirement, settings)
    spent = time.process_time() - start
    print(f"design: {spent:.1f} s CPU, stop: {design.stop}")
    print("cost tr R_0 per iteration:", np.array2string(design.costs, precision=5))
    print("non-increasing:", bool(np.all(np.diff(design.costs) <= 0)))
    ellipsoid = oed.Ellipsoid(THETA0, design.information, design.chi2)
    for name, grid in (("design grid", omega), ("10x denser grid", dense)):
        bracket = mimo_worst_case(
            STRUCTURE, ellipsoid, controller(grid), grid, transfer="sensitivity"
        )
        ratio_u, ratio_l = bracket.upper / bound(grid), bracket.lower / bound(grid)
        print(f"{name}: max upper/γ {ratio_u.max():.5f}, max lower/γ {ratio_l.max():.5f}")
    reference = multivariable_information(
        STRUCTURE, THETA0, NOISE, args.samples, design.spectrum.values, controller=controller
    )
    difference = np.abs(reference - design.information).max() / np.abs(reference).max()
    print(f"affine information vs multivariable_information: {difference:.2e} relative")
    start = time.process_time()
    rate, coverage = monte_carlo(design, args.samples, args.runs, dense, settings.alpha)
    spent = time.process_time() - start
    error = np.sqrt(rate * (1 - rate) / args.runs)
    print(
        f"Monte Carlo ({args.runs} closed-loop runs, {spent:.1f} s CPU): validation rate "
        f"{rate:.3f} ± {error:.3f} (α = {settings.alpha}; ≥ α − 3 s.e.: "
        f"{rate >= settings.alpha - 3 * error}); coverage of θ0 by U_N {coverage:.3f}"
    )
    if rate == 1.0:
        # no failure: the s.e. formula degenerates; the rule of three bounds the failure rate.
        print(f"  no failed run: failure probability < {3 / args.runs:.3f} (95 %, rule of three)")


if __name__ == "__main__":
    main()
