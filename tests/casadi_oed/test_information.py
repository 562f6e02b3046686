"""Information matrix (6.6): closed forms, reference case C2, time-domain averages."""

import control
import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import InputError, UnstableModelError
from casadi_oed.information import information_from_data, information_matrix

BJ = (oed.BJ(nb=2, nc=1, nd=1, nf=2, nk=1), np.array([1.0, 0.5, 0.3, -0.5, -1.5, 0.7]))
# A well-damped loop for BJ: closed-loop poles inside |z| < 0.9.
CONTROLLER = control.tf([0.1, 0.0], [1.0, -0.5], True)


def test_c2_per_sample_information():
    # Case C2: OE G0 = 0.36 z⁻¹/(1 − 0.7 z⁻¹), λ = 0.1, unit white input.
    information = information_matrix(
        oed.Experiment(oed.OE(1, 1), [0.36, -0.7], 0.1, 1, setting="open"), 1.0
    )
    expected = np.array([[19.60784, -9.68858], [-9.68858, 14.55730]])
    np.testing.assert_allclose(information, expected, rtol=1e-6)  # README gives 7 digits


def test_fir_closed_form():
    # FIR, open loop, white input of variance s²: P⁻¹ = N s²/σ² I exactly.
    information = information_matrix(
        oed.Experiment(oed.FIR(3), [1.0, 0.2, 0.1], 0.5, 100, setting="open"), 2.0
    )
    np.testing.assert_allclose(information, 100 * 2.0 / 0.5 * np.eye(3), rtol=1e-12, atol=1e-10)


def test_linear_in_n_and_in_the_spectrum():
    structure, theta = BJ
    one = information_matrix(
        oed.Experiment(structure, theta, 0.1, 1, controller_id=CONTROLLER), 1.0
    )
    noise_only = information_matrix(
        oed.Experiment(structure, theta, 0.1, 1, controller_id=CONTROLLER), 0.0
    )
    three = information_matrix(
        oed.Experiment(structure, theta, 0.1, 7, controller_id=CONTROLLER), 3.0
    )
    np.testing.assert_allclose(three, 7 * (3 * (one - noise_only) + noise_only), rtol=1e-9)


@pytest.mark.parametrize("closed", [False, True], ids=["open", "closed"])
def test_matches_long_time_domain_simulation(closed):
    # Ē ψψᵀ/σ² estimated from N = 4·10⁵ samples; its relative sampling error is of
    # order √(correlation time/N) ≈ 0.5 % here, well inside the 2 % asked for.
    structure, theta = BJ
    n, variance = 400_000, 0.1
    controller = CONTROLLER if closed else None
    rng = np.random.default_rng(20 + closed)

    def spectrum(omega):
        return 1.0 + 0.8 * np.cos(omega)

    # r = w(t) + b w(t−1) with Φ_r = (1 + b²) + 2b cos ω: b = 0.5 gives 1.25 + cos ω;
    # scale w so that Φ_r = 1 + 0.8 cos ω: (1 + b²)s² = 1, 2 b s² = 0.8 → b = 0.5, s² = 0.8.
    w = np.sqrt(0.8) * rng.standard_normal(n + 1)
    r = w[1:] + 0.5 * w[:-1]
    data = oed.simulate(oed.Plant(structure, theta, variance), r, controller=controller, rng=rng)
    frequency = information_matrix(
        oed.Experiment(structure, theta, variance, n, controller_id=controller), spectrum
    )
    time = information_from_data(structure, theta, data, variance)
    error = np.linalg.norm(time - frequency) / np.linalg.norm(frequency)
    assert error < 0.02
    noise_part = information_matrix(
        oed.Experiment(structure, theta, variance, n, controller_id=controller), 0.0
    )
    assert_blocks_match(structure, theta, data, variance, frequency, noise_part)


