"""The information requirement of the informed NMPC, what the input can reach, and its benefit.

The MPC measures the supersaturation S only (σ_S = 1e-3). Its information
(6.7) on θ = (log kb, log b, log kg, log g) along the plain NMPC batch has
eigenvalues from about 8e-4 (almost pure log kb: nucleation hardly moves S) to
1.5e5. Asking for "1.5 × the plain batch's information" in every direction
(the earlier requirement) asks for 1.5 × the nucleation information too, and
:func:`best_open_loop` shows that no input within the MPC's own bounds
(303.15–323.15 K, monotone cooling at most 1.5 K/min, 0 ≤ S ≤ S_max) reaches
more than about 1.0 × the plain batch in that direction: the requirement is
unreachable, not just hard for a receding horizon.

The requirement used instead is a bound per parameter (Bombois (2013),
eq. (7.7)): the variances of the growth parameters log kg and log g, which govern the
S the MPC predicts and tracks, are to be at most 1/``divisor`` of the plain
batch's. :func:`growth_requirement` writes it as one matrix,

    P⁻¹ ⪰ R = E diag(1/v) Eᵀ   ⇔   [P]_{EE} ⪯ diag(v)   (E selects log kg, log g),

which implies [P]_ii ≤ v_i for each of them (it is sufficient, not necessary:
it bounds the 2×2 growth block of P by diag(v)). :func:`window_information`
recomputes the window's information from the applied temperatures with CVODES
(independently of the MPC's Runge–Kutta model), at the MPC's θ or at the
plant's θ0; :func:`growth_monte_carlo` refits the kinetics from noisy plant
data along a batch's temperatures and returns the estimation errors.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from scipy.linalg import eigh

from casadi_oed.checks import as_count, as_float_array, as_number, check_positive_definite
from casadi_oed.criteria import Criterion
from casadi_oed.errors import DimensionError, InputError, InputTypeError, SolverError
from casadi_oed.identification import Prior
from casadi_oed.nonlinear import (
    BatchExperiment,
    Estimator,
    ODEModel,
    PiecewiseConstant,
    fisher_information,
)
from mpc import InformationSettings, Sensitivities

from .closed_loop import (
    METASTABLE_SUPERSATURATION,
    SAMPLING_INTERVAL,
    ClosedLoopBatch,
    run_closed_loop,
    sampled_model,
)
from .model import C6_DURATION, C6_TEMPERATURES
from .plant import TruePlant
from .recipe import RecipeSettings

__all__ = [
    "GROWTH_PARAMETERS",
    "INFORMED_SETTINGS",
    "InformedStudy",
    "OpenLoopExcitation",
    "best_open_loop",
    "growth_monte_carlo",
    "growth_requirement",
    "informed_study",
    "reachable_multiple",
    "window_information",
]

#: The parameters the informed NMPC's requirement bounds.
GROWTH_PARAMETERS = ("log kg", "log g")
#: Settings of the informed NMPC's information constraint. The receding horizon
#: of 8 samples plans the excitation late and the realised information lags the
#: plans, hence a reserve: R is to be met after 15 of the 30 samples (lead 0.5),
#: aiming 25 % above it. The planned sensitivities are linearised once per step
#: (:attr:`mpc.Sensitivities.LINEARISED`): about 15× less CPU per step than
#: propagating them inside the NLP. Measured on the main study's learned
#: kinetics: t = 2.47 (RMS 1.41e-2), exact sensitivities t = 2.34 (RMS 1.4e-2).
INFORMED_SETTINGS = InformationSettings(
    dither=1.0, lead=0.5, backoff=0.25, sensitivities=Sensitivities.LINEARISED
)
_N = round(C6_DURATION / SAMPLING_INTERVAL)


def growth_requirement(
    information: Any,
    names: Sequence[str],
    divisor: float = 2.0,
    parameters: Sequence[str] = GROWTH_PARAMETERS,
) -> np.ndarray:
    """R = E diag(d / [P]_ii) Eᵀ, d = ``divisor``, P the inverse of ``information``.

    Parameters
    ----------
    information : array_like, shape (k, k)
        Information of the reference batch (the plain NMPC's), invertible.
    names : sequence of str
        Parameter names of θ (``model.parameter_names``).
    divisor : float
        > 1: each bounded variance becomes at most 1/divisor of the reference's.
    parameters : sequence of str
        Names of the bounded parameters.
    """
    information = as_float_array(information, "information", ndim=2)
    names = list(names)
    if information.shape != (len(names), len(names)):
        raise DimensionError(f"information must be {len(names)}x{len(names)}")
    divisor = as_number(divisor, "divisor", lower=1, lower_open=True)
    unknown = [p for p in parameters if p not in names]
    if unknown or not parameters:
        raise InputError(f"parameters must be some of {names}, got {list(parameters)}")
    information = check_positive_definite(information, "information")
    variances = np.diag(np.linalg.inv(information))
    requirement = np.zeros_like(information)
    for name in parameters:
        i = names.index(name)
        requirement[i, i] = divisor / variances[i]
    return requirement


def reachable_multiple(information: Any, requirement: Any) -> float:
    """The largest t with ``information`` ⪰ t · ``requirement`` (≥ 1: the requirement is met)."""
    information = check_positive_definite(information, "information")
    requirement = as_float_array(requirement, "requirement", ndim=2)
    if requirement.shape != information.shape:
        raise DimensionError(
            f"requirement must have the information's shape {information.shape}, got "
            f"{requirement.shape}"
        )
    largest = float(eigh(requirement, information, eigvals_only=True).max())
    return np.inf if largest <= 0 else 1.0 / largest


@dataclass(frozen=True)
class OpenLoopExcitation:
    """The best open-loop input for a requirement within the MPC's bounds.

    Attributes
    ----------
    temperatures : numpy.ndarray
        T per 60 s move (K).
    multiple : float
        Largest t with I(T) ⪰ t R (the MPC's information convention).
    status : str
        IPOPT's status.
    """

    temperatures: np.ndarray
    multiple: float
    status: str


def best_open_loop(
    model: ODEModel, requirement: Any, start: Any, theta: Any = None
) -> OpenLoopExcitation:
    """max t s.t. I(u) ⪰ t R over the 30 moves, within the bounds of the informed NMPC.

    I(u) is the MPC's information: Σ_{t<30} ψ(t)ψ(t)ᵀ/σ_S² of the sampled
    model (:func:`~crystallization.closed_loop.sampled_model`) at ``theta``
    (the model's nominal θ by default). The bounds are the MPC's, as hard
    constraints: 303.15–323.15 K, each move in [−1.5, 0] K from 323.15 K,
    0 ≤ S ≤ S_max at every sample. A
    local optimum (the problem is not convex): an upper bound on the MPC's
    reach only in that sense; started from ``start`` (e.g. the plain batch).

    Raises
    ------
    SolverError
        IPOPT did not converge.
    """
    sampled = sampled_model(model)
    k = model.n_params
    point = ca.DM(model.check_theta(theta))
    requirement = np.asarray(requirement, dtype=float)
    start = np.asarray(start, dtype=float).ravel()
    if requirement.shape != (k, k) or start.size != _N:
        raise InputError(f"requirement must be {k}x{k} and start hold {_N} temperatures")
    u, theta = ca.SX.sym("u", _N), ca.SX.sym("theta", k)
    state, outputs = ca.DM(sampled.initial_state()), []
    for step in range(_N):
        outputs.append(sampled.output(state, theta))
        state = sampled.update(state, 0.0, u[step], theta)
    outputs.append(sampled.output(state, theta))
    supersaturation = ca.vertcat(*outputs)
    nominal = point
    psi = ca.substitute(ca.jacobian(supersaturation[:_N], theta), theta, nominal)
    information = psi.T @ psi / 1e-6
    evaluate = ca.Function("information", [u], [information])
    initial = np.asarray(evaluate(start))
    start_multiple = reachable_multiple(initial, requirement)
    # Scaled by the start's information so that the 1e-3…1e5 spread stays O(1).
    scale = ca.DM(np.diag(1.0 / np.sqrt(np.diag(initial))))
    level = ca.SX.sym("t")
    rows, columns = np.tril_indices(k)
    entries = ca.SX.sym("L", rows.size)
    factor = ca.SX(k, k)
    for index, (i, j) in enumerate(zip(rows, columns, strict=True)):
        factor[i, j] = entries[index]
    residual = scale @ (information - level * ca.DM(requirement)) @ scale - factor @ factor.T
    moves = u - ca.vertcat(max(C6_TEMPERATURES), u[:-1])
    nominal_s = ca.substitute(supersaturation, theta, nominal)
    rate = RecipeSettings.max_cooling_rate * SAMPLING_INTERVAL / 60.0
    g = ca.vertcat(*[residual[i, j] for i, j in zip(rows, columns, strict=True)], moves, nominal_s)
    lbg = np.concatenate([np.zeros(rows.size), np.full(_N, -rate), np.zeros(_N + 1)])
    ubg = np.concatenate(
        [np.zeros(rows.size), np.zeros(_N), np.full(_N + 1, METASTABLE_SUPERSATURATION)]
    )
    shifted = np.diag(1 / np.sqrt(np.diag(initial)))
    shifted = shifted @ (initial - 0.98 * start_multiple * requirement) @ shifted
    cholesky = np.linalg.cholesky(0.5 * (shifted + shifted.T))[rows, columns]
    solver = ca.nlpsol(
        "best_open_loop",
        "ipopt",
        {"x": ca.vertcat(u, level, entries), "f": -level / start_multiple, "g": g},
        {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": 3000,
            # Started at a feasible point near its own optimum: a small barrier keeps
            # IPOPT from leaving it for the poorer local optimum at low temperatures.
            "ipopt.mu_init": 1e-6,
            "ipopt.warm_start_init_point": "yes",
            "ipopt.bound_push": 1e-9,
            "ipopt.bound_frac": 1e-9,
        },
    )
    result = solver(
        x0=np.concatenate([start, [0.98 * start_multiple], cholesky]),
        lbx=np.concatenate(
            [np.full(_N, min(C6_TEMPERATURES)), [-np.inf], np.where(rows == columns, 0, -np.inf)]
        ),
        ubx=np.concatenate(
            [np.full(_N, max(C6_TEMPERATURES)), [np.inf], np.full(rows.size, np.inf)]
        ),
        lbg=lbg,
        ubg=ubg,
    )
    status = str(solver.stats()["return_status"])
    if not solver.stats()["success"]:
        raise SolverError(
            f"IPOPT did not solve the best open-loop excitation: {status}", "ipopt", status
        )
    temperatures = np.clip(np.asarray(result["x"][:_N]).ravel(), *sorted(C6_TEMPERATURES))
    multiple = reachable_multiple(np.asarray(evaluate(temperatures)), requirement)
    return OpenLoopExcitation(temperatures, multiple, status)


def _direction(vector: np.ndarray, names: Sequence[str]) -> str:
    """A unit vector in the parameter names, largest components first."""
    order = np.argsort(-np.abs(vector))
    sign = np.sign(vector[order[0]])
    return " ".join(f"{sign * vector[i]:+.2f}·{names[i]}" for i in order if abs(vector[i]) >= 0.05)


def _window_experiment(temperatures: Any, times: Any) -> BatchExperiment:
    temperatures = np.asarray(temperatures, dtype=float).ravel()
    if temperatures.size != _N:
        raise InputError(f"temperatures must hold {_N} values, got {temperatures.size}")
    edges = SAMPLING_INTERVAL * np.arange(_N + 1)
    return BatchExperiment(PiecewiseConstant(edges, temperatures), times, (1e-6,), ("S",))


def window_information(model: ODEModel, temperatures: Any, theta: Any = None) -> np.ndarray:
    """The MPC window's S-information (σ_S = 1e-3) of held temperatures, by CVODES.

    The window's samples are S before each move, t = 0, 60, …, 1740 s (that at
    t = 0 carries no information), as in :class:`mpc.InformationTracker`.
    """
    times = SAMPLING_INTERVAL * np.arange(1, _N)
    return fisher_information(model, _window_experiment(temperatures, times), theta).information


def _check_common(rng: Any, prior: Any, plant: Any) -> None:
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if not isinstance(prior, Prior):
        raise InputTypeError(f"prior must be a Prior, got {type(prior).__name__}")
    if plant is not None and not isinstance(plant, TruePlant):
        raise InputTypeError(f"plant must be a TruePlant, got {type(plant).__name__}")


def growth_monte_carlo(
    model: ODEModel,
    temperatures: Any,
    prior: Prior,
    *,
    runs: int,
    rng: np.random.Generator,
    plant: TruePlant | None = None,
) -> np.ndarray:
    """Estimation errors θ̂ − θ0 from ``runs`` noisy plant batches under ``temperatures``.

    Each run measures the plant's S after every move (60 … 1800 s, σ_S = 1e-3)
    and refits θ with the Gaussian ``prior`` (9.1) — the S data alone cannot
    place log kb. The inputs are replayed open loop (the closed loop's noise
    would change them slightly).

    Raises
    ------
    SolverError
        A fit failed (IPOPT's status attached by the estimator).
    """
    runs = as_count(runs, "runs", 2)
    _check_common(rng, prior, plant)
    plant = plant or TruePlant()
    times = SAMPLING_INTERVAL * np.arange(1, _N + 1)
    experiment = _window_experiment(temperatures, times)
    clean = plant.model.simulate(experiment.profile, times).outputs
    clean = clean[:, list(plant.model.output_names).index("S")]
    estimator = Estimator(model, [experiment])
    truth = plant.theta(model)
    errors = []
    for _ in range(runs):
        measured = clean + 1e-3 * rng.standard_normal(clean.shape)
        fit = estimator.fit([measured[:, None]], theta_init=prior.theta, prior=prior)
        errors.append(fit.theta - truth)
    return np.array(errors)


@dataclass(frozen=True)
class InformedStudy:
    """The informed NMPC batch against the plain one (see :func:`informed_study`).

    Attributes
    ----------
    run : ClosedLoopBatch
        The informed batch.
    requirement : numpy.ndarray
        R of :func:`growth_requirement`.
    old_reach : float
        Largest t with I(u) ⪰ t · I_plain over the best open-loop input: the
        old requirement 1.5 × I_plain is reachable only if t ≥ 1.5.
    new_reach : float
        Largest t with I(u) ⪰ t R over the best open-loop input.
    multiple_nominal, multiple_true : float
        Largest t with I ⪰ t R for the informed batch's temperatures, by CVODES,
        at the MPC's θ and at the plant's θ0 (≥ 1: met).
    variance_ratios : dict
        Monte Carlo variance informed / plain of each bounded parameter.
    variance_standard_error : float
        Standard error of the log of such a ratio, √(4/(runs − 1)).
    criteria : tuple of Criterion
        The checks, then the numbers without a target (``passed=None``).
    """

    run: ClosedLoopBatch
    requirement: np.ndarray
    old_reach: float
    new_reach: float
    multiple_nominal: float
    multiple_true: float
    variance_ratios: dict[str, float]
    variance_standard_error: float
    criteria: tuple[Criterion, ...] = ()


def _held(run: ClosedLoopBatch) -> bool:
    """Whether the batch kept the T bounds, the cooling rate and 0 ≤ S ≤ S_max."""
    steps = np.diff(np.concatenate([[max(C6_TEMPERATURES)], run.temperatures]))
    rate = RecipeSettings.max_cooling_rate * SAMPLING_INTERVAL / 60.0
    low, high = sorted(C6_TEMPERATURES)
    return (
        bool(np.all((run.temperatures >= low - 1e-9) & (run.temperatures <= high + 1e-9)))
        and bool(np.all((steps >= -rate - 1e-6) & (steps <= 1e-6)))
        and 0.0 <= float(run.supersaturation.min())
        and float(run.supersaturation.max()) <= METASTABLE_SUPERSATURATION
    )


def _variance_ratios(
    model: ODEModel,
    batches: dict[str, ClosedLoopBatch],
    prior: Prior,
    *,
    runs: int,
    rng: np.random.Generator,
    plant: TruePlant,
) -> tuple[dict[str, float], dict[str, float]]:
    """Monte Carlo variance ratios informed / plain of the growth parameters, and predicted."""
    errors = {
        label: growth_monte_carlo(model, batch.temperatures, prior, runs=runs, rng=rng, plant=plant)
        for label, batch in batches.items()
    }
    names = list(model.parameter_names)
    ratios = {
        name: float(
            np.var(errors["informed"][:, names.index(name)], ddof=1)
            / np.var(errors["plain"][:, names.index(name)], ddof=1)
        )
        for name in GROWTH_PARAMETERS
    }
    # The same ratios from the information of the refits' data plus the prior (9.2).
    truth = plant.theta(model)
    predicted = {}
    for label, batch in batches.items():
        experiment = _window_experiment(
            batch.temperatures, SAMPLING_INTERVAL * np.arange(1, _N + 1)
        )
        information = fisher_information(model, experiment, truth).information
        predicted[label] = np.diag(np.linalg.inv(information + prior.information))
    predicted_ratios = {
        name: float(
            predicted["informed"][names.index(name)] / predicted["plain"][names.index(name)]
        )
        for name in GROWTH_PARAMETERS
    }
    return ratios, predicted_ratios


def _informed_criteria(
    result: InformedStudy,
    plain: ClosedLoopBatch,
    old_check: float,
    plain_information: np.ndarray,
    names: Sequence[str],
    *,
    divisor: float,
    runs: int,
    predicted_ratios: dict[str, float],
) -> tuple[Criterion, ...]:
    """The checks of the informed batch and its tracking cost (a measurement)."""
    run, requirement, error = result.run, result.requirement, result.variance_standard_error
    values, vectors = np.linalg.eigh(plain_information)
    nominal, true = result.multiple_nominal, result.multiple_true
    return (
        Criterion(
            "the old requirement (1.5 × the plain information) is unreachable within the bounds",
            result.old_reach < 1.5,
            f"best open-loop input reaches {result.old_reach:.3f} × the plain information in its "
            f"weakest direction ({old_check:.3f} recomputed by CVODES; eigenvalues of the plain "
            "information "
            f"{', '.join(f'{w:.1e}' for w in values)}; the weakest is "
            f"{_direction(vectors[:, 0], names)})",
        ),
        Criterion(
            f"growth requirement (var log kg, log g ÷ {divisor:g}) reachable open loop",
            result.new_reach >= 1.0,
            f"best open-loop input reaches {result.new_reach:.2f} × R (plain batch "
            f"{reachable_multiple(plain_information, requirement):.2f} × R)",
        ),
        Criterion(
            "informed NMPC meets the growth requirement on the true plant",
            run.margin is not None and run.margin >= 0 and nominal >= 1 and true >= 1,
            f"MPC margin {run.margin:.3f}; I ⪰ t R with t = {nominal:.3f} (CVODES, MPC's θ), "
            f"{true:.3f} (CVODES, plant θ0)",
        ),
        Criterion(
            "informed NMPC holds T bounds, 0 ≤ ΔT ≤ 1.5 K per move and 0 ≤ S ≤ S_max at every step",
            _held(run) and run.failures == 0,
            f"T {run.temperatures.min():.2f}–{run.temperatures.max():.2f} K, max cooling "
            f"{run.max_cooling_rate:.6f} K/min, S {run.supersaturation.min():.4f}–"
            f"{run.max_supersaturation:.4f} (S_max {METASTABLE_SUPERSATURATION:.4f}), "
            f"failed solves {run.failures}",
        ),
        Criterion(
            f"informed batch's estimates better ({runs} Monte Carlo refits per batch, prior (9.1))",
            all(np.log(r) + 2 * error < 0 for r in result.variance_ratios.values()),
            "variance informed / plain "
            + ", ".join(f"{n} {r:.2f}" for n, r in result.variance_ratios.items())
            + f" (±2 SE of the log ratio: ×/÷ {np.exp(2 * error):.2f}); predicted by the "
            "information at θ0 with the prior: "
            + ", ".join(f"{n} {r:.2f}" for n, r in predicted_ratios.items()),
        ),
        # No target for what the excitation may cost in tracking: a number, not a check.
        Criterion(
            "tracking cost of the excitation (informed vs plain NMPC)",
            None,
            f"RMS(S − S_ref) {run.tracking_error:.2e} vs {plain.tracking_error:.2e} "
            f"({run.tracking_error / plain.tracking_error:.1f}×); median step "
            f"{np.median(run.solve_times):.2f} s",
        ),
    )


def informed_study(
    model: ODEModel,
    plain: ClosedLoopBatch,
    plain_information: Any,
    reference: Any,
    *,
    rng: np.random.Generator,
    prior: Prior,
    theta: Any = None,
    plant: TruePlant | None = None,
    divisor: float = 2.0,
    runs: int = 150,
) -> InformedStudy:
    """The informed NMPC batch for :func:`growth_requirement`, checked and compared with ``plain``.

    Parameters
    ----------
    model : ODEModel
        The MPC's C6 model.
    plain : ClosedLoopBatch
        The plain NMPC batch on the same reference, with the same θ.
    plain_information : array_like
        Its window information at θ (the MPC's convention, :class:`mpc.InformationTracker`).
    reference : array_like
        S_ref at 60 … 1800 s, optionally followed by the preview past the batch
        end (:func:`~crystallization.closed_loop.batch_reference`).
    rng : numpy.random.Generator
    prior : Prior
        Of the Monte Carlo refits (9.1).
    theta : array_like, optional
        θ of the MPC's model (e.g. the learned kinetics; nominal by default): ψ
        and hence the information are evaluated there.
    plant : TruePlant, optional
    divisor : float
        The growth variances ÷ ``divisor`` of the plain batch's.
    runs : int
        Monte Carlo refits per batch.
    """
    if not isinstance(plain, ClosedLoopBatch):
        raise InputTypeError(f"plain must be a ClosedLoopBatch, got {type(plain).__name__}")
    _check_common(rng, prior, plant)
    divisor = as_number(divisor, "divisor", lower=1, lower_open=True)
    runs = as_count(runs, "runs", 2)
    plant = plant or TruePlant()
    plain_information = as_float_array(plain_information, "plain_information", ndim=2)
    theta = model.check_theta(theta)
    old = best_open_loop(model, plain_information, plain.temperatures, theta)
    old_check = reachable_multiple(
        window_information(model, old.temperatures, theta), plain_information
    )
    requirement = growth_requirement(plain_information, model.parameter_names, divisor)
    new = best_open_loop(model, requirement, plain.temperatures, theta)
    run = run_closed_loop(
        model,
        reference,
        rng=rng,
        plant=plant,
        theta=theta,
        requirement=requirement,
        information_settings=INFORMED_SETTINGS,
    )
    truth = plant.theta(model)
    nominal = reachable_multiple(window_information(model, run.temperatures, theta), requirement)
    true = reachable_multiple(window_information(model, run.temperatures, truth), requirement)
    ratios, predicted_ratios = _variance_ratios(
        model, {"plain": plain, "informed": run}, prior, runs=runs, rng=rng, plant=plant
    )
    # Two independent sample variances: the log of their ratio has SE √(2/(n−1) · 2).
    error = float(np.sqrt(4.0 / (runs - 1)))
    result = InformedStudy(
        run, requirement, old.multiple, new.multiple, nominal, true, ratios, error
    )
    criteria = _informed_criteria(
        result,
        plain,
        old_check,
        plain_information,
        model.parameter_names,
        divisor=divisor,
        runs=runs,
        predicted_ratios=predicted_ratios,
    )
    return dataclasses.replace(result, criteria=criteria)
