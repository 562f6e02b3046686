"""The re-identification hook of simulate_closed_loop (Bombois (2013) §9.2 under MPC)."""

from __future__ import annotations

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import InputError
from casadi_oed.nonlinear import PolynomialModel
from mpc import MPC, Reidentification, simulate_closed_loop
from mpc.reference import c5_problem

WRONG = np.array([0.45, -0.8])


def _controller(problem, theta):
    return MPC(PolynomialModel(problem.structure, theta), problem.settings)


def test_mpc_model_is_reidentified_every_k_samples():
    problem = c5_problem()
    controller = _controller(problem, WRONG)
    excitation = 0.5 * np.random.default_rng(1).standard_normal(900)
    hook = Reidentification(problem.structure, every=300)
    log = simulate_closed_loop(
        problem.plant, controller, 900, excitation=excitation, rng=2, reidentify=hook
    )
    found = log.metadata["reidentifications"]
    assert [entry["sample"] for entry in found] == [300, 600, 900]
    # Two ways: the first estimate is identify() on the logged window.
    first = oed.identify(problem.structure, log.dataset(0, 300))
    np.testing.assert_allclose(found[0]["theta"], first.theta, rtol=1e-8)
    # The chain (9.1)-(9.2): the information grows, and the MPC runs the last estimate.
    information = [np.linalg.inv(entry["covariance"]) for entry in found]
    assert np.linalg.eigvalsh(information[2] - information[1]).min() > 0
    np.testing.assert_allclose(controller.theta, found[-1]["theta"])
    # The last estimate is consistent with θ0 (4 standard deviations per parameter).
    error = np.array(found[-1]["theta"]) - problem.theta0
    assert np.all(np.abs(error) < 4 * np.sqrt(np.diag(found[-1]["covariance"])))
    # ... and rejects the wrong starting model: outside the 99.9 % ellipsoid (χ²(2) = 13.8).
    offset = WRONG - np.array(found[-1]["theta"])
    assert offset @ information[-1] @ offset > 13.8


def test_without_the_hook_the_log_is_unchanged():
    problem = c5_problem()
    excitation = 0.5 * np.random.default_rng(1).standard_normal(200)
    plain = simulate_closed_loop(
        problem.plant, _controller(problem, WRONG), 200, excitation=excitation, rng=2
    )
    hooked = simulate_closed_loop(
        problem.plant,
        _controller(problem, WRONG),
        200,
        excitation=excitation,
        rng=2,
        reidentify=Reidentification(problem.structure, every=500),
    )
    assert "reidentifications" not in plain.metadata
    np.testing.assert_array_equal(plain.u, hooked.u)


def test_hook_needs_a_controller_that_takes_new_parameters():
    problem = c5_problem()
    with pytest.raises(InputError, match="update_parameters"):
        simulate_closed_loop(
            problem.plant,
            lambda y, reference: 0.0,
            10,
            rng=0,
            reidentify=Reidentification(problem.structure, every=5),
        )
    with pytest.raises(InputError, match="every must be a positive integer"):
        Reidentification(problem.structure, every=0)
