"""The fast paths of the inkjet study against the plain ones they replace."""

import casadi as ca
import numpy as np
from scipy.linalg import svd

from casadi_oed.threads import one_blas_thread
from inkjet import design_problem as design
from inkjet.design import PulseDesign, reference_output
from inkjet.pulse import STANDARD_PULSE, PulseBounds, pulse_train
from inkjet.simulator import HeadParameters, Printhead


def _two_resonances():
    """Two lightly damped order-6 G_d (first mode near 72 kHz, Ts = 0.1 µs) and a G_c."""
    models = []
    for frequency, damping, gain in ((72.0e3, 0.11, 1.0), (73.0e3, 0.10, 0.9), (75.0e3, 0.2, 0.1)):
        poles = []
        for scale, zeta in ((1.0, damping), (2.7, 0.15), (4.1, 0.3)):
            s = 2 * np.pi * frequency * scale * (-zeta + 1j * np.sqrt(1 - zeta**2))
            poles += [np.exp(s * 1e-7), np.exp(np.conj(s) * 1e-7)]
        f = np.real(np.poly(poles))
        b = np.r_[0.0, gain * f.sum() * np.array([0.3, 0.25, 0.2, 0.15, 0.06, 0.04])]
        models.append((b, f))
    return models[:2], models[2]


def test_structured_hessian_equals_casadi_forward_over_reverse():
    """``hess_lag`` of (10.4), written by its structure, against CasADi's own AD Hessian.

    Both are exact; they differ by rounding only. The filters' poles sit near
    z = 1 (10 MHz sampling), so their observer canonical form cancels ≈ 8 digits:
    the two orderings agree to ≈ 1e-8 of the largest entry (measured 2e-8 on the
    printhead's models); 1e-6 is that with a margin, far below any real error
    (a missing term changes entries by O(1) of the largest).
    """
    grid, cross = _two_resonances()
    symbols, nlp, _ = design._nlp(2, PulseBounds())
    structured = design._lagrangian_hessian(symbols, nlp)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nlp["g"].numel())
    lagrangian = lam_f * nlp["f"] + ca.dot(lam_g, nlp["g"])
    automatic = ca.Function(
        "automatic",
        [nlp["x"], nlp["p"], lam_f, lam_g],
        [ca.triu(ca.hessian(lagrangian, nlp["x"])[0])],
    )
    reference = reference_output(*grid[0], part_a_end=12.6, taper=1.0)
    parameters = PulseDesign(2)._parameters(grid, cross, reference, 0.7)
    rng = np.random.default_rng(0)
    for delay in (0.0, 4.0, 9.5):
        x = np.r_[STANDARD_PULSE + rng.uniform(0.0, 0.5, 9), delay, 1.0]
        multipliers = np.r_[rng.uniform(0.1, 1.0, 2), rng.uniform(0.0, 1.0, 9)]
        ours = np.array(structured(x, parameters, 1.0, multipliers))
        theirs = np.array(automatic(x, parameters, 1.0, multipliers))
        assert np.abs(theirs).max() > 1e-3
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6 * np.abs(theirs).max())


def test_structured_constraint_jacobian_equals_casadi_ad():
    """``jac_g`` of (10.4) (g and its Jacobian) against CasADi's AD of the same g.

    Rounding only, as for the Hessian: 1e-8 of the largest entry (the same
    cancellation in the filters, one derivative less).
    """
    grid, cross = _two_resonances()
    symbols, nlp, _ = design._nlp(2, PulseBounds())
    structured = design._constraint_jacobian(symbols, nlp, PulseBounds())
    automatic = ca.Function(
        "automatic", [nlp["x"], nlp["p"]], [nlp["g"], ca.jacobian(nlp["g"], nlp["x"])]
    )
    reference = reference_output(*grid[0], part_a_end=12.6, taper=1.0)
    parameters = PulseDesign(2)._parameters(grid, cross, reference, 0.7)
    rng = np.random.default_rng(1)
    for delay in (0.0, 6.0):
        x = np.r_[STANDARD_PULSE + rng.uniform(0.0, 0.5, 9), delay, 0.3]
        (g_ours, jac_ours), (g_theirs, jac_theirs) = (
            [np.array(out) for out in function(x, parameters)]
            for function in (structured, automatic)
        )
        np.testing.assert_allclose(g_ours, g_theirs, rtol=1e-12, atol=1e-12)
        assert np.abs(jac_theirs[:2, :10]).max() > 1e-3
        np.testing.assert_allclose(
            jac_ours, jac_theirs, rtol=0, atol=1e-8 * np.abs(jac_theirs).max()
        )


def test_designs_of_one_size_share_one_built_problem():
    first, second = PulseDesign(1), PulseDesign(1)
    assert first._solver is second._solver
    assert PulseDesign(1, max_iterations=2)._solver is not first._solver


def test_one_blas_thread_gives_the_same_factorisation():
    """The identification's SVDs with one BLAS thread equal the threaded ones to rounding."""
    matrix = np.random.default_rng(2).standard_normal((1875, 12))
    threaded = svd(matrix, full_matrices=False)[1]
    with one_blas_thread():
        single = svd(matrix, full_matrices=False)[1]
    # Singular values of a well-conditioned matrix: the same to rounding either way.
    np.testing.assert_allclose(single, threaded, rtol=1e-12)


def test_buffered_chunks_equal_the_step_function_called_sample_by_sample():
    """Printhead.simulate (mapaccum chunks through a FunctionBuffer) against ``step`` per sample.

    The same SX instructions in the same order, so the same numbers to the last
    bit; 1234 samples cover two full chunks and a padded third.
    """
    head = Printhead(HeadParameters(), 3)
    rng = np.random.default_rng(4)
    u = np.zeros((3, 1234))
    u[1] = pulse_train(STANDARD_PULSE, [0.0, 60.0], 1234)
    u[0] = rng.uniform(0.0, 5.0, 1234)
    x0 = head.rest_state(np.array([0.0, 12.0, 3.0]))
    simulation = head.simulate(u, x0=x0)
    x, outputs = x0, []
    for t in range(u.shape[1]):
        x_next, out = head.step(x, u[:, t], head.parameters.vector())
        outputs.append(np.asarray(out).ravel())
        x = np.asarray(x_next).ravel()
    outputs = np.array(outputs).T.reshape(3, 4, -1)
    np.testing.assert_array_equal(simulation.y, outputs[:, 0])
    np.testing.assert_array_equal(simulation.velocity, outputs[:, 1])
    np.testing.assert_array_equal(simulation.drop_flux, outputs[:, 2])
    np.testing.assert_array_equal(simulation.refill, outputs[:, 3])
    np.testing.assert_array_equal(simulation.final_state, x)
    assert np.nanmax(simulation.velocity[1]) > HeadParameters().capillary_speed
