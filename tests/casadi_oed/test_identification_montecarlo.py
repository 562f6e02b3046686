"""Monte Carlo check of the asymptotic theory of Bombois (2013) §6.1.

Two studies, each with fixed seeds: BJ in open loop and the Landau ARX system
(case C1) in closed loop with the documented C_id. For each:

* the sample covariance of θ̂ agrees with P_θ from (6.6) within 15 % (Frobenius);
* the average of the data-based estimates (6.7) agrees with (6.6) within 10 %;
* the bias is within 3 standard errors (per parameter);
* the coverage Pr(θ0 ∈ U) at α = 0.95 lies in [0.92, 0.98].

Tolerances vs sample size: with n runs, the Frobenius error of a sample
covariance has standard deviation √((‖P‖²_F + (tr P)²)/n)/‖P‖_F; the test
asserts that this sampling error is below 5 %, so the 15 % bound is at least
three of its standard deviations away from the truth. The records are long
(N = 5000 for BJ, 4000 for Landau) because the finite-sample bias of θ̂ is
O(1/N) while the standard error of the mean over n runs is O(1/√(nN)): at
N = 2000 the bias of BJ's b1 was already 3 standard errors of a 1200-run mean. The coverage interval
[0.92, 0.98] is ±4.8 binomial standard errors at n = 1200.

The run count each check needs: the Frobenius check binds — a sampling standard
deviation below 5 % needs n ≥ (‖P‖²_F + (tr P)²)/‖P‖²_F / 0.05², which is
2.53/0.0025 = 1013 for BJ and 2.45/0.0025 = 979 for Landau (the test asserts it at
the n it runs); the coverage interval at 3 binomial standard errors needs
n ≥ 0.95·0.05·(3/0.03)² = 475; the 10 % check of the mean of (6.7) is far less
noisy than the sample covariance. The bias bound is 3 standard errors of the
n-run mean, so it widens as n falls: a smaller n would loosen it, and n = 1200
(≥ 1013 with room) is kept.
"""

from dataclasses import dataclass

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.cases import landau_controller, landau_plant
from casadi_oed.information import information_matrix
from casadi_oed.montecarlo import run_monte_carlo

RUNS = 1200


@dataclass(frozen=True)
class Study:
    plant: oed.Plant
    n_samples: int
    closed_loop: bool

    def controller(self):
        return landau_controller() if self.closed_loop else None

    def __call__(self, rng: np.random.Generator, index: int) -> dict:
        data = oed.simulate(
            self.plant, rng.standard_normal(self.n_samples), controller=self.controller(), rng=rng
        )
        estimate = oed.identify(self.plant.structure, data)
        return {
            "theta": estimate.theta,
            "covariance": estimate.covariance,
            "inside": float(estimate.ellipsoid(0.95).contains(self.plant.theta)),
        }


BJ_STUDY = Study(
    oed.Plant(oed.BJ(nb=2, nc=1, nd=1, nf=2, nk=1), [1.0, 0.5, 0.3, -0.5, -1.5, 0.7], 0.1),
    n_samples=5000,
    closed_loop=False,
)
LANDAU_STUDY = Study(landau_plant(), n_samples=4000, closed_loop=True)


@pytest.mark.slow
@pytest.mark.parametrize("study", [BJ_STUDY, LANDAU_STUDY], ids=["BJ-open", "Landau-closed"])
def test_monte_carlo_agrees_with_asymptotic_covariance(study):
    result = run_monte_carlo(study, RUNS, seed=2024, n_jobs=2, progress=False)
    assert len(result) == RUNS and not result.failures
    plant = study.plant
    asymptotic = np.linalg.inv(
        information_matrix(
            oed.Experiment(
                plant.structure,
                plant.theta,
                plant.noise_variance,
                study.n_samples,
                controller_id=study.controller(),
            ),
            1.0,
        )
    )
    norm = np.linalg.norm(asymptotic)
    sampling_error = np.sqrt((norm**2 + np.trace(asymptotic) ** 2) / RUNS) / norm
    assert sampling_error < 0.05  # the 15 % bound is > 3 sampling standard deviations

    thetas = result.stack("theta")
    sample_covariance = np.cov(thetas, rowvar=False)
    assert np.linalg.norm(sample_covariance - asymptotic) / norm < 0.15

    mean_estimated = result.stack("covariance").mean(axis=0)
    assert np.linalg.norm(mean_estimated - asymptotic) / norm < 0.10

    standard_error = np.sqrt(np.diag(sample_covariance) / RUNS)
    assert np.all(np.abs(thetas.mean(axis=0) - plant.theta) < 3 * standard_error)

    coverage = result.stack("inside").mean()
    assert 0.92 <= coverage <= 0.98
