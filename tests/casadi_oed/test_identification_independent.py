"""identify against an independent computation of its criterion (Bombois (2013) (6.4), (6.7)).

The reference here shares no code with the toolbox: the residual
ε(θ) = D/C (A y − B/F u) of each record is two ``scipy.signal.lfilter`` calls on
polynomials split from θ by hand, and its Jacobian is taken by the complex step
(exact to rounding: ∂ε/∂θ_j = Im ε(θ + i h e_j) / h). At θ̂ the estimate must
have σ̂² = (1/N) Σ ε², the covariance (6.7) σ̂² (JᵀJ)⁻¹ and the information JᵀJ/σ̂²
of that reference, and the Gauss–Newton step the reference takes from θ̂ must
predict no decrease of the criterion beyond the iteration's tolerance.
"""

import numpy as np
import pytest
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.records import Records
from tests.structure_examples import EXAMPLES

STEP = 1e-30


def reference_residual(structure, theta, u, y):
    """ε(θ) of one record by lfilter alone (θ may be complex)."""
    orders = [structure.na, structure.nb, structure.nc, structure.nd, structure.nf]
    parts = np.split(np.asarray(theta), np.cumsum(orders)[:-1])
    a, c, d, f = (np.concatenate([[1.0], parts[i]]) for i in (0, 2, 3, 4))
    b = np.concatenate([np.zeros(structure.nk), parts[1]])
    return lfilter(d, c, lfilter(a, [1.0], y) - lfilter(b, f, u))


def reference(structure, theta, records):
    """ε of the records end to end and J = ∂ε/∂θ by the complex step."""
    eps = np.concatenate([reference_residual(structure, theta, u, y).real for u, y in records])
    columns = []
    for j in range(theta.size):
        shifted = theta.astype(complex)
        shifted[j] += 1j * STEP
        columns.append(
            np.concatenate([reference_residual(structure, shifted, u, y).imag for u, y in records])
            / STEP
        )
    return eps, np.column_stack(columns)


def simulated(name, n_samples, seed):
    structure, theta0 = EXAMPLES[name]
    rng = np.random.default_rng(seed)
    return oed.simulate(oed.Plant(structure, theta0, 0.1), rng.standard_normal(n_samples), rng=rng)


def assert_matches_reference(structure, estimate, records):
    eps, jacobian = reference(structure, estimate.theta, records)
    n = eps.size
    sigma2 = float(eps @ eps) / n
    gram = jacobian.T @ jacobian
    np.testing.assert_allclose(estimate.noise_variance, sigma2, rtol=1e-12)
    np.testing.assert_allclose(estimate.information, gram / sigma2, rtol=1e-10)
    np.testing.assert_allclose(estimate.covariance, sigma2 * np.linalg.inv(gram), rtol=1e-10)
    # ψ = −J: the Gauss–Newton step from θ̂ is −(JᵀJ)⁻¹Jᵀε and its predicted decrease
    # εᵀJ(JᵀJ)⁻¹Jᵀε of Σ ε² is within the tolerance (1e-12 relative) identify stops at.
    gradient = -jacobian.T @ eps
    predicted = float(gradient @ np.linalg.solve(gram, gradient))
    assert predicted <= 1e-11 * float(eps @ eps)


@pytest.mark.parametrize("name", EXAMPLES)
@pytest.mark.parametrize("n_samples", [400, 5000])
def test_estimate_is_the_reference_optimum_with_its_covariance(name, n_samples):
    structure = EXAMPLES[name][0]
    data = simulated(name, n_samples, seed=n_samples)
    estimate = oed.identify(structure, data)
    assert_matches_reference(structure, estimate, [(data.u, data.y)])


@pytest.mark.parametrize("name", ["OE", "BJ", "ARMAX"])
def test_merged_records_sum_the_reference_criteria(name):
    structure = EXAMPLES[name][0]
    parts = [simulated(name, n, seed) for n, seed in ((700, 1), (300, 2), (1200, 3))]
    estimate = oed.identify(structure, oed.Dataset.merge(*parts))
    assert_matches_reference(structure, estimate, [(p.u, p.y) for p in parts])


def test_records_filtered_together_equal_each_record_alone():
    structure, theta0 = EXAMPLES["BJ"]
    parts = [simulated("BJ", n, seed) for n, seed in ((50, 4), (400, 5), (120, 6))]
    records = Records.from_dataset(structure, oed.Dataset.merge(*parts))
    theta = np.asarray(theta0) * 0.9
    eps, psi = records.errors_and_gradients(theta)
    alone = [structure.prediction_error_and_gradient(theta, p.u, p.y) for p in parts]
    np.testing.assert_array_equal(eps, np.concatenate([e for e, _ in alone]))
    np.testing.assert_array_equal(psi, np.vstack([g for _, g in alone]))
    padded_eps, padded_psi = records.padded_errors(structure.polynomials(theta))
    np.testing.assert_allclose(padded_eps @ padded_eps, eps @ eps, rtol=1e-14)
    steady, count = records.steady_gram(padded_psi, 60)
    rows = [g[60:] for _, g in alone]
    assert count == sum(r.shape[0] for r in rows) == 0 + 340 + 60
    np.testing.assert_allclose(steady, sum(r.T @ r for r in rows), rtol=1e-13)
