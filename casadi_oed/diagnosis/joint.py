"""Joint design of the diagnosis and re-identification experiments, problem (8.16).

    min_{Φ_det, Φ_id}  J_r(Φ_det, θ_H1) + J_r(Φ_id, θ_H1)                (8.16)
    s.t.  J_r(Φ_det, θ_H0) ≤ β                                        (H0 cost bound)
          J(G(θ), C_com, ω) ≤ 1   ∀θ ∈ Ū(θ_H0, I_0, α0), ω on a grid       (8.13)
          J(G(θ), C_com, ω*) ≥ 1  ∀θ ∈ Ū(θ_H1, I_1, α1)                    (8.17)
          J(G(θ), C(θ_H1), ω) ≤ 1 ∀θ ∈ U(θ_H1, I_id, α_id), ω on a grid    (8.15)

with I_0 = I(θ_H0, Φ_det), I_1 = I(θ_H1, Φ_det) and I_id = I_1 + I(θ_H1, Φ_id):
the re-identification uses the diagnosis data as its prior, (8.6)–(8.7). θ_H0
and θ_H1 come from the two-scenario initialisation
(:func:`~casadi_oed.diagnosis.two_scenario_initialisation`). Both experiments
run in the loop [C_com G0] (C_id = C_com) and last N samples each.

(8.13) and (8.15) are the LMI (7.6) of :class:`~casadi_oed.RobustPerformanceConstraint`.
(8.17) is its mirror, :class:`DetectionConstraint`: J² ≥ 1 ⇔ θ̃ᵀ(N − D)θ̃ ≥ 0,
and by the (lossless) S-lemma this holds on the ellipsoid iff
∃ s ≥ 0 : s (N − D) + E(I_1) ⪰ 0, E = blockdiag(I_1, −χ_α1), affine in Φ_det.
ω* is searched over the frequencies where J(θ_H1, ω) > 1 (footnote 9). Every
block works in coordinates whitened at its own θ (docs/conventions.rst, "Numerics"), and every
solution is checked a posteriori: (8.13), (8.15) with the exact worst case on
a 10× denser grid (failing frequencies are added and the problem re-solved),
(8.17) with the exact best case over Ū.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import cvxpy as cp
import numpy as np

from ..checks import as_float_array, check_fields, count, known_fields, optional
from ..design import ExcitationCost, RobustPerformanceConstraint
from ..design.constraints import SEED_RADIUS_FACTOR, ConstraintCheck, DesignConstraint
from ..design.problem import DesignContext, SolverState, information_terms
from ..design.solvers import ACCEPTED, nonnegative_solution, solve_with_clarabel
from ..errors import InfeasibleDesignError, InputError, InputTypeError, SolverError
from ..experiment import Experiment
from ..polynomials import tf_to_polynomials
from ..spectra import DesignedSpectrum, MASpectrum, Spectrum, check_spectrum
from ..structures import PolynomialStructure
from .admissible import AdmissibleSet
from .detection import DetectionConstraint
from .joint_settings import LEVEL, JointSettings

__all__ = [
    "DetectionConstraint",
    "JointDesign",
    "JointOptions",
    "joint_design",
    "separate_designs",
]


@dataclass(frozen=True)
class JointDesign:
    """Solution of (8.16) (or of the two-stage baseline of :func:`separate_designs`).

    Attributes
    ----------
    omega_star : float
        The chosen ω* of (8.17).
    diagnosis, reidentification : DesignedSpectrum
        Φ_r,det and Φ_r,id.
    cost_diagnosis, cost_reidentification : float
        J_r(Φ_det, θ_H1) and J_r(Φ_id, θ_H1), (7.3).
    cost_diagnosis_h0 : float
        J_r(Φ_det, θ_H0), bounded by β.
    information_h0, information_h1, information_id : numpy.ndarray
        I_0, I_1 and I_id of (8.13)–(8.15).
    checks : list of ConstraintCheck
        A-posteriori checks (all pass).
    candidates : dict
        ω* tried → objective (``inf`` when infeasible).
    """

    omega_star: float
    diagnosis: DesignedSpectrum
    reidentification: DesignedSpectrum
    cost_diagnosis: float
    cost_reidentification: float
    cost_diagnosis_h0: float
    information_h0: np.ndarray
    information_h1: np.ndarray
    information_id: np.ndarray
    checks: list[ConstraintCheck]
    candidates: dict[float, float] = field(default_factory=dict)

    @property
    def total_cost(self) -> float:
        """J_r(Φ_det, θ_H1) + J_r(Φ_id, θ_H1), the objective of (8.16)."""
        return self.cost_diagnosis + self.cost_reidentification

    @property
    def passed(self) -> bool:
        """Every a-posteriori check holds."""
        return all(check.passed for check in self.checks)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "omega_star": self.omega_star,
            "diagnosis_coefficients": self.diagnosis.coefficients.tolist(),
            "reidentification_coefficients": self.reidentification.coefficients.tolist(),
            "cost_diagnosis": self.cost_diagnosis,
            "cost_reidentification": self.cost_reidentification,
            "cost_diagnosis_h0": self.cost_diagnosis_h0,
            "total_cost": self.total_cost,
            "information_h0": self.information_h0.tolist(),
            "information_h1": self.information_h1.tolist(),
            "information_id": self.information_id.tolist(),
            "checks": [check.to_dict() for check in self.checks],
            "candidates": {str(k): v for k, v in self.candidates.items()},
        }


@dataclass(frozen=True)
class _Scenario:
    """Numbers of one scenario θ: information terms, whitening and cost vector."""

    context: DesignContext
    transform: np.ndarray
    noise: np.ndarray
    basis: np.ndarray
    cost: np.ndarray

    def information(self, coefficients: Any, experiments: int = 1) -> Any:
        """Whitened I(θ, Φ) of ``experiments`` N-sample experiments (cvxpy or numpy)."""
        transform = self.transform
        k = transform.shape[0]
        noise = transform.T @ self.noise @ transform
        basis = np.einsum("ji,mjk,kl->mil", transform, self.basis, transform)
        if isinstance(coefficients, cp.Expression):
            flat = basis.reshape(basis.shape[0], k * k).T
            stacked = cp.reshape(flat @ coefficients, (k, k), order="F")
            return experiments * 0.5 * (noise + noise.T) + 0.5 * (stacked + stacked.T)
        return experiments * noise + np.tensordot(coefficients, basis, axes=1)

    def raw_information(self, coefficients: np.ndarray) -> np.ndarray:
        value = self.noise + np.tensordot(coefficients, self.basis, axes=1)
        return 0.5 * (value + value.T)


def _scenario(
    structure: PolynomialStructure,
    theta: np.ndarray,
    noise_variance: float,
    n_samples: int,
    controller: Any,
    spectrum: Spectrum,
    cost: ExcitationCost,
) -> _Scenario:
    context = DesignContext(
        structure, theta, noise_variance, n_samples, controller, "closed", spectrum
    )
    noise, basis = information_terms(context)
    reference = noise + basis[0] if isinstance(spectrum, MASpectrum) else noise + basis.mean(0)
    transform = np.linalg.inv(np.linalg.cholesky(reference)).T
    return _Scenario(context, transform, noise, basis, cost.linear(context))


def _copy_context(scenario: _Scenario, information: Any) -> SolverState:
    """The state one block of (8.16) is built against: its scenario and information."""
    return SolverState(
        scenario.context, scenario.transform, parametric=False, information=information
    )


class _Problem:
    """One instance of (8.16) at a fixed ω* (or one stage of the separate baseline)."""

    def __init__(self, setup: _Setup, omega_star: float | None, stage: str) -> None:
        self.setup, self.stage = setup, stage
        self.omega_star = omega_star

    def solve(self, grids: dict[str, np.ndarray], fixed_diagnosis: np.ndarray | None) -> dict:
        setup, s = self.setup, self.setup.settings
        h0, h1, spectrum = setup.h0, setup.h1, s.spectrum
        admissible = s.admissible
        n = spectrum.n_coefficients
        c_det = cp.Variable(n) if fixed_diagnosis is None else fixed_diagnosis
        c_id = cp.Variable(n) if self.stage != "diagnosis" else np.zeros(n)
        constraints: list[cp.Constraint] = []
        blocks: list[tuple[DesignConstraint, SolverState, Any]] = []
        scale = setup.cost_scale
        if fixed_diagnosis is None:
            constraints += spectrum.positivity(c_det)
            constraints.append(h0.cost @ c_det <= s.beta)
            ctx0 = _copy_context(h0, h0.information(c_det))
            ctx1 = _copy_context(h1, h1.information(c_det))
            # (8.13) and (8.15) are Bombois (2013)'s ellipsoid forms (radius √χ_α around
            # θ_init); the rates they promise are checked by Monte Carlo in the tests.
            performance = RobustPerformanceConstraint(
                admissible.measure,
                admissible.controller,
                admissible.threshold,
                grids["h0"],
                alpha=s.alpha0,
                radius_factor=SEED_RADIUS_FACTOR,
                name="no false alarm (8.13)",
            )
            detection = DetectionConstraint(
                admissible.measure,
                admissible.controller,
                self.omega_star,
                s.alpha1,
                admissible.threshold,
            )
            blocks += [(performance, ctx0, "h0"), (detection, ctx1, "h1")]
        if self.stage != "diagnosis":
            constraints += spectrum.positivity(c_id)
            prior = h1.information(c_det) if s.use_prior else 0.0
            ctx_id = _copy_context(h1, prior + h1.information(c_id))
            accuracy = RobustPerformanceConstraint(
                admissible.measure,
                s.new_controller,
                admissible.threshold,
                grids["id"],
                alpha=s.alpha_id,
                radius_factor=SEED_RADIUS_FACTOR,
                name="re-identification accuracy (8.15)",
            )
            blocks.append((accuracy, ctx_id, "id"))
        for constraint, context, _ in blocks:
            constraints += constraint.build(context)
        if setup.minimise_h0_cost:  # the smallest β of an informative diagnosis
            objective = (h0.cost @ c_det) / scale
        else:
            objective = (h1.cost @ c_det + h1.cost @ c_id) / scale
        problem = cp.Problem(cp.Minimize(objective), constraints)
        status = solve_with_clarabel(problem)
        if status.startswith("infeasible"):
            return {"status": "infeasible"}
        if status not in ACCEPTED:
            raise SolverError(
                f"the joint design (8.16) was not solved: CLARABEL returned {status!r}",
                solver="CLARABEL",
                status=status,
            )
        if fixed_diagnosis is not None:
            det = np.asarray(fixed_diagnosis, float)
        else:
            det = nonnegative_solution(spectrum, c_det.value, "CLARABEL")[0]
        if self.stage == "diagnosis":
            ident = np.zeros(n)
        else:
            ident = nonnegative_solution(spectrum, c_id.value, "CLARABEL")[0]
        informations = {
            "h0": h0.raw_information(det),
            "h1": h1.raw_information(det),
            "id": (h1.raw_information(det) if s.use_prior else 0.0) + h1.raw_information(ident),
        }
        checks = []
        for constraint, context, key in blocks:
            context.solution = det if key != "id" else ident
            checks.append((key, constraint.check(context, informations[key])))
        return {
            "status": "optimal",
            "det": det,
            "id": ident,
            "informations": informations,
            "checks": checks,
            "objective": float(h1.cost @ det + h1.cost @ ident),
        }


def _refined(problem: _Problem, setup: _Setup, fixed: np.ndarray | None, rounds: int) -> dict:
    grids = {"h0": setup.settings.omega, "id": setup.settings.omega}
    for _ in range(rounds + 1):
        result = problem.solve(grids, fixed)
        if result["status"] != "optimal":
            return result
        failing = {key: check.failing_omega for key, check in result["checks"] if not check.passed}
        if not failing:
            return result
        if "h1" in failing:
            raise SolverError(
                "the detection constraint (8.17) fails its a-posteriori best-case check",
                solver="CLARABEL",
                status="check_failed",
            )
        for key, omega in failing.items():
            grids[key] = np.unique(np.concatenate([grids[key], omega]))
    raise SolverError(
        f"the joint design still fails its dense-grid check after {rounds} refinements",
        solver="refinement",
        status="not_converged",
    )


@dataclass(frozen=True)
class _Setup:
    """JointSettings with the numbers of both scenarios (and the β-search flag)."""

    settings: JointSettings
    h0: _Scenario
    h1: _Scenario
    cost_scale: float
    minimise_h0_cost: bool = False


def _setup(settings: JointSettings) -> _Setup:
    s = settings
    structure, controller = s.admissible.structure, s.admissible.controller
    h0 = _scenario(structure, s.theta_h0, s.noise_variance_h0, s.N, controller, s.spectrum, s.cost)
    h1 = _scenario(structure, s.theta_h1, s.noise_variance_h1, s.N, controller, s.spectrum, s.cost)
    is_ma = isinstance(s.spectrum, MASpectrum)
    reference = float(h1.cost[0]) if is_ma else float(h1.cost.mean())
    return _Setup(s, h0, h1, reference if reference > 0 else 1.0)


def candidate_frequencies(
    admissible: AdmissibleSet, theta_h1: Any, n_candidates: int = 8
) -> np.ndarray:
    """Frequencies where J(θ_H1, ω) exceeds the threshold: the ω* of (8.17) worth trying.

    The peak of J(θ_H1, ·) and up to ``n_candidates − 1`` others spread over the
    set (footnote 9 solves (8.16) at each and keeps the cheapest).
    """
    curve = admissible.performance_curve(theta_h1)
    above = np.flatnonzero(curve > admissible.threshold)
    if above.size == 0:
        return np.zeros(0)
    spread = above[np.linspace(0, above.size - 1, min(n_candidates - 1, above.size)).astype(int)]
    return np.unique(admissible.omega[np.concatenate([[np.argmax(curve)], spread])])


def _result(result: dict, omega_star: float, setup: _Setup, candidates: dict) -> JointDesign:
    spectrum, h0 = setup.settings.spectrum, setup.h0
    return JointDesign(
        omega_star=float(omega_star),
        diagnosis=DesignedSpectrum(spectrum, result["det"]),
        reidentification=DesignedSpectrum(spectrum, result["id"]),
        cost_diagnosis=float(setup.h1.cost @ result["det"]),
        cost_reidentification=float(setup.h1.cost @ result["id"]),
        cost_diagnosis_h0=float(h0.cost @ result["det"]),
        information_h0=result["informations"]["h0"],
        information_h1=result["informations"]["h1"],
        information_id=np.asarray(result["informations"]["id"]),
        checks=[check for _, check in result["checks"]],
        candidates=candidates,
    )


def _best_over_candidates(
    setup: _Setup, stage: str, rounds: int, n_candidates: int, omega_star: float | None
) -> tuple[dict, float, dict]:
    admissible, theta_h1 = setup.settings.admissible, setup.settings.theta_h1
    if omega_star is None:
        candidates = candidate_frequencies(admissible, theta_h1, n_candidates)
        if candidates.size == 0:
            raise InfeasibleDesignError(
                "theta_h1 is itself inside D_adm (J(θ_H1, ω) <= 1 at every ω): the two "
                "scenarios cannot be told apart, no diagnosis experiment exists",
                constraint="detection (8.17)",
            )
    else:
        candidates = np.array([float(omega_star)])
    tried: dict[float, float] = {}
    best: tuple[dict, float] | None = None
    for w in candidates:
        result = _refined(_Problem(setup, float(w), stage), setup, None, rounds)
        tried[float(w)] = result["objective"] if result["status"] == "optimal" else float("inf")
        if result["status"] == "optimal" and (
            best is None or result["objective"] < best[0]["objective"]
        ):
            best = (result, float(w))
    if best is None:
        _raise_infeasible(setup, candidates, rounds)
    return best[0], best[1], tried


def _raise_infeasible(setup: _Setup, candidates: np.ndarray, rounds: int) -> None:
    """Tell a too small β apart from constraints incompatible at any cost."""
    relaxed = replace(setup, settings=replace(setup.settings, beta=1e12), minimise_h0_cost=True)
    costs = []
    for w in candidates:
        result = _refined(_Problem(relaxed, float(w), "diagnosis"), relaxed, None, rounds)
        if result["status"] == "optimal":
            costs.append(float(setup.h0.cost @ result["det"]))
    if costs:
        smallest = min(costs)
        raise InfeasibleDesignError(
            f"beta = {setup.settings.beta:.6g} is below the H0 cost of any informative diagnosis: "
            f"meeting (8.13) and (8.17) needs J_r(Φ_det, θ_H0) >= {smallest:.6g}; raise beta "
            f"above that (or lower alpha0/alpha1, lengthen N)",
            constraint="H0 cost bound beta",
            best_gamma=smallest,
        )
    raise InfeasibleDesignError(
        "no diagnosis/re-identification experiment meets (8.13), (8.17) and (8.15) at any "
        f"candidate omega* {np.round(candidates, 4).tolist()} for N = {setup.settings.N}",
        constraint="(8.13), (8.17), (8.15)",
    )


@known_fields
@dataclass(frozen=True)
class JointOptions:
    """How (8.16) is parametrised and solved; shared by :func:`joint_design` and
    :func:`separate_designs`.

    Attributes
    ----------
    spectrum : Spectrum, optional
        Parametrisation of both spectra (default ``MASpectrum(10)``).
    cost : ExcitationCost, optional
        (7.3); default the output power β_y = 1.
    alpha0, alpha1, alpha_id : float
        Levels of (8.13), (8.17) and (8.15).
    omega : array_like, optional
        Grid of (8.13) and (8.15) (default 60 points on [0.001, π]), refined a posteriori.
    n_candidates : int
        ω* tried in the search.
    max_refinements : int
        Rounds of the dense-grid refinement.
    """

    spectrum: Spectrum | None = None
    cost: ExcitationCost | None = None
    alpha0: float = 0.9
    alpha1: float = 0.9
    alpha_id: float = 0.9
    omega: Any = None
    n_candidates: int = 8
    max_refinements: int = 5

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "n_candidates": count(1),
                "max_refinements": count(0),
                "alpha0": LEVEL,
                "alpha1": LEVEL,
                "alpha_id": LEVEL,
                "spectrum": optional(lambda value, name: check_spectrum(value)),
            },
        )
        if self.omega is not None:  # checked here, kept as given (JointSettings converts it)
            as_float_array(self.omega, "omega", ndim=None)
        if self.cost is not None and not isinstance(self.cost, ExcitationCost):
            raise InputTypeError(f"cost must be an ExcitationCost, got {type(self.cost).__name__}")


def _joint_settings(
    admissible: AdmissibleSet,
    h0: Experiment,
    h1: Experiment,
    beta: float,
    new_controller: Any,
    options: JointOptions | None,
    use_prior: bool = True,
) -> tuple[JointSettings, JointOptions]:
    """The checked inputs of (8.16) from the two scenarios' experiments."""
    options = JointOptions() if options is None else options
    if not isinstance(options, JointOptions):
        raise InputTypeError(f"options must be a JointOptions, got {type(options).__name__}")
    if not isinstance(admissible, AdmissibleSet):
        raise InputTypeError(
            f"admissible must be an AdmissibleSet, got {type(admissible).__name__}"
        )
    for name, experiment in (("h0", h0), ("h1", h1)):
        if not isinstance(experiment, Experiment):
            raise InputTypeError(
                f"{name} must be a casadi_oed.Experiment (θ, σ_e², N of the scenario in the "
                f"loop [C_com G0]), got {type(experiment).__name__}"
            )
        experiment.require_samples(f"the joint design ({name})")
        if experiment.structure != admissible.structure:
            raise InputError(
                f"{name}.model must be the admissible set's structure "
                f"{admissible.structure!r}, got {experiment.model!r}"
            )
        if experiment.controller_id is None or not _same_controller(
            experiment.controller_id, admissible.controller
        ):
            raise InputError(
                f"{name}.controller_id must be C_com, the admissible set's controller: both "
                "experiments run in the loop [C_com G0]"
            )
    if h0.n_samples != h1.n_samples:
        raise InputError(
            f"h0 and h1 must have the same N (one experiment, two scenarios), got "
            f"{h0.n_samples} and {h1.n_samples}"
        )
    settings = JointSettings(
        admissible,
        h0.theta,
        h1.theta,
        h0.noise_variance,
        h1.noise_variance,
        h0.n_samples,
        beta,
        new_controller,
        options.spectrum,
        options.cost,
        options.alpha0,
        options.alpha1,
        options.alpha_id,
        options.omega,
        use_prior,
    )
    return settings, options


