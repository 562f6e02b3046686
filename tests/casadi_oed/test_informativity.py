"""Informative data (Bombois (2013) §11.2, J.12): theory vs the rank of (6.6), costless
identification.

The reference rank in these tests is computed independently of
``casadi_oed.informativity`` and of the loop formulas of ``information.py``:
F_r = (u_r/r) Λ_G/H0 and F_v = ((u_e/e) Λ_G + Λ_H)/H0 are built from the
closed-loop polynomials of ``experiment.closed_loop_polynomials`` and the AD
gradients of the structure, the noise part is averaged on a uniform grid of
2¹³ points (trapezoidal rule, exact to rounding for closed-loop poles |p| ≤ 0.9:
the aliasing error is ~0.9^8192), the multisine lines are point evaluations.
"""

import warnings

import control
import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import (
    DimensionError,
    InputError,
    InputTypeError,
    NotInformativeError,
    UnstableModelError,
)
from casadi_oed.experiment import closed_loop_polynomials
from casadi_oed.information import information_from_data
from casadi_oed.informativity import (
    DEFAULT_TOLERANCE,
    NonGenericWarning,
    costless_identification_possible,
    excitation_points,
    informative_without_excitation,
    is_informative,
    minimum_sinusoids,
    multisine_information,
    predicted_rank,
    required_richness,
)

# numpy.linalg.matrix_rank tolerance on the unit-diagonal scaled reference (6.6):
# rounding in assembling a k×k matrix (k ≤ 12) with O(1) entries and in its SVD
# is ~k·eps ≈ 3e-15 of σ_max, the quadrature adds nothing visible, so exact null
# directions sit below 1e-14; 1e-12 leaves two decades of margin above them. The
# genuine singular values of the random cases are asserted to stay above 1e-9
# (ten times DEFAULT_TOLERANCE), so the library threshold sees the same gap.
REFERENCE_RANK_TOL = 1e-12


def _response(polynomial, omega):
    return np.polyval(np.asarray(polynomial)[::-1], np.exp(-1j * omega))


def reference_information(structure, theta, noise_variance, controller, omega, powers):
    """Per-sample (6.6) from closed_loop_polynomials (independent path)."""
    plant = oed.Plant(structure, theta, noise_variance)
    if controller is None:  # u = r: u_r = 1, u_e = 0
        loop = {"u_r": (np.ones(1), np.ones(1)), "u_e": (np.zeros(1), np.ones(1))}
    else:
        loop = closed_loop_polynomials(plant, controller)

    def rows(w, which):
        _, noise = structure.freqresp(theta, w)
        dg, dh = structure.gradients(theta, w)
        num, den = loop[which]
        transfer = _response(num, w) / _response(den, w)
        if which == "u_r":
            return transfer[:, None] * dg / noise[:, None]
        # u_e is the e -> u response: ψ's noise part is (Λ_G u_e + Λ_H)/H0.
        return (transfer[:, None] * dg + dh) / noise[:, None]

    grid = 2.0 * np.pi * np.arange(2**13) / 2**13
    fv = rows(grid, "u_e")
    information = np.einsum("wi,wj->ij", fv, fv.conj()).real / grid.size
    if len(omega):
        fr = rows(np.asarray(omega, dtype=float), "u_r")
        information += np.einsum("w,wi,wj->ij", powers, fr, fr.conj()).real / noise_variance
    return 0.5 * (information + information.T)


def reference_rank(information):
    """numpy's SVD rank of the unit-diagonal scaled matrix, and its singular values / σ_max.

    A parameter that receives no information at all (zero diagonal entry) is left
    unscaled: its zero row and column give a zero singular value.
    """
    diagonal = np.diag(information)
    scale = np.sqrt(np.where(diagonal > 0, diagonal, 1.0))
    scaled = information / np.outer(scale, scale)
    values = np.linalg.svd(scaled, compute_uv=False)
    if values[0] == 0.0:
        return 0, values
    rank = np.linalg.matrix_rank(scaled, tol=REFERENCE_RANK_TOL * values[0])
    return int(rank), values / values[0]


# -- random cases -------------------------------------------------------------------------


