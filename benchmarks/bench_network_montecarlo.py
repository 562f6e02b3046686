"""Monte Carlo of the network module estimates: bias, covariance, and the immersed module.

What is measured
----------------
The six-node network with loops of the network tests (target G_21, w1 → w2),
N = 2000 samples, white unit excitation on w1, w3, w4, w6 and unit white noise
on every node, ``--runs`` (default 200) independent experiments per scenario:

* ``direct``: predictor inputs w1, w3, w5 (the conditions hold), MISO OE;
* ``two-stage``: the same predictor inputs, projection on r1, r3, r4, r6 (20 FIR
  taps and 20 leads), MISO OE;
* ``two-stage without w3``: predictor inputs w1, w5, the parallel path
  w1 → w3 → w2 left open, so the estimate tends to the immersed module
  G̃_21 = G_21 + G_23 G_31; only w1 and w4 excited (variance 4), projection on
  r1, r4, MISO OE of the immersed orders.

Printed per scenario and frequency: the bias of the mean of Ĝ_21 relative to
G_21 and to G̃_21 in units of its standard error (sd / √runs; |t| < 3 is
"within 3 s.e."), and the ratio of the empirical variance of Re Ĝ and Im Ĝ to
the mean predicted one (from each run's P_θ; its own relative s.e. is
√(2 / runs) = 0.10 for 200 runs).

Run:  PYTHONPATH=. python benchmarks/bench_network_montecarlo.py [--runs 200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tests.casadi_oed.network.examples import SCENARIOS, monte_carlo

OMEGA = np.array([0.3, 1.0, 2.0])


def report(name: str, result: dict) -> None:
    """Print bias t-values and variance ratios of one scenario."""
    estimates = result["estimates"]
    runs = estimates.shape[0]
    mean, sd = estimates.mean(axis=0), estimates.std(axis=0, ddof=1)
    for part, take in (("Re", np.real), ("Im", np.imag)):
        error = take(estimates)
        se = error.std(axis=0, ddof=1) / np.sqrt(runs)
        t_true = (error.mean(axis=0) - take(result["true"])) / se
        t_immersed = (error.mean(axis=0) - take(result["immersed"])) / se
        column = 0 if part == "Re" else 1
        ratio = error.var(axis=0, ddof=1) / result["predicted_variance"][:, :, column].mean(axis=0)
        print(
            f"  {part}: t vs G_21 {np.round(t_true, 2)}  t vs immersed {np.round(t_immersed, 2)}"
            f"  var emp/pred {np.round(ratio, 3)}"
        )
    print(f"  |mean − G_21| {np.round(np.abs(mean - result['true']), 4)}  sd {np.round(sd, 4)}")


def main() -> None:
    """All scenarios, in turn."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--samples", type=int, default=2000)
    arguments = parser.parse_args()
    for name in SCENARIOS:
        start = time.process_time()
        result = monte_carlo(name, arguments.runs, arguments.samples, OMEGA, seed=2013)
        print(
            f"{name}: {arguments.runs} runs ({result['failures']} not converged, left out), "
            f"N = {arguments.samples}, "
            f"{time.process_time() - start:.0f} s CPU, ω = {OMEGA}"
        )
        report(name, result)


if __name__ == "__main__":
    main()
