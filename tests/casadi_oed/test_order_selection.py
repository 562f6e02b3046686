"""ARX order and delay selection on simulated ARX data of known order.

Reference: the true order of the simulating system. MDL (BIC) is consistent, so
it must find the true order in ≥ 90 % of 100 seeds. AIC is not (it overfits with
a probability that does not vanish with N, Shibata 1976): we assert it never
underfits and measure how often it overfits against the one-spare-parameter
rate P(χ²₁ > 2) = 0.157 that each larger candidate adds.
"""

import numpy as np
import pytest
from scipy.stats import chi2

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.order_selection import arx_order_search, estimate_delay

TRUE = oed.ARX(na=2, nb=2, nk=2)
THETA = np.array([-1.2, 0.5, 1.0, 0.4])


def _data(seed, n=1000, structure=TRUE, theta=THETA):
    rng = np.random.default_rng(seed)
    return oed.simulate(oed.Plant(structure, theta, 0.5), rng.standard_normal(n), rng=rng)


def test_mdl_finds_the_true_order_and_aic_does_not_underfit():
    seeds = range(100)
    mdl_hits, aic_hits, aic_under = 0, 0, 0
    for seed in seeds:
        data = _data(seed)
        best = arx_order_search(data, range(1, 5), range(1, 5), [2]).best
        mdl_hits += (best.na, best.nb) == (2, 2)
        aic = arx_order_search(data, range(1, 5), range(1, 5), [2], criterion="aic").best
        aic_hits += (aic.na, aic.nb) == (2, 2)
        aic_under += aic.na < 2 or aic.nb < 2
    assert mdl_hits >= 90
    assert aic_under == 0
    # One spare parameter alone beats the true order with probability 0.157, so AIC is
    # right at most ≈ 84 % of the time; it should not be far below that either.
    spare = chi2.sf(2.0, 1)
    assert aic_hits <= 100 * (1 - spare) + 3 * np.sqrt(100 * spare * (1 - spare))
    assert aic_hits >= 50


def test_validation_criterion_and_fpe():
    data = _data(3, n=2000)
    estimation, validation = data.split(0.5)
    search = arx_order_search(estimation, range(1, 4), range(1, 4), [2],
                              criterion="validation", validation=validation)  # fmt: skip
    best = search.best
    assert (best.na, best.nb) in {(2, 2), (2, 3), (3, 2), (3, 3)}
    assert all(c.validation_loss is not None for c in search.candidates)
    # FPE and AIC agree to first order in d/N: the same ranking on this grid.
    fpe = arx_order_search(estimation, range(1, 4), range(1, 4), [2], criterion="fpe").best
    aic = arx_order_search(estimation, range(1, 4), range(1, 4), [2], criterion="aic").best
    assert (fpe.na, fpe.nb) == (aic.na, aic.nb)
    table = search.to_dict()
    assert table["best"] == {"na": best.na, "nb": best.nb, "nk": 2}
    assert len(table["candidates"]) == 9


def test_least_squares_matches_identify_on_the_chosen_structure():
    data = _data(5)
    best = arx_order_search(data, [2], [2], [2]).best
    estimate = oed.identify(best.structure, data)
    # Same ARX least-squares problem up to the first `start` samples: close, not equal.
    np.testing.assert_allclose(best.theta, estimate.theta, atol=3e-3)
    # And within four standard deviations (6.7) of the truth.
    sd = np.sqrt(np.diag(estimate.covariance))
    assert np.all(np.abs(np.array(best.theta) - THETA) < 4 * sd)


@pytest.mark.parametrize("seed", range(10))
def test_delay_is_found(seed):
    structure = oed.ARX(na=2, nb=2, nk=4)
    assert estimate_delay(_data(seed, structure=structure), max_delay=8) == 4


def test_plot_marks_the_choice():
    import matplotlib.pyplot as plt

    axis = arx_order_search(_data(0, n=400), range(1, 4), range(1, 4), [2]).plot()
    assert axis.get_xlabel() == "number of parameters d = na + nb"
    assert "best: na=" in axis.get_legend().get_texts()[1].get_text()
    plt.close("all")


def test_order_search_errors():
    data = _data(0, n=100)
    with pytest.raises(InputError, match="criterion must be one of"):
        arx_order_search(data, criterion="bic")
    with pytest.raises(InputError, match="needs validation data"):
        arx_order_search(data, criterion="validation")
    with pytest.raises(InputError, match="nb must be a non-empty set of integers >= 1"):
        arx_order_search(data, nb=[0])
    with pytest.raises(InputTypeError, match="data must be a Dataset"):
        arx_order_search(data.y)
    with pytest.raises(DimensionError, match="too few for orders"):
        arx_order_search(_data(0, n=30), range(1, 10), range(1, 10))
    with pytest.raises(InputError, match="max_delay must be an integer >= 0"):
        estimate_delay(data, max_delay=-1)
