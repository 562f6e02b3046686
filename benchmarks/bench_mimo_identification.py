"""MIMO state-space identification: subspace against SIPPY, PEM against SIPPY's and scipy's.

A 2-input 2-output innovations-form system of order 3 (a pole pair and a real
pole, D = 0, Λ = [[0.5, 0.1], [0.1, 0.3]]) is simulated with white Gaussian
inputs. On the same data and order:

1. **Subspace.** ``casadi_oed.subspace_identify`` (PO-MOESP, then N4SID) against
   SIPPY's ``system_identification(y, u, "MOESP" | "N4SID", SS_fixed_order=3)``
   with the same horizons (future = past = 6) and D = 0. Their frequency
   responses G_ij(e^{jω}) at 40 frequencies are compared in the units of the
   estimate's own uncertainty: the Mahalanobis distance √(δᵀ C⁻¹ δ) of
   δ = (Re, Im)(G_ours − G_SIPPY), with C the first-order covariance of
   (Re, Im) G_ij from P_θ (Bombois (2013) (6.7)) at our estimate. The maximum
   over frequencies and channels is printed next to the 95 % radius
   √χ²₂(0.95) = 2.45.
2. **Prediction-error refinement.** Time (CPU, ``time.process_time``) of

   * ``ours``: :func:`casadi_oed.multivariable.identify_state_space` — subspace
     start, then Gauss–Newton on log det Λ̂ with the exact ψ (observable
     canonical form, 18 parameters);
   * ``scipy``: ``scipy.optimize.least_squares`` on the same predictor (the
     structure's ``prediction_error``, whitened by Λ̂ of the start) with
     finite-difference Jacobians, from the same subspace start;
   * ``SIPPY``: sippy-unipi's MIMO prediction-error method, ``"ARMAX"`` with
     ``ARMAX_mod="OPT"`` (one MISO ARMAX per output solved by IPOPT through
     CasADi, its only MIMO PEM; orders na = nb = nc = 3 and SIPPY's delay 0 (B starts at q⁻¹) — the
     input-output form of an order-3 state space).

   Rounds are interleaved (ours, scipy, SIPPY, ours, ...); medians and the
   ratios scipy/ours and SIPPY/ours are printed, with each estimate's RMS error
   of G against the true G0 (all three solve comparable problems) and the fit of
   the subspace start and of the refined model on fresh validation data.

SIPPY is optional (``pip install casadi-oed[bench]``). On a shared machine set
``OPENBLAS_NUM_THREADS=1`` in the shell (small QR factorisations are otherwise
dominated by thread contention).

Usage::

    python benchmarks/bench_mimo_identification.py            # N = 1e4, 1e5; 3 rounds
    python benchmarks/bench_mimo_identification.py --quick    # N = 2000, 1e4; 1 round
    python benchmarks/bench_mimo_identification.py --sizes 10000 --rounds 1
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

import numpy as np
import scipy.optimize
from scipy.stats import chi2

from casadi_oed import Dataset, SubspaceOptions, subspace_identify
from casadi_oed.multivariable import StateSpaceStructure, identify_state_space

try:
    from sippy_unipi import system_identification
except ImportError:  # optional bench extra
    system_identification = None

A0 = np.array([[0.7, 0.3, 0.0], [-0.3, 0.7, 0.0], [0.0, 0.0, -0.6]])
B0 = np.array([[1.0, 0.0], [0.5, 1.0], [1.0, 1.2]])
C0 = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, -0.8]])
K0 = np.array([[0.4, 0.1], [0.0, 0.3], [-0.3, 0.2]])
LAMBDA0 = np.array([[0.5, 0.1], [0.1, 0.3]])
ORDER, FUTURE = 3, 6
OMEGA = np.linspace(0.02, 3.1, 40)
STRUCTURE = StateSpaceStructure(ORDER, 2, 2)


def response(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: Any) -> np.ndarray:
    """C (e^{jω} I − A)⁻¹ B + D on OMEGA, shape (40, p, m)."""
    z = np.exp(1j * OMEGA)[:, None, None]
    return c @ np.linalg.solve(z * np.eye(a.shape[0]) - a, b.astype(complex)) + d


def data(n_samples: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """White inputs and the outputs of the true innovations model (a plain loop)."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n_samples, 2))
    e = rng.multivariate_normal(np.zeros(2), LAMBDA0, size=n_samples)
    x, y = np.zeros(ORDER), np.empty((n_samples, 2))
    for t in range(n_samples):
        y[t] = C0 @ x + e[t]
        x = A0 @ x + B0 @ u[t] + K0 @ e[t]
    return u, y