def _same_controller(first: Any, second: Any) -> bool:
    one, two = tf_to_polynomials(first, "controller_id"), tf_to_polynomials(second, "controller")
    return all(a.shape == b.shape and np.array_equal(a, b) for a, b in zip(one, two, strict=True))


def joint_design(
    admissible: AdmissibleSet,
    h0: Experiment,
    h1: Experiment,
    beta: float,
    new_controller: Any,
    *,
    options: JointOptions | None = None,
    omega_star: float | None = None,
) -> JointDesign:
    """Solve (8.16): the cheapest diagnosis + re-identification pair (module docstring).

    Parameters
    ----------
    admissible : AdmissibleSet
        D_adm(C_com); its controller runs both experiments (C_id = C_com).
    h0, h1 : Experiment
        The experiment under each scenario: θ_0,H0^init and θ_0,H1^init (the
        two-scenario initialisation), σ_e² of each scenario, N (the same, the
        length of each experiment) and ``controller_id`` C_com.
    beta : float
        Bound on J_r(Φ_det, θ_H0), the cost if H0 turns out true.
    new_controller : control.TransferFunction
        C(θ̂_id), the controller the re-identified model will get, approximated by
        the fixed design rule applied to θ_H1 (e.g. ``pid_for_model(s, theta_h1)``).
    options : JointOptions, optional
        Spectrum family, cost, levels α0, α1, α_id, grid, ω* candidates and
        refinement rounds (defaults of :class:`JointOptions`).
    omega_star : float, optional
        Fix ω* instead of searching it.

    Returns
    -------
    JointDesign

    Raises
    ------
    InfeasibleDesignError
        β below the H0 cost of any informative diagnosis (``best_gamma`` holds the
        smallest β that works), or constraints incompatible at any cost.
    SolverError
        Solver failure (status attached).
    """
    settings, options = _joint_settings(admissible, h0, h1, beta, new_controller, options)
    setup = _setup(settings)
    result, w, tried = _best_over_candidates(
        setup, "joint", options.max_refinements, options.n_candidates, omega_star
    )
    return _result(result, w, setup, tried)


