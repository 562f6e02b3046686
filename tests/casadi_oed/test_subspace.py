"""Subspace identification of MIMO innovations-form models: exactness, variance, whiteness.

The true systems are written here as matrices and simulated by the test's own
recursion; the SISO case is checked against the toolbox's prediction-error ARX
estimate and its covariance, Bombois (2013) (6.7).
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import (
    DimensionError,
    InputError,
    InputTypeError,
    NotInformativeError,
    OEDError,
    UnstableModelError,
)
from casadi_oed.subspace import (
    SubspaceEstimate,
    SubspaceOptions,
    _output_impulse,
    _stable_gain,
    subspace_identify,
)
from tests.bad_input_tables import raises_named, table


def _rotation(radius: float, angle: float) -> np.ndarray:
    return radius * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])


A0 = np.zeros((4, 4))
A0[:2, :2] = _rotation(0.85, 0.4)
A0[2:, 2:] = _rotation(0.6, 1.3)
B0 = np.array([[1.0, 0.2], [0.0, 0.5], [0.3, -1.0], [0.8, 0.4]])
C0 = np.array([[1.0, 0.0, 0.5, 0.2], [0.1, 0.7, 0.0, 1.0]])
D0 = np.array([[0.2, 0.0], [0.0, -0.1]])
K0 = np.array([[0.3, 0.1], [0.0, 0.2], [0.1, -0.2], [0.2, 0.1]])
LAMBDA0 = np.array([[0.5, 0.1], [0.1, 0.3]])
OMEGA = np.linspace(0.01, 3.1, 40)
OPTIONS = SubspaceOptions(past_horizon=15)


def true_response(omega: np.ndarray) -> np.ndarray:
    """G0(e^{jω}) = C0 (e^{jω} I − A0)⁻¹ B0 + D0, evaluated frequency by frequency."""
    out = np.empty((omega.size, 2, 2), dtype=complex)
    for index, w in enumerate(omega):
        out[index] = C0 @ np.linalg.inv(np.exp(1j * w) * np.eye(4) - A0) @ B0 + D0
    return out


def simulate_true(u: np.ndarray, e: np.ndarray) -> np.ndarray:
    """y of the innovations model (A0, B0, C0, D0, K0) from a zero state."""
    x = np.zeros(4)
    y = np.empty((u.shape[0], 2))
    for t in range(u.shape[0]):
        y[t] = C0 @ x + D0 @ u[t] + e[t]
        x = A0 @ x + B0 @ u[t] + K0 @ e[t]
    return y


def noisy_data(n_samples: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n_samples, 2))
    e = rng.multivariate_normal(np.zeros(2), LAMBDA0, size=n_samples)
    return u, simulate_true(u, e), e


def test_noise_free_data_give_the_true_frequency_response_and_order():
    rng = np.random.default_rng(1)
    u = rng.standard_normal((1000, 2))
    y = simulate_true(u, np.zeros_like(u))
    for method in ("moesp", "n4sid"):
        estimate = subspace_identify(u, y, options=SubspaceOptions(method=method))
        assert estimate.order == 4
        error = np.abs(estimate.frequency_response(OMEGA) - true_response(OMEGA))
        assert error.max() < 1e-6, method
        assert np.abs(estimate.simulate(u) - y).max() < 1e-6
        assert estimate.singular_values[4] < 1e-8 * estimate.singular_values[3]
    # Eigenvalues do not depend on the state basis.
    assert np.allclose(
        np.sort_complex(np.linalg.eigvals(estimate.A)), np.sort_complex(np.linalg.eigvals(A0))
    )


def test_python_control_model_has_the_same_frequency_response():
    u, y, _ = noisy_data(600, 3)
    estimate = subspace_identify(u, y, 4, options=OPTIONS, sampling_time=0.5)
    system = estimate.to_statespace()
    assert system.dt == 0.5
    response = np.moveaxis(system(np.exp(1j * OMEGA)), -1, 0)
    assert np.allclose(response, estimate.frequency_response(OMEGA), atol=1e-12)
    with_noise = estimate.to_statespace(noise=True)
    assert with_noise.ninputs == 4


def test_both_projections_give_the_same_model_on_noisy_data():
    """Orthogonal and oblique projections span the same Γ_f as N → ∞.

    With B, D, K re-estimated by least squares, the two models differ by much less
    than either differs from the truth.
    """
    u, y, _ = noisy_data(4000, 200)
    responses = [
        subspace_identify(u, y, 4, options=SubspaceOptions(past_horizon=15, method=method))
        for method in ("moesp", "n4sid")
    ]
    moesp, n4sid = (estimate.frequency_response(OMEGA) for estimate in responses)
    error = np.sqrt(np.mean(np.abs(moesp - true_response(OMEGA)) ** 2))
    assert np.sqrt(np.mean(np.abs(moesp - n4sid) ** 2)) < 0.05 * error


def _monte_carlo(n_samples: int, runs: int, first_seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-run summed squared frequency-response error and the innovations covariances."""
    truth = true_response(OMEGA)
    squared, covariances = [], []
    for seed in range(first_seed, first_seed + runs):
        u, y, _ = noisy_data(n_samples, seed)
        estimate = subspace_identify(u, y, 4, options=OPTIONS)
        squared.append(np.sum(np.abs(estimate.frequency_response(OMEGA) - truth) ** 2))
        covariances.append(estimate.noise_covariance)
    return np.array(squared), np.array(covariances)