def _roots_polynomial(rng, order, low, high, avoid, separation=0.15):
    """Monic z⁻¹ polynomial with random (real or complex-pair) roots, |root| in [low, high],
    at least ``separation`` from each other and from ``avoid`` (keeps the case generic)."""
    roots = []
    while len(roots) < order:
        radius = rng.uniform(low, high)
        if order - len(roots) >= 2 and rng.random() < 0.5:
            angle = rng.uniform(0.3, np.pi - 0.3)
            candidate = [radius * np.exp(1j * angle), radius * np.exp(-1j * angle)]
        else:
            candidate = [radius * rng.choice([-1.0, 1.0])]
        if all(abs(c - o) >= separation for c in candidate for o in roots + avoid):
            roots += candidate
    avoid += roots
    return np.atleast_1d(np.real(np.poly(roots)))


def random_case(rng):
    """Random structure of orders 1–3 and a random stable θ0 with separated roots."""
    kind = rng.choice(["ARX", "ARMAX", "OE", "BJ", "FIR"])
    nk = int(rng.integers(1, 3))
    n = [int(rng.integers(1, 4)) for _ in range(4)]
    structure = {
        "ARX": lambda: oed.ARX(n[0], n[1], nk),
        "ARMAX": lambda: oed.ARMAX(n[0], n[1], n[2], nk),
        "OE": lambda: oed.OE(n[1], n[3], nk),
        "BJ": lambda: oed.BJ(n[1], n[2], n[0], n[3], nk),
        "FIR": lambda: oed.FIR(n[1], nk),
    }[kind]()
    used: list = []
    a = _roots_polynomial(rng, structure.na, 0.2, 0.8, used)
    f = _roots_polynomial(rng, structure.nf, 0.2, 0.8, used)
    d = _roots_polynomial(rng, structure.nd, 0.2, 0.8, used)
    c = _roots_polynomial(rng, structure.nc, 0.1, 0.8, used)
    gain = rng.uniform(0.5, 1.5) * rng.choice([-1.0, 1.0])
    b = gain * _roots_polynomial(rng, structure.nb - 1, 0.2, 1.4, used)  # may be NMP
    theta = structure.theta_from_polynomials(
        a=a, b=np.concatenate([np.zeros(nk), b]), c=c, d=d, f=f
    )
    return structure, theta


def random_controller(rng, structure, theta):
    """Random C_id = X/Y (degrees 0–2), redrawn until the loop is stable with poles ≤ 0.9."""
    plant = oed.Plant(structure, theta, 1.0)
    while True:
        nx, ny = int(rng.integers(0, 3)), int(rng.integers(0, 3))
        x = rng.uniform(-0.4, 0.4, nx + 1)
        x[0] = rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 0.4)
        x[-1] = rng.choice([-1.0, 1.0]) * rng.uniform(0.05, 0.4) if nx else x[0]
        y = _roots_polynomial(rng, ny, 0.1, 0.7, [])
        try:
            loop = closed_loop_polynomials(plant, (x, y))
        except UnstableModelError:
            continue
        if np.max(np.abs(np.roots(loop["y_r"][1]))) <= 0.9:
            return (x, y)


def random_frequencies(rng):
    """0–2 sinusoids in separated bands of (0, π); sometimes a line at 0 or π too."""
    count = int(rng.integers(0, 3))
    omega = list(np.pi * (np.arange(count) + rng.uniform(0.2, 0.8, count)) / max(count, 1))
    if rng.random() < 0.25:
        omega.append(rng.choice([0.0, np.pi]))
    return np.array(omega)


