"""identify on multivariable structures: the log det optimum, experiments, informativity,
scaling, prediction, saving — each against a computation that does not use the engine."""

from __future__ import annotations

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import NotInformativeError, SolverError
from casadi_oed.multivariable import (
    MIMOARX,
    MultivariableEstimate,
    MultivariableSettings,
    identify_multivariable,
)
from tests.casadi_oed.multivariable import _systems as system

NAMES = (("force", "valve"), ("level", "flow"))


def _data(runs_seed: int = 0, n: int = 800) -> oed.Dataset:
    u, y = system.open_loop(1, n, np.random.default_rng(runs_seed))
    return oed.Dataset(u[0], y[0], names=NAMES)


def _regressors(u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """φ(t) = [−y(t−1), u(t−1)] of one experiment started at rest, (N, 4)."""
    phi = np.zeros((u.shape[0], 4))
    phi[1:, :2], phi[1:, 2:] = -y[:-1], u[:-1]
    return phi


def test_identify_returns_a_multivariable_estimate_with_its_channels():
    data = _data()
    estimate = oed.identify(system.STRUCTURE, data)
    assert isinstance(estimate, MultivariableEstimate)
    assert (estimate.n_inputs, estimate.n_outputs, estimate.n_samples) == (2, 2, 800)
    assert estimate.metadata["input_names"] == ["force", "valve"]
    # ARX with the same regressors in every row: the least-squares start is the optimum,
    # so the first Gauss–Newton step predicts no decrease and θ̂ is that start exactly.
    start = system.STRUCTURE.initial_theta(data.input_data, data.output_data)
    assert np.array_equal(estimate.theta, start) and estimate.iterations == 1
    ellipsoid = estimate.ellipsoid(0.9)
    assert np.array_equal(ellipsoid.information, estimate.information)
    assert ellipsoid.chi2 == pytest.approx(13.361566136511726)  # χ²_0.9(8)
    # an IdentificationSettings is read as the MultivariableSettings with the same fields
    same = oed.identify(system.STRUCTURE, data, settings=oed.IdentificationSettings())
    assert np.array_equal(same.theta, estimate.theta)
    started = oed.identify(system.STRUCTURE, data, theta_init=system.THETA0)
    assert np.allclose(started.theta, estimate.theta, rtol=0, atol=1e-10)


def test_siso_special_case_reproduces_the_siso_arx_estimate():
    """p = m = 1: log det is log σ̂², so θ̂, P_θ and σ̂² are those of identify(ARX)."""
    plant = oed.Plant(oed.ARX(2, 2, 1), [-1.2, 0.5, 1.0, 0.4], 0.05)
    data = oed.simulate(plant, np.random.default_rng(4).standard_normal(600), rng=5)
    siso = oed.identify(oed.ARX(2, 2, 1), data)
    mimo = oed.identify(MIMOARX(2, 2, 1, n_outputs=1, n_inputs=1), data)
    assert np.allclose(mimo.theta, siso.theta, rtol=0, atol=1e-10)
    assert np.allclose(mimo.covariance, siso.covariance, rtol=1e-10, atol=0)
    assert mimo.noise_covariance[0, 0] == pytest.approx(siso.noise_variance, rel=1e-10)


def test_different_regressors_per_output_converge_to_iterated_generalised_least_squares():
    """With A diagonal the outputs have different regressors, so the log det optimum is
    not row-wise least squares but the fixed point of generalised least squares with the
    weight Λ̂⁻¹ (seemingly unrelated regressions), iterated here to convergence."""
    structure = MIMOARX([[1, 0], [0, 1]], 1, 1, n_inputs=2)
    rng = np.random.default_rng(6)
    n = 1000
    u = rng.standard_normal((n, 2))
    e = rng.standard_normal((n, 2)) @ np.linalg.cholesky([[1.0, 0.8], [0.8, 1.0]]).T * 0.1
    y = structure.simulate([-0.6, 1.0, 0.5, -0.3, 0.2, 0.9], u)
    y = y + np.column_stack([np.convolve(e[:, i], 0.6 ** np.arange(60))[:n] for i in (0, 1)])
    data = oed.Dataset(u, y)
    estimate = oed.identify(structure, data)
    phi = _regressors(u, y)
    rows = [phi[:, [0, 2, 3]], phi[:, [1, 2, 3]]]
    theta = structure.initial_theta(u, y)
    ordinary = theta.copy()
    for _ in range(200):
        eps = y - np.column_stack([rows[0] @ theta[:3], rows[1] @ theta[3:]])
        weight = np.linalg.inv(eps.T @ eps / n)
        # the normal equations of Σ_t εᵀ W ε with the block regressor diag(Φ_1, Φ_2)
        normal = np.block([[weight[i, j] * rows[i].T @ rows[j] for j in (0, 1)] for i in (0, 1)])
        right = np.concatenate(
            [sum(weight[i, j] * rows[i].T @ y[:, j] for j in (0, 1)) for i in (0, 1)]
        )
        theta = np.linalg.solve(normal, right)
    sd = np.sqrt(np.diag(estimate.covariance))
    assert np.all(np.abs(estimate.theta - theta) <= 1e-5 * sd)
    assert np.max(np.abs(ordinary - theta) / sd) > 0.05  # not the row-wise LS start
    assert estimate.iterations > 2
    with pytest.raises(SolverError, match="max_iterations=1"):
        identify_multivariable(structure, data, settings=MultivariableSettings(max_iterations=1))


def test_merged_experiments_are_never_crossed():
    rng = np.random.default_rng(7)
    first, second = system.open_loop(1, 300, rng), system.open_loop(1, 400, rng)
    merged = oed.Dataset.merge(
        oed.Dataset(first[0][0], first[1][0]), oed.Dataset(second[0][0], second[1][0])
    )
    assert merged.boundaries == (300,)
    estimate = oed.identify(system.STRUCTURE, merged)
    phi = np.vstack(
        [_regressors(first[0][0], first[1][0]), _regressors(second[0][0], second[1][0])]
    )
    y = np.vstack([first[1][0], second[1][0]])
    separate = np.linalg.lstsq(phi, y, rcond=None)[0].T.ravel()
    assert np.allclose(estimate.theta, separate, rtol=0, atol=1e-12)
    across = np.linalg.lstsq(_regressors(merged.input_data, merged.output_data), y, rcond=None)[0]
    assert np.max(np.abs(across.T.ravel() - separate)) > 1e-8


def test_unexcited_input_is_named_with_its_directions():
    """A single sinusoid excites two directions of an FIR part: with three b coefficients
    on the second input one direction per output is lost, and the error names the input."""
    structure = MIMOARX(1, [[1, 3], [1, 3]], 1)
    rng = np.random.default_rng(8)
    n = 600
    u = np.column_stack([rng.standard_normal(n), np.sin(0.7 * np.arange(n))])
    y = structure.simulate(0.3 * rng.standard_normal(structure.n_params), u)
    y = y + 0.05 * rng.standard_normal((n, 2))
    with pytest.raises(NotInformativeError) as caught:
        oed.identify(structure, oed.Dataset(u, y, names=NAMES))
    message = str(caught.value)
    assert "input 'valve' lacks excitation" in message and "'force'" not in message
    assert "b(1,2)_" in message and "b(2,2)_" in message
    directions = caught.value.directions
    assert directions.shape == (structure.n_params, 2)
    plant_of_valve = [
        i for i, name in enumerate(structure.parameter_names) if ",2)" in name and name[0] == "b"
    ]
    assert np.allclose(np.linalg.norm(directions[plant_of_valve], axis=0), 1.0)
    u[:, 1] = 0.0
    with pytest.raises(NotInformativeError, match=r"'valve' \(zero at every sample\)"):
        oed.identify(structure, oed.Dataset(u, y, names=NAMES))


def test_channels_of_extreme_magnitude_are_rescaled_exactly():
    """Output 2 in units 2^320 times smaller: θ, Λ̂ and P_θ change by the exact factors."""
    data = _data(9)
    factor = 2.0**-320
    scaled = oed.Dataset(data.input_data, data.output_data * [1.0, factor])
    base, small = oed.identify(system.STRUCTURE, data), oed.identify(system.STRUCTURE, scaled)
    # a(1,2) multiplies y2 in the equation of y1; the row of y2 scales by the factor.
    change = np.array([1.0, 1 / factor, 1.0, 1.0, factor, 1.0, factor, factor])
    assert np.allclose(small.theta, base.theta * change, rtol=1e-12, atol=0)
    assert np.allclose(small.covariance, base.covariance * np.outer(change, change), rtol=1e-10)
    noise = base.noise_covariance * np.outer([1.0, factor], [1.0, factor])
    assert np.allclose(small.noise_covariance, noise, rtol=1e-10, atol=0)


def test_predictions_and_fits():
    data = _data(10, 500)
    estimate = oed.identify(system.STRUCTURE, data)
    u, y = data.input_data, data.output_data
    a1, b1 = system.split_theta(estimate.theta)
    simulated = estimate.predict(data)
    assert np.allclose(simulated, system.STRUCTURE.simulate(estimate.theta, u))
    one = estimate.predict(data, horizon=1)
    assert np.allclose(one, _regressors(u, y) @ estimate.theta.reshape(2, 4).T)
    # two steps ahead: ŷ(t|t−2) = −A1 ŷ(t−1|t−2) + B1 u(t−1), ŷ(t−1|t−2) from y(t−2)
    # (and from rest before t = 0)
    inner = np.zeros_like(y)
    inner[1:] = -y[:-1] @ a1.T + u[:-1] @ b1.T
    two = np.zeros_like(y)
    two[1:] = -inner[:-1] @ a1.T + u[:-1] @ b1.T
    assert np.allclose(estimate.predict(data, horizon=2), two)
    # k steps ahead from rest: for t < k no output is known yet, so ŷ is the simulation
    far = estimate.predict(data, horizon=40)
    assert np.allclose(far[:40], simulated[:40])
    assert np.allclose(far[60:], simulated[60:], atol=1e-6)  # the poles are below 0.6
    assert np.array_equal(estimate.predict(data, horizon=500), simulated)
    fits = estimate.compare(data)
    expected = 100 * (
        1 - np.linalg.norm(y - simulated, axis=0) / np.linalg.norm(y - y.mean(0), axis=0)
    )
    assert np.allclose(fits, expected) and np.all(fits > 80)
    assert np.all(estimate.compare(data, horizon=1) >= fits)
    assert np.allclose(estimate.compare(data, horizon=1), estimate.metadata["fit_percent"])


def test_saved_estimate_loads_identically(tmp_path):
    estimate = oed.identify(system.STRUCTURE, _data(11))
    loaded = MultivariableEstimate.load(estimate.save(tmp_path / "estimate.json"))
    assert loaded.structure == estimate.structure
    for name in ("theta", "covariance", "information", "noise_covariance"):
        assert np.array_equal(getattr(loaded, name), getattr(estimate, name))
    assert loaded.metadata == estimate.metadata and loaded.n_samples == estimate.n_samples


def test_frequency_uncertainty_is_the_first_order_image_of_the_covariance():
    estimate = oed.identify(system.STRUCTURE, _data(12))
    omega = np.array([0.1, 1.0, 3.0])
    band = estimate.frequency_uncertainty(omega, alpha=0.9)
    d_g = system.STRUCTURE.gradients(estimate.theta, omega)[0]
    t = np.stack([d_g[:, 1, 0, 1].real, d_g[:, 1, 0, 1].imag])  # channel G_12 at ω = 1
    assert np.allclose(band.covariance[1, 0, 1], t @ estimate.covariance @ t.T)
    g = band.response[1, 0, 1]
    unit = np.array([g.real, g.imag]) / abs(g)
    sd = np.sqrt(unit @ band.covariance[1, 0, 1] @ unit)
    assert band.magnitude_sd[1, 0, 1] == pytest.approx(sd)
    assert band.magnitude_high[1, 0, 1] - abs(g) == pytest.approx(1.6448536269514722 * sd)
    ellipses = band.ellipses(0, 1)
    assert np.allclose(ellipses.shape, band.parameter_chi2 * band.covariance[:, 0, 1])
    assert band.parameter_chi2 == pytest.approx(13.361566136511726)  # χ²_0.9(8)


def test_noise_free_data_give_the_true_parameters():
    """Zero residuals: Λ̂ falls to its floor and the iteration stops at the exact θ0."""
    u = np.random.default_rng(13).standard_normal((300, 2))
    data = oed.Dataset(u, system.STRUCTURE.simulate(system.THETA0, u))
    estimate = oed.identify(system.STRUCTURE, data)
    assert np.allclose(estimate.theta, system.THETA0, rtol=0, atol=1e-12)
