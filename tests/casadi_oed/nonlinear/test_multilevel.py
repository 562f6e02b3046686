"""Multilevel excitation (Forgione et al. 2014): stationary design, realisation, Monte Carlo."""

import itertools

import cvxpy as cp
import numpy as np
import pytest

from casadi_oed.errors import InputError, SolverError
from casadi_oed.nonlinear import (
    BatchExperiment,
    EstimationSettings,
    Estimator,
    IntegratorSettings,
    ODEModel,
    ODEOptions,
    PiecewiseConstant,
    batch_multilevel_design,
    fisher_information,
    multilevel_design,
    simulate_batch,
)

LEVELS = [-1.0, 0.0, 1.0]
VARIANCE = 0.01
# This criterion is smooth enough at 1e-9 for the acceptable-level stop of IPOPT.
FAST = EstimationSettings(integrator=IntegratorSettings(abstol=1e-9, reltol=1e-9))


def hammerstein() -> ODEModel:
    """dx/dt = −a x + b u + c u², y = x: the u² term needs more than two levels."""
    return ODEModel(
        lambda x, u, p: -p[0] * x[0] + p[1] * u[0] + p[2] * u[0] ** 2,
        lambda x, u, p: x[0],
        [0.0],
        states=["x"],
        inputs=["u"],
        parameters=["a", "b", "c"],
        outputs=["y"],
        nominal=[1.0, 1.0, 0.5],
        options=ODEOptions(input_bounds=(-1.0, 1.0)),
    )


@pytest.fixture(scope="module")
def design():
    return multilevel_design(
        hammerstein(), LEVELS, order=2, hold=1.0, sampling_interval=0.25, noise_variance=VARIANCE
    )


def test_design_is_a_stationary_distribution(design):
    p = design.probabilities.reshape(3, 3)
    assert np.all(p >= 0)
    assert p.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(p.sum(axis=1), p.sum(axis=0), atol=1e-7)


def test_design_beats_every_other_stationary_distribution_tried(design):
    # Independent levels (q ⊗ q) and reversible two-state-like chains are stationary too.
    rng = np.random.default_rng(0)
    best = np.linalg.slogdet(design.information_per_hold)[1]
    subsequence_information = np.array(
        [
            fisher_information(
                hammerstein(),
                BatchExperiment(
                    PiecewiseConstant([0.0, 1.0, 2.0], [LEVELS[i], LEVELS[j]]),
                    np.arange(1.25, 2.0 + 1e-9, 0.25),
                    VARIANCE,
                ),
            ).information
            for i, j in itertools.product(range(3), repeat=2)
        ]
    )
    for _ in range(30):
        q = rng.dirichlet(np.ones(3))
        symmetric = rng.random((3, 3))
        symmetric = (symmetric + symmetric.T) / (symmetric + symmetric.T).sum()
        for p in (np.outer(q, q).ravel(), symmetric.ravel()):
            other = np.einsum("s,sjk->jk", p, subsequence_information)
            assert np.linalg.slogdet(other)[1] <= best + 1e-6
    np.testing.assert_allclose(
        design.uniform_information_per_hold, subsequence_information.mean(axis=0), rtol=1e-9
    )


def test_realisation_has_the_designed_subsequence_frequencies(design):
    holds = 20000
    levels = design.realize(holds, rng=np.random.default_rng(1)).values[:, 0]
    index = np.searchsorted(LEVELS, levels)
    pairs = index[:-1] * 3 + index[1:]
    frequencies = np.bincount(pairs, minlength=9) / pairs.size
    # Markov-chain samples are correlated: allow 5 binomial standard errors.
    error = 5 * np.sqrt(design.probabilities * (1 - design.probabilities) / pairs.size) + 1e-12
    assert np.all(np.abs(frequencies - design.probabilities) <= error)


def test_bad_arguments_are_named():
    with pytest.raises(InputError, match="at least 2 levels"):
        multilevel_design(hammerstein(), [1.0], 2, 1.0, 0.25, VARIANCE)
    with pytest.raises(InputError, match="do not excite every parameter"):
        multilevel_design(hammerstein(), [0.0, 1.0], 1, 1.0, 0.25, VARIANCE)


