"""C6 batch-to-batch learning: is the covariance of the learned kinetics right?

For each seed, :func:`crystallization.batch_to_batch` runs five batches on the
true plant from the nominal prior twice: re-estimating from every batch so far
with the first prior (``refit_all=True``, the default) and with Bombois (2013)'s
chained Gaussian prior N(θ̂_i, P_i) (``refit_all=False``). If the final
covariance P were right, the normalised error ε = (θ̂ − θ0)ᵀ P⁻¹ (θ̂ − θ0) would
be χ²(4): mean 4, 95 % of the seeds below χ²_0.95(4) = 9.49. Printed per seed
with the z-scores of each parameter and the last batch's gap to the true-plant
optimum, then per form the mean ε, the fraction inside the 95 % ellipsoid with
its binomial standard error, and the worst last-batch gap.

    python benchmarks/bench_learning_coverage.py --seeds 12     # ~90 s per seed
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.stats import chi2

from crystallization.batches import batch_to_batch
from crystallization.plant import TruePlant, learning_model

FORMS = {"all batches, first prior": True, "chained prior (seed)": False}


def normalised_error(theta: np.ndarray, covariance: np.ndarray, truth: np.ndarray) -> float:
    error = theta - truth
    return float(error @ np.linalg.solve(covariance, error))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=12)
    parser.add_argument("--batches", type=int, default=5)
    args = parser.parse_args()
    model, plant = learning_model(), TruePlant()
    errors: dict[str, list[float]] = {name: [] for name in FORMS}
    gaps: dict[str, list[float]] = {name: [] for name in FORMS}
    for seed in range(args.seeds):
        for name, refit_all in FORMS.items():
            learning = batch_to_batch(
                args.batches,
                rng=np.random.default_rng(seed),
                plant=plant,
                model=model,
                refit_all=refit_all,
            )
            final, truth = learning.final, learning.theta_true
            errors[name].append(normalised_error(final.theta, final.covariance, truth))
            gaps[name].append(float(learning.gaps[-1]))
            z = (final.theta - truth) / np.sqrt(np.diag(final.covariance))
            print(
                f"seed {seed}, {name}: ε {errors[name][-1]:.2f}, z {np.round(z, 2).tolist()}, "
                f"last gap {100 * gaps[name][-1]:.3f} %",
                flush=True,
            )
    bound = chi2.ppf(0.95, len(model.parameter_names))
    for name in FORMS:
        values = np.asarray(errors[name])
        se = np.sqrt(0.95 * 0.05 / values.size)
        print(
            f"{name}: mean ε {values.mean():.2f} (χ²(4): 4), inside the 95 % ellipsoid "
            f"{np.mean(values <= bound):.2f} (expected 0.95 ± {se:.2f} s.e.), worst last-batch "
            f"gap {100 * max(gaps[name]):.3f} %, {values.size} seeds"
        )


if __name__ == "__main__":
    main()
