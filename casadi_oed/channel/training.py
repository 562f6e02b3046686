"""Optimal training sequences for a telecommunication channel (Bombois (2013) chapter 12).

A training sequence u(t), t = 1 … N, of power p is sent through the channel; the
receiver identifies G(z, θ̂) from it (output error, y = G₀ u + v) and equalises the
data that follow with the certainty-equivalence Wiener filter κ(θ̂)
(:func:`~casadi_oed.channel.nominal_equaliser`). The equalisation cost of the
estimation error is the application cost of Bombois (2013) (9.8) (J.22's
application-oriented training design):

    V(θ̂) = J(θ₀, κ(θ̂))² − J(θ₀, κ(θ₀))² = (κ(θ̂) − κ₀)ᵀ A(θ₀) (κ(θ̂) − κ₀)

(exact: κ₀ minimises the quadratic J(θ₀, ·)², so the cross term vanishes), with
Hessian V'' = 2 Jκᵀ A(θ₀) Jκ, Jκ = ∂κ/∂θ = A⁻¹(∂b/∂θ − ∂A/∂θ κ₀) at θ₀
(:func:`equalisation_hessian`). Since θ̂ ~ N(θ₀, P_θ) asymptotically
(Bombois (2013) §6.1), the expected degradation is, to second order,

    E V(θ̂) ≈ ½ tr(V'' P_θ),   P_θ⁻¹ = (N/σ_v²) (1/2π)∫ Λ_G Λ_G^* Φ_u dω     (6.6)

(open loop, H = 1). P_θ⁻¹ is affine in the MA coefficients c of Φ_u
(:class:`~casadi_oed.MASpectrum`, the autocorrelation of u at lags 0 … M−1), so

    min_c tr(X)  s.t.  [[X, Wᵀ], [W, P_θ⁻¹(c)]] ⪰ 0,  Φ_u(c) ≥ 0,  power(c) ≤ p,

W = (V''/2)^{1/2}, is an SDP (cvxpy + Clarabel): the training spectrum of least
expected degradation at power p, to be compared with white noise of the same
power (P_θ⁻¹ = (N p/σ_v²) I for an FIR channel). :func:`degradation_trial` is one
Monte Carlo run of either, for :func:`~casadi_oed.montecarlo.run_monte_carlo`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import as_float_array, check_fields, count, known_fields, number, optional
from ..design.solvers import nonnegative_solution
from ..errors import InputError, InputTypeError, SolverError
from ..experiment import Plant, simulate
from ..identification import identify
from ..robustness.h2 import DeconvolutionSetting
from ..spectra import MASpectrum
from ..structures import PolynomialStructure
from .equalisers import _basis, _checked, nominal_equaliser, wiener_normal_equations

__all__ = [
    "TrainingDesign",
    "TrainingSetting",
    "degradation_trial",
    "design_training_sequence",
    "equalisation_degradation",
    "equalisation_hessian",
]


@known_fields
@dataclass(frozen=True)
class TrainingSetting:
    """The training experiment: its length, its power and the size of its spectrum.

    Parameters
    ----------
    n_samples : int
        N ≥ 1, the length of the training sequence.
    power : float
        p > 0, the power (1/2π)∫Φ_u of the training sequence.
    n_lags : int or None
        M ≥ 1, the number of MA coefficients of Φ_u (autocorrelation lags
        0 … M−1); default the number of channel parameters k, which for an FIR
        channel already spans every achievable P_θ⁻¹.
    """

    n_samples: int = 100
    power: float = 1.0
    n_lags: int | None = None

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "n_samples": count(1),
                "power": number(lower=0.0, lower_open=True),
                "n_lags": optional(count(1)),
            },
        )


def _check_output_error(structure: PolynomialStructure, caller: str) -> None:
    """The training model y = G u + v with white v: H = 1 (FIR or OE structures).

    Raises
    ------
    InputError
        If the structure has a noise model (na, nc or nd > 0).
    """
    if structure.na or structure.nc or structure.nd:
        raise InputError(
            f"{caller} needs an output-error channel model (FIR or OE: na = nc = nd = 0, "
            f"white receiver noise), got {structure!r}"
        )


def equalisation_hessian(
    structure: PolynomialStructure, theta: Any, setting: DeconvolutionSetting, n_taps: int
) -> np.ndarray:
    """V'' = 2 Jκᵀ A(θ) Jκ, the Hessian of the equalisation cost V at θ (9.8).

    Parameters
    ----------
    structure : PolynomialStructure
    theta : array_like, shape (k,)
        θ₀ (in a design: the initial estimate).
    setting : DeconvolutionSetting
    n_taps : int

    Returns
    -------
    numpy.ndarray, shape (k, k)
    """
    structure, theta, setting, n_taps = _checked(structure, theta, setting, n_taps)
    omega = setting.omega
    a, b = wiener_normal_equations(structure, theta, setting, n_taps)
    taps = np.linalg.solve(a, b)
    gain, _ = structure.freqresp(theta, omega)
    slope, _ = structure.gradients(theta, omega)  # Λ_G, (n, k)
    e = _basis(omega, n_taps)
    outer = np.einsum("ni,nj->nij", e.conj(), e).real
    d_weight = 2 * setting.signal_variance * (gain.conj()[:, None] * slope).real  # (n, k)
    d_a = np.einsum("nl,nij->lij", d_weight, outer) / omega.size
    shift = np.exp(1j * setting.delay * omega)
    d_b = setting.signal_variance * np.einsum("n,nl,ni->li", shift, slope, e).real / omega.size
    jacobian = np.linalg.solve(a, (d_b - d_a @ taps).T)  # (n_taps, k)
    hessian = 2 * jacobian.T @ a @ jacobian
    return 0.5 * (hessian + hessian.T)


def equalisation_degradation(
    structure: PolynomialStructure,
    theta_true: Any,
    theta_hat: Any,
    setting: DeconvolutionSetting,
    n_taps: int,
) -> float:
    """V(θ̂) = J(θ₀, κ(θ̂))² − J(θ₀, κ(θ₀))² ≥ 0: the extra error variance of the
    Wiener filter of θ̂ on the true channel θ₀ (exact, no Taylor expansion).

    Parameters
    ----------
    structure : PolynomialStructure
    theta_true, theta_hat : array_like, shape (k,)
    setting : DeconvolutionSetting
    n_taps : int
    """
    a, b = wiener_normal_equations(structure, theta_true, setting, n_taps)
    designed = nominal_equaliser(structure, theta_hat, setting, n_taps).taps
    # κ₀ = A⁻¹b minimises the quadratic J(θ₀, ·)²: the cross term vanishes.
    offset = designed - np.linalg.solve(a, b)
    return float(offset @ a @ offset)


@dataclass(frozen=True)
class TrainingDesign:
    """The training spectrum of least expected equalisation degradation at power p.

    Attributes
    ----------
    structure : PolynomialStructure
    theta : numpy.ndarray, shape (k,)
        The channel the design was made for.
    setting : DeconvolutionSetting
    n_taps : int
    training : TrainingSetting
    spectrum : MASpectrum
    coefficients : numpy.ndarray, shape (M,)
        The designed MA coefficients (power units).
    information : numpy.ndarray, shape (k, k)
        P_θ⁻¹ of the designed sequence (6.6).
    hessian : numpy.ndarray, shape (k, k)
        V''.
    expected_degradation : float
        ½ tr(V'' P_θ).
    white_expected_degradation : float
        ½ tr(V'' P_θ) of white noise of the same power.
    """

    structure: PolynomialStructure
    theta: np.ndarray
    setting: DeconvolutionSetting
    n_taps: int
    training: TrainingSetting
    spectrum: MASpectrum
    coefficients: np.ndarray
    information: np.ndarray
    hessian: np.ndarray
    expected_degradation: float
    white_expected_degradation: float

    @property
    def white_coefficients(self) -> np.ndarray:
        """The MA coefficients of white noise of the same power."""
        out = np.zeros(self.spectrum.n_coefficients)
        out[0] = self.training.power
        return out

    @property
    def gain(self) -> float:
        """white / designed expected degradation (> 1: the design helps)."""
        return self.white_expected_degradation / self.expected_degradation

    def spectrum_values(self, omega: Any) -> np.ndarray:
        """Φ_u(ω) of the designed sequence."""
        return self.spectrum.values(self.coefficients, omega)

    def realize(self, rng: np.random.Generator | int | None = None) -> np.ndarray:
        """A training sequence of N samples with the designed spectrum (filtered noise)."""
        return self.spectrum.realize(self.coefficients, self.training.n_samples, rng)


def _information_basis(
    structure: PolynomialStructure, theta: np.ndarray, spectrum: MASpectrum
) -> np.ndarray:
    """B_m = (1/2π)∫ Re(Λ_G Λ_G^*) b_m dω, so that P_θ⁻¹ = (N/σ_v²) Σ c_m B_m (6.6)."""

    def integrand(omega: np.ndarray) -> np.ndarray:
        slope, _ = structure.gradients(theta, omega)
        return np.einsum("ni,nj->nij", slope.conj(), slope).real

    basis = spectrum.linear_map(integrand)
    return 0.5 * (basis + np.swapaxes(basis, 1, 2))


def _half_trace(hessian: np.ndarray, information: np.ndarray) -> float:
    return float(0.5 * np.trace(np.linalg.solve(information, hessian)))


def _solve_training(basis: np.ndarray, root: np.ndarray, spectrum: MASpectrum) -> np.ndarray:
    """min tr X s.t. [[X, Ŵᵀ], [Ŵ, Σ ĉ_m B_m]] ⪰ 0, power(ĉ) ≤ 1 (normalised units)."""
    k = root.shape[0]
    unit = cp.Variable(spectrum.n_coefficients)
    slack = cp.Variable((k, k), symmetric=True)
    information = sum(unit[m] * basis[m] for m in range(spectrum.n_coefficients))
    block = cp.bmat([[slack, root.T], [root, information]])
    power = spectrum.linear_map(lambda omega: np.ones_like(omega))
    constraints = [0.5 * (block + block.T) >> 0, power @ unit <= 1.0]
    constraints += spectrum.positivity(unit)
    problem = cp.Problem(cp.Minimize(cp.trace(slack)), constraints)
    statuses = []
    for solver in ("CLARABEL", "SCS"):
        try:
            problem.solve(solver=solver)
        except cp.error.SolverError as error:
            statuses.append(f"{solver}: {error}")
            continue
        if problem.status == cp.OPTIMAL:
            return nonnegative_solution(spectrum, unit.value, solver)[0]
        statuses.append(f"{solver}: {problem.status}")
    raise SolverError(
        "the training-sequence SDP was not solved: " + "; ".join(statuses),
        solver="CLARABEL+SCS",
        status=str(problem.status),
    )


def design_training_sequence(
    structure: PolynomialStructure,
    theta: Any,
    setting: DeconvolutionSetting,
    n_taps: int,
    training: TrainingSetting | None = None,
) -> TrainingDesign:
    """The training spectrum minimising the expected equalisation degradation ½ tr(V''P_θ).

    See the module docstring for the SDP; (6.6) gives P_θ⁻¹, (9.8) the cost V.

    Parameters
    ----------
    structure : PolynomialStructure
        The channel structure (FIR or OE; the training is identified in open loop).
    theta : array_like, shape (k,)
        The channel the design is made for (θ₀, or an initial estimate).
    setting : DeconvolutionSetting
        The equalisation problem (its noise variance is also the training's).
    n_taps : int
        Taps of the Wiener filter that will be designed from θ̂.
    training : TrainingSetting, optional
        N, the power p and the number of MA lags (default ``TrainingSetting()``).

    Returns
    -------
    TrainingDesign

    Raises
    ------
    SolverError
        If the SDP fails, or if ½ tr(V''P_θ) recomputed from the solution differs
        from the SDP's optimum by more than 1e-4 (relative).
    """
    structure, theta, setting, n_taps = _checked(structure, theta, setting, n_taps)
    _check_output_error(structure, "design_training_sequence")
    training = TrainingSetting() if training is None else training
    if not isinstance(training, TrainingSetting):
        raise InputTypeError(f"training must be a TrainingSetting, got {type(training).__name__}")
    spectrum = MASpectrum(structure.n_params if training.n_lags is None else training.n_lags)
    hessian = equalisation_hessian(structure, theta, setting, n_taps)
    basis = _information_basis(structure, theta, spectrum)
    values, vectors = np.linalg.eigh(hessian / 2)
    root = (vectors * np.sqrt(np.clip(values, 0.0, None))) @ vectors.T
    scale = max(float(np.linalg.norm(root, 2)), np.finfo(float).tiny)
    unit = _solve_training(basis, root / scale, spectrum)
    alpha = training.n_samples * training.power / setting.noise_variance
    information = alpha * np.einsum("m,mij->ij", unit, basis)
    white = np.zeros(spectrum.n_coefficients)
    white[0] = 1.0 / spectrum.linear_map(lambda omega: np.ones_like(omega))[0]
    expected = _half_trace(hessian, information)
    white_expected = _half_trace(hessian, alpha * np.einsum("m,mij->ij", white, basis))
    if expected > white_expected * (1 + 1e-6):
        raise SolverError(
            f"the designed training ({expected:.6g}) is worse than white noise "
            f"({white_expected:.6g}) of the same power, which is feasible",
            solver="CLARABEL",
            status="inaccurate",
        )
    return TrainingDesign(
        structure, theta, setting, n_taps, training, spectrum, training.power * unit,
        information, hessian, expected, white_expected,
    )  # fmt: skip


def degradation_trial(
    rng: np.random.Generator, index: int, *, design: Any, coefficients: Any = None
) -> dict[str, Any]:
    """One Monte Carlo run: train, identify θ̂ (6.4), equalise with κ(θ̂), score V(θ̂).

    The sequence is ``design.spectrum.realize(coefficients, N, rng)`` (filtered
    white noise; ``coefficients`` default the design's, pass
    ``design.white_coefficients`` for white noise of the same power), the data
    y = G(θ₀) u + v with θ₀ = ``design.theta`` and σ_v² of the setting.

    Parameters
    ----------
    rng : numpy.random.Generator
    index : int
        The run index (unused; the signature of
        :func:`~casadi_oed.montecarlo.run_monte_carlo`).
    design : TrainingDesign or LeastCostlyTraining
        What to train with and for (the spectrum family, N, θ₀, the setting).
    coefficients : array_like, optional

    Returns
    -------
    dict
        ``degradation`` (V(θ̂)), ``theta_hat`` and ``power`` (the sample power of u).
    """
    coefficients = (
        design.coefficients
        if coefficients is None
        else as_float_array(coefficients, "coefficients")
    )
    u = design.spectrum.realize(coefficients, design.training.n_samples, rng)
    plant = Plant(design.structure, design.theta, design.setting.noise_variance)
    estimate = identify(design.structure, simulate(plant, u, rng=rng))
    degradation = equalisation_degradation(
        design.structure, design.theta, estimate.theta, design.setting, design.n_taps
    )
    return {"degradation": degradation, "theta_hat": estimate.theta, "power": float(np.mean(u**2))}
