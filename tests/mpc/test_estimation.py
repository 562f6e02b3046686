"""The state estimators against independent references and against the truth.

* Linear model: the EKF is the Kalman filter — against a Kalman filter written
  here in numpy (standard, not Joseph, covariance form) to 1e-9, and at steady
  state against python-control's ``dlqe`` (gain and covariance, 1e-8); the MHE
  without bounds gives the same estimate (its arrival cost is the Kalman prior).
* do-mpc's CSTR with only C_b and T_R measured (open-loop run, plant by CVODES at
  1e-10, estimators on RK4, β uncertain): the RMS error of a measured state is at
  most its noise σ (the filtered variance of a measured channel is below R:
  C P(t|t) Cᵀ = R − R S⁻¹ R ⪯ R), of an unmeasured state at most 3 times the
  filter's own standard error, and every RMS error is below that of the open-loop
  prediction from the same prior; β̂ lies within 3 s.e. of the truth, the s.e.
  from the estimator's own covariance.
* A failed IPOPT solve is recorded and warned about, or raised.
"""

from __future__ import annotations

import copy

import casadi as ca
import control
import numpy as np
import pytest
from scipy.stats import chi2

import mpc
from casadi_oed.errors import SolverError
from mpc.process_cases import CSTR, cstr_controller, cstr_model
from mpc.process_simulation import ProcessSimulator, run_process_loop

A = np.array([[0.9, 0.2, 0.0], [-0.1, 0.8, 0.1], [0.0, 0.05, 0.7]])
B = np.array([[0.0], [1.0], [0.5]])
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
Q = np.diag([0.02, 0.01, 0.03])
R = np.diag([0.1, 0.05])

#: Measurement noise σ of C_b (mol/l) and T_R (°C) in the CSTR runs.
SIGMA = np.array([0.01, 0.2])
SKIP = 20  # the transient from the wrong prior is left out of the RMS


def _linear_model() -> mpc.EstimationModel:
    x, u, p = ca.SX.sym("x", 3), ca.SX.sym("u", 1), ca.SX.sym("p", 0)
    return mpc.EstimationModel.from_map((x, u, p), ca.DM(A) @ x + ca.DM(B) @ u, ca.DM(C) @ x, 1.0)


def _linear_data(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, 2)), rng.standard_normal((n, 1))


def _numpy_kalman(y: np.ndarray, u: np.ndarray, x0: np.ndarray, P0: np.ndarray) -> np.ndarray:
    """x̂(t|t), textbook form: P⁻ = A P Aᵀ + Q, K = P⁻Cᵀ(CP⁻Cᵀ+R)⁻¹, P = (I − KC)P⁻."""
    x, P, out = x0.copy(), P0.copy(), []
    for t in range(len(y)):
        if t:
            x, P = A @ x + B @ u[t - 1], A @ P @ A.T + Q
        K = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        x, P = x + K @ (y[t] - C @ x), (np.eye(3) - K @ C) @ P
        out.append(x)
    return np.array(out)


def _linear_prior() -> tuple[mpc.EstimatorPrior, mpc.NoiseCovariances]:
    return mpc.EstimatorPrior(np.array([1.0, -1.0, 0.5]), np.eye(3)), mpc.NoiseCovariances(Q, R)


def _run(estimator, y, u):
    return np.array([estimator.update(y[t], u[t - 1] if t else None)[0] for t in range(len(y))])


def test_ekf_on_a_linear_model_is_the_kalman_filter():
    y, u = _linear_data(60, 1)
    prior, noise = _linear_prior()
    ekf = mpc.ExtendedKalmanFilter(_linear_model(), prior, noise)
    expected = _numpy_kalman(y, u, prior.state, prior.state_covariance)
    np.testing.assert_allclose(_run(ekf, y, u), expected, rtol=1e-9, atol=1e-11)


def test_ekf_steady_state_gain_and_covariance_match_dlqe():
    """dlqe gives L = A P⁻Cᵀ(CP⁻Cᵀ+R)⁻¹ and P⁻ (the predicted covariance) of the DARE."""
    y, u = _linear_data(300, 2)
    prior, noise = _linear_prior()
    ekf = mpc.ExtendedKalmanFilter(_linear_model(), prior, noise)
    _run(ekf, y, u)
    L, P_predicted, _ = control.dlqe(A, np.eye(3), C, Q, R)
    # Measurement-updated covariance of the DARE solution (independent of the filter code).
    S = C @ P_predicted @ C.T + R
    P_filtered = P_predicted - P_predicted @ C.T @ np.linalg.solve(S, C @ P_predicted)
    np.testing.assert_allclose(ekf.covariance, P_filtered, rtol=1e-8, atol=1e-12)
    # The filter's gain, read off its (affine) response to a unit change of each output.
    columns = []
    for i in range(2):
        first, second = copy.deepcopy(ekf), copy.deepcopy(ekf)
        first.update(y[0], u[0])
        second.update(y[0] + np.eye(2)[i], u[0])
        columns.append(second.state - first.state)
    np.testing.assert_allclose(A @ np.column_stack(columns), L, rtol=1e-8, atol=1e-12)