def test_theory_and_is_informative_agree_with_the_rank_of_6_6_on_random_cases():
    rng = np.random.default_rng(20240611)
    n_cases, outcomes, kinds = 40, {True: 0, False: 0}, set()
    for _ in range(n_cases):
        structure, theta = random_case(rng)
        controller = None if rng.random() < 0.5 else random_controller(rng, structure, theta)
        omega = random_frequencies(rng)
        powers = rng.uniform(0.5, 2.0, omega.size)
        variance = rng.uniform(0.05, 1.0)
        reference = reference_information(structure, theta, variance, controller, omega, powers)
        rank, values = reference_rank(reference)
        k = structure.n_params
        # The rank is unambiguous: a gap between rounding level and genuine information.
        assert values[rank:].max(initial=0.0) < 1e-14
        assert values[:rank].min(initial=1.0) > 10 * DEFAULT_TOLERANCE
        spectrum = oed.MultisineSpectrum(omega) if omega.size else 0.0
        result = is_informative(
            oed.Experiment(structure, theta, variance, controller_id=controller),
            spectrum,
            powers=powers if omega.size else None,
        )
        label = f"{structure!r}, C={controller}, omega={omega}"
        assert result.rank == rank, label
        assert bool(result) == (rank == k), label
        assert result.directions.shape == (k, k - rank)
        assert predicted_rank(structure, theta, omega, controller) == rank, label
        theory = minimum_sinusoids(oed.Experiment(structure, theta, 1.0, controller_id=controller))
        assert theory == minimum_sinusoids(
            oed.Experiment(structure, theta, 1.0, controller_id=controller), method="rank", rng=rng
        )
        outcomes[rank == k] += 1
        kinds.add((type(structure).__name__, controller is None))
    assert min(outcomes.values()) >= 8  # both outcomes well represented
    assert len(kinds) >= 8  # most structures, in open and in closed loop


# -- edge frequencies and controller poles on the circle ------------------------------------


@pytest.mark.parametrize(
    ("omega", "rank"),
    [([0.0], 1), ([np.pi], 1), ([1.0], 2), ([0.0, np.pi], 2), ([0.0, np.pi, 1.0], 3)],
)
def test_lines_at_zero_and_pi_contribute_rank_one(omega, rank):
    # FIR(3) in open loop: (6.6) is Σ p_i Re[λλᴴ](ω_i), λ = (e^{-jω}, e^{-2jω}, e^{-3jω}).
    structure, theta = oed.FIR(3), [1.0, 0.5, 0.2]
    result = is_informative(oed.Experiment(structure, theta, 0.1), oed.MultisineSpectrum(omega))
    assert result.rank == rank == predicted_rank(structure, theta, omega)
    assert min(excitation_points(omega), 3) == rank  # a line at 0, π counts once
    reference, _ = reference_rank(
        reference_information(structure, theta, 0.1, None, omega, [1] * len(omega))
    )
    assert reference == rank


def test_a_constant_suffices_when_one_condition_is_missing():
    # ARX(2, 2) with C = x0 + x1 z⁻¹: ν = min(2 − 1 + 1 − 1, 2 − 0) = 1, so a step
    # (a line at ω = 0, rank one) is enough, though no single sinusoid is "needed".
    structure, theta = oed.ARX(2, 2), [-1.2, 0.5, 1.0, 0.4]
    controller = ([0.3, -0.1], [1.0])
    assert required_richness(structure, theta, controller) == 1
    assert not informative_without_excitation(
        oed.Experiment(structure, theta, 0.1, controller_id=controller)
    )
    assert is_informative(
        oed.Experiment(structure, theta, 0.1, controller_id=controller),
        oed.MultisineSpectrum([0.0]),
    )
    assert minimum_sinusoids(oed.Experiment(structure, theta, 1.0, controller_id=controller)) == 1


def test_an_integrator_blocks_the_line_at_zero():
    # C = 0.05/(1 − z⁻¹): S(1) = 0, a constant r never reaches u (in closed loop);
    # ARX(2, 2) needs ν = min(2, 2 − 1) = 1 condition, so DC alone fails, 1 sinusoid works.
    structure, theta = oed.ARX(2, 2), [-1.2, 0.5, 1.0, 0.4]
    controller = control.tf([0.05, 0.0], [1.0, -1.0], True)
    assert required_richness(structure, theta, controller) == 1
    assert excitation_points([0.0], controller) == 0
    assert (
        is_informative(
            oed.Experiment(structure, theta, 0.1, controller_id=controller),
            oed.MultisineSpectrum([0.0]),
        ).rank
        == 3
    )
    assert is_informative(
        oed.Experiment(structure, theta, 0.1, controller_id=controller),
        oed.MultisineSpectrum([0.7]),
    )
    assert predicted_rank(structure, theta, [0.0], controller) == 3


# -- costless identification: the controller-complexity threshold (J.12) -----------------------

ARX_CASE = (oed.ARX(2, 2), np.array([-1.2, 0.5, 1.0, 0.4]))