@pytest.mark.slow
def test_monte_carlo_covariance_of_multilevel_design_is_smaller_than_random(design):
    """The designed profile's Monte Carlo covariance is smaller than a random profile's.

    Run count: the log-det threshold 3·√(6/n) rises as n falls (0.60 at n = 150);
    the measured reduction is log 5.0 = 1.61 (seed 7), 8 of its standard errors.
    The trace comparison has no margin of its own: the standard error of log tr
    of an n-run covariance is √(2 tr(Σ²)/n)/tr Σ ≤ √(2/n), so that of the difference
    of two is at most √(4/n) — 0.16 at n = 150, against the measured log ratio
    log 1.50 = 0.41 (2.5 of them; 2 of them at n = 100). The trace comparison is
    what needs the 150 runs, which are kept.
    """
    holds, runs = 16, 150
    model = hammerstein()
    times = np.arange(0.25, holds + 1e-9, 0.25)
    rng = np.random.default_rng(7)
    profiles = {
        "multilevel": design.realize(holds, rng=rng),
        "random": PiecewiseConstant(np.arange(holds + 1.0), rng.choice(LEVELS, holds)),
    }
    covariances = {}
    for label, profile in profiles.items():
        experiment = BatchExperiment(profile, times, VARIANCE)
        estimator = Estimator(model, [experiment], FAST)
        errors = []
        for _ in range(runs):
            batch = simulate_batch(model, experiment, rng=rng)
            errors.append(estimator.fit([batch.measurements]).theta - model.nominal_theta)
        covariances[label] = np.cov(np.array(errors).T)
    det = {k: np.linalg.det(c) for k, c in covariances.items()}
    trace = {k: np.trace(c) for k, c in covariances.items()}
    # log det of a 3x3 sample covariance from n runs has a standard error of about
    # sqrt(2·3/n) = 0.2: the designed reduction must exceed three of them.
    assert np.log(det["random"] / det["multilevel"]) > 3 * np.sqrt(6 / runs)
    assert trace["multilevel"] < trace["random"]
    print(
        f"MC det ratio random/multilevel {det['random'] / det['multilevel']:.2f}, "
        f"trace ratio {trace['random'] / trace['multilevel']:.2f}"
    )


def batch_candidates(holds: int = 3) -> list[BatchExperiment]:
    """Every level sequence of a ``holds``-hold batch of the Hammerstein model, sampled at 0.25."""
    times = np.arange(0.25, holds + 1e-9, 0.25)
    return [
        BatchExperiment(PiecewiseConstant(np.arange(holds + 1.0), list(s)), times, VARIANCE)
        for s in itertools.product(LEVELS, repeat=holds)
    ]


def test_batch_design_meets_the_kiefer_wolfowitz_condition():
    model, candidates = hammerstein(), batch_candidates()
    design = batch_multilevel_design(model, candidates)
    p = design.probabilities
    assert np.all(p >= 0) and p.sum() == pytest.approx(1.0)
    # Informations recomputed here, one candidate at a time.
    informations = np.array([fisher_information(model, c).information for c in candidates])
    np.testing.assert_allclose(design.informations, informations, rtol=1e-9)
    # D-optimality (Kiefer–Wolfowitz): tr(M⁻¹ I(s)) ≤ k everywhere, = k on the support.
    inverse = np.linalg.inv(np.einsum("s,sjk->jk", p, informations))
    sensitivity = np.array([np.trace(inverse @ information) for information in informations])
    np.testing.assert_allclose(design.sensitivities(), sensitivity, rtol=1e-9)
    assert sensitivity.max() <= 3 * (1 + 1e-5)
    support = p > 1e-4
    np.testing.assert_allclose(sensitivity[support], 3.0, rtol=1e-4)
    # And no other mixture of the candidates tried does better.
    best = np.linalg.slogdet(design.information)[1]
    for q in np.random.default_rng(2).dirichlet(np.ones(27), 50):
        assert np.linalg.slogdet(np.einsum("s,sjk->jk", q, informations))[1] <= best + 1e-7
    np.testing.assert_allclose(design.uniform_information, informations.mean(axis=0), rtol=1e-9)
    draws = [design.draw(np.random.default_rng(3)) for _ in range(5)]
    assert all(support[d] for d in draws)


def test_batch_design_errors_are_named(monkeypatch):
    with pytest.raises(InputError, match="at least one candidate"):
        batch_multilevel_design(hammerstein(), [])
    with pytest.raises(InputError, match="do not excite every parameter"):
        batch_multilevel_design(hammerstein(), batch_candidates()[:1])

    def fail(*args, **kwargs):
        raise cp.SolverError("forced")

    monkeypatch.setattr(cp.Problem, "solve", fail)
    with pytest.raises(SolverError, match="Clarabel failed on the batch multilevel design"):
        batch_multilevel_design(hammerstein(), batch_candidates())