def assert_blocks_match(structure, theta, data, variance, frequency, noise_part, batches=40):
    """Each block of the time-domain information against (6.6).

    The noise part is only ~0.5 % of the norm, so a 2 % Frobenius check passes with
    its sign flipped. Every block (plant b, f; noise c, d; cross) is checked entry by
    entry against its own standard error, estimated by batch means: 40 batches of
    10⁴ samples, each ≫ the ~30-sample correlation time of ψψᵀ (|poles| ≤ 0.84),
    so the batch informations are nearly independent and SE = std/√40. Allowing
    5 SE for the 21 distinct entries fails by chance with probability < 21 · 6e-7.
    """
    n = data.n_samples
    time = information_from_data(structure, theta, data, variance)
    _, psi = structure.prediction_error_and_gradient(theta, data.u, data.y)
    split = psi.reshape(batches, n // batches, -1)
    per_batch = np.einsum("bti,btj->bij", split, split) * batches / variance
    np.testing.assert_allclose(per_batch.mean(axis=0), time, rtol=1e-9)
    standard_error = per_batch.std(axis=0, ddof=1) / np.sqrt(batches)
    plant = np.array([name[0] in "bf" for name in structure.parameter_names])
    blocks = {"plant": np.outer(plant, plant), "noise": np.outer(~plant, ~plant)}
    blocks["cross"] = ~(blocks["plant"] | blocks["noise"])
    for name, block in blocks.items():
        z = np.abs(time - frequency)[block] / standard_error[block]
        assert z.max() <= 5.0, (name, z.max())
    # The check has the power the Frobenius one lacks: a flipped noise part fails it.
    flipped = frequency - 2 * noise_part
    assert np.max(np.abs(time - flipped) / standard_error) > 20.0


def test_closed_loop_noise_contributes_information():
    # OE in closed loop: even with r = 0 the noise excites G through the controller
    # (F_v = −C S Λ_G ≠ 0), while in open loop r = 0 gives no information.
    structure, theta = oed.OE(1, 1), [0.36, -0.7]
    closed = information_matrix(
        oed.Experiment(structure, theta, 0.1, 100, controller_id=control.tf([1.0], [1.0], True)),
        0.0,
    )
    opened = information_matrix(oed.Experiment(structure, theta, 0.1, 100, setting="open"), 0.0)
    assert np.linalg.matrix_rank(closed) >= 1
    np.testing.assert_array_equal(opened, 0.0)


def test_bad_arguments():
    structure, theta = BJ
    with pytest.raises(InputError, match="setting"):
        information_matrix(oed.Experiment(structure, theta, 0.1, 10, setting="closed-loop"), 1.0)
    with pytest.raises(InputError, match="no controller"):
        information_matrix(
            oed.Experiment(structure, theta, 0.1, 10, controller_id=CONTROLLER, setting="open"), 1.0
        )
    with pytest.raises(InputError, match=">= 0"):
        information_matrix(oed.Experiment(structure, theta, 0.1, 10), lambda w: np.cos(w))
    with pytest.raises(InputError, match="noise_variance"):
        information_matrix(oed.Experiment(structure, theta, -1.0, 10), 1.0)
    with pytest.raises(UnstableModelError):
        information_matrix(oed.Experiment(structure, theta, 0.1, 10, controller_id=50.0), 1.0)


def test_stealth_information_matches_a_simulated_stealth_loop():
    # Stealth (Bombois (2013) §7.4, Fig. 7.3) with G_init = G0 and an LTI C: the controller sees
    # y − G0 r, so y = G0 r + S H e and u = r − C S H e. Ē ψψᵀ/σ² of that loop must
    # equal N/σ² ∫ Λ_G Λ_Gᴴ/|H|² Φ_r + M_e, M_e being the unexcited loop's information.
    from scipy.signal import lfilter

    from casadi_oed.experiment import closed_loop_polynomials

    structure, theta = BJ
    n, variance = 400_000, 0.1
    plant = oed.Plant(structure, theta, variance)
    rng = np.random.default_rng(30)
    r, e = rng.standard_normal(n), np.sqrt(variance) * rng.standard_normal(n)
    loop = closed_loop_polynomials(plant, CONTROLLER)
    p = structure.polynomials(theta)
    y = lfilter(p["b"], p["f"], r) + lfilter(*loop["y_e"], e)
    u = r + lfilter(*loop["u_e"], e)
    time = information_from_data(structure, theta, oed.Dataset(u, y), variance)
    frequency = information_matrix(
        oed.Experiment(structure, theta, variance, n, controller_id=CONTROLLER, setting="stealth"),
        1.0,
    )
    assert np.linalg.norm(time - frequency) / np.linalg.norm(frequency) < 0.02
    noise_part = information_matrix(
        oed.Experiment(structure, theta, variance, n, controller_id=CONTROLLER, setting="stealth"),
        0.0,
    )
    assert_blocks_match(structure, theta, oed.Dataset(u, y), variance, frequency, noise_part)
    # Without an LTI controller M_e is neglected (M_e ⪰ 0): a lower bound.
    lower = information_matrix(
        oed.Experiment(structure, theta, variance, n, setting="stealth"), 1.0
    )
    assert np.linalg.eigvalsh(frequency - lower).min() > -1e-6 * np.linalg.norm(frequency)
