"""Fisher information of ODE experiments: closed forms, sums, priors, identifiability."""

import numpy as np
import pytest

from casadi_oed.errors import DimensionError, InputError, NotInformativeError
from casadi_oed.identification import Prior
from casadi_oed.nonlinear import (
    BatchExperiment,
    ODEModel,
    PiecewiseConstant,
    check_identifiable,
    describe_combination,
    fisher_information,
    identifiability,
)

from ._textbook import TIGHT, decay, decay_information, first_order, first_order_response

TIMES = np.linspace(0.5, 10.0, 20)
HOLD = PiecewiseConstant([0.0, 10.0], [0.0])


def test_information_of_exponential_decay_matches_closed_form():
    experiment = BatchExperiment(HOLD, TIMES, noise_variance=0.01)
    result = fisher_information(decay(settings=TIGHT), experiment)
    np.testing.assert_allclose(
        result.information, decay_information(2.0, 0.3, TIMES, 0.01), rtol=1e-8
    )
    np.testing.assert_allclose(result.eigenvalues, np.linalg.eigvalsh(result.information))
    np.testing.assert_allclose(result.covariance @ result.information, np.eye(2), atol=1e-9)


def test_information_of_first_order_system_under_steps_matches_closed_form():
    edges, values = np.array([0.0, 2.0, 5.0, 10.0]), np.array([1.0, -1.0, 0.5])
    experiment = BatchExperiment(PiecewiseConstant(edges, values), TIMES, noise_variance=0.04)
    result = fisher_information(first_order(settings=TIGHT), experiment)
    _, gradient = first_order_response(0.5, 2.0, edges, values, TIMES)
    np.testing.assert_allclose(result.information, gradient.T @ gradient / 0.04, rtol=1e-8)


def test_experiments_add_and_a_prior_adds_its_information():
    model = decay(settings=TIGHT)
    early = BatchExperiment(HOLD, TIMES[:8], noise_variance=0.01)
    late = BatchExperiment(HOLD, TIMES[8:], noise_variance=0.04)
    prior = Prior([2.0, 0.3], np.diag([5.0, 50.0]))
    total = fisher_information(model, [early, late], prior=prior).information
    expected = (
        decay_information(2.0, 0.3, TIMES[:8], 0.01)
        + decay_information(2.0, 0.3, TIMES[8:], 0.04)
        + np.diag([5.0, 50.0])
    )
    np.testing.assert_allclose(total, expected, rtol=1e-8)


def test_noise_variance_per_measured_output():
    two_outputs = ODEModel(
        lambda x, u, p: -p[1] * x[0],
        lambda x, u, p: [x[0], 3 * x[0]],
        lambda p: [p[0]],
        states=["x"],
        inputs=["u"],
        parameters=["A", "k"],
        outputs=["y", "z"],
        nominal=[2.0, 0.3],
        settings=TIGHT,
    )
    both = BatchExperiment(HOLD, TIMES, noise_variance=[0.01, 0.09])
    only_z = BatchExperiment(HOLD, TIMES, noise_variance=0.09, outputs=("z",))
    single = decay_information(2.0, 0.3, TIMES, 0.01)
    np.testing.assert_allclose(
        fisher_information(two_outputs, both).information, 2 * single, rtol=1e-8
    )
    np.testing.assert_allclose(
        fisher_information(two_outputs, only_z).information, single, rtol=1e-8
    )
    with pytest.raises(InputError, match="outputs \\['w'\\] are not outputs"):
        fisher_information(two_outputs, BatchExperiment(HOLD, TIMES, outputs=("w",)))
    with pytest.raises(DimensionError, match="noise_variance has 3 entries for 2"):
        fisher_information(two_outputs, BatchExperiment(HOLD, TIMES, [1.0, 1.0, 1.0]))


def product_model() -> ODEModel:
    """dx/dt = −a x + b c u: b and c enter only as their product."""
    return ODEModel(
        lambda x, u, p: -p[0] * x[0] + p[1] * p[2] * u[0],
        lambda x, u, p: x[0],
        [0.0],
        states=["x"],
        inputs=["u"],
        parameters=["a", "b", "c"],
        outputs=["y"],
        nominal=[0.5, 2.0, 0.7],
        log_parameters=["a", "b", "c"],
    )


def test_collinear_parameters_are_detected_and_named():
    steps = PiecewiseConstant([0.0, 2.0, 5.0, 10.0], [1.0, -1.0, 0.5])
    experiment = BatchExperiment(steps, TIMES, noise_variance=0.01)
    result = fisher_information(product_model(), experiment)
    report = identifiability(result)
    assert report.rank == 2
    assert report.combinations == ["0.71·log b − 0.71·log c"]
    np.testing.assert_allclose(np.abs(report.directions[:, 0]), [0, 2**-0.5, 2**-0.5], atol=1e-6)
    with pytest.raises(
        NotInformativeError, match=r"cannot separate 0\.71·log b − 0\.71·log c"
    ) as info:
        check_identifiable(result)
    assert info.value.parameter_names == ["log a", "log b", "log c"]
    fixed = identifiability(fisher_information(product_model().with_fixed(["c"]), experiment))
    assert fixed.identifiable
    assert np.isfinite(fixed.condition_number)


def test_rank_does_not_depend_on_parameter_units():
    information = np.diag([1e12, 1e-6])  # badly scaled, but both identified
    assert identifiability(information, ["big", "small"]).identifiable
    singular = np.array([[1e12, 1e3], [1e3, 1e-6]])  # exactly rank one
    report = identifiability(singular, ["big", "small"])
    assert report.rank == 1
    assert "small" in report.combinations[0]


def test_describe_combination_signs_and_drops_small_terms():
    assert describe_combination(np.array([-1.0, 1.0, 1e-4]), ["x", "y", "z"]) == "0.71·x − 0.71·y"
    assert describe_combination(np.array([0.0, 3.0, 4.0]), ["x", "y", "z"], 1) == "0.6·y + 0.8·z"
