"""Reference case C5 of ``docs/cases.rst`` as a ready-to-run MPC problem.

C5: x(t+1) = 0.9 x + u, y = 0.6 x + e, λ = 1; tracking cost Σ (y − ref)²,
prediction and control horizons 5, |u| ≤ 1, |y| ≤ 1 (soft); application cost
over 10 samples, γ = 200, α = 0.99 in the MOOSE2 convention
N·I_F ⪰ γ χ²_α(2)/2 · V''_app.

Choices this module makes and documents (docs/cases.rst leaves them open):

* **θ order.** docs/cases.rst's θ0 = [c, a] = [0.6, 0.9]; in casadi_oed's OE(1, 1, 1)
  order [b1, f1] this is θ0 = [0.6, −0.9] (G0 = 0.6 z⁻¹/(1 − 0.9 z⁻¹)), the
  order used here.
* **Application reference.** docs/cases.rst gives +1 for 3 samples then −1 for 4,
  i.e. 7 of the 10 samples; the remaining 3 hold the last value (−1), and the
  MPC's preview beyond sample 10 holds −1 too.
* **Application cost.** V(θ) = (1/10) Σ_{t=1}^{10} (y_t(θ) − y_t(θ0))² with y_t(θ)
  the noise-free output of G0 under the C5 MPC designed with the model θ
  (:class:`mpc.application.ApplicationCost`); V'' = (2/10) JᵀJ by central
  differences (h = 10⁻⁴ relative), which gives
  V'' ≈ [[3.4468, −2.4934], [−2.4934, 6.3054]] (4 digits agree for h = 10⁻³…10⁻⁵).
* **Identification window.** During identification the loop regulates y to 0
  (reference 0: the excitation is then all the information and its cost is the
  whole tracking cost), the MPC uses θ_init = θ0 (as in the design problems of
  MOOSE2 and C.58), and the window is N = 3000 samples. With |y| ≤ 1 the
  requirement R = γ χ²_0.99(2)/2 · V'' (eigenvalues ≈ 1844 and 7138) cannot be
  met much faster: R_bb = 3175 while ψ_b² ≤ (1/0.6)² per sample when |ŷ| ≤ 1,
  so N ≥ 1143 even with the output pinned at its bound; at N = 2000 the MPC
  meets R only by leaving |y| ≤ 1 on ~8 % of the samples, at N = 3000 it
  meets R with the output inside its bounds.
* **Back-off.** The MPC targets 1.1 R. The guarantee of (7.7) is stated for
  P⁻¹ at θ0 and σ_e²; the identified P̂⁻¹ (at θ̂, with σ̂²) fluctuates by a few
  per cent around it, and with a 1 % back-off it met R in only ~60 % of Monte
  Carlo runs; with 10 % it meets R in all of them (200 runs), for 4 % more
  tracking cost.
* **Weights.** Output slack σ₁ = σ₂ = 10⁵ (a violation costs more than an
  information shortfall of one horizon's worth, weighted 10⁴), so the MPC
  stays inside |y| ≤ 1 unless it cannot.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from casadi_oed.cases import case_c5
from casadi_oed.checks import as_count, as_number, check_fields, count, known_fields, number
from casadi_oed.design.constraints import ApplicationConstraint
from casadi_oed.errors import InputTypeError
from casadi_oed.experiment import Experiment, Plant
from casadi_oed.nonlinear import PolynomialModel
from casadi_oed.structures import OE

from .application import ApplicationCost
from .controller import MPC
from .information import InformationConstraint
from .settings import InformationSettings, MPCSettings, PSDFormulation

__all__ = ["C5_WINDOW", "C5Problem", "c5_problem"]

#: Identification window of the C5 runs (see the module docstring).
C5_WINDOW = 3000


@known_fields
@dataclass(frozen=True)
class C5Problem:
    """Case C5 as objects: plant, MPC settings, application cost and requirement.

    Attributes
    ----------
    structure : casadi_oed.OE
        OE(nb=1, nf=1, nk=1).
    theta0 : numpy.ndarray
        [b1, f1] = [0.6, −0.9].
    noise_variance : float
        λ = 1.
    settings : MPCSettings
        N_p = N_c = 5, output weight 1, |u| ≤ 1, |y| ≤ 1 (soft, σ₁ = σ₂ = 10⁵).
    application_reference : numpy.ndarray, shape (10,)
        [1, 1, 1, −1, −1, −1, −1, −1, −1, −1].
    gamma, alpha : float
        200 and 0.99 (MOOSE2 convention).
    window : int
        N.
    information_settings : InformationSettings
        Cholesky formulation (the most reliable on this case), schedule pacing,
        back-off 10 % (see the module docstring).
    requirement_scale : float
        The MPC is asked for ``requirement_scale`` · R. 1 is (7.7). 4 (twice the
        ellipsoid radius) makes the *identified* ellipsoid U(θ̂) lie inside the
        application set whenever θ0 ∈ U(θ̂): ‖θ − θ0‖ ≤ ‖θ − θ̂‖ + ‖θ̂ − θ0‖ in
        the P⁻¹-norm (the same argument as ``RobustPerformanceConstraint``'s
        ``radius_factor``). The application set itself never changes.
    """

    structure: OE
    theta0: np.ndarray
    noise_variance: float
    settings: MPCSettings
    application_reference: np.ndarray
    gamma: float
    alpha: float
    window: int
    information_settings: InformationSettings = field(
        default_factory=lambda: InformationSettings(
            formulation=PSDFormulation.CHOLESKY, backoff=0.1
        )
    )
    requirement_scale: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.settings, MPCSettings):
            raise InputTypeError(
                f"settings must be MPCSettings, got {type(self.settings).__name__}"
            )
        if not isinstance(self.information_settings, InformationSettings):
            raise InputTypeError(
                "information_settings must be InformationSettings, "
                f"got {type(self.information_settings).__name__}"
            )
        check_fields(
            self,
            {
                "noise_variance": number(lower=0.0, lower_open=True),
                "gamma": number(lower=0.0, lower_open=True),
                "alpha": number(lower=0.0, upper=1.0, lower_open=True, upper_open=True),
                "window": count(1),
                "requirement_scale": number(lower=1.0),
            },
        )

    @property
    def plant(self) -> Plant:
        """The true system G0 = 0.6 z⁻¹/(1 − 0.9 z⁻¹), H0 = 1, λ = 1."""
        return Plant(self.structure, self.theta0, self.noise_variance)

    @cached_property
    def application_cost(self) -> ApplicationCost:
        """V(θ) of the module docstring."""
        return ApplicationCost(
            self.structure, self.theta0, self.settings, self.application_reference
        )

    @cached_property
    def hessian(self) -> np.ndarray:
        """V''(θ0) = (2/M) JᵀJ, J by central differences (relative step 10⁻⁴)."""
        return self.application_cost.hessian(1e-4)

    @property
    def constraint(self) -> ApplicationConstraint:
        """``ApplicationConstraint.moose2(V'', s γ, α)``: P⁻¹ ⪰ s γ χ²_α(2)/2 · V''
        (s = ``requirement_scale``)."""
        return ApplicationConstraint.moose2(
            self.hessian, self.requirement_scale * self.gamma, self.alpha
        )

    @property
    def requirement(self) -> np.ndarray:
        """R = s γ χ²_α(2)/2 · V'' (s = ``requirement_scale``)."""
        return self.constraint.requirement(self.structure.n_params)

    def application_set_contains(self, theta: np.ndarray) -> np.ndarray | bool:
        """θ in the (Taylor) application set {θ : (γ/2)(θ − θ0)ᵀ V'' (θ − θ0) ≤ 1}."""
        delta = np.atleast_2d(theta) - self.theta0
        inside = 0.5 * self.gamma * np.einsum("ij,jk,ik->i", delta, self.hessian, delta) <= 1.0
        return bool(inside[0]) if np.ndim(theta) == 1 else inside

    @property
    def experiment(self) -> Experiment:
        """The identification experiment: θ0, σ_e² and the window N."""
        return Experiment.from_plant(
            Plant(self.structure, self.theta0, self.noise_variance), self.window
        )

    def controller(self, information: bool = True, theta: np.ndarray | None = None) -> MPC:
        """The C5 MPC on the model θ (default θ0), with the information constraint."""
        model = PolynomialModel(self.structure, self.theta0 if theta is None else theta)
        constraint = None
        if information:
            constraint = InformationConstraint(
                self.constraint, self.experiment, settings=self.information_settings
            )
        return MPC(model, self.settings, information=constraint)


def c5_problem(window: int = C5_WINDOW, requirement_scale: float = 1.0) -> C5Problem:
    """Case C5 with the numbers of :func:`casadi_oed.cases.case_c5` (see the module docstring).

    Parameters
    ----------
    window : int
        Identification window N.
    requirement_scale : float
        See :class:`C5Problem` (4 guarantees validation on the identified ellipsoid).
    """
    window = as_count(window, "window", 1)
    requirement_scale = as_number(requirement_scale, "requirement_scale", lower=1.0)
    case = case_c5()
    structure = OE(nb=1, nf=1, nk=case.nk)
    theta0 = np.array([*case.b, *case.f[1:]])
    reference = np.array(case.reference)
    reference = np.concatenate(
        [reference, np.full(case.application_samples - reference.size, reference[-1])]
    )
    settings = MPCSettings(
        prediction_horizon=case.prediction_horizon,
        control_horizon=case.control_horizon,
        output_weight=1.0,
        input_bounds=(-case.input_bound, case.input_bound),
        output_bounds=(-case.output_bound, case.output_bound),
        slack_weight=1e5,
        slack_quadratic_weight=1e5,
    )
    return C5Problem(
        structure=structure,
        theta0=theta0,
        noise_variance=case.noise_variance,
        settings=settings,
        application_reference=reference,
        gamma=case.gamma,
        alpha=case.alpha,
        window=int(window),
        requirement_scale=float(requirement_scale),
    )
