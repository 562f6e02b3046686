"""The alternating MIMO least costly design (Bombois (2013) J.09, §7.4) on a small 2 × 2 loop."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.design.mimo import MIMODesignSettings, MIMORequirement, mimo_least_costly_design
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.multivariable import MIMOARX, multivariable_information
from casadi_oed.robustness import mimo_worst_case

STRUCTURE = MIMOARX(1, 1, 1, n_outputs=2, n_inputs=2, diagonal=True)
THETA0 = np.array([-0.7, 0.6, 0.2, -0.5, 0.15, 0.5])
GAIN = np.diag([0.4, 0.5])
NOISE = 0.1 * np.eye(2)
OMEGA = np.array([0.3, 1.2, 2.6])


def _controller(omega):
    return np.broadcast_to(GAIN, (np.size(omega), 2, 2)).astype(complex)


def _bound(omega):
    plant = STRUCTURE.freqresp(THETA0, omega)[0]
    sensitivity = np.linalg.inv(np.eye(2) + plant @ _controller(omega))
    return 1.1 * np.linalg.svd(sensitivity, compute_uv=False)[:, 0]


@pytest.fixture(scope="module")
def run():
    """The design and the warnings its call raised."""
    requirement = MIMORequirement(_controller, OMEGA, _bound(OMEGA))
    settings = MIMODesignSettings(n_lags=1, max_iterations=2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        design = mimo_least_costly_design(STRUCTURE, THETA0, NOISE, 500, requirement, settings)
    return design, caught


@pytest.fixture(scope="module")
def design(run):
    return run[0]


def test_every_sdp_is_recorded_and_none_warns(run):
    # White start: one A step per power of two tried (3 frequencies each); then per
    # iteration one B step and 3 A steps.
    design, caught = run
    statuses = design.solver["statuses"]
    assert sum(statuses.values()) == design.solver["solves"]
    iterations = design.costs.size - 1
    assert design.solver["solves"] >= OMEGA.size + iterations * (1 + OMEGA.size)
    assert all(key.split(": ")[1] in ("optimal", "optimal_inaccurate") for key in statuses)
    assert not [w for w in caught if "inaccurate" in str(w.message)]


def test_cost_sequence_is_non_increasing_and_below_the_white_start(design):
    """B's optimum at iteration i is feasible at i + 1 (A's multipliers certify it)."""
    assert design.costs.size >= 2
    assert np.all(np.diff(design.costs) <= 1e-9 * design.costs[0])
    assert design.cost < 0.9 * design.costs[0]
    assert design.stop


def test_final_design_is_validated_on_the_grid_and_a_denser_one(design):
    """The bracket of :func:`mimo_worst_case` (the row-wise LMI, another path) is ≤ γ."""
    ellipsoid = oed.Ellipsoid(THETA0, design.information, design.chi2)
    dense = np.linspace(OMEGA[0], OMEGA[-1], 10 * OMEGA.size)
    for grid in (OMEGA, dense):
        bracket = mimo_worst_case(
            STRUCTURE, ellipsoid, _controller(grid), grid, transfer="sensitivity"
        )
        assert np.all(bracket.upper <= _bound(grid))
        assert np.all(bracket.lower <= bracket.upper * (1 + 1e-12))
    # the constraint binds somewhere on the design grid (least costly: no slack everywhere).
    bracket = mimo_worst_case(
        STRUCTURE, ellipsoid, _controller(OMEGA), OMEGA, transfer="sensitivity"
    )
    assert np.max(bracket.upper / _bound(OMEGA)) > 0.95


def test_information_is_the_multivariable_formula_at_the_designed_spectrum(design):
    """The affine model of (6.6) in R_0 equals multivariable_information (adaptive quadrature)."""
    covariance = design.spectrum.covariances[0]
    reference = multivariable_information(
        STRUCTURE, THETA0, NOISE, 500, covariance, controller=_controller
    )
    np.testing.assert_allclose(design.information, reference, rtol=1e-8, atol=1e-8)
    assert np.all(np.linalg.eigvalsh(covariance) >= -1e-8)


def test_realisation_has_the_designed_covariance(design):
    """r realised from Φ_r = R_0 (white): sample covariance within 5 s.e. (N = 20000).

    Each entry's estimate has s.e. ≤ √((R_ii R_jj + R_ij²)/N); 5 s.e. over four
    entries leaves a false-alarm probability below 1e-5.
    """
    n = 20000
    r = design.realize(n, np.random.default_rng(4))
    covariance = design.spectrum.covariances[0]
    sample = r.T @ r / n
    diag = np.diag(covariance)
    error = np.sqrt((np.outer(diag, diag) + covariance**2) / n)
    assert np.all(np.abs(sample - covariance) <= 5 * error)


@pytest.mark.parametrize(
    ("build", "error", "match"),
    [
        (lambda: MIMORequirement("C", OMEGA, 1.0), InputTypeError, "controller"),
        (lambda: MIMORequirement(_controller, [0.0, 1.0], 1.0), InputError, "omega"),
        (lambda: MIMORequirement(_controller, OMEGA, -1.0), InputError, "gamma"),
        (lambda: MIMORequirement(_controller, OMEGA, True), InputTypeError, "gamma"),
        (
            lambda: MIMORequirement(_controller, OMEGA, 1.0, "relative_error"),
            InputError,
            "transfer",
        ),
        (lambda: MIMODesignSettings(n_lags=0), InputError, "n_lags"),
        (lambda: MIMODesignSettings(alpha=1.5), InputError, "alpha"),
        (lambda: MIMODesignSettings(rtol=True), InputTypeError, "rtol"),
        (lambda: MIMODesignSettings(n_lag=2), InputTypeError, "n_lag"),
        (lambda: MIMODesignSettings(margin=float("nan")), InputError, "margin"),
    ],
)
def test_bad_inputs_are_named(build, error, match):
    with pytest.raises(error, match=match):
        build()


def test_bad_problem_inputs_are_named():
    requirement = MIMORequirement(_controller, OMEGA, 1.0)
    with pytest.raises(InputTypeError, match="structure"):
        mimo_least_costly_design(oed.ARX(1, 1, 1), THETA0, NOISE, 500, requirement)
    with pytest.raises(DimensionError, match="noise_covariance"):
        mimo_least_costly_design(STRUCTURE, THETA0, np.eye(3), 500, requirement)
    with pytest.raises(InputError, match="n_samples"):
        mimo_least_costly_design(STRUCTURE, THETA0, NOISE, -5, requirement)
    with pytest.raises(InputTypeError, match="requirement"):
        mimo_least_costly_design(STRUCTURE, THETA0, NOISE, 500, {"gamma": 1.0})
    wrong = MIMORequirement(lambda w: np.zeros((np.size(w), 2, 3)), OMEGA, 1.0)
    with pytest.raises(DimensionError, match=r"\(3, 2, 2\)"):
        mimo_least_costly_design(STRUCTURE, THETA0, NOISE, 500, wrong)


def test_realisation_from_a_singular_gram_has_the_ma_covariances():
    """Q of rank 1 (Φ_r singular on the circle): lags 0 and 1 of r are R_0 and R_1.

    R_0 = V_0V_0ᵀ + V_1V_1ᵀ, R_1 = V_1V_0ᵀ for Q = VVᵀ; with N = 40000 each sample
    covariance has s.e. below √(2 max|R|²/N) ≈ 0.02; 6 s.e. is a false alarm
    probability below 1e-7 per entry.
    """
    from casadi_oed import MatrixMASpectrum
    from casadi_oed.design.mimo import MIMODesign, _ma_covariances

    vector = np.array([[1.0], [0.5], [-0.4], [0.8]])
    gram = vector @ vector.T
    covariances = np.array(_ma_covariances(gram, 2, 2))
    design = MIMODesign(
        MatrixMASpectrum(covariances), np.eye(6), np.array([1.0]), "test", 12.6, gram
    )
    n = 40000
    r = design.realize(n, 7)
    lag0, lag1 = r.T @ r / n, r[1:].T @ r[:-1] / (n - 1)
    scale = np.sqrt(2 * np.abs(covariances).max() ** 2 / n)
    assert np.abs(lag0 - covariances[0]).max() <= 6 * scale
    assert np.abs(lag1 - covariances[1]).max() <= 6 * scale
    np.testing.assert_allclose(covariances[1], vector[2:] @ vector[:2].T)
