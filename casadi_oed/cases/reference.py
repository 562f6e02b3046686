"""Reference problems with known answers (cases C2–C5 of ``docs/cases.rst``).

Each case is a frozen dataclass holding the numbers of the project's reference
case list *exactly as tabulated there*, so that tests in every module quote the
same numbers and the same case name. The cases were computed independently of
this toolbox (closed forms, or an independent solver checked by brute force);
``tests/casadi_oed/test_cases.py`` recomputes the ones that have a cheap closed form.

Case C1, the Landau benchmark, lives in :mod:`casadi_oed.cases.landau` with its
identification controller. Library modules never import this package: it is
data for tests, examples, benchmarks and the demo (an import-linter contract).

Conventions (docs/conventions.rst)
----------------------------------
- Discrete time, frequencies ω in rad/sample on [0, π].
- Polynomials in z⁻¹, ascending: ``(1, a1, a2)`` is 1 + a1 z⁻¹ + a2 z⁻².
- ``b`` starts after the ``nk`` delays: B(z⁻¹) = z^-nk (b0 + b1 z⁻¹ + ...), so
  B0 = z⁻³(0.10276 + 0.18123 z⁻¹) is ``b=(0.10276, 0.18123), nk=3``.
- θ stacks the free coefficients polynomial by polynomial (ARX [a; b], OE [b; f],
  FIR [b]); monic polynomials contribute no leading 1.
- Closed loop u = r − C_id y, S = 1/(1 + C_id G), T = C_id G/(1 + C_id G).
- Controllers and models are ``control.TransferFunction`` objects with ``dt=True``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from ..polynomials import transfer_function

__all__ = [
    "ApplicationConstraintCase",
    "LeastCostlyCase",
    "MPCInformationCase",
    "WorstCaseCase",
    "case_c2",
    "case_c3",
    "case_c4",
    "case_c5",
]


# ---------------------------------------------------------------------------
# The cases as data
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class WorstCaseCase:
    """Case C2: worst-case |T| over a prediction-error ellipsoid (Bombois (2013) §6.3.1).

    OE plant G0 = b1 z⁻¹/(1 + f1 z⁻¹), H = 1, identified in open loop with a
    unit-variance white input; the ellipsoid is centred at θ0 with
    P⁻¹ = N·I_F, and T = G C/(1 + G C) with C = 1.

    Attributes
    ----------
    name : str
        ``"C2"``.
    b, f : tuple of float
        B (after ``nk`` delays) and the monic F of G0, z⁻¹ ascending.
    nk : int
        Input delay (1).
    theta0 : tuple of float
        θ0 = [b1, f1] (OE order [b; f]).
    noise_variance : float
        λ = σ_e².
    n_samples : int
        N, the number of samples of the experiment.
    input_variance : float
        Variance of the white identification input.
    controller_gain : float
        The static controller C entering T only.
    alpha : float
        Confidence level of the ellipsoid.
    chi2_quantile : float
        χ²_α(2) as given in docs/cases.rst.
    information_per_sample : tuple of tuple of float
        The per-sample information matrix I_F = (1/λ) E[ψψᵀ], ψ = ∂ŷ/∂θ.
    omega : tuple of float
        Frequencies of the table, rad/sample.
    nominal : tuple of float
        |T(θ0)| at ``omega``.
    worst_case : tuple of float
        max over the ellipsoid of |T(θ)| at ``omega``.
    """

    name: str
    b: tuple[float, ...]
    f: tuple[float, ...]
    nk: int
    theta0: tuple[float, ...]
    noise_variance: float
    n_samples: int
    input_variance: float
    controller_gain: float
    alpha: float
    chi2_quantile: float
    information_per_sample: tuple[tuple[float, ...], ...]
    omega: tuple[float, ...]
    nominal: tuple[float, ...]
    worst_case: tuple[float, ...]

    @property
    def inverse_covariance(self) -> np.ndarray:
        """P⁻¹ = N·I_F, the information of the whole experiment."""
        return self.n_samples * np.array(self.information_per_sample, dtype=float)

    def transfer_function(self) -> control.TransferFunction:
        """G0 = B/F as a ``control.TransferFunction`` (``dt=True``)."""
        return transfer_function(self.b, self.f, self.nk)

    def controller(self) -> control.TransferFunction:
        """The static controller C = 1 as a ``control.TransferFunction``."""
        return control.tf([self.controller_gain], [1.0], True)


@dataclass(frozen=True)
class LeastCostlyCase:
    """Case C3: least costly open-loop input for the plant of case C2.

    Minimise the input power subject to worst-case |T(θ)| ≤ 1.05·|T(θ0)| at each
    ω of ``numpy.linspace(1e-3, π, 40)``, the ellipsoid being centred at
    θ_init = θ0 with confidence α; the input spectrum is MA with M lags (M = 1 is
    white noise). docs/cases.rst says "same plant as C2": N, λ and C = 1 are those
    of case C2 (with them the white-noise power is reproduced by brute force in
    ``tests/test_cases.py``).

    Attributes
    ----------
    name : str
        ``"C3"``.
    b, f, nk, theta0, noise_variance, n_samples, controller_gain, alpha
        As in :class:`WorstCaseCase`.
    relative_bound : float
        The allowed ratio worst-case |T| / |T(θ0)| (1.05).
    omega : tuple of float
        The 40 constraint frequencies, ``numpy.linspace(1e-3, π, 40)``.
    lags : tuple of int
        Numbers M of MA lags of the input spectrum in the table.
    min_power : tuple of float
        Minimum input power for each M of ``lags``.
    equality_lags : int
        The M whose design meets the bound with equality.
    equality_ratio : float
        The ratio reached at the active frequency for that design (1.0500).
    """

    name: str
    b: tuple[float, ...]
    f: tuple[float, ...]
    nk: int
    theta0: tuple[float, ...]
    noise_variance: float
    n_samples: int
    controller_gain: float
    alpha: float
    relative_bound: float
    omega: tuple[float, ...]
    lags: tuple[int, ...]
    min_power: tuple[float, ...]
    equality_lags: int
    equality_ratio: float

    def transfer_function(self) -> control.TransferFunction:
        """G0 = B/F as a ``control.TransferFunction`` (``dt=True``)."""
        return transfer_function(self.b, self.f, self.nk)


@dataclass(frozen=True)
class ApplicationConstraintCase:
    """Case C4: application (Taylor) constraint with a closed-form answer.

    FIR y = θ1 u(t−1) + θ2 u(t−2) + e. Constraint N·I_F ⪰ (γ χ²_α(2)/2)·V'' with
    V'' = [[1, ρ], [ρ, 1]]: **MOOSE2 convention, γ multiplying** (not Bombois (2013)'s
    χ²/(2γ) of docs/conventions.rst). The minimum input power is ``min_power`` for every
    |ρ| ≤ cos(π/(M+1)) (M lags of an MA input spectrum); white noise needs
    ``min_power·(1 + |ρ|)``; with V'' = diag(0, 1) white noise is optimal.

    Attributes
    ----------
    name : str
        ``"C4"``.
    b : tuple of float
        θ0 as the FIR b polynomial after ``nk`` = 1 delay.
    nk : int
        Input delay (1).
    theta0 : tuple of float
        θ0 = [10, −9].
    noise_variance : float
        λ.
    n_samples : int
        N.
    alpha : float
        Confidence level.
    gamma : float
        γ of the MOOSE2 convention.
    convention : str
        ``"MOOSE2"``.
    min_power : float
        Minimum input power when |ρ| ≤ cos(π/(M+1)).
    white_noise_rho : tuple of float
        ρ values tabulated for white noise.
    white_noise_power : tuple of float
        The white-noise power for each ρ of ``white_noise_rho``.
    diagonal_hessian : tuple of tuple of float
        The second V'' of the case, diag(0, 1).
    diagonal_min_power : float
        Minimum power (attained by white noise) for ``diagonal_hessian``.
    """

    name: str
    b: tuple[float, ...]
    nk: int
    theta0: tuple[float, ...]
    noise_variance: float
    n_samples: int
    alpha: float
    gamma: float
    convention: str
    min_power: float
    white_noise_rho: tuple[float, ...]
    white_noise_power: tuple[float, ...]
    diagonal_hessian: tuple[tuple[float, ...], ...]
    diagonal_min_power: float

    @staticmethod
    def hessian(rho: float) -> np.ndarray:
        """V'' = [[1, ρ], [ρ, 1]] of the case."""
        return np.array([[1.0, rho], [rho, 1.0]])

    @staticmethod
    def rho_limit(lags: int) -> float:
        """cos(π/(M+1)): largest |ρ| for which M lags reach ``min_power``."""
        return math.cos(math.pi / (lags + 1))


@dataclass(frozen=True)
class MPCInformationCase:
    """Case C5: MPC with an information (application) requirement.

    First-order OE in state space x(t+1) = a x(t) + u(t), y = c x(t) + e(t),
    θ0 = [c, a] = [0.6, 0.9] **in that order, as given by docs/cases.rst** (the OE
    polynomial form is ``b = (c,)``, ``f = (1, −a)``, ``nk = 1``, whose OE θ
    would be [0.6, −0.9]). Tracking cost Σ(y − ref)², |u| ≤ 1, |y| ≤ 1;
    application requirement N·I_F ⪰ γ χ²_α(2)/2 · V''_app (MOOSE2 convention as
    case C4). A closed-loop run must end with the identified ellipsoid inside
    the application set while the constraints hold.

    Attributes
    ----------
    name : str
        ``"C5"``.
    state_pole : float
        a.
    output_gain : float
        c.
    theta0 : tuple of float
        [c, a].
    noise_variance : float
        λ.
    prediction_horizon, control_horizon : int
        MPC horizons.
    input_bound, output_bound : float
        |u| ≤ input_bound, |y| ≤ output_bound.
    application_samples : int
        Length of the application cost horizon (10).
    reference : tuple of float
        docs/cases.rst's reference: +1 for 3 samples, then −1 for 4. docs/cases.rst
        does not say what the remaining 3 of the 10 samples are; this is the
        pattern exactly as given.
    gamma : float
        γ of the MOOSE2 convention.
    alpha : float
        Confidence level.
    convention : str
        ``"MOOSE2"``.
    """

    name: str
    state_pole: float
    output_gain: float
    theta0: tuple[float, ...]
    noise_variance: float
    prediction_horizon: int
    control_horizon: int
    input_bound: float
    output_bound: float
    application_samples: int
    reference: tuple[float, ...]
    gamma: float
    alpha: float
    convention: str

    @property
    def b(self) -> tuple[float, ...]:
        """B of the equivalent OE model (after ``nk`` = 1 delay): (c,)."""
        return (self.output_gain,)

    @property
    def f(self) -> tuple[float, ...]:
        """F of the equivalent OE model: (1, −a)."""
        return (1.0, -self.state_pole)

    @property
    def nk(self) -> int:
        """Input delay of the equivalent OE model (1)."""
        return 1

    def transfer_function(self) -> control.TransferFunction:
        """G0 = c z⁻¹/(1 − a z⁻¹) as a ``control.TransferFunction``."""
        return transfer_function(self.b, self.f, self.nk)


def case_c2() -> WorstCaseCase:
    """Case C2, worst-case |T| over a PE ellipsoid, with the numbers of docs/cases.rst.

    Returns
    -------
    WorstCaseCase
        G0 = 0.36 z⁻¹/(1 − 0.7 z⁻¹), λ = 0.1, N = 500, α = 0.95, the per-sample
        I_F and the table of |T(θ0)| and worst-case |T| at ω = 0.05, 0.3, 1, 2, 3
        (source: ``docs/cases.rst``, case C2, Bombois (2013) §6.3.1).
    """
    return WorstCaseCase(
        name="C2",
        b=(0.36,),
        f=(1.0, -0.7),
        nk=1,
        theta0=(0.36, -0.7),
        noise_variance=0.1,
        n_samples=500,
        input_variance=1.0,
        controller_gain=1.0,
        alpha=0.95,
        chi2_quantile=5.991465,
        information_per_sample=((19.60784, -9.68858), (-9.68858, 14.55730)),
        omega=(0.05, 0.3, 1.0, 2.0, 3.0),
        nominal=(0.544923, 0.527379, 0.416193, 0.304410, 0.269167),
        worst_case=(0.569714, 0.549580, 0.444709, 0.339328, 0.303688),
    )


def case_c3() -> LeastCostlyCase:
    """Case C3, least costly open-loop input, with the numbers of docs/cases.rst.

    Returns
    -------
    LeastCostlyCase
        The plant of case C2, bound 1.05·|T(θ0)| on ``linspace(1e-3, π, 40)``,
        and the minimum powers 6.27387, 4.34174, 3.32058, 2.66646 for
        M = 1, 2, 5, 10 (source: ``docs/cases.rst``, case C3).
    """
    c2 = case_c2()
    return LeastCostlyCase(
        name="C3",
        b=c2.b,
        f=c2.f,
        nk=c2.nk,
        theta0=c2.theta0,
        noise_variance=c2.noise_variance,
        n_samples=c2.n_samples,
        controller_gain=c2.controller_gain,
        alpha=0.95,
        relative_bound=1.05,
        omega=tuple(float(w) for w in np.linspace(1e-3, np.pi, 40)),
        lags=(1, 2, 5, 10),
        min_power=(6.27387, 4.34174, 3.32058, 2.66646),
        equality_lags=10,
        equality_ratio=1.0500,
    )


def case_c4() -> ApplicationConstraintCase:
    """Case C4, application (Taylor) constraint in closed form, numbers of docs/cases.rst.

    Returns
    -------
    ApplicationConstraintCase
        FIR θ0 = [10, −9], λ = 1, N = 500, α = 0.95, γ = 100 (MOOSE2
        convention), minimum power 0.599146, white-noise powers 0.89872 (ρ = 0.5)
        and 1.13838 (ρ = −0.9) (source: ``docs/cases.rst``, case C4).
    """
    return ApplicationConstraintCase(
        name="C4",
        b=(10.0, -9.0),
        nk=1,
        theta0=(10.0, -9.0),
        noise_variance=1.0,
        n_samples=500,
        alpha=0.95,
        gamma=100.0,
        convention="MOOSE2",
        min_power=0.599146,
        white_noise_rho=(0.5, -0.9),
        white_noise_power=(0.89872, 1.13838),
        diagonal_hessian=((0.0, 0.0), (0.0, 1.0)),
        diagonal_min_power=0.599146,
    )


def case_c5() -> MPCInformationCase:
    """Case C5, MPC with an information requirement, with the numbers of docs/cases.rst.

    Returns
    -------
    MPCInformationCase
        x(t+1) = 0.9 x + u, y = 0.6 x + e, θ0 = [0.6, 0.9], λ = 1, horizons 5,
        |u| ≤ 1, |y| ≤ 1, application horizon 10 with reference +1 (3 samples)
        then −1 (4 samples), γ = 200, α = 0.99, MOOSE2 convention (source:
        ``docs/cases.rst``, case C5).
    """
    return MPCInformationCase(
        name="C5",
        state_pole=0.9,
        output_gain=0.6,
        theta0=(0.6, 0.9),
        noise_variance=1.0,
        prediction_horizon=5,
        control_horizon=5,
        input_bound=1.0,
        output_bound=1.0,
        application_samples=10,
        reference=(1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -1.0),
        gamma=200.0,
        alpha=0.99,
        convention="MOOSE2",
    )