@pytest.mark.parametrize(
    ("numerator", "denominator", "richness"),
    [
        ([0.3], [1.0], 2),  # n_x = 0, n_y = 0
        ([0.3, -0.1], [1.0], 1),  # n_x = 1 = na − nk: one short
        ([0.3, -0.1, 0.05], [1.0], 0),  # n_x = 2 = na − nk + 1: costless
        ([0.3], [1.0, -0.4], 1),  # n_y = 1 = nb − 1: one short
        ([0.3], [1.0, -0.4, 0.1], 0),  # n_y = 2 = nb: costless
    ],
)
def test_controller_complexity_flips_costless_identification(numerator, denominator, richness):
    structure, theta = ARX_CASE
    controller = (np.array(numerator), np.array(denominator))
    plant = oed.Plant(structure, theta, 0.1)
    assert required_richness(structure, theta, controller) == richness
    assert costless_identification_possible(structure, controller) == (richness == 0)
    result = informative_without_excitation(
        oed.Experiment(structure, theta, 0.1, controller_id=controller)
    )
    assert result.rank == structure.n_params - richness
    # The data say the same: r = 0, u = −C y exactly.
    data = oed.simulate(plant, np.zeros(4000), controller=controller, rng=7)
    gram = information_from_data(structure, theta, data, 0.1)
    assert reference_rank(gram)[0] == structure.n_params - richness
    if richness == 0:
        estimate = oed.identify(structure, data)
        error = (estimate.theta - theta) / np.sqrt(np.diag(estimate.covariance))
        assert np.all(np.abs(error) < 4.0)
    else:
        with pytest.raises(NotInformativeError) as caught:
            oed.identify(structure, data)
        # Theory: δA = −X m, δB = Y m with m ∈ span{q, ..., q^ν}; the error's directions
        # and is_informative's span that same subspace.
        x, y = controller
        basis = []
        for shift in range(1, richness + 1):
            m = np.zeros(shift + 1)
            m[shift] = 1.0
            da, db = -np.convolve(x, m), np.convolve(y, m)
            basis.append(np.concatenate([np.pad(da, (0, 4))[1:3], np.pad(db, (0, 4))[1:3]]))
        basis = np.array(basis).T
        for directions in (caught.value.directions, result.directions):
            assert directions.shape[1] == richness
            residual = directions - basis @ np.linalg.lstsq(basis, directions, rcond=None)[0]
            assert np.abs(residual).max() < 1e-6


def test_delay_and_armax_thresholds():
    # ARMAX(1, 1, 1): a proportional controller leaves ν = min(1, 1) = 1; n_x = 1 is costless.
    structure, theta = oed.ARMAX(1, 1, 1), np.array([-0.7, 1.0, 0.4])
    plant = oed.Plant(structure, theta, 0.1)
    for controller, costless in (
        ((np.array([0.3]), np.array([1.0])), False),
        ((np.array([0.3, -0.1]), np.array([1.0])), True),
    ):
        assert costless_identification_possible(structure, controller, theta) == costless
        assert (
            bool(
                informative_without_excitation(
                    oed.Experiment(structure, theta, 0.1, controller_id=controller)
                )
            )
            == costless
        )
        data = oed.simulate(plant, np.zeros(5000), controller=controller, rng=3)
        if costless:
            estimate = oed.identify(structure, data)
            error = (estimate.theta - theta) / np.sqrt(np.diag(estimate.covariance))
            assert np.all(np.abs(error) < 4.0)
        else:
            with pytest.raises(NotInformativeError):
                oed.identify(structure, data)
    # A two-sample delay lowers the requirement: ARX(2, 2, nk=2) with n_x = 1 is costless.
    structure, theta = oed.ARX(2, 2, nk=2), np.array([-1.2, 0.5, 1.0, 0.4])
    controller = (np.array([0.2, -0.05]), np.array([1.0]))
    assert required_richness(structure, theta, controller) == 0
    assert informative_without_excitation(
        oed.Experiment(structure, theta, 0.1, controller_id=controller)
    )


