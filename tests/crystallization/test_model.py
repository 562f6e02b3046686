"""The C6 and C6b crystallisers against the documented numbers of the reference cases."""

import numpy as np
import pytest
from scipy.stats import chi2

from casadi_oed.errors import NotInformativeError
from casadi_oed.nonlinear import (
    BatchExperiment,
    Estimator,
    IntegratorSettings,
    estimate,
    fisher_information,
    identifiability,
    simulate_batch,
)
from crystallization import (
    c6_linear_cooling,
    c6_model,
    c6b_experiment,
    c6b_hold_profile,
    c6b_model,
    estimate_kinetics,
)
from crystallization.excitation import CleanBatch
from crystallization.model import C6_CRYSTAL_DENSITY, C6_SHAPE_FACTOR

TIGHT = IntegratorSettings(abstol=1e-12, reltol=1e-12)
# The nucleation sensitivities of C6 are 1e-6 of the growth ones: a tighter absolute tolerance.
TIGHTER = IntegratorSettings(abstol=1e-14, reltol=1e-12)
MINUTES = np.arange(1.0, 30.01, 1.0)
C6B_NOISE = [0.05**2, 0.01**2, 1e-4**2]  # Ln (µm), CV, C (g/cm³)
MEASURED = ("Ln", "CV", "C")


def test_c6_linear_cooling_reproduces_the_documented_trajectory():
    # Reference case C6: S ≈ 0.037 → 0.025, seed L10 ≈ 275 → 527 µm.
    model = c6_model()
    times = np.arange(0.0, 1800.1, 30.0)
    trajectory = model.simulate(c6_linear_cooling(), times)
    concentration, l10, supersaturation = trajectory.outputs.T[:3]
    assert supersaturation[0] == pytest.approx(0.037, abs=5e-4)
    assert supersaturation[-1] == pytest.approx(0.025, abs=1.5e-3)
    assert np.all((supersaturation > 0.024) & (supersaturation < 0.038))
    assert l10[0] == pytest.approx(275, abs=1)
    assert l10[-1] == pytest.approx(527, abs=3)
    # Independent check: solute plus crystal mass, C + ρc kv (μ3,s + μ3,n), is conserved.
    states = trajectory.states
    total = concentration + C6_CRYSTAL_DENSITY * C6_SHAPE_FACTOR * (states[:, 3] + states[:, 7])
    np.testing.assert_allclose(total, total[0], rtol=1e-7)


def test_c6b_four_holds_reach_the_published_answer():
    # Reference case C6b: Ln = 15.117 µm, CV = 1.0131, C = 0.12021 g/cm³ at 30 min.
    trajectory = c6b_model().simulate(c6b_hold_profile(), [0.0, 30.0])
    (ln0, cv0, _, _), (ln, cv, concentration, _) = trajectory.outputs
    assert ln0 == pytest.approx(15.559, abs=1e-3)
    assert cv0 == pytest.approx(2.008, abs=1e-3)
    assert ln == pytest.approx(15.117, abs=1e-3)
    assert cv == pytest.approx(1.0131, abs=1e-4)
    assert concentration == pytest.approx(0.12021, abs=1e-5)


@pytest.mark.parametrize(
    ("model", "profile", "times"),
    [
        (c6_model(settings=TIGHTER), c6_linear_cooling(), np.arange(60.0, 1800.1, 60.0)),
        (c6b_model(settings=TIGHT), c6b_hold_profile(), MINUTES),
    ],
    ids=["C6", "C6b"],
)
def test_crystalliser_sensitivities_match_central_differences(model, profile, times):
    theta = model.nominal_theta
    exact = model.simulate(profile, times, theta, sensitivities=True).sensitivities
    for j, name in enumerate(model.parameter_names):
        step = 1e-4 * max(1.0, abs(theta[j]))
        unit = np.zeros(theta.size)
        unit[j] = 1.0

        def outputs(multiple, j=j, unit=unit, step=step):
            return model.simulate(profile, times, theta + multiple * step * unit).outputs

        # Fourth-order central difference: the Arrhenius terms (exp(−E/RT), E/RT ≈ 23)
        # curve too fast for the second-order one to show six digits.
        central = (8 * (outputs(1) - outputs(-1)) - (outputs(2) - outputs(-2))) / (12 * step)
        # Relative to each output's largest sensitivity to this parameter.
        scale = np.max(np.abs(central), axis=0)
        error = np.max(np.abs(exact[:, :, j] - central), axis=0) / scale
        assert np.all(error < 1e-6), (name, error)