def separate_designs(
    admissible: AdmissibleSet,
    h0: Experiment,
    h1: Experiment,
    beta: float,
    new_controller: Any,
    *,
    options: JointOptions | None = None,
    use_prior: bool = True,
) -> JointDesign:
    """The baseline of (8.16): the two experiments designed one after the other.

    Stage 1 is the cheapest diagnosis alone (min J_r(Φ_det, θ_H1) s.t. β,
    (8.13), (8.17), ω* searched); stage 2 the cheapest re-identification meeting
    (8.15) with Φ_det fixed, using the diagnosis data as prior (``use_prior``) or
    not. The other arguments are those of :func:`joint_design`. Stage 1's
    solution with stage 2's is feasible for (8.16), so the joint optimum can
    only be cheaper.
    """
    settings, options = _joint_settings(
        admissible, h0, h1, beta, new_controller, options, use_prior
    )
    setup = _setup(settings)
    rounds = options.max_refinements
    first, w, tried = _best_over_candidates(setup, "diagnosis", rounds, options.n_candidates, None)
    second = _refined(_Problem(setup, w, "reidentification"), setup, first["det"], rounds)
    if second["status"] != "optimal":
        raise InfeasibleDesignError(
            "no re-identification experiment meets (8.15) after this diagnosis",
            constraint="re-identification accuracy (8.15)",
        )
    second["checks"] = first["checks"] + second["checks"]
    return _result(second, w, setup, tried)