def test_output_error_structures_need_only_a_nonzero_controller():
    for structure, theta in (
        (oed.OE(2, 2), [1.0, 0.5, -0.7, 0.3]),
        (oed.BJ(2, 1, 2, 2), [1.0, 0.5, 0.3, -0.5, 0.2, -0.7, 0.3]),
        (oed.FIR(3), [1.0, 0.5, 0.2]),
    ):
        assert required_richness(structure, theta) == structure.nb + structure.nf
        assert costless_identification_possible(structure, 0.2, theta)
        assert informative_without_excitation(
            oed.Experiment(structure, theta, 0.1, controller_id=0.2)
        )
        assert minimum_sinusoids(oed.Experiment(structure, theta, 1.0, controller_id=0.2)) == 0
        assert minimum_sinusoids(oed.Experiment(structure, theta, 1.0)) == -(
            -(structure.nb + structure.nf) // 2
        )


def test_bj_costless_is_local_not_global():
    # BJ(1,1,1,1), C = k, r = 0: P⁻¹ ≻ 0, but (c, f) swapped with b' = b + (f − c)/k
    # gives the same closed-loop noise model CFY/(D(FY + BX)): ε(θ') = ε(θ0) = e.
    structure, gain = oed.BJ(1, 1, 1, 1), 0.3
    b, c, d, f = 1.0, 0.3, -0.5, -0.7
    theta, swapped = np.array([b, c, d, f]), np.array([b + (f - c) / gain, f, d, c])
    assert informative_without_excitation(oed.Experiment(structure, theta, 0.1, controller_id=gain))
    data = oed.simulate(oed.Plant(structure, theta, 0.1), np.zeros(3000), controller=gain, rng=5)
    eps = structure.prediction_error(theta, data.u, data.y)
    np.testing.assert_allclose(structure.prediction_error(swapped, data.u, data.y), eps, atol=1e-9)


# -- non-generic cases: J.12's common roots, cancellations, fallbacks ------------------------


def test_armax_common_roots_of_a_and_c_raise_the_richness():
    # J.12: in open loop ARMAX needs nb + (common roots of A and C); here C = A.
    structure = oed.ARMAX(2, 2, 2)
    theta = np.array([-0.7, 0.3, 1.0, 0.5, -0.7, 0.3])
    assert required_richness(structure, theta) == 4
    assert required_richness(structure) == 2  # generic
    assert minimum_sinusoids(oed.Experiment(structure, theta, 1.0)) == 2
    assert minimum_sinusoids(oed.Experiment(structure, theta, 1.0), method="rank") == 2
    assert (
        is_informative(oed.Experiment(structure, theta, 1.0), oed.MultisineSpectrum([1.0])).rank
        == 4
    )
    assert predicted_rank(structure, theta, [1.0]) == 4


def test_common_factor_of_the_controller_is_cancelled():
    structure, theta = ARX_CASE
    common = np.array([1.0, -0.4])
    controller = (np.convolve([0.3, -0.1], common), common)  # = 0.3 − 0.1 z⁻¹
    assert required_richness(structure, theta, controller) == 1
    assert (
        informative_without_excitation(
            oed.Experiment(structure, theta, 0.1, controller_id=controller)
        ).rank
        == 3
    )


def test_no_closed_form_falls_back_to_the_rank_with_a_warning():
    # Pole–zero cancellation in OE: not identifiable by any excitation.
    structure, theta = oed.OE(2, 1), [1.0, 0.5, 0.5]  # B = z⁻¹(1 + 0.5 z⁻¹) = F z⁻¹
    with pytest.raises(InputError, match="B and F share a root"):
        required_richness(structure, theta)
    with pytest.warns(NonGenericWarning, match="B and F"), pytest.raises(NotInformativeError):
        minimum_sinusoids(oed.Experiment(structure, theta, 1.0))
    # A structure outside the table (na and nf both > 0) and the stealth setting.
    general = oed.PolynomialStructure(na=1, nb=1, nf=1)
    with pytest.warns(NonGenericWarning, match="no closed form"):
        assert minimum_sinusoids(oed.Experiment(general, [-0.5, 1.0, -0.3], 1.0)) == 1
    with pytest.warns(NonGenericWarning, match="stealth"):
        assert (
            minimum_sinusoids(
                oed.Experiment(oed.OE(2, 2), [1.0, 0.5, -0.7, 0.3], 1.0, setting="stealth")
            )
            == 2
        )
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the theory path warns about nothing
        assert minimum_sinusoids(oed.Experiment(oed.OE(2, 2), [1.0, 0.5, -0.7, 0.3], 1.0)) == 2


# -- the exact line spectrum ----------------------------------------------------------------