@pytest.fixture(scope="module")
def monte_carlo() -> SimpleNamespace:
    runs = 50
    short = _monte_carlo(2000, runs, 100)
    long = _monte_carlo(8000, runs, 1000)
    return SimpleNamespace(runs=runs, short=short, long=long)


def test_frequency_response_error_halves_when_the_data_are_four_times_longer(monte_carlo):
    """Variance ∝ 1/N: RMS(N) / RMS(4N) = 2, within 3 s.e. of the Monte Carlo ratio.

    The s.e. is the delta method on the two sample means of the per-run squared
    errors: relative s.e. of each mean = sample std / (mean √runs), and the RMS
    ratio's relative s.e. is half the root-sum-square of the two.
    """
    (short, _), (long, _) = monte_carlo.short, monte_carlo.long
    relative = [np.std(s, ddof=1) / (np.mean(s) * np.sqrt(monte_carlo.runs)) for s in (short, long)]
    ratio = np.sqrt(np.mean(short) / np.mean(long))
    standard_error = ratio * 0.5 * np.hypot(*relative)
    assert abs(ratio - 2.0) <= 3.0 * standard_error, (ratio, standard_error)
    assert standard_error < 0.2  # the test can tell 2 from √2 or 4


def test_innovations_covariance_matches_the_truth_within_its_sampling_error(monte_carlo):
    """Mean of Λ̂ over runs within 3 s.e. plus the degrees-of-freedom bias.

    For Gaussian e, var(Λ̂_ij) = (Λ_ii Λ_jj + Λ_ij²) / N per run. The residuals
    are those of a fitted model: n(2p + m) + pm = 28 free parameters of an
    innovations model of order 4 with 2 inputs and 2 outputs, plus the 4 of the
    initial state, k = 32 over p = 2 outputs, lower E Λ̂ by about (k / p) / N
    relative, allowed on top. Each single run must also lie within 4.5 of its
    standard deviations (100 runs × 3 entries: a larger deviation is a defect).
    """
    for n_samples, covariances in ((2000, monte_carlo.short[1]), (8000, monte_carlo.long[1])):
        mean = covariances.mean(axis=0)
        diagonal = np.diag(LAMBDA0)
        variance = (np.outer(diagonal, diagonal) + LAMBDA0**2) / n_samples
        tolerance = 3.0 * np.sqrt(variance / monte_carlo.runs) + 16.0 / n_samples * np.abs(LAMBDA0)
        assert np.all(np.abs(mean - LAMBDA0) <= tolerance), (n_samples, mean)
        single = 4.5 * np.sqrt(variance) + 16.0 / n_samples * np.abs(LAMBDA0)
        assert np.all(np.abs(covariances - LAMBDA0) <= single)


def test_siso_first_order_arx_agrees_with_prediction_error_estimate():
    """y + a y(t−1) = b u(t−1) + e is x(t+1) = −a x + b u − a e, y = x + e (D = 0)."""
    a, b, variance, n_samples = -0.7, 1.0, 0.2, 2000
    structure = oed.ARX(1, 1, 1)
    rng = np.random.default_rng(7)
    data = oed.simulate(
        oed.Plant(structure, [a, b], variance), rng.standard_normal(n_samples), rng=8
    )
    options = SubspaceOptions(feedthrough=False, past_horizon=12)
    estimate = subspace_identify(data.u, data.y, 1, options=options)
    reference = oed.identify(structure, data)
    z = np.exp(-1j * OMEGA)
    truth = b * z / (1 + a * z)
    # Gradient of G = b z⁻¹ / (1 + a z⁻¹) with respect to (a, b), for the delta method.
    gradient = np.stack([-b * z**2 / (1 + a * z) ** 2, z / (1 + a * z)], axis=1)
    real, imag = gradient.real, gradient.imag
    cov = reference.covariance
    spread = np.einsum("wi,ij,wj->w", real, cov, real) + np.einsum("wi,ij,wj->w", imag, cov, imag)
    response = estimate.frequency_response(OMEGA)[:, 0, 0]
    assert np.all(np.abs(response - truth) <= 3.0 * np.sqrt(spread))
    pole = np.linalg.eigvals(estimate.A)[0].real
    assert abs(pole + a) <= 3.0 * np.sqrt(cov[0, 0])
    assert abs(estimate.noise_covariance[0, 0] - variance) <= 3.0 * variance * np.sqrt(
        2 / n_samples
    )
    assert np.allclose(estimate.D, 0.0)


