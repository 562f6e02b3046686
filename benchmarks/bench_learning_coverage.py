"""C6 batch-to-batch learning: is the covariance of the learned kinetics right?

For each seed, :func:`crystallization.batch_to_batch` runs five batches on the
true plant from the nominal prior, re-estimating after each batch with the
chained Gaussian prior (9.1)–(9.2). If the final covariance P were right, the
normalised error ε = (θ̂ − θ0)ᵀ P⁻¹ (θ̂ − θ0) would be χ²(4): mean 4, 95 % of the
seeds below χ²_0.95(4) = 9.49. Printed per seed with the z-scores of each
parameter, then the mean, the fraction inside the 95 % ellipsoid and the
binomial standard error. ``--joint`` also re-estimates each seed's five batches
at once from the nominal prior (one Gauss–Newton over all the data: no chained
linearisation) and prints its ε beside the chained one.

    python benchmarks/bench_learning_coverage.py --seeds 12          # ~40 s per seed
    python benchmarks/bench_learning_coverage.py --seeds 4 --joint
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.stats import chi2

from crystallization.batches import batch_to_batch
from crystallization.estimation import estimate_kinetics
from crystallization.plant import TruePlant, learning_model, nominal_prior


def normalised_error(theta: np.ndarray, covariance: np.ndarray, truth: np.ndarray) -> float:
    error = theta - truth
    return float(error @ np.linalg.solve(covariance, error))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=12)
    parser.add_argument("--batches", type=int, default=5)
    parser.add_argument("--joint", action="store_true")
    args = parser.parse_args()
    model, plant = learning_model(), TruePlant()
    chained, joint = [], []
    for seed in range(args.seeds):
        learning = batch_to_batch(
            args.batches, rng=np.random.default_rng(seed), plant=plant, model=model
        )
        final, truth = learning.final, learning.theta_true
        chained.append(normalised_error(final.theta, final.covariance, truth))
        z = (final.theta - truth) / np.sqrt(np.diag(final.covariance))
        line = f"seed {seed}: chained ε {chained[-1]:.2f}, z {np.round(z, 2).tolist()}"
        if args.joint:
            batches = [record.batch for record in learning.records]
            once = estimate_kinetics(model, batches, prior=nominal_prior(model))
            joint.append(normalised_error(once.theta, once.covariance, truth))
            line += f"; all batches at once ε {joint[-1]:.2f}"
        print(line, flush=True)
    bound = chi2.ppf(0.95, len(model.parameter_names))
    for name, values in (("chained", chained), ("all at once", joint)):
        if not values:
            continue
        values = np.asarray(values)
        inside = float(np.mean(values <= bound))
        se = np.sqrt(0.95 * 0.05 / values.size)
        print(
            f"{name}: mean ε {values.mean():.2f} (χ²(4): 4), inside the 95 % ellipsoid "
            f"{inside:.2f} (expected 0.95 ± {se:.2f} s.e.), {values.size} seeds"
        )


if __name__ == "__main__":
    main()