def test_multisine_information_matches_a_time_domain_average():
    # Open-loop OE: ψ is a deterministic filtering of u, so Σψψᵀ/(Nσ²) of one record
    # of the multisine converges to the line formula with an O(1/N) transient error.
    structure, theta, variance = oed.OE(2, 2), np.array([1.0, 0.5, -0.7, 0.3]), 0.1
    spectrum, powers = oed.MultisineSpectrum([0.4, 1.3, 2.6]), np.array([1.0, 0.5, 2.0])
    n = 40_000
    u = spectrum.realize(powers, n)
    data = oed.simulate(oed.Plant(structure, theta, variance), u, rng=0)
    time = information_from_data(structure, theta, data, variance) / n
    lines = multisine_information(
        oed.Experiment(structure, theta, variance, setting="open"), spectrum, powers
    )
    assert np.linalg.norm(time - lines) / np.linalg.norm(lines) < 5e-3
    assert np.allclose(
        multisine_information(oed.Experiment(structure, theta, variance, 10), spectrum, 2 * powers),
        20 * lines,
    )


# -- the result object and bad arguments ----------------------------------------------------


def test_result_object():
    structure, theta = ARX_CASE
    bad = informative_without_excitation(oed.Experiment(structure, theta, 0.1, controller_id=0.3))
    assert not bad and bad.rank == 2 and bad.n_params == 4
    assert bad.smallest_relative_eigenvalue < 1e-12
    assert "not informative" in str(bad) and "b1" in bad.describe()
    good = is_informative(oed.Experiment(structure, theta, 0.1, controller_id=0.3), 1.0)  # white r
    assert good and good.directions.shape == (4, 0)
    assert str(good).startswith("informative: rank 4/4")
    assert good.information.shape == (4, 4) and good.parameter_names == ["a1", "a2", "b1", "b2"]


def test_bad_arguments():
    structure, theta = ARX_CASE
    multisine = oed.MultisineSpectrum([1.0, 2.0])
    cases = [
        (
            InputError,
            "tolerance",
            lambda: is_informative(oed.Experiment(structure, theta, 1), 1.0, tolerance=2),
        ),
        (
            InputTypeError,
            "tolerance",
            lambda: is_informative(oed.Experiment(structure, theta, 1), 1.0, tolerance="x"),
        ),
        (
            InputError,
            "powers",
            lambda: is_informative(oed.Experiment(structure, theta, 1), 1.0, powers=[1.0]),
        ),
        (
            InputError,
            "powers must be 2 line variances",
            lambda: is_informative(oed.Experiment(structure, theta, 1), multisine, powers=[1.0]),
        ),
        (
            InputError,
            "powers",
            lambda: is_informative(oed.Experiment(structure, theta, 1), multisine, powers=[1, -1]),
        ),
        (
            InputTypeError,
            "MASpectrum",
            lambda: multisine_information(oed.Experiment(structure, theta, 1), oed.MASpectrum(3)),
        ),
        (
            InputError,
            "frequencies",
            lambda: multisine_information(oed.Experiment(structure, theta, 1), [4.0]),
        ),
        (
            InputError,
            "method",
            lambda: minimum_sinusoids(oed.Experiment(structure, theta, 1.0), method="guess"),
        ),
        (
            InputError,
            "controller",
            lambda: informative_without_excitation(oed.Experiment(structure, theta, 1)),
        ),
        (InputError, "controller", lambda: costless_identification_possible(structure, None)),
        (
            InputError,
            "setting",
            lambda: required_richness(structure, theta, 0.3, setting="stealth"),
        ),
        (
            InputError,
            "setting='open'",
            lambda: required_richness(structure, theta, 0.3, setting="open"),
        ),
        (InputTypeError, "structure", lambda: required_richness("ARX", theta)),
        (
            InputError,
            "noise_variance",
            lambda: is_informative(oed.Experiment(structure, theta, -1.0), 1.0),
        ),
        (
            DimensionError,
            "theta",
            lambda: is_informative(oed.Experiment(structure, theta[:3], 1.0), 1.0),
        ),
        (
            UnstableModelError,
            "controller",
            lambda: is_informative(oed.Experiment(structure, theta, 1.0, controller_id=50.0), 1.0),
        ),
    ]
    for error, word, call in cases:
        with pytest.raises(error, match=word):
            call()
