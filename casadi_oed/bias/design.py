"""The least costly excitation when the model is too simple: bias and variance together.

The least costly design of Bombois (2013) chapter 7 bounds the variance error of a
full-order model; §7.4 names its extension to reduced-order structures and the
conclusions (chapter 13) the trade-off between variance and bias errors as open.
With a structure that cannot represent G0, the identified model converges to
θ*(Φ_r) (:mod:`~casadi_oed.bias.asymptotic`), so the control measure J carries a
bias J(G(θ*)) − J(G0) that depends on the spectrum, plus the variance around θ*. The design here is

    min_{c, θ}  J_r(c)                                          (7.3)
    s.t.        ∂V̄/∂θ (θ, c) = 0                                θ = θ*(Φ_r(c))
                Φ_r(ω_j; c) ≥ floor · c_0 on a dense grid
                J(θ, ω_i) + √χ²_α(k) · √(∇J(θ, ω_i)ᵀ P*(θ, c) ∇J(θ, ω_i)) ≤ γ(ω_i),

P* = Ψ⁻¹ Q Ψ⁻¹ / N the sandwich covariance, one direct NLP over the MA spectrum
coefficients c and θ solved by IPOPT (the first-order condition of the inner
minimisation replaces it; Ψ ≻ 0 is checked at the solution). The last constraint,
written (γ − J)² ≥ χ² ∇Jᵀ P* ∇J with J ≤ γ, keeps J(θ̂_N) ≤ γ for every θ̂_N in the
α-ellipsoid around θ* (to first order): the validation requirement holds with
probability ≥ α.

Stopping rule (the outer loop). After each solve the design is checked
independently: θ* of the designed spectrum is recomputed by
:func:`~casadi_oed.bias.asymptotic_model` from the Levy start (not from the NLP's θ),
and bias + spread is evaluated on a grid ten times denser than the constraint grid.
If θ* differs from the NLP's θ (relative 1e-4, another local minimum) the design
is refused; if bias + spread exceeds γ anywhere (relative 1e-6), the frequencies of
the violated peaks join the constraint grid and the NLP is solved again from the
last solution. The loop stops when the check passes, or raises after
``max_rounds`` rounds.

The full-order (variance-only) design is the same problem for the system the
full-order designer believes in — the plant G(θ_init) with the true noise — in which
θ* = θ_init for every spectrum, the bias is zero and P* is (6.6):
:func:`variance_only_design`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from ..checks import (
    as_count,
    as_number,
    check_fields,
    count,
    known_fields,
    number,
)
from ..criteria import Criterion
from ..design.constraints import ExcitationCost
from ..design.grid import dense_grid
from ..errors import InfeasibleDesignError, InputError, InputTypeError, SolverError
from ..experiment import Plant
from ..spectra import DesignedSpectrum, MASpectrum
from ..structures import PolynomialStructure
from ..uncertainty import chi2_quantile
from .asymptotic import (
    AsymptoticModel,
    AsymptoticSettings,
    _check_problem,
    asymptotic_model,
    measure_ratio,
)
from .frequency import LoopGrid, error_terms
from .requirement import Requirement

__all__ = [
    "BiasAwareDesign",
    "BiasDesignSettings",
    "Requirement",
    "bias_aware_design",
    "variance_only_design",
]


@known_fields
@dataclass(frozen=True)
class BiasDesignSettings:
    """Settings of :func:`bias_aware_design`.

    Parameters
    ----------
    max_rounds : int
        Solve–check rounds of the outer loop (the stopping rule of the module).
    max_iterations : int
        IPOPT iterations per solve. With the limited-memory Hessian at the
        default tolerance a round of the undermodelled OE reference problem
        takes from tens to about 1500 iterations (its first rounds start far
        from the optimum), hence the generous limit.
    tolerance : float
        IPOPT tolerance.
    grid_points : int
        m of the quadrature half grid (:func:`~casadi_oed.bias.frequency.half_grid`).
    spectrum_floor : float
        Φ_r(ω) ≥ floor · (power of r) on the grid: keeps the spectrum away from
        zero, where its spectral factor (the realisation) is ill-conditioned.
    """

    max_rounds: int = 5
    max_iterations: int = 3000
    tolerance: float = 1e-9
    grid_points: int = 128
    spectrum_floor: float = 0.01

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "max_rounds": count(1),
                "max_iterations": count(1),
                "tolerance": number(lower=0.0, upper=1.0, lower_open=True, upper_open=True),
                "grid_points": count(16),
                "spectrum_floor": number(lower=0.0, upper=1.0, upper_open=True),
            },
        )


@dataclass(frozen=True, eq=False)
class BiasAwareDesign:
    """A designed spectrum with its asymptotic model, bias and spread.

    Attributes
    ----------
    spectrum : DesignedSpectrum
    cost : float
        J_r of the spectrum (7.3).
    model : AsymptoticModel
        θ* and the sandwich covariance for the designed spectrum (recomputed
        independently of the NLP).
    n_samples : int
    requirement : Requirement
        On the final constraint grid.
    omega : numpy.ndarray
        The dense check grid.
    bias, spread : numpy.ndarray
        J(θ*) − J(G0) and √χ² √(∇Jᵀ P* ∇J) on ``omega``.
    rounds : int
        Solve–check rounds used.
    bias_aware : bool
        False for :func:`variance_only_design`.
    """

    spectrum: DesignedSpectrum
    cost: float
    model: AsymptoticModel
    n_samples: int
    requirement: Requirement
    omega: np.ndarray
    bias: np.ndarray
    spread: np.ndarray
    rounds: int
    bias_aware: bool = True
    solver: dict[str, Any] = field(default_factory=dict)

    @property
    def margin(self) -> float:
        """max_ω (J(θ*) + spread)/γ on the dense grid (≤ 1: the design holds)."""
        measure_at_model = self.bias + self._reference
        return float(np.max((measure_at_model + self.spread) / self.requirement.bound(self.omega)))

    @property
    def _reference(self) -> np.ndarray:
        requirement = self.requirement
        _, at_plant = measure_ratio(
            requirement.measure,
            self.model.structure,
            self.model.plant,
            requirement.controller,
            self.omega,
        )
        return at_plant

    def on_plant(self, plant: Plant) -> BiasAwareDesign:
        """The same spectrum judged on another system (e.g. a variance-only design on the
        true one): θ*, bias and spread recomputed against ``plant``."""
        model = asymptotic_model(
            self.model.structure, plant, self.spectrum, controller_id=self.model.controller_id
        )
        requirement = self.requirement
        bias = model.measure_bias(requirement.measure, requirement.controller, self.omega)
        spread = model.measure_spread(
            requirement.measure,
            requirement.controller,
            self.omega,
            self.n_samples,
            alpha=requirement.alpha,
        )
        return BiasAwareDesign(**{**vars(self), "model": model, "bias": bias, "spread": spread})

    def criteria(self) -> list[Criterion]:
        """The design's verdict and its price, as :class:`~casadi_oed.criteria.Criterion`."""
        kind = "bias-aware" if self.bias_aware else "variance-only"
        return [
            Criterion(
                f"{kind} design: bias + spread <= gamma",
                self.margin <= 1.0 + 1e-6,
                f"margin {self.margin:.4f} after {self.rounds} round(s)",
            ),
            Criterion(f"{kind} design cost", None, f"J_r = {self.cost:.4g}"),
        ]