def _autocorrelation(signal: np.ndarray, other: np.ndarray, lags: int) -> np.ndarray:
    a, b = signal - signal.mean(), other - other.mean()
    scale = np.sqrt(np.sum(a * a) * np.sum(b * b))
    return np.array([np.sum(a[lag:] * b[: b.size - lag]) / scale for lag in range(1, lags + 1)])


def test_one_step_prediction_errors_are_white():
    """Auto- and cross-correlations of ε at lags 1…30 within ±2.58/√N for ≥ 95 % of lags.

    The simulation error y − G u of the same data is coloured by H and fails the
    same test, so the test can tell the noise model from none.
    """
    n_samples = 4000
    u, y, _ = noisy_data(n_samples, 42)
    estimate = subspace_identify(u, y, 4, options=OPTIONS)
    bound = 2.58 / np.sqrt(n_samples)

    def fraction_inside(errors: np.ndarray) -> float:
        values = [
            _autocorrelation(errors[:, i], errors[:, j], 30) for i in range(2) for j in range(2)
        ]
        return float(np.mean(np.abs(np.concatenate(values)) <= bound))

    skip = OPTIONS.past
    assert fraction_inside((y - estimate.predict(u, y))[skip:]) >= 0.95
    assert fraction_inside((y - estimate.simulate(u))[skip:]) < 0.8


def test_an_unstable_predictor_gain_is_replaced_by_the_minimum_phase_one():
    """H = 1 + 2.5/(z − 0.5) = (z + 2)/(z − 0.5) has its zero at −2 (A − KC = −2).

    On the unit circle |z + 2| = 2 |z + 1/2|, so the same spectrum Λ|H|² is
    4Λ |H'|² with the minimum-phase H' = (z + 0.5)/(z − 0.5) = 1 + 1/(z − 0.5):
    the stable gain is K' = 1, whatever Λ.
    """
    rng = np.random.default_rng(0)
    innovations = rng.standard_normal((20000, 1))
    gain = _stable_gain(np.array([[0.5]]), np.array([[1.0]]), np.array([[2.5]]), innovations)
    assert gain == pytest.approx(np.array([[1.0]]), abs=1e-9)


@pytest.fixture(scope="module")
def world() -> SimpleNamespace:
    """Valid data and a valid estimate to spoil, built once."""
    u, y, _ = noisy_data(400, 5)
    estimate = subspace_identify(u, y, 4, options=SubspaceOptions(future_horizon=6))
    return SimpleNamespace(u=u, y=y, estimate=estimate)


def _with_column(array: np.ndarray, column: int, values: Any) -> np.ndarray:
    copy = array.copy()
    copy[:, column] = values
    return copy


def _estimate_with(world: SimpleNamespace, **changes: Any) -> SubspaceEstimate:
    e = world.estimate
    fields = {name: getattr(e, name) for name in ("A", "B", "C", "D", "K", "noise_covariance")}
    fields.update(singular_values=e.singular_values, order=e.order)
    return SubspaceEstimate(**{**fields, **changes})


def _sinusoid(world: SimpleNamespace) -> np.ndarray:
    t = np.arange(world.u.shape[0])
    return np.column_stack([np.sin(0.3 * t), world.u[:, 1]])


