"""The validation probability of a design and the short-data loop, on case C3.

Tolerances: a probability estimated from n independent runs has standard error
√(p(1 − p)/n); two independent estimates differ by at most 3 √(p(1−p)(1/n₁ + 1/n₂))
except about 1 time in 370. The loop runs serially with few runs to stay within the
test budget; its target here is α = 0.8 (certifying 0.95 needs about 300 runs per
scale: benchmarks/bench_short_data.py does that).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed import finite_sample as fs
from casadi_oed.cases import case_c3

#: 140 of 300 runs validated Bombois (2013)'s radius on C3 (benchmarks/bench_validation_rate.py).
BOOK_RATE, BOOK_RUNS = 140 / 300, 300


@pytest.fixture(scope="module")
def c3() -> SimpleNamespace:
    """Case C3 (N = 500) and the same at a short N = 100: the book's-radius and the
    radius-2 designs (M = 10) and the validation criterion."""
    case = case_c3()
    structure, theta = oed.OE(nb=1, nf=1), np.asarray(case.theta0)
    omega = np.asarray(case.omega)
    g, _ = structure.freqresp(theta, omega)
    bound = case.relative_bound * np.abs(g / (1 + g))

    def design(
        radius_factor: float, n_samples: int = case.n_samples
    ) -> tuple[oed.Design, oed.RobustPerformanceConstraint]:
        experiment = oed.Experiment(
            structure, theta, case.noise_variance, n_samples, setting="open"
        )
        constraint = oed.RobustPerformanceConstraint(
            oed.ComplementarySensitivity(), 1.0, bound, omega, radius_factor=radius_factor
        )
        found = oed.least_costly_design(
            experiment,
            [constraint],
            spectrum=oed.MASpectrum(10),
            cost=oed.ExcitationCost.input_power(),
        )
        return found, constraint

    book, constraint = design(oed.SEED_RADIUS_FACTOR)
    default, _ = design(2.0)
    short = SimpleNamespace(
        book=design(oed.SEED_RADIUS_FACTOR, 100)[0], default=design(2.0, 100)[0]
    )
    return SimpleNamespace(
        book=book, default=default, constraint=constraint, case=case, short=short
    )


def test_scaling_the_power_by_four_is_the_radius_two_design(c3):
    """In open loop P⁻¹ is linear in Φ_r (6.6), and radius 2 needs 4× the information: the
    radius-2 least costly design is the book's design with 4× its spectrum."""
    scaled = fs.scale_design(c3.book, 4.0)
    assert scaled.cost == pytest.approx(c3.default.cost, rel=1e-5)
    np.testing.assert_allclose(scaled.information, c3.default.information, rtol=1e-5)
    assert c3.book.cost == pytest.approx(c3.case.min_power[-1], rel=1e-4)


def test_scaling_the_length_multiplies_the_information():
    """P⁻¹ is proportional to N (6.6); J_r, a power, is unchanged."""
    design = oed.least_costly_design(
        oed.Experiment(oed.FIR(2), [10.0, -9.0], 1.0, 500, setting="open"),
        [oed.ApplicationConstraint.moose2(np.eye(2), 100.0)],
        spectrum=oed.MASpectrum(3),
        cost=oed.ExcitationCost.input_power(),
    )
    longer = fs.scale_design(design, 1.5, by="samples")
    assert longer.n_samples == 750 and longer.cost == design.cost
    scale = np.abs(design.information).max()
    np.testing.assert_allclose(
        longer.information, 1.5 * design.information, rtol=1e-9, atol=1e-12 * scale
    )
    assert longer.checks == [] and longer.solver["by"] == "samples"


@pytest.mark.slow
def test_the_books_radius_validates_about_half_of_the_time(c3):
    """100 runs: the rate agrees with 140/300 within 3 s.e. of the difference, and its
    interval lies below α = 0.95 (the asymptotic design does not deliver α)."""
    runs = 100
    estimate = fs.validation_probability(
        c3.book, c3.constraint, settings=fs.RunSettings(n_runs=runs, seed=11, n_jobs=1)
    )
    se = np.sqrt(BOOK_RATE * (1 - BOOK_RATE) * (1 / runs + 1 / BOOK_RUNS))
    assert abs(estimate.probability - BOOK_RATE) <= 3 * se
    assert estimate.decision(0.95) == "fails"
    assert estimate.failed_identifications == 0
    assert estimate.criterion(0.95).passed is False