def _symbolic_measure(ratio: Any, theta: Any) -> tuple[Any, Any]:
    """Re z and Im z (n × 1 each) of the single-row measure z = a θ̃ / (b θ̃)."""
    tilde = ca.vertcat(theta, 1.0)
    rows = ratio.numerator[:, 0, :]
    top = (ca.mtimes(ca.DM(rows.real), tilde), ca.mtimes(ca.DM(rows.imag), tilde))
    den = ratio.denominator
    bottom = (ca.mtimes(ca.DM(den.real), tilde), ca.mtimes(ca.DM(den.imag), tilde))
    norm = bottom[0] ** 2 + bottom[1] ** 2
    return (
        (top[0] * bottom[0] + top[1] * bottom[1]) / norm,
        (top[1] * bottom[0] - top[0] * bottom[1]) / norm,
    )


def _requirement_constraints(
    problem: _Problem, requirement: Requirement, theta: Any, terms: Any
) -> tuple[Any, Any]:
    """The slack 1 − J/γ and the three 2 × 2 conditions of s I ⪰ χ² Z P* Zᵀ / γ², s = slack²."""
    structure, k = problem.structure, problem.structure.n_params
    ratio, at_plant = measure_ratio(
        requirement.measure, structure, problem.plant, requirement.controller, requirement.omega
    )
    if ratio.numerator.shape[1] != 1:
        raise InputError(
            f"the bias-aware design takes single-row measures (J = |z|: RelativeModelError, "
            f"Sensitivity, ...), {type(requirement.measure).__name__} has "
            f"{ratio.numerator.shape[1]} rows"
        )
    z_re, z_im = _symbolic_measure(ratio, theta)
    # (+1e-24: J = 0 exactly at the believed plant of the variance-only design.)
    measure = ca.sqrt(z_re**2 + z_im**2 + 1e-24)
    gamma = ca.DM(requirement.gamma)
    slack = 1.0 - (measure - ca.DM(at_plant)) / gamma
    scale = chi2_quantile(requirement.alpha, k) / problem.n_samples
    x_re = ca.solve(terms.hessian, ca.jacobian(z_re, theta).T)  # Ψ⁻¹ ∇Re z, k × n
    x_im = ca.solve(terms.hessian, ca.jacobian(z_im, theta).T)
    q = terms.score_covariance

    def block(x: Any, y: Any) -> Any:
        return ca.sum1(ca.mtimes(q, x) * y).T * scale / gamma**2

    m11, m22, m12 = block(x_re, x_re), block(x_im, x_im), block(x_re, x_im)
    room = slack**2
    return slack, ca.vertcat(room - m11, room - m22, (room - m11) * (room - m22) - m12**2)


