"""MISO structures: the SISO special case, the information (6.6), speed and a Monte Carlo study.

Prints, in one run:

1. the one-input MISO OE, BJ and ARX estimates through ``casadi_oed.identify`` against
   the SISO ones (largest relative differences of θ̂ and P_θ);
2. the multivariable information against the SISO ``information_matrix`` for
   m = p = 1 (open and closed loop, white and coloured Φ_r);
3. CPU time of ``identify`` (interleaved rounds, medians): SISO BJ against the
   one-input MISO BJ, and a two-input MISO BJ;
4. with ``--monte-carlo``: the two-input OE and BJ studies of the tests
   (generalised eigenvalues of the sample covariance against P_θ, bias in
   standard errors, 95 % coverage).

    python benchmarks/bench_miso.py                # ~10 s
    python benchmarks/bench_miso.py --monte-carlo  # adds 4500 estimates, ~30 s of CPU
"""

from __future__ import annotations

import argparse
import time

import control
import numpy as np
from scipy.linalg import eigh
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.information import information_matrix
from casadi_oed.multivariable import MISOARX, MISOBJ, MISOOE, multivariable_information

PAIRS = [
    ("OE", MISOOE([2], [2], [1]), oed.OE(2, 2, 1), [1.0, 0.5, -1.2, 0.5]),
    ("BJ", MISOBJ([2], 1, 1, [2], [1]), oed.BJ(2, 1, 1, 2, 1), [1.0, 0.5, 0.3, -0.5, -1.5, 0.7]),
    ("ARX", MISOARX(2, [2], [1]), oed.ARX(2, 2, 1), [-1.2, 0.5, 1.0, 0.3]),
]


def siso_special_case() -> None:
    """θ̂ and P_θ of the one-input MISO estimates against the SISO ones."""
    print("1. one-input MISO against SISO through casadi_oed.identify (N = 1500, seed 7)")
    for name, miso, siso, theta in PAIRS:
        rng = np.random.default_rng(7)
        data = oed.simulate(oed.Plant(siso, theta, 0.1), rng.standard_normal(1500), rng=rng)
        expected, estimate = oed.identify(siso, data), oed.identify(miso, data)
        d_theta = np.abs(estimate.theta - expected.theta).max() / np.abs(expected.theta).max()
        d_cov = np.abs(estimate.covariance - expected.covariance).max()
        d_cov /= np.abs(expected.covariance).max()
        print(f"   {name:4s} max|Δθ|/max|θ| = {d_theta:.1e}   max|ΔP|/max|P| = {d_cov:.1e}")


def siso_information() -> None:
    """The multivariable (6.6) against the SISO routine for m = p = 1."""
    print("2. multivariable (6.6) against casadi_oed.information_matrix, m = p = 1")
    controller = control.tf([0.3, -0.1], [1, -0.5], True)
    for name, miso, siso, theta in PAIRS:
        worst = 0.0
        for c_id in (None, controller):
            for spectrum in (2.0, lambda omega: 1.0 + 0.8 * np.cos(omega)):
                experiment = oed.Experiment(siso, theta, 0.1, 1000, controller_id=c_id)
                expected = information_matrix(experiment, spectrum)
                computed = multivariable_information(
                    miso, theta, 0.1, 1000, spectrum, controller=c_id
                )
                worst = max(worst, np.abs(computed - expected).max() / np.abs(expected).max())
        print(f"   {name:4s} largest relative difference (open/closed, white/coloured) {worst:.1e}")


def _two_input_data(n: int, rng: np.random.Generator) -> tuple[MISOBJ, np.ndarray, oed.Dataset]:
    structure = MISOBJ(nb=[1, 1], nc=1, nd=1, nf=[1, 1], nk=[1, 0])
    theta = np.array([1.0, 0.5, 0.5, -0.2, -0.8, -0.6])
    polys = structure.polynomials(theta)
    u = rng.standard_normal((n, 2))
    y = structure.simulate(theta, u)[:, 0]
    y += lfilter(polys["c"], polys["d"], 0.5 * rng.standard_normal(n))
    return structure, theta, oed.Dataset(u, y)


def speed(rounds: int = 7) -> None:
    """CPU time of identify, SISO BJ / one-input MISO BJ / two-input MISO BJ, interleaved."""
    print(f"3. CPU time of identify, N = 2000, {rounds} interleaved rounds (medians)")
    _, miso, siso, theta = PAIRS[1]
    rng = np.random.default_rng(3)
    data = oed.simulate(oed.Plant(siso, theta, 0.1), rng.standard_normal(2000), rng=rng)
    two_inputs, _, two_data = _two_input_data(2000, rng)
    calls = {
        "SISO BJ": lambda: oed.identify(siso, data),
        "MISO BJ, 1 input": lambda: oed.identify(miso, data),
        "MISO BJ, 2 inputs": lambda: oed.identify(two_inputs, two_data),
    }
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(rounds):
        for name, call in calls.items():
            start = time.process_time()
            call()
            times[name].append(time.process_time() - start)
    medians = {name: float(np.median(values)) for name, values in times.items()}
    for name, value in medians.items():
        print(f"   {name:18s} {1e3 * value:7.2f} ms")
    ratio = medians["MISO BJ, 1 input"] / medians["SISO BJ"]
    print(f"   ratio MISO (1 input) / SISO = {ratio:.2f}")


def monte_carlo() -> None:
    """The Monte Carlo studies of the tests, with their statistics printed."""
    from casadi_oed.montecarlo import run_monte_carlo
    from tests.casadi_oed.multivariable.test_miso_montecarlo import BJ_STUDY, CHUNK, OE_STUDY

    print("4. Monte Carlo (two inputs), seed 2026")
    for name, study, n_runs in (("OE", OE_STUDY, 2000), ("BJ", BJ_STUDY, 2500)):
        start = time.perf_counter()
        result = run_monte_carlo(study, n_runs // CHUNK, seed=2026, n_jobs=2, progress=False)
        k = study.structure.n_params
        thetas = result.stack("theta").reshape(n_runs, k)
        theta0 = np.array(study.theta)
        information = multivariable_information(
            study.structure, theta0, study.noise_variance, study.n_samples, 1.0
        )
        sample = np.cov(thetas, rowvar=False)
        ratios = eigh(sample, np.linalg.inv(information), eigvals_only=True)
        bias = (thetas.mean(axis=0) - theta0) / np.sqrt(np.diag(sample) / n_runs)
        coverage = result.stack("inside").mean()
        print(
            f"   {name}: n = {n_runs}, N = {study.n_samples}, {time.perf_counter() - start:.0f} s"
        )
        print(f"      generalised eigenvalues of (S, P_θ): {np.array2string(ratios, precision=3)}")
        print(f"      bias / s.e.: {np.array2string(bias, precision=2)}")
        print(f"      95 % coverage {coverage:.4f} (± {3 * np.sqrt(0.95 * 0.05 / n_runs):.4f})")


def main() -> None:
    """Run the sections asked for."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--monte-carlo", action="store_true", help="add the Monte Carlo studies")
    arguments = parser.parse_args()
    siso_special_case()
    siso_information()
    speed()
    if arguments.monte_carlo:
        monte_carlo()


if __name__ == "__main__":
    main()
