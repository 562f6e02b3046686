"""The innovations-form state-space structure: predictor, gradients, forms, and the estimator.

The true systems are simulated here by a plain recursion over t (vectorised over
Monte Carlo runs), independent of the Schur-form filter under test.
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError, NotInformativeError
from casadi_oed.models import model_from_dict
from casadi_oed.multivariable import (
    StateSpaceParametrisation,
    StateSpaceStructure,
    identifiable_covariance,
    identify_state_space,
    select_state_order,
    state_space_filter,
)

# A 2 x 2 system of order 2 (indices (1, 1): the canonical C is I) and one of order 3.
A2 = np.array([[0.6, 0.3], [-0.2, 0.5]])
B2 = np.array([[1.0, 0.3], [0.2, 0.8]])
C2 = np.array([[1.0, 0.5], [0.2, 1.0]])
K2 = np.array([[0.3, 0.1], [0.0, 0.2]])
A3 = np.array([[0.7, 0.3, 0.0], [-0.3, 0.7, 0.0], [0.0, 0.0, -0.6]])
B3 = np.array([[1.0, 0.0], [0.5, 1.0], [1.0, 1.2]])
C3 = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, -0.8]])
K3 = np.array([[0.4, 0.1], [0.0, 0.3], [0.2, -0.1]])
D3 = np.array([[0.2, 0.0], [0.1, -0.3]])
LAMBDA = np.array([[0.5, 0.1], [0.1, 0.3]])
OMEGA = np.array([0.3, 1.2])


def simulate_runs(system, n_samples, runs, rng, d=None):
    """u (R, N, 2) white, y (R, N, 2) of x⁺ = A x + B u + K e, y = C x + D u + e."""
    a, b, c, k = system
    d = np.zeros((c.shape[0], b.shape[1])) if d is None else d
    u = rng.standard_normal((runs, n_samples, b.shape[1]))
    e = rng.standard_normal((runs, n_samples, c.shape[0])) @ np.linalg.cholesky(LAMBDA).T
    x = np.zeros((runs, a.shape[0]))
    y = np.empty_like(e)
    for t in range(n_samples):
        y[:, t] = x @ c.T + u[:, t] @ d.T + e[:, t]
        x = x @ a.T + u[:, t] @ b.T + e[:, t] @ k.T
    return u, y


def dataset(u, y):
    return oed.Dataset(u=u, y=y)


def response(a, b, c, d, omega):
    z = np.exp(1j * omega)[:, None, None]
    return c @ np.linalg.solve(z * np.eye(a.shape[0]) - a, b.astype(complex)) + d


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    rng = np.random.default_rng(4)
    u, y = simulate_runs((A3, B3, C3, K3), 600, 1, rng, d=D3)
    structure = StateSpaceStructure(3, 2, 2, feedthrough=True)
    theta = structure.to_theta(A3, B3, C3, D3, K3)
    u2, y2 = simulate_runs((A2, B2, C2, K2), 2000, 1, rng)
    data = dataset(u2[0], y2[0])
    return SimpleNamespace(
        u=u[0],
        y=y[0],
        structure=structure,
        theta=theta,
        data=data,
        estimate=identify_state_space(data, 2),
    )


def test_prediction_errors_match_the_predictor_recursion(world):
    """ε from the Schur-form filter against the predictor written out sample by sample."""
    a, b, c, d, k = (world.structure.matrices(world.theta)[key] for key in "ABCDK")
    x, expected = np.zeros(3), np.empty_like(world.y)
    for t in range(world.y.shape[0]):
        expected[t] = world.y[t] - c @ x - d @ world.u[t]
        x = (a - k @ c) @ x + (b - k @ d) @ world.u[t] + k @ world.y[t]
    eps = world.structure.prediction_error(world.theta, world.u, world.y)
    np.testing.assert_allclose(eps, expected, atol=1e-11)


@pytest.mark.parametrize("modal", [False, True], ids=["adjugate", "modal"])
def test_psi_is_the_casadi_derivative_of_the_predictor(world, modal, monkeypatch):
    """ψ = −∂ε/∂θ against CasADi's algorithmic derivative of a mapaccum over the predictor.

    Both ways of computing ψ are checked: the adjugate form (orders up to 6) and the
    modal recursion per parameter (higher orders), forced here on the order-3 model.
    """
    if modal:
        monkeypatch.setattr(state_space_filter, "_ADJUGATE_MAX_ORDER", 0)
    structure, n_samples = world.structure, 80
    u, y = world.u[:n_samples], world.y[:n_samples]
    theta = ca.SX.sym("theta", structure.n_params)
    constant = structure.matrices(np.zeros(structure.n_params))
    jac = structure.jacobians()
    mats = {
        key: ca.DM(constant[key]) + sum(theta[j] * ca.DM(jac[key][j]) for j in range(theta.numel()))
        for key in "ABCDK"
    }
    x, w = ca.SX.sym("x", 3), ca.SX.sym("w", 4)
    eps = w[2:] - mats["C"] @ x - mats["D"] @ w[:2]
    step = ca.Function(
        "step", [x, w, theta], [mats["A"] @ x + mats["B"] @ w[:2] + mats["K"] @ eps, eps]
    )
    run = step.mapaccum("run", n_samples, [0], [0])
    signals = ca.DM(np.hstack([u, y]).T)
    _, errors = run(ca.DM.zeros(3), signals, ca.repmat(theta, 1, n_samples))
    flat = ca.reshape(errors, -1, 1)
    derivative = ca.Function("d", [theta], [flat, ca.jacobian(flat, theta)])
    value, gradient = (np.array(item) for item in derivative(world.theta))
    eps, psi = structure.prediction_error_and_gradient(world.theta, u, y)
    np.testing.assert_allclose(eps.ravel(), value.ravel(), atol=1e-12)
    np.testing.assert_allclose(psi.reshape(-1, theta.numel()), -gradient, atol=1e-10)


def test_frequency_responses_and_their_gradients(world):
    structure, theta = world.structure, world.theta
    g, h = structure.freqresp(theta, OMEGA)
    np.testing.assert_allclose(g, response(A3, B3, C3, D3, OMEGA), atol=1e-12)
    np.testing.assert_allclose(h, response(A3, K3, C3, np.eye(2), OMEGA), atol=1e-12)
    dg, dh = structure.gradients(theta, OMEGA)
    step = 1e-6
    for j in range(structure.n_params):
        up, down = theta.copy(), theta.copy()
        up[j] += step
        down[j] -= step
        (g_up, h_up), (g_down, h_down) = (
            structure.freqresp(up, OMEGA),
            structure.freqresp(down, OMEGA),
        )
        np.testing.assert_allclose(dg[j], (g_up - g_down) / (2 * step), atol=1e-7)
        np.testing.assert_allclose(dh[j], (h_up - h_down) / (2 * step), atol=1e-7)


def test_similar_realisations_have_one_canonical_theta(world):
    """T A T⁻¹, T B, C T⁻¹, T K of any invertible T give the same θ (identifiable form)."""
    t = np.array([[2.0, 0.3, -0.5], [0.1, 1.0, 0.4], [0.0, -0.7, 1.5]])
    ti = np.linalg.inv(t)
    theta = world.structure.to_theta(t @ A3 @ ti, t @ B3, C3 @ ti, D3, t @ K3)
    np.testing.assert_allclose(theta, world.theta, atol=1e-12)
    assert world.structure.n_params == 2 * 3 + 3 * 2 + 3 * 2 + 2 * 2


def test_full_parametrisation_gives_the_same_response_covariance(world):
    """The covariance of G(e^{jω}) from the full θ on its identifiable subspace equals
    that of the canonical θ: both are first-order images of the same model set."""
    canonical = StateSpaceStructure(2, 2, 2)
    full = StateSpaceStructure(2, 2, 2, parametrisation="full")
    assert full.parametrisation is StateSpaceParametrisation.FULL
    u, y = world.data.u, world.data.y
    results = []
    for structure in (canonical, full):
        theta = structure.to_theta(A2, B2, C2, None, K2)
        _, psi = structure.prediction_error_and_gradient(theta, u, y)
        white = np.linalg.inv(np.linalg.cholesky(LAMBDA))
        jacobian = np.matmul(white, psi).reshape(-1, structure.n_params)
        covariance = identifiable_covariance(structure, theta, jacobian.T @ jacobian)
        gradient = structure.gradients(theta, OMEGA)[0].reshape(structure.n_params, -1)
        stacked = np.hstack([gradient.real, gradient.imag])
        results.append(stacked.T @ covariance @ stacked)
    np.testing.assert_allclose(results[1], results[0], rtol=1e-6, atol=1e-12)
    assert (
        np.linalg.matrix_rank(
            identifiable_covariance(
                full, full.to_theta(A2, B2, C2, None, K2), np.eye(full.n_params)
            )
        )
        == full.n_params - 4
    )


def test_theta_scale_is_an_exact_change_of_units(world):
    s_u, s_y = np.array([4.0, 0.5]), np.array([0.25, 8.0])
    scale = world.structure.theta_scale(s_u, s_y)
    eps = world.structure.prediction_error(world.theta, world.u, world.y)
    scaled = world.structure.prediction_error(world.theta / scale, world.u / s_u, world.y / s_y)
    np.testing.assert_allclose(scaled * s_y, eps, atol=1e-10)


def test_description_round_trip(world):
    for structure in (world.structure, StateSpaceStructure(2, 2, 2, parametrisation="full")):
        assert model_from_dict(structure.to_dict()) == structure


def test_order_selection_reads_the_true_orders(world):
    assert select_state_order(world.data.u, world.data.y) == 2
    assert select_state_order(world.u, world.y) == 3


def test_prediction_error_refinement_improves_the_subspace_start(world):
    """log det Λ̂ — the criterion — and the total one-step fit of PEM beat the subspace start."""
    estimate = world.estimate
    start = np.array(estimate.metadata["subspace_theta"])
    eps = estimate.structure.prediction_error(start, world.data.u, world.data.y)
    start_criterion = np.linalg.slogdet(eps.T @ eps / eps.shape[0])[1]
    assert estimate.metadata["criterion"] <= start_criterion
    assert sum(estimate.metadata["fit_percent"]) >= sum(estimate.metadata["subspace_fit_percent"])


def test_casadi_identify_dispatches_the_state_space_structure(world):
    estimate = oed.identify(StateSpaceStructure(2, 2, 2), world.data)
    np.testing.assert_allclose(estimate.theta, world.estimate.theta, rtol=1e-8, atol=1e-10)


def test_one_channel_state_space_is_the_armax_model_set():
    """SISO, the observable form of order n is ARMAX(n, n, n, nk=1): G = B/A, H = C/A.

    Both estimators start from rest and minimise Σ ε², so they reach the same model:
    G, H and σ̂² agree to the convergence tolerance of the two Gauss–Newton iterations.
    """
    rng = np.random.default_rng(5)
    plant = oed.Plant(oed.ARMAX(2, 2, 2, 1), [-1.2, 0.5, 1.0, 0.4, 0.3, 0.1], 0.2)
    data = oed.simulate(plant, rng.standard_normal(1500), rng=2)
    armax = oed.identify(oed.ARMAX(2, 2, 2, 1), data)
    state_space = oed.identify(StateSpaceStructure(2, 1, 1), oed.Dataset(u=data.u, y=data.y))
    omega = np.linspace(0.1, 3.0, 7)
    (g, h), (g_armax, h_armax) = state_space.freqresp(omega), armax.freqresp(omega)
    np.testing.assert_allclose(g[:, 0, 0], g_armax, atol=1e-5)
    np.testing.assert_allclose(h[:, 0, 0], h_armax, atol=1e-5)
    np.testing.assert_allclose(state_space.noise_covariance[0, 0], armax.noise_variance, rtol=1e-9)


def test_the_full_parametrisation_is_refused_by_the_prediction_error_method(world):
    """n² = 4 similarity directions leave G and H unchanged: named as not identifiable."""
    full = StateSpaceStructure(2, 2, 2, parametrisation="full")
    with pytest.raises(NotInformativeError, match="4 parameter direction"):
        oed.identify(full, world.data)


@pytest.mark.slow
def test_monte_carlo_bias_covariance_and_coverage():
    """R = 200 runs of N = 1000 samples of the order-2 system; subspace start + PEM.

    Tolerances from the sample size R:

    * bias: each of Re/Im G_ij(ω) at two ω (16 numbers) within 3 standard errors
      s/√R of the sample mean;
    * covariance: at each ω the 8 numbers Re/Im G_ij are whitened by their
      delta-method covariance T P_θ Tᵀ (P_θ the mean of the runs' own
      covariances); the eigenvalues of the whitened sample covariance average 1
      within 15 % (the mean is trace/8, relative standard error √(2/(8 R)) = 3.5 %,
      so 15 % is over 4 s.e.) and each lies within the Marchenko–Pastur edges
      (1 ± √(8/R))² widened by 0.15; the same for θ itself (k = 12, the form is
      identifiable, so θ is a parametrisation-invariant quantity too);
    * coverage: θ0 in the 95 % ellipsoid U (6.8) of each run, and |G0_ij(e^{jω})| in
      each channel's 95 % band of the run (at both ω), in 95 % ± 3·√(0.95·0.05/R)
      = ± 4.6 % of the runs.
    """
    runs, n_samples = 200, 1000
    structure = StateSpaceStructure(2, 2, 2)
    theta0 = structure.to_theta(A2, B2, C2, None, K2)
    u, y = simulate_runs((A2, B2, C2, K2), n_samples, runs, np.random.default_rng(11))
    thetas, covariances, inside, covered = [], [], [], []
    magnitude = np.abs(response(A2, B2, C2, 0.0, OMEGA))
    for r in range(runs):
        estimate = identify_state_space(dataset(u[r], y[r]), 2)
        thetas.append(estimate.theta)
        covariances.append(estimate.covariance)
        inside.append(estimate.ellipsoid(0.95).contains(theta0))
        band = estimate.frequency_uncertainty(OMEGA, 0.95)
        covered.append((band.magnitude_low <= magnitude) & (magnitude <= band.magnitude_high))
    thetas = np.array(thetas)
    predicted = np.mean(covariances, axis=0)
    gradient = structure.gradients(theta0, OMEGA)[0]  # (k, F, 2, 2)
    responses = np.array([structure.freqresp(t, OMEGA)[0] for t in thetas])  # (R, F, 2, 2)
    truth = response(A2, B2, C2, 0.0, OMEGA)
    split = lambda g: np.concatenate([g.real, g.imag], axis=-1)  # noqa: E731
    error = split(responses.reshape(runs, -1)).mean(axis=0) - split(truth.ravel())
    spread = split(responses.reshape(runs, -1)).std(axis=0, ddof=1)
    assert np.all(np.abs(error) <= 3 * spread / np.sqrt(runs))
    checks = [(thetas, predicted)]
    for f in range(OMEGA.size):  # 8 numbers per frequency: a covariance of full rank
        mapping = split(gradient[:, f].reshape(structure.n_params, -1)).T
        checks.append((split(responses[:, f].reshape(runs, -1)), mapping @ predicted @ mapping.T))
    for sample, prediction in checks:
        factor = np.linalg.cholesky(prediction)
        whitened = np.linalg.solve(factor, np.linalg.solve(factor, np.cov(sample.T)).T)
        values = np.linalg.eigvalsh(0.5 * (whitened + whitened.T))
        ratio = np.sqrt(sample.shape[1] / runs)
        assert abs(values.mean() - 1.0) <= 0.15
        assert values.min() >= (1 - ratio) ** 2 - 0.15 and values.max() <= (1 + ratio) ** 2 + 0.15
    binomial = 3 * np.sqrt(0.95 * 0.05 / runs)
    assert abs(np.mean(inside) - 0.95) <= binomial
    # Each channel's 95 % band of |G_ij(e^{jω})| covers the true magnitude as often.
    assert np.all(np.abs(np.mean(covered, axis=0) - 0.95) <= binomial)


def test_an_order_the_data_cannot_carry_is_a_named_error(world):
    with pytest.raises(InputError, match="samples cannot carry"):
        identify_state_space(dataset(world.data.u[:60], world.data.y[:60]), 6)
    # Noise-free data of the order-2 system carry no third state direction.
    rng = np.random.default_rng(3)
    u = rng.standard_normal((400, 2))
    y = StateSpaceStructure(2, 2, 2, noise_model=False).simulate(
        StateSpaceStructure(2, 2, 2, noise_model=False).to_theta(A2, B2, C2), u
    )
    with pytest.raises(NotInformativeError, match="at most 2, not n_states=3"):
        identify_state_space(dataset(u, y), 3, noise_model=False)


def test_an_output_that_does_not_observe_its_states_is_named():
    """Indices (2, 0) ask y[:, 0] to observe both states; with A diagonal and C = I it sees one."""
    structure = StateSpaceStructure(2, 2, 2, observability_indices=(2, 0))
    with pytest.raises(NotInformativeError, match=r"output y\[:, 0\]"):
        structure.to_theta(np.diag([0.5, 0.7]), B2, np.eye(2), None, K2)


def test_channel_count_mismatches_name_the_signal(world):
    with pytest.raises(DimensionError, match=r"u must have shape \(N, 2\).*got shape \(600, 3\)"):
        world.structure.prediction_error(world.theta, np.hstack([world.u, world.u[:, :1]]), world.y)
    with pytest.raises(DimensionError, match="y must have shape"):
        world.structure.prediction_error(world.theta, world.u, world.y[:, :1])
    with pytest.raises(DimensionError, match="1 output channel"):
        oed.identify(StateSpaceStructure(2, 2, 2), dataset(world.data.u, world.data.y[:, 0]))
