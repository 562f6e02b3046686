"""Nominal and robust FIR deconvolution filters (equalisers) for an identified channel.

Bombois (2013) §6.2.1, Remark (a robust filter is designed directly, J.13) and the
telecommunication channels of chapter 12. With the conventions of
:mod:`casadi_oed.robustness.h2`, an FIR filter K(z) = Σ_m κ_m z^{−m} makes the
error variance J(θ, κ)² = (1/2π)∫Φ_ε a convex quadratic in κ:

    J² = σ_u² − 2 b(θ)ᵀκ + κᵀ A(θ) κ,
    A = mean_ω (σ_u²|G|² + σ_v²) Re(ē eᵀ),  b = σ_u² mean_ω Re(e^{jωd} G e),

with e(ω) = [1, e^{−jω}, …] (the means over the setting's midpoint grid, exact for
an FIR channel). :func:`nominal_equaliser` is the Wiener filter κ = A(θ̂)⁻¹ b(θ̂)
of the identified model. :func:`robust_equaliser` minimises the frequency-wise
bound (∗) of :func:`~casadi_oed.h2_worst_case` over κ: for each ω of the grid,
Φ_ε(ω, θ) ≤ ζ(ω) on U is, by the S-procedure (6.17) with its own τ(ω) ≥ 0 and a
Schur complement, the LMI (whitened coordinates x̃ = [x; 1], E = diag(I, −1),
d = b x̃ the denominator row, R(κ) = [Re; Im] of (e^{−jωd} d − K(κ) [Z_N, 0]) x̃'s
row, affine in κ)

    [[ζ'(ω) Re dᴴd + τ(ω) E,  σ_u R(κ)ᵀ], [σ_u R(κ), I₂]] ⪰ 0,
    ζ(ω) ≥ ζ'(ω) + σ_v² |K(e^{jω})|²,

jointly convex in (κ, ζ, ζ', τ): the robust filter of J.13 is one SDP
(cvxpy + Clarabel), and its bound is checked a posteriori with the independent
worst-case path of :func:`~casadi_oed.h2_worst_case`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import as_count, as_float_array
from ..errors import SolverError
from ..robustness.h2 import DeconvolutionSetting, Equaliser, error_spectrum_ratio, h2_worst_case
from ..robustness.stability import check_region, check_structure
from ..structures import PolynomialStructure
from ..uncertainty import UncertaintyRegion

__all__ = [
    "RobustEqualiser",
    "equaliser_error",
    "nominal_equaliser",
    "robust_equaliser",
    "wiener_normal_equations",
]


def _basis(omega: np.ndarray, n_taps: int) -> np.ndarray:
    """e(ω) = [1, e^{−jω}, …, e^{−jω(n_taps−1)}], shape (n, n_taps)."""
    return np.exp(-1j * np.outer(omega, np.arange(n_taps)))


def _checked(structure: Any, theta: Any, setting: Any, n_taps: Any) -> tuple:
    structure = check_structure(structure)
    theta = structure.check_theta(theta)
    n_taps = as_count(n_taps, "n_taps", 1)
    # error_spectrum_ratio checks the setting (and the channel's linear-fractional form).
    error_spectrum_ratio(structure, 1.0, setting, omega=np.array([0.0]))
    return structure, theta, setting, n_taps


def wiener_normal_equations(
    structure: PolynomialStructure, theta: Any, setting: DeconvolutionSetting, n_taps: int
) -> tuple[np.ndarray, np.ndarray]:
    """A(θ) and b(θ) of J(θ, κ)² = σ_u² − 2bᵀκ + κᵀAκ (module docstring).

    Parameters
    ----------
    structure : PolynomialStructure
        The channel structure.
    theta : array_like, shape (k,)
    setting : DeconvolutionSetting
    n_taps : int
        Number of filter taps (≥ 1).

    Returns
    -------
    A : numpy.ndarray, shape (n_taps, n_taps)
    b : numpy.ndarray, shape (n_taps,)
    """
    structure, theta, setting, n_taps = _checked(structure, theta, setting, n_taps)
    omega = setting.omega
    gain, _ = structure.freqresp(theta, omega)
    e = _basis(omega, n_taps)
    weight = setting.signal_variance * np.abs(gain) ** 2 + setting.noise_variance
    a = np.einsum("n,ni,nj->ij", weight, e.conj(), e).real / omega.size
    shift = np.exp(1j * setting.delay * omega)
    b = setting.signal_variance * (shift[:, None] * gain[:, None] * e).real.mean(axis=0)
    return 0.5 * (a + a.T), b


def nominal_equaliser(
    structure: PolynomialStructure, theta: Any, setting: DeconvolutionSetting, n_taps: int
) -> Equaliser:
    """The Wiener (minimum error variance) FIR filter of the channel G(θ), κ = A⁻¹b.

    The certainty-equivalence filter of the identified model θ̂; its error on the
    true channel is J(θ₀, κ(θ̂)).

    Parameters
    ----------
    structure : PolynomialStructure
    theta : array_like, shape (k,)
    setting : DeconvolutionSetting
    n_taps : int

    Returns
    -------
    Equaliser
    """
    a, b = wiener_normal_equations(structure, theta, setting, n_taps)
    return Equaliser(np.linalg.solve(a, b), setting.delay)


@dataclass(frozen=True)
class RobustEqualiser:
    """The filter minimising the frequency-wise worst-case H2 bound over D (J.13).

    Attributes
    ----------
    equaliser : Equaliser
    bound : float
        The SDP's optimal bound sqrt(mean ζ) on the setting's grid.
    check : float
        The same bound recomputed by :func:`~casadi_oed.h2_worst_case` (exact path).
    solver : str
        The cvxpy solver that solved the SDP.
    """

    equaliser: Equaliser
    bound: float
    check: float
    solver: str

    @property
    def check_gap(self) -> float:
        """|bound − check| / check: the a-posteriori agreement of the two paths."""
        return abs(self.bound - self.check) / self.check


def _frequency_lmis(white: Any, e: np.ndarray, setting: DeconvolutionSetting, taps: Any) -> tuple:
    """The per-frequency LMIs and the SOC of the module docstring, for taps κ."""
    n, k1 = white.denominator.shape
    ball = np.diag(np.r_[np.ones(k1 - 1), -1.0])
    zeta, zeta_g, tau = cp.Variable(n), cp.Variable(n), cp.Variable(n, nonneg=True)
    constraints = []
    sigma_u = np.sqrt(setting.signal_variance)
    for i in range(n):
        d = white.denominator[i]
        plant = white.plant[i]
        shift = np.exp(-1j * setting.delay * white.omega[i])
        fixed = np.stack([(shift * d).real, (shift * d).imag])  # (2, k+1)
        slope = np.einsum("m,j->jm", e[i], plant)  # K(κ) [Z_N, 0] x̃'s row = slope @ κ
        moving = np.concatenate([slope.real, slope.imag], axis=0)  # (2(k+1), n_taps)
        rows = fixed - cp.reshape(moving @ taps, (2, k1), order="C")
        outer = np.outer(d.conj(), d).real
        block = cp.bmat(
            [
                [zeta_g[i] * outer + tau[i] * ball, sigma_u * rows.T],
                [sigma_u * rows, np.eye(2)],
            ]
        )
        constraints.append(0.5 * (block + block.T) >> 0)
    gain = np.concatenate([e.real, e.imag], axis=0) @ taps
    power = cp.square(gain[:n]) + cp.square(gain[n:])
    constraints.append(zeta >= zeta_g + setting.noise_variance * power)
    return zeta, constraints


@dataclass(frozen=True)
class _White:
    omega: np.ndarray
    denominator: np.ndarray
    plant: np.ndarray


def _whitened_rows(region: UncertaintyRegion, setting: DeconvolutionSetting) -> _White:
    """b x̃ and [Z_N, 0] x̃'s rows in whitened coordinates, scaled by |b| per ω."""
    U, structure = check_region(region)
    omega = setting.omega
    plant_rows, den_rows = structure.plant_fraction(omega)
    ones = np.ones((omega.size, 1))
    transform = U.whitening().transform
    b = np.concatenate([den_rows, ones], axis=1) @ transform
    plant = np.concatenate([plant_rows, 0.0 * ones], axis=1) @ transform
    # The ratio is invariant to a common scale of its rows: unit-norm b per frequency.
    scale = np.linalg.norm(b, axis=1)[:, None]
    return _White(omega, b / scale, plant / scale)