@dataclass(frozen=True, eq=False)
class _Problem:
    """The facts one design NLP is built from."""

    structure: PolynomialStructure
    plant: Plant
    requirement: Requirement
    n_samples: int
    spectrum: MASpectrum
    cost: ExcitationCost
    controller_id: Any
    settings: BiasDesignSettings


def _basis(spectrum: MASpectrum, omega: np.ndarray) -> np.ndarray:
    basis = 2.0 * np.cos(np.outer(omega, np.arange(spectrum.M)))
    basis[:, 0] = 1.0
    return basis


def _cost_vector(problem: _Problem, loop: LoopGrid) -> np.ndarray:
    cost = problem.cost
    gain = cost.beta_y * loop.output_gain() + cost.beta_u * loop.input_gain() + cost.beta_r
    return (loop.weights * gain) @ _basis(problem.spectrum, loop.omega)


def _solve_nlp(
    problem: _Problem, requirement: Requirement, start: np.ndarray, theta_start: np.ndarray
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """One IPOPT solve of the design NLP on ``requirement``'s grid."""
    structure, k = problem.structure, problem.structure.n_params
    loop = LoopGrid.build(problem.plant, problem.controller_id, problem.settings.grid_points)
    basis = _basis(problem.spectrum, loop.omega)
    # Positivity on a grid much denser than the degree M − 1 of Φ_r (linear, cheap).
    positivity = _basis(problem.spectrum, np.linspace(0.0, np.pi, 32 * problem.spectrum.M + 1))
    # The coefficients in units of the starting power: c = power · x.
    power = max(float(start[0]), 1e-300)
    scaled = ca.SX.sym("x", problem.spectrum.M)
    coefficients = power * scaled
    theta = ca.SX.sym("theta", k)
    phi = ca.mtimes(ca.DM(basis), coefficients).T
    terms = error_terms(structure, loop, theta, phi)
    slack, conditions = _requirement_constraints(problem, requirement, theta, terms)
    linear = _cost_vector(problem, loop)
    scale = float(linear @ start) if float(linear @ start) > 0 else 1.0
    gradient_scale = 1.0 / max(
        float(
            ca.Function("v", [theta, scaled], [terms.residual_variance])(theta_start, start / power)
        ),
        1e-300,
    )
    constraints = ca.vertcat(
        terms.gradient * gradient_scale,
        ca.mtimes(ca.DM(positivity), scaled) - problem.settings.spectrum_floor * scaled[0],
        slack,
        conditions,
    )
    n_c, n_grid = requirement.omega.size, positivity.shape[0]
    lower = np.concatenate([np.zeros(k), np.zeros(n_grid), np.zeros(n_c), np.zeros(3 * n_c)])
    upper = np.concatenate([np.zeros(k), np.full(n_grid, np.inf), np.full(4 * n_c, np.inf)])
    solver = ca.nlpsol(
        "bias_aware_design",
        "ipopt",
        {
            "x": ca.vertcat(scaled, theta),
            "f": ca.dot(ca.DM(linear), coefficients) / scale,
            "g": constraints,
        },
        {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.max_iter": problem.settings.max_iterations,
            "ipopt.tol": problem.settings.tolerance,
        },
    )
    solution = solver(x0=np.concatenate([start / power, theta_start]), lbg=lower, ubg=upper)
    stats = solver.stats()
    status = stats["return_status"]
    if status in ("Infeasible_Problem_Detected", "Local_Infeasibility"):
        raise InfeasibleDesignError(
            f"no spectrum of {problem.spectrum!r} keeps bias + spread below gamma for "
            f"N={problem.n_samples} ({status}): the bias alone may exceed gamma",
            constraint="bias + spread <= gamma",
        )
    if not stats["success"]:
        raise SolverError(
            f"IPOPT did not solve the bias-aware design: {status}", solver="ipopt", status=status
        )
    x = np.asarray(solution["x"]).ravel()
    return (
        power * x[: problem.spectrum.M],
        x[problem.spectrum.M :],
        {"status": status, "iterations": stats["iter_count"]},
    )


def _check_design(
    problem: _Problem, coefficients: np.ndarray, theta: np.ndarray, rounds: int
) -> BiasAwareDesign:
    """The independent a-posteriori evaluation of a solved design (no refinement)."""
    # IPOPT meets the positivity constraints to its tolerance only, and on a grid:
    # lifting the spectrum by the (tiny) deficit makes it a valid spectrum at a
    # negligible cost. A large deficit is a grid too coarse, not a tolerance.
    lifted = problem.spectrum.nonnegative(coefficients)
    deficit = float(lifted[0] - coefficients[0])  # −min Φ_r where Φ_r dips below 0
    peak = float(problem.spectrum.values(coefficients, np.linspace(0, np.pi, 257)).max())
    if deficit > 1e-4 * max(peak, 1e-300):
        raise SolverError(
            f"the designed MA spectrum is negative ({-deficit:.3g}) between grid points; "
            "raise settings.grid_points",
            solver="ipopt",
            status="negative_spectrum",
        )
    coefficients = lifted
    designed = DesignedSpectrum(problem.spectrum, coefficients)
    model = asymptotic_model(
        problem.structure,
        problem.plant,
        designed,
        controller_id=problem.controller_id,
        settings=AsymptoticSettings(grid_points=2 * problem.settings.grid_points),
    )
    if np.linalg.norm(model.theta - theta) > 1e-4 * max(np.linalg.norm(theta), 1.0):
        raise SolverError(
            f"the NLP's theta {theta} is not the asymptotic model of its spectrum "
            f"({model.theta}): another local minimum of the criterion",
            solver="ipopt",
            status="not_the_minimiser",
        )
    requirement = problem.requirement
    omega = dense_grid(requirement.omega)
    bias = model.measure_bias(requirement.measure, requirement.controller, omega)
    spread = model.measure_spread(
        requirement.measure,
        requirement.controller,
        omega,
        problem.n_samples,
        alpha=requirement.alpha,
    )
    loop = LoopGrid.build(problem.plant, problem.controller_id, problem.settings.grid_points)
    cost = float(_cost_vector(problem, loop) @ coefficients)
    return BiasAwareDesign(
        designed, cost, model, problem.n_samples, requirement, omega, bias, spread, rounds
    )


def _violations(design: BiasAwareDesign) -> np.ndarray:
    """Frequencies of the local maxima of (J + spread)/γ above 1 on the dense grid."""
    ratio = (design.bias + design._reference + design.spread) / design.requirement.bound(
        design.omega
    )
    peak = np.r_[True, ratio[1:] >= ratio[:-1]] & np.r_[ratio[:-1] >= ratio[1:], True]
    return design.omega[peak & (ratio > 1.0 + 1e-6)]


def _design(problem: _Problem, theta_start: np.ndarray, start: np.ndarray) -> BiasAwareDesign:
    """The solve–check loop (the stopping rule of the module)."""
    requirement = problem.requirement
    for round_ in range(1, problem.settings.max_rounds + 1):
        coefficients, theta, solver = _solve_nlp(problem, requirement, start, theta_start)
        design = _check_design(problem, coefficients, theta, round_)
        failing = _violations(design)
        if failing.size == 0:
            return BiasAwareDesign(**{**vars(design), "solver": solver})
        requirement = requirement.with_omega(
            np.unique(np.concatenate([requirement.omega, failing]))
        )
        start, theta_start = coefficients, theta
    raise SolverError(
        f"the bias-aware design still violates the requirement at {failing.size} frequencies "
        f"after max_rounds={problem.settings.max_rounds} rounds (margin {design.margin:.4g})",
        solver="ipopt",
        status="not_converged",
    )


def _problem(
    structure: Any,
    plant: Any,
    requirement: Any,
    n_samples: Any,
    spectrum: Any,
    cost: Any,
    controller_id: Any,
    settings: Any,
) -> _Problem:
    _check_problem(structure, plant)
    if not isinstance(requirement, Requirement):
        raise InputTypeError(f"requirement must be a Requirement, got {type(requirement).__name__}")
    if not isinstance(spectrum, MASpectrum):
        raise InputTypeError(
            f"spectrum must be an MASpectrum (the coefficients are the decision variables), "
            f"got {type(spectrum).__name__}"
        )
    cost = ExcitationCost.input_power() if cost is None else cost
    if not isinstance(cost, ExcitationCost):
        raise InputTypeError(f"cost must be an ExcitationCost, got {type(cost).__name__}")
    settings = BiasDesignSettings() if settings is None else settings
    if not isinstance(settings, BiasDesignSettings):
        raise InputTypeError(f"settings must be BiasDesignSettings, got {type(settings).__name__}")
    n = as_count(n_samples, "n_samples", 2 * structure.n_params + 1)
    return _Problem(structure, plant, requirement, n, spectrum, cost, controller_id, settings)


def bias_aware_design(
    structure: PolynomialStructure,
    plant: Plant,
    requirement: Requirement,
    n_samples: int,
    *,
    spectrum: MASpectrum | None = None,
    cost: ExcitationCost | None = None,
    controller_id: Any = None,
    initial_power: float = 1.0,
    settings: BiasDesignSettings | None = None,
) -> BiasAwareDesign:
    """The cheapest MA spectrum whose bias + spread of the measure stays below γ.

    Parameters
    ----------
    structure : PolynomialStructure
        The (reduced-order) model structure to be identified.
    plant : Plant
        The true system, or the best description of it available (a high-order
        model): the bias is computed against it.
    requirement : Requirement
        The measure, its grid, γ and α.
    n_samples : int
        N of the experiment.
    spectrum : MASpectrum, optional
        The parametrisation of Φ_r (default ``MASpectrum(12)``).
    cost : ExcitationCost, optional
        J_r (default: the power of u_r).
    controller_id : optional
        C_id of a closed-loop experiment.
    initial_power : float
        The white-noise variance the NLP starts from.
    settings : BiasDesignSettings, optional

    Returns
    -------
    BiasAwareDesign

    Raises
    ------
    InfeasibleDesignError
        If IPOPT finds no feasible spectrum (e.g. the bias alone exceeds γ
        whatever the spectrum of the family).
    SolverError
        If IPOPT fails or the outer loop does not meet the requirement.
    """
    spectrum = MASpectrum(12) if spectrum is None else spectrum
    problem = _problem(
        structure, plant, requirement, n_samples, spectrum, cost, controller_id, settings
    )
    power = as_number(initial_power, "initial_power", lower=0.0, lower_open=True)
    pilot = asymptotic_model(structure, plant, power, controller_id=controller_id)
    return _design(problem, pilot.theta, _white_start(problem, pilot, power))


def variance_only_design(
    structure: PolynomialStructure,
    theta_init: Any,
    plant: Plant,
    requirement: Requirement,
    n_samples: int,
    *,
    spectrum: MASpectrum | None = None,
    cost: ExcitationCost | None = None,
    controller_id: Any = None,
    initial_power: float = 1.0,
    settings: BiasDesignSettings | None = None,
) -> BiasAwareDesign:
    """The full-order design: the same problem for the plant G(θ_init) (no bias, (6.6)).

    The full-order designer takes G(θ_init) for G0 and keeps the true noise model
    H0 and σ² of ``plant``; θ* = θ_init for every spectrum, the bias is zero and the
    spread uses σ² (Ē ψψᵀ)⁻¹/N. The measure's reference (a
    :class:`~casadi_oed.RelativeModelError` without one) is then G(θ_init). The
    returned design's ``model`` is that of the believed system; evaluate it on the
    true system with :func:`~casadi_oed.bias.asymptotic_model`.
    """
    theta_init = structure.check_theta(theta_init, "theta_init")
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant must be a casadi_oed.Plant, got {type(plant).__name__}")
    believed = _believed_plant(structure, theta_init, plant)
    spectrum = MASpectrum(12) if spectrum is None else spectrum
    problem = _problem(
        structure, believed, requirement, n_samples, spectrum, cost, controller_id, settings
    )
    power = as_number(initial_power, "initial_power", lower=0.0, lower_open=True)
    pilot = asymptotic_model(structure, believed, power, controller_id=controller_id)
    design = _design(problem, theta_init, _white_start(problem, pilot, power))
    return BiasAwareDesign(**{**vars(design), "bias_aware": False})


def _white_start(problem: _Problem, pilot: AsymptoticModel, power: float) -> np.ndarray:
    """White noise scaled so that its spread (∝ 1/√power) fills γ − bias (half of γ at least).

    In open loop with a fixed noise model θ* does not depend on the power of white
    noise, only the spread does; a start close to the feasible scale lets IPOPT's
    first steps stay where its linearisation holds.
    """
    requirement = problem.requirement
    bias = pilot.measure_bias(requirement.measure, requirement.controller, requirement.omega)
    spread = pilot.measure_spread(
        requirement.measure,
        requirement.controller,
        requirement.omega,
        problem.n_samples,
        alpha=requirement.alpha,
    )
    room = requirement.gamma - np.clip(bias, 0.0, 0.5 * requirement.gamma)
    start = np.zeros(problem.spectrum.M)
    start[0] = power * float(np.max(spread / room)) ** 2
    return start


def _believed_plant(structure: PolynomialStructure, theta: np.ndarray, plant: Plant) -> Plant:
    """G(θ_init) with H0 of ``plant`` when the structure has no noise model of its own."""
    if structure.nc or structure.nd or structure.na:
        raise InputError(
            "variance_only_design takes the noise model from theta_init, which needs a "
            f"structure without noise polynomials of its own (OE, FIR); got {structure!r}"
        )
    noise = plant.structure.polynomials(plant.theta)
    if noise["c"].size > 1 or noise["d"].size > 1 or noise["a"].size > 1:
        raise InputError(
            "variance_only_design with an OE/FIR structure assumes white output noise "
            "(H0 = 1) in plant"
        )
    return Plant(structure, theta, plant.noise_variance)