@pytest.mark.slow
def test_the_loop_reaches_its_target_at_short_n_and_costs_less_than_radius_two(c3):
    """C3 at N = 100. Target α = 0.8, 60 runs per scale (up to 120 while undecided),
    bisection to 50 %.

    The scale returned is certified (lower bound ≥ α); a fresh estimate with another
    seed (100 runs) is ≥ α − 3 s.e.; its cost is below the radius-2 design's."""
    alpha = 0.8
    book, default = c3.short.book, c3.short.default
    result = fs.short_data_design(
        book,
        c3.constraint,
        settings=fs.ScalingSettings(alpha=alpha, rtol=0.5, max_runs=120),
        runs=fs.RunSettings(n_runs=60, seed=1, n_jobs=1),
    )
    assert result.reached and result.steps[0].scale == 1.0 and not result.steps[0].certified
    assert result.probability.interval[0] >= alpha
    assert result.design.checks[0].passed and result.design.passed
    assert result.design.cost < default.cost and result.design.n_samples == 100
    assert result.design.cost == pytest.approx(result.scale * book.cost, rel=1e-9)
    rejected = [s.scale for s in result.steps if not s.certified]
    assert max(rejected) < result.scale <= (1 + 0.5) * max(rejected)
    fresh = fs.validation_probability(
        result.design, c3.constraint, settings=fs.RunSettings(n_runs=100, seed=99, n_jobs=1)
    )
    assert fresh.probability >= alpha - 3 * np.sqrt(alpha * (1 - alpha) / 100)
    assert "scale" in result.table() and result.criterion().passed


def test_an_unreachable_target_warns_and_returns_the_largest_scale(c3):
    """α = 0.999 cannot be certified with 20 runs (the lower bound of 20/20 is 0.83)."""
    with pytest.warns(RuntimeWarning, match="max_scale"):
        result = fs.short_data_design(
            c3.book,
            c3.constraint,
            settings=fs.ScalingSettings(alpha=0.999, by=fs.ScaleBy.SAMPLES, max_scale=2.0),
            runs=fs.RunSettings(n_runs=20, seed=0, n_jobs=1),
        )
    assert not result.reached and [s.scale for s in result.steps] == [1.0, 2.0]
    assert result.design.n_samples == 2 * c3.book.n_samples
    assert result.criterion().passed is False


def test_true_systems_are_drawn_inside_the_prior_and_around_its_centre(c3):
    """2000 draws from N(θ_init, P) restricted to the 95 % ellipsoid: all inside, and the
    mean within 3 s.e. (per coordinate, σ/√2000 bounds the truncated law's s.e.)."""
    prior = oed.Ellipsoid(c3.book.theta_init, c3.book.information, 5.991, 0.95)
    trial = fs.probability.validation_trial(c3.book, c3.constraint, prior)
    rng = np.random.default_rng(0)
    draws = np.array([trial.true_system(rng).theta for _ in range(2000)])
    assert np.all(prior.contains(draws))
    sd = np.sqrt(np.diag(prior.covariance))
    assert np.all(np.abs(draws.mean(axis=0) - prior.center) <= 3 * sd / np.sqrt(2000))


def test_clopper_pearson_interval_matches_its_definition():
    """The bounds solve P(X ≥ k | p_low) = P(X ≤ k | p_high) = 2.5 % (binomial tails)."""
    from scipy import stats

    low, high = fs.binomial_interval(140, 300)
    assert stats.binom.sf(139, 300, low) == pytest.approx(0.025, rel=1e-6)
    assert stats.binom.cdf(140, 300, high) == pytest.approx(0.025, rel=1e-6)
    assert fs.binomial_interval(0, 10)[0] == 0.0 and fs.binomial_interval(10, 10)[1] == 1.0