def test_mhe_without_bounds_on_a_linear_model_is_the_kalman_filter():
    y, u = _linear_data(12, 3)
    prior, noise = _linear_prior()
    settings = mpc.MHESettings(horizon=4, tolerance=1e-12)
    mhe = mpc.MovingHorizonEstimator(_linear_model(), prior, noise, settings=settings)
    expected = _numpy_kalman(y, u, prior.state, prior.state_covariance)
    np.testing.assert_allclose(_run(mhe, y, u), expected, rtol=1e-7, atol=1e-8)
    assert all(record.success for record in mhe.records)


def test_a_failed_mhe_solve_is_recorded_and_warned_or_raised():
    """Without process noise x(1) = A x(0) + B u is forced out of the state bounds: infeasible."""
    prior = mpc.EstimatorPrior(np.zeros(3), np.eye(3))
    noise = mpc.NoiseCovariances(np.zeros((3, 3)), R)
    bounds = (-0.1, 0.1)

    def estimator(policy):
        settings = mpc.MHESettings(horizon=2, on_failure=policy)
        return mpc.MovingHorizonEstimator(
            _linear_model(), prior, noise, settings=settings, state_bounds=bounds
        )

    mhe = estimator(mpc.FailurePolicy.RECORD)
    mhe.update(np.zeros(2))
    with pytest.warns(RuntimeWarning, match="MHE step 1: IPOPT returned") as caught:
        mhe.update(np.zeros(2), [10.0])
    assert [record.step for record in mhe.failures] == [1]
    status = mhe.failures[0].status
    assert status != "Solve_Succeeded" and status in str(caught[0].message)
    assert mhe.records[0].success
    raising = estimator(mpc.FailurePolicy.RAISE)
    raising.update(np.zeros(2))
    with pytest.raises(SolverError, match="MHE step 1"):
        raising.update(np.zeros(2), [10.0])


# -- do-mpc's CSTR, C_b and T_R measured --------------------------------------------------