def delta_covariance(theta: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(F, p, m, 2, 2) covariance of (Re, Im) G_ij from P_θ = (Σ ψ Λ̂⁻¹ ψᵀ)⁻¹ at θ."""
    eps, psi = STRUCTURE.prediction_error_and_gradient(theta, u, y)
    white = np.linalg.inv(np.linalg.cholesky(eps.T @ eps / eps.shape[0]))
    jacobian = np.matmul(white, psi).reshape(-1, theta.size)
    covariance = np.linalg.inv(jacobian.T @ jacobian)
    gradient = STRUCTURE.gradients(theta, OMEGA)[0]
    mapping = np.stack([gradient.real, gradient.imag], axis=-1)
    return np.einsum("kfijr,kl,lfijs->fijrs", mapping, covariance, mapping)


def subspace_comparison(u: np.ndarray, y: np.ndarray, method: str) -> dict[str, float]:
    """Max Mahalanobis distance between our and SIPPY's subspace G, in our uncertainty."""
    options = SubspaceOptions(future_horizon=FUTURE, feedthrough=False, method=method)
    ours = subspace_identify(u, y, ORDER, options=options)
    theta = STRUCTURE.from_subspace(ours)
    model = system_identification(
        y.T, u.T, method.upper(), SS_fixed_order=ORDER, SS_f=FUTURE, SS_p=FUTURE
    )
    theirs = response(np.asarray(model.A), np.asarray(model.B), np.asarray(model.C), model.D)
    mine = ours.frequency_response(OMEGA)
    delta = mine - theirs
    stacked = np.stack([delta.real, delta.imag], axis=-1)
    covariance = delta_covariance(theta, u, y)
    distance = np.sqrt(
        np.einsum("fijr,fijrs,fijs->fij", stacked, np.linalg.inv(covariance), stacked)
    )
    truth = response(A0, B0, C0, 0.0)
    return {
        "max_distance": float(distance.max()),
        "rms_ours": rms(mine - truth),
        "rms_sippy": rms(theirs - truth),
    }


def ours_pem(u: np.ndarray, y: np.ndarray) -> np.ndarray:
    estimate = identify_state_space(Dataset(u=u, y=y), ORDER)
    return STRUCTURE.freqresp(estimate.theta, OMEGA)[0], estimate


def scipy_pem(u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """least_squares with finite differences on the whitened prediction errors."""
    start = STRUCTURE.initial_theta(u, y)
    eps = STRUCTURE.prediction_error(start, u, y)
    white = np.linalg.inv(np.linalg.cholesky(eps.T @ eps / eps.shape[0]))

    def residuals(theta: np.ndarray) -> np.ndarray:
        return (STRUCTURE.prediction_error(theta, u, y) @ white.T).ravel()

    result = scipy.optimize.least_squares(residuals, start, jac="2-point", x_scale="jac")
    return STRUCTURE.freqresp(result.x, OMEGA)[0], result


def sippy_pem(u: np.ndarray, y: np.ndarray) -> np.ndarray:
    model = system_identification(
        y.T, u.T, "ARMAX", ARMAX_orders=[ORDER, ORDER, ORDER, 0], ARMAX_mod="OPT"
    )
    z = np.exp(1j * OMEGA)
    return np.array([np.asarray(model.G(point), dtype=complex) for point in z]), model


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.abs(values) ** 2)))


def timed(function: Any, *arguments: Any) -> tuple[float, Any]:
    start = time.process_time()
    result = function(*arguments)
    return time.process_time() - start, result


def validation_fits(estimate: Any, n_samples: int) -> tuple[float, float]:
    """Mean one-step fit (%) of the subspace start and of the refined θ on fresh data."""
    u, y = data(min(n_samples, 20000), seed=12345)
    fits = []
    for theta in (np.array(estimate.metadata["subspace_theta"]), estimate.theta):
        eps = STRUCTURE.prediction_error(theta, u, y)
        spread = np.linalg.norm(y - y.mean(axis=0), axis=0)
        fits.append(float(np.mean(100 * (1 - np.linalg.norm(eps, axis=0) / spread))))
    return fits[0], fits[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 2000, 10000; 1 round")
    parser.add_argument("--sizes", type=int, nargs="*", default=None)
    parser.add_argument("--rounds", type=int, default=None)
    parser.add_argument("--no-sippy-pem", action="store_true", help="skip SIPPY's PEM")
    arguments = parser.parse_args()
    if system_identification is None:
        print("SIPPY (sippy-unipi) is not installed: pip install casadi-oed[bench]; skipping.")
        return
    sizes, rounds = ((2000, 10000), 1) if arguments.quick else ((10000, 100000), 3)
    sizes = arguments.sizes or sizes
    rounds = arguments.rounds or rounds
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    print(f"cpus {os.cpu_count()}; OPENBLAS_NUM_THREADS={threads}; load {os.getloadavg()[0]:.2f}")
    print(f"95 % radius of a 2-D Mahalanobis distance: {np.sqrt(chi2.ppf(0.95, 2)):.2f}")
    truth = response(A0, B0, C0, 0.0)
    for n_samples in sizes:
        u, y = data(n_samples, seed=n_samples)
        for method in ("moesp", "n4sid"):
            result = subspace_comparison(u, y, method)
            print(
                f"N={n_samples} subspace vs SIPPY {method.upper()}: max normalised difference "
                f"{result['max_distance']:.3f}; rms G-G0 ours {result['rms_ours']:.4f}, "
                f"SIPPY {result['rms_sippy']:.4f}"
            )
        runners = {"ours": ours_pem, "scipy": scipy_pem}
        if not arguments.no_sippy_pem:
            runners["sippy"] = sippy_pem
        times: dict[str, list[float]] = {name: [] for name in runners}
        responses: dict[str, Any] = {}
        for _ in range(rounds):  # interleaved: the machine's load hits all alike
            for name, runner in runners.items():
                seconds, (g, fitted) = timed(runner, u, y)
                times[name].append(seconds)
                responses[name] = (g, fitted)
        median = {name: float(np.median(values)) for name, values in times.items()}
        start_fit, refined_fit = validation_fits(responses["ours"][1], n_samples)
        line = [f"N={n_samples} PEM cpu s (median of {rounds}):"]
        for name in runners:
            ratio = "" if name == "ours" else f" ({median[name] / median['ours']:.1f}x ours)"
            line.append(
                f"{name} {median[name]:.3f}{ratio} rms G-G0 {rms(responses[name][0] - truth):.4f};"
            )
        print(" ".join(line))
        print(
            f"N={n_samples} validation one-step fit: subspace start {start_fit:.3f} %, "
            f"refined {refined_fit:.3f} %; iterations {responses['ours'][1].iterations}"
        )


if __name__ == "__main__":
    main()
