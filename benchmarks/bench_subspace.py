"""Subspace identification against SIPPY's N4SID on the same MIMO data.

A 2-input 2-output 4th-order innovations-form system (two pole pairs, D ≠ 0,
Λ = [[0.5, 0.1], [0.1, 0.3]]) is simulated with white Gaussian inputs for each
N. Both methods get the same data, order 4 and horizons (future 10, past 15):

* ``ours``: :func:`casadi_oed.subspace_identify` (PO-MOESP by default, ``--method n4sid``
  for the oblique projection);
* ``SIPPY``: sippy-unipi's ``system_identification(y, u, "N4SID", ...)`` with
  ``SS_D_required=True``.

Timing is CPU time (``time.process_time``) in interleaved rounds (ours, SIPPY,
ours, SIPPY, ...); the medians and SIPPY / ours are printed. Agreement is the
RMS over 40 frequencies and the 4 channels of |G_ours − G_SIPPY|, printed next to
each method's RMS error against the true G0 (the scale of the estimates' own
error: agreement within it means the two estimates are equally good and close).

SIPPY is optional (``pip install casadi-oed[bench]``); without it the script says
so and exits. On a loaded machine, ``OPENBLAS_NUM_THREADS=1`` avoids the thread
contention that makes the small QR factorisations many times slower.

Usage::

    python benchmarks/bench_subspace.py             # N = 2000, 20000, 100000; 3 rounds
    python benchmarks/bench_subspace.py --quick     # N = 2000, 20000; 2 rounds
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from casadi_oed import SubspaceOptions, subspace_identify

try:
    from sippy_unipi import system_identification
except ImportError:  # optional bench extra
    system_identification = None

A0 = np.array(
    [
        [0.85 * np.cos(0.4), -0.85 * np.sin(0.4), 0.0, 0.0],
        [0.85 * np.sin(0.4), 0.85 * np.cos(0.4), 0.0, 0.0],
        [0.0, 0.0, 0.6 * np.cos(1.3), -0.6 * np.sin(1.3)],
        [0.0, 0.0, 0.6 * np.sin(1.3), 0.6 * np.cos(1.3)],
    ]
)
B0 = np.array([[1.0, 0.2], [0.0, 0.5], [0.3, -1.0], [0.8, 0.4]])
C0 = np.array([[1.0, 0.0, 0.5, 0.2], [0.1, 0.7, 0.0, 1.0]])
D0 = np.array([[0.2, 0.0], [0.0, -0.1]])
K0 = np.array([[0.3, 0.1], [0.0, 0.2], [0.1, -0.2], [0.2, 0.1]])
LAMBDA0 = np.array([[0.5, 0.1], [0.1, 0.3]])
OMEGA = np.linspace(0.01, 3.1, 40)
FUTURE, PAST, ORDER = 10, 15, 4


def response(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """C (e^{jω} I − A)⁻¹ B + D on OMEGA, shape (len(OMEGA), p, m)."""
    z = np.exp(1j * OMEGA)[:, None, None]
    return c @ np.linalg.solve(z * np.eye(a.shape[0]) - a, b.astype(complex)) + d


def data(n_samples: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """White inputs and the outputs of the true innovations model."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n_samples, 2))
    e = rng.multivariate_normal(np.zeros(2), LAMBDA0, size=n_samples)
    x, y = np.zeros(4), np.empty((n_samples, 2))
    for t in range(n_samples):
        y[t] = C0 @ x + D0 @ u[t] + e[t]
        x = A0 @ x + B0 @ u[t] + K0 @ e[t]
    return u, y


def ours(u: np.ndarray, y: np.ndarray, method: str) -> np.ndarray:
    options = SubspaceOptions(future_horizon=FUTURE, past_horizon=PAST, method=method)
    estimate = subspace_identify(u, y, ORDER, options=options)
    return estimate.frequency_response(OMEGA)


def sippy(u: np.ndarray, y: np.ndarray) -> np.ndarray:
    model = system_identification(
        y.T, u.T, "N4SID", SS_fixed_order=ORDER, SS_f=FUTURE, SS_p=PAST, SS_D_required=True
    )
    return response(np.asarray(model.A), np.asarray(model.B), np.asarray(model.C), model.D)


def timed(function, *arguments) -> tuple[float, np.ndarray]:
    start = time.process_time()
    result = function(*arguments)
    return time.process_time() - start, result


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.abs(values) ** 2)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N up to 20000, 2 rounds")
    parser.add_argument("--method", default="moesp", choices=("moesp", "n4sid"))
    arguments = parser.parse_args()
    if system_identification is None:
        print("SIPPY (sippy-unipi) is not installed: pip install casadi-oed[bench]; skipping.")
        return
    sizes, rounds = ((2000, 20000), 2) if arguments.quick else ((2000, 20000, 100000), 3)
    truth = response(A0, B0, C0, D0)
    print(
        f"{'N':>7} {'ours s':>8} {'SIPPY s':>8} {'SIPPY/ours':>10} "
        f"{'rms ours-G0':>12} {'rms SIPPY-G0':>13} {'rms ours-SIPPY':>15}"
    )
    for n_samples in sizes:
        u, y = data(n_samples, seed=n_samples)
        times: dict[str, list[float]] = {"ours": [], "sippy": []}
        for _ in range(rounds):  # interleaved: the machine's load hits both alike
            seconds, ours_response = timed(ours, u, y, arguments.method)
            times["ours"].append(seconds)
            seconds, sippy_response = timed(sippy, u, y)
            times["sippy"].append(seconds)
        mine, theirs = np.median(times["ours"]), np.median(times["sippy"])
        print(
            f"{n_samples:>7} {mine:>8.3f} {theirs:>8.3f} {theirs / mine:>10.2f} "
            f"{rms(ours_response - truth):>12.4f} {rms(sippy_response - truth):>13.4f} "
            f"{rms(ours_response - sippy_response):>15.4f}"
        )


if __name__ == "__main__":
    main()