def _cstr_inputs(n: int, seed: int) -> np.ndarray:
    """Piecewise-constant F ∈ [5, 40] 1/h and Q_dot ∈ [−6000, −500] kW, 10 samples each."""
    rng = np.random.default_rng(seed)
    levels = np.column_stack([rng.uniform(5, 40, n // 10), rng.uniform(-6000, -500, n // 10)])
    return np.repeat(levels, 10, axis=0)


@pytest.fixture(scope="module")
def cstr() -> dict:
    process = CSTR.model()
    model = mpc.estimation_model(process, CSTR.t_step, measured=("C_b", "T_R"))
    plant = mpc.estimation_model(
        process, CSTR.t_step, measured=("C_b", "T_R"), method=mpc.Discretisation.CVODES
    )
    prior = mpc.EstimatorPrior(
        CSTR.x0 * np.array([1.3, 1.0, 1.0, 0.98]),
        np.diag([0.3, 0.05, 1.0, 4.0]) ** 2,
        parameters=[1.0, 1.1],
        estimated=["beta"],
        parameter_covariance=[[0.1**2]],
    )
    noise = mpc.NoiseCovariances(np.diag([1e-3, 1e-3, 0.05, 0.05]) ** 2, np.diag(SIGMA**2))
    inputs = _cstr_inputs(100, 0)
    openloop = mpc.predict_open_loop(model, prior.state, prior.parameters, inputs)
    return {
        "model": model,
        "plant": plant,
        "prior": prior,
        "noise": noise,
        "inputs": inputs,
        "open_loop": openloop,
    }


def _cstr_run(cstr: dict, estimator) -> mpc.EstimationRun:
    return mpc.run_with_estimator(
        cstr["plant"],
        estimator,
        cstr["inputs"],
        100,
        x0=CSTR.x0,
        parameters=CSTR.parameters,
        noise_std=SIGMA,
        rng=5,
    )


def _check_cstr_run(run: mpc.EstimationRun, cstr: dict) -> np.ndarray:
    rms = run.rms_error(SKIP)
    assert rms[1] <= SIGMA[0] and rms[2] <= SIGMA[1], rms  # measured: C_b, T_R
    filter_se = np.sqrt(np.mean(run.state_standard_errors()[SKIP:] ** 2, axis=0))
    assert rms[0] <= 3 * filter_se[0] and rms[3] <= 3 * filter_se[3], (rms, filter_se)
    open_rms = np.sqrt(np.mean((cstr["open_loop"] - run.states)[SKIP:] ** 2, axis=0))
    assert np.all(rms < open_rms), (rms, open_rms)
    beta, se = run.parameters[-1, 1], np.sqrt(run.covariances[-1][-1, -1])
    assert abs(beta - CSTR.parameters[1]) <= 3 * se, (beta, se)
    assert all(criterion.passed is not False for criterion in run.summary(SKIP))
    return rms


@pytest.mark.slow
def test_ekf_on_the_cstr_tracks_the_true_states_and_beta(cstr):
    ekf = mpc.ExtendedKalmanFilter(cstr["model"], cstr["prior"], cstr["noise"])
    _check_cstr_run(_cstr_run(cstr, ekf), cstr)


@pytest.mark.slow
def test_ekf_standard_error_of_beta_matches_a_monte_carlo(cstr):
    """20 noise realisations of the same open-loop run (the plant is noise-free, so its
    states are computed once): z = (β̂ − β)/s.e. is N(0, 1) if the s.e. is right, so
    Σ z² ~ χ²(20) and must lie within its 0.1 % and 99.9 % quantiles (6.0, 45.3)."""
    runs, steps = 20, 60
    inputs = cstr["inputs"][:steps]
    states = [CSTR.x0]
    for u in inputs[:-1]:
        states.append(cstr["plant"].step(states[-1], u, CSTR.parameters))
    outputs = np.array([cstr["plant"].measure(x, [0.0, 0.0], CSTR.parameters) for x in states])
    noise = np.random.default_rng(100).standard_normal((runs, steps, 2)) * SIGMA
    scores = []
    for run in range(runs):
        ekf = mpc.ExtendedKalmanFilter(cstr["model"], cstr["prior"], cstr["noise"])
        for t in range(steps):
            ekf.update(outputs[t] + noise[run, t], inputs[t - 1] if t else None)
        scores.append((ekf.parameters[1] - CSTR.parameters[1]) / np.sqrt(ekf.covariance[-1, -1]))
    total = float(np.sum(np.square(scores)))
    assert chi2.ppf(0.001, runs) <= total <= chi2.ppf(0.999, runs), scores


@pytest.mark.slow
def test_mhe_on_the_cstr_tracks_the_true_states_and_beta(cstr):
    mhe = mpc.MovingHorizonEstimator(
        cstr["model"],
        cstr["prior"],
        cstr["noise"],
        settings=mpc.MHESettings(horizon=10),
        state_bounds=([0.0, 0.0, 50.0, 50.0], [5.0, 5.0, 200.0, 200.0]),
        parameter_bounds=([0.5], [1.5]),
    )
    run = _cstr_run(cstr, mhe)
    _check_cstr_run(run, cstr)
    assert not mhe.failures and len(run.records) == 100


@pytest.mark.slow
def test_the_ekf_closes_the_process_mpc_loop_beside_full_state_feedback(cstr):
    """do-mpc's CSTR controller on the noisy plant, fed by the EKF from C_b and T_R only."""
    steps = 40
    plant = ProcessSimulator(cstr_model(), CSTR.t_step, noise=[0.0, *SIGMA, 0.0], seed=3)
    estimator = mpc.LoopEstimator(
        mpc.ExtendedKalmanFilter(cstr["model"], cstr["prior"], cstr["noise"]), outputs=(1, 2)
    )
    log = run_process_loop(cstr_controller(), plant, steps, x0=CSTR.x0, estimator=estimator)
    full = run_process_loop(
        cstr_controller(), ProcessSimulator(cstr_model(), CSTR.t_step), steps, x0=CSTR.x0
    )
    assert log.success.all() and full.success.all()
    rms = np.sqrt(np.mean((log.x_estimate - log.x)[SKIP:] ** 2, axis=0))
    se = np.sqrt(np.mean([np.diag(P)[:4] for P in estimator.covariances[SKIP:]], axis=0))
    assert rms[1] <= SIGMA[0] and rms[2] <= SIGMA[1], rms
    assert rms[0] <= 3 * se[0] and rms[3] <= 3 * se[3], (rms, se)
    # Both loops settle C_b on its reference 0.6 (the EKF's within its noise-level error).
    assert abs(full.x[-1, 1] - 0.6) < 1e-3 and abs(log.x[-1, 1] - 0.6) < 2 * SIGMA[0]
    beta, beta_se = estimator.parameters[-1][1], np.sqrt(estimator.covariances[-1][-1, -1])
    assert abs(beta - 1.0) <= 3 * beta_se, (beta, beta_se)


def test_full_state_feedback_returns_the_measured_state():
    feedback = mpc.FullStateFeedback(4, CSTR.parameters)
    state, parameters = feedback.update(CSTR.x0)
    np.testing.assert_array_equal(state, CSTR.x0)
    np.testing.assert_array_equal(parameters, CSTR.parameters)
    assert isinstance(feedback, mpc.StateEstimator)