SMALL = SubspaceOptions(future_horizon=6)
CASES: list[tuple[str, Callable[[SimpleNamespace], Any], type[OEDError], list[str]]] = [
    ("u text", lambda w: subspace_identify("abc", w.y), InputTypeError, ["u", "numeric"]),
    (
        "y text in a list",
        lambda w: subspace_identify(w.u[:3], [[1.0, "x"]] * 3),
        InputTypeError,
        ["y", "text"],
    ),
    (
        "y with NaN",
        lambda w: subspace_identify(w.u, _with_column(w.y, 0, np.nan)),
        InputError,
        ["y", "NaN"],
    ),
    (
        "u and y lengths differ",
        lambda w: subspace_identify(w.u, w.y[:-1]),
        DimensionError,
        ["u", "y", "(400, 2)", "(399, 2)"],
    ),
    ("u 3-D", lambda w: subspace_identify(w.u[:, :, None], w.y), DimensionError, ["u", "shape"]),
    ("u transposed", lambda w: subspace_identify(w.u.T, w.y), DimensionError, ["u", "transpose"]),
    ("u empty", lambda w: subspace_identify(np.zeros((0, 2)), w.y), DimensionError, ["u"]),
    (
        "u[:, 1] constant",
        lambda w: subspace_identify(_with_column(w.u, 1, 3.0), w.y),
        NotInformativeError,
        ["u[:, 1] is constant"],
    ),
    (
        "y[:, 0] constant",
        lambda w: subspace_identify(w.u, _with_column(w.y, 0, 0.0)),
        NotInformativeError,
        ["y[:, 0] is constant"],
    ),
    (
        "inputs proportional",
        lambda w: subspace_identify(_with_column(w.u, 1, 2.0 * w.u[:, 0]), w.y),
        NotInformativeError,
        ["u[:, 0] and u[:, 1]", "linearly dependent"],
    ),
    (
        "input a single sinusoid",
        lambda w: subspace_identify(_sinusoid(w), w.y, options=SMALL),
        NotInformativeError,
        ["persistently exciting", "order"],
    ),
    (
        "too few samples for the horizons",
        lambda w: subspace_identify(w.u[:60], w.y[:60]),
        InputError,
        ["60 samples", "past_horizon=10", "future_horizon=10"],
    ),
    (
        "order beyond the horizon",
        lambda w: subspace_identify(w.u, w.y, 11, options=SMALL),
        InputError,
        ["order 11", "future_horizon=6", "at most", "10"],
    ),
    ("order zero", lambda w: subspace_identify(w.u, w.y, 0), InputError, ["order", ">= 1"]),
    ("order float", lambda w: subspace_identify(w.u, w.y, 2.5), InputTypeError, ["order"]),
    (
        "method misspelt",
        lambda w: SubspaceOptions(method="moesb"),
        InputError,
        ["method", "did you mean 'moesp'"],
    ),
    ("method not text", lambda w: SubspaceOptions(method=1), InputTypeError, ["method"]),
    (
        "future horizon 1",
        lambda w: SubspaceOptions(future_horizon=1),
        InputError,
        ["future_horizon", ">= 2"],
    ),
    (
        "feedthrough as text",
        lambda w: SubspaceOptions(feedthrough="no"),
        InputTypeError,
        ["feedthrough", "True or False"],
    ),
    (
        "options keyword misspelt",
        lambda w: SubspaceOptions(past_horizn=3),
        InputTypeError,
        ["past_horizn", "past_horizon"],
    ),
    (
        "options as a dict",
        lambda w: subspace_identify(w.u, w.y, options={"method": "moesp"}),
        InputTypeError,
        ["options", "SubspaceOptions"],
    ),
    (
        "negative sampling time",
        lambda w: subspace_identify(w.u, w.y, options=SMALL, sampling_time=-1.0),
        InputError,
        ["sampling_time", "> 0"],
    ),
    (
        "frequency NaN",
        lambda w: w.estimate.frequency_response([0.1, np.nan]),
        InputError,
        ["omega", "NaN"],
    ),
    (
        "predict with one input column",
        lambda w: w.estimate.predict(w.u[:, :1], w.y),
        DimensionError,
        ["u", "2 column"],
    ),
    (
        "predict with a short y",
        lambda w: w.estimate.predict(w.u, w.y[:10]),
        DimensionError,
        ["y", "(400, 2)", "(10, 2)"],
    ),
    (
        "estimated A unstable over the data length",
        lambda w: _output_impulse(np.array([[2.0]]), np.array([[1.0]]), 5000),
        UnstableModelError,
        ["spectral radius 2", ">= 1", "5000 samples"],
    ),
    (
        "estimate with K of the wrong shape",
        lambda w: _estimate_with(w, K=np.zeros((2, 2))),
        DimensionError,
        ["K", "(4, 2)"],
    ),
]


def test_there_are_enough_cases():
    assert len(CASES) >= 15
    assert len({case[0] for case in CASES}) == len(CASES)


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)