def test_c6b_growth_collinearity_is_detected_and_named():
    experiment = BatchExperiment(c6b_hold_profile(), MINUTES, C6B_NOISE, MEASURED)
    report = identifiability(fisher_information(c6b_model(), experiment))
    assert (report.rank, report.n_params) == (8, 9)
    assert report.combinations == ["0.58·log kg − 0.58·log a − 0.58·log b"]
    assert report.condition_number > 1e20
    free = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1"])
    batch = simulate_batch(free, experiment, rng=np.random.default_rng(5))
    with pytest.raises(NotInformativeError, match=r"0\.58·log kg − 0\.58·log a − 0\.58·log b"):
        estimate(free, batch)


def test_c6b_estimation_with_kg_fixed_recovers_a_mismatched_plant():
    model = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
    truth = model.theta_from({"k2": 1.9, "a": 0.52, "b": 7.0})
    experiment = BatchExperiment(c6b_hold_profile(), MINUTES, C6B_NOISE, MEASURED)
    batch = simulate_batch(model, experiment, truth, rng=np.random.default_rng(8))
    result = estimate(model, batch)
    assert identifiability(result.information).identifiable
    error = result.theta - truth
    assert float(error @ result.information @ error) < chi2.ppf(0.999, 3)
    assert result.noise_variance == pytest.approx(1.0, abs=0.5)


@pytest.mark.slow
def test_c6b_monte_carlo_matches_the_information():
    """Whitened Monte Carlo covariance and coverage of C6b against the information.

    Run count: both bounds are 3 standard errors of the run count (variance
    3·√(2/199) = 30 %, coverage 3·√(0.95·0.05/200) = 0.046), widening as the count
    falls, so the 200 runs are kept.
    """
    runs = 200
    model = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
    experiment = BatchExperiment(c6b_hold_profile(), MINUTES, C6B_NOISE, MEASURED)
    information = fisher_information(model, experiment).information
    estimator = Estimator(model, [experiment])
    # simulate_batch's measurements, the model integrated once (test_design checks the draws).
    clean = CleanBatch(model, experiment)
    rng = np.random.default_rng(31)
    errors = []
    for _ in range(runs):
        errors.append(estimator.fit([clean.noisy(rng)]).theta - model.nominal_theta)
    errors = np.array(errors)
    root = np.linalg.cholesky(np.linalg.inv(information))
    whitened = np.linalg.solve(root, errors.T).T
    eigenvalues = np.linalg.eigvalsh(np.cov(whitened.T))
    # Sample size 200: a variance has standard error sqrt(2/199) ≈ 10 %; allow 3 of them.
    assert np.all(np.abs(eigenvalues - 1) < 3 * np.sqrt(2 / (runs - 1))), eigenvalues
    inside = np.einsum("ij,jk,ik->i", errors, information, errors) <= chi2.ppf(0.95, 3)
    assert abs(inside.mean() - 0.95) < 3 * np.sqrt(0.95 * 0.05 / runs)


def test_estimate_kinetics_records_identifiability_and_uses_the_prior():
    model = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
    truth = model.theta_from({"k2": 1.9, "a": 0.52, "b": 7.0})
    rng = np.random.default_rng(12)
    first = simulate_batch(model, c6b_experiment(c6b_hold_profile()), truth, rng=rng)
    second = simulate_batch(
        model, c6b_experiment(c6b_hold_profile([32.0, 26.0, 30.0, 18.0])), truth, rng=rng
    )
    earlier = estimate_kinetics(model, first)
    later = estimate_kinetics(model, second, prior=earlier)
    assert "rank 3 of 3" in later.metadata["identifiability"]
    # (9.2): the information of the second batch adds to the prior's.
    second_information = fisher_information(model, second.experiment, later.theta).information
    np.testing.assert_allclose(
        later.information, second_information + earlier.information, rtol=1e-6
    )
    error = later.theta - truth
    assert float(error @ later.information @ error) < chi2.ppf(0.999, 3)
    with pytest.raises(NotInformativeError, match=r"0\.58·log kg − 0\.58·log a − 0\.58·log b"):
        estimate_kinetics(c6b_model(fixed=["ka", "kb", "kc", "kd", "k1"]), first)