def _solve(problem: cp.Problem) -> str:
    statuses = []
    for solver, options in (("CLARABEL", {}), ("SCS", {"eps": 1e-9, "max_iters": 100_000})):
        try:
            problem.solve(solver=solver, **options)
        except cp.error.SolverError as error:
            statuses.append(f"{solver}: {error}")
            continue
        if problem.status == cp.OPTIMAL:
            return solver
        statuses.append(f"{solver}: {problem.status}")
    raise SolverError(
        "the robust equaliser SDP was not solved: " + "; ".join(statuses),
        solver="CLARABEL+SCS",
        status=str(problem.status),
    )


def robust_equaliser(
    region: UncertaintyRegion, setting: DeconvolutionSetting, n_taps: int
) -> RobustEqualiser:
    """The FIR filter minimising the worst-case H2 bound (∗) over D (J.13, (6.14)–(6.17)).

    Parameters
    ----------
    region : UncertaintyRegion
        D: the ellipsoid U (6.8) and the channel structure.
    setting : DeconvolutionSetting
        Delay, variances and the grid the bound is minimised on (one LMI of size
        k + 3 per grid frequency: 32 to 128 points are typical; evaluate the result
        on a finer grid with :func:`~casadi_oed.h2_worst_case`).
    n_taps : int
        Number of filter taps (≥ 1).

    Returns
    -------
    RobustEqualiser
        With the SDP's bound and its a-posteriori check.

    Raises
    ------
    SolverError
        If neither Clarabel nor SCS solves the SDP, or if the a-posteriori check
        differs from the SDP's bound by more than 1e-4 (relative).
    """
    U, structure = check_region(region)
    _checked(structure, U.center, setting, n_taps)
    white = _whitened_rows(region, setting)
    e = _basis(white.omega, n_taps)
    taps = cp.Variable(n_taps)
    zeta, constraints = _frequency_lmis(white, e, setting, taps)
    problem = cp.Problem(cp.Minimize(cp.sum(zeta) / white.omega.size), constraints)
    solver = _solve(problem)
    equaliser = Equaliser(np.asarray(taps.value, dtype=float), setting.delay)
    bound = float(np.sqrt(max(problem.value, 0.0)))
    check = h2_worst_case(region, equaliser, setting).bound
    if abs(bound - check) > 1e-4 * check:
        raise SolverError(
            f"the robust equaliser's SDP bound {bound:.8g} does not match its a-posteriori "
            f"worst case {check:.8g} over U",
            solver=solver,
            status="inaccurate",
        )
    return RobustEqualiser(equaliser, bound, check, solver)


def equaliser_error(
    structure: PolynomialStructure, theta: Any, taps: Any, setting: DeconvolutionSetting
) -> float:
    """J(θ, κ)² = σ_u² − 2bᵀκ + κᵀAκ: the error variance of the taps κ on the channel θ.

    Parameters
    ----------
    structure : PolynomialStructure
    theta : array_like, shape (k,)
    taps : array_like, shape (n_taps,)
    setting : DeconvolutionSetting
    """
    taps = as_float_array(taps, "taps")
    a, b = wiener_normal_equations(structure, theta, setting, taps.size)
    return float(setting.signal_variance - 2 * b @ taps + taps @ a @ taps)
