"""Recipe optimisation of the C6 crystalliser: the cooling profile that makes the best product.

The recipe (Bombois (2013) §9.5, C.54) is a cooling profile of the seeded C6 batch with a
*piecewise constant cooling rate* on ``n_intervals`` equal intervals, so that
the temperature is piecewise linear and continuous from T(0) = 323.15 K,

    T(t_{i+1}) = T(t_i) + r_i (t_{i+1} − t_i),      −r_max ≤ r_i ≤ 0,

(monotone cooling with a cooling-rate limit), T within the input bounds
303.15–323.15 K. Product quality is the seed mean size at the end of the batch
discounted by the mass of the crystals nucleated on the way,

    J(r) = L10,s(t_f) − w · φ_n(t_f),    φ_n = μ3,n / (μ3,s + μ3,n),

(w in µm per unit nucleated mass fraction; w ≈ L10 makes J the seed mean size
weighted by the seed mass fraction), maximised by IPOPT subject to the
metastable zone along the batch, C(t) ≤ Cm(T(t)) (no primary nucleation) and
S(t) ≥ S_min (the solution stays supersaturated: the kinetics switch off at
S = 0, a kink the NLP should not sit on). A small penalty ε Σ (r_{i+1} − r_i)²
on the changes of the rate keeps the problem well posed where J is flat (late
in the batch, after the solute is spent, the rate hardly matters).

The NLP is built once per model with θ as an NLP *parameter*: batch-to-batch
learning (:mod:`crystallization.batches`) re-solves it at every new estimate.
Derivatives come through CasADi's sensitivities of the integrators. The
integrator restarts only at the recipe's knots, where the cooling rate jumps,
with the path samples inside an interval as its output times; consecutive
intervals with the same sample pattern share one integrator chained by
``mapaccum`` (:func:`knot_trajectory`). Restarting at every sample as well
(:meth:`~casadi_oed.nonlinear.ODEModel.symbolic_samples`) gives the same
outputs to the integration tolerance at about twice the cost of the
constraint Jacobian.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import as_float_array, as_number, check_fields, count, known_fields, number
from casadi_oed.errors import (
    DimensionError,
    InfeasibleDesignError,
    InputError,
    InputTypeError,
    SolverError,
)
from casadi_oed.nonlinear import ODEModel, PiecewiseLinear
from casadi_oed.nonlinear.arguments import as_instance, as_optional

from .model import C6_DURATION, C6_TEMPERATURES

__all__ = [
    "Recipe",
    "RecipeOptimizer",
    "RecipeSettings",
    "cooling_profile",
    "knot_trajectory",
    "recipe_quality",
]

#: Where the path constraints and the quality are evaluated: every 60 s.
PATH_INTERVAL = 60.0
_ACCEPTED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@known_fields
@dataclass(frozen=True)
class RecipeSettings:
    """The recipe problem.

    Parameters
    ----------
    n_intervals : int
        Intervals of constant cooling rate over the batch.
    max_cooling_rate : float
        r_max in K/min (the rate limit of the jacket).
    nucleation_penalty : float
        w in µm per unit nucleated mass fraction.
    min_supersaturation : float
        S_min along the batch (relative supersaturation, dimensionless).
    smoothing : float
        ε, in µm per (K/min)² of change of the cooling rate.
    max_iterations : int
    tolerance : float
        IPOPT tolerance on the scaled problem.
    """

    n_intervals: int = 10
    max_cooling_rate: float = 1.5
    nucleation_penalty: float = 500.0
    min_supersaturation: float = 0.005
    smoothing: float = 0.5
    max_iterations: int = 200
    tolerance: float = 1e-8

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "n_intervals": count(1),
                "max_cooling_rate": number(lower=0, lower_open=True),
                "nucleation_penalty": number(lower=0),
                "min_supersaturation": number(lower=0),
                "smoothing": number(lower=0),
                "max_iterations": count(1),
                "tolerance": number(lower=0, upper=1, lower_open=True, upper_open=True),
            },
        )

    @property
    def knots(self) -> np.ndarray:
        """Times (s) of the rate changes, 0 … 1800."""
        return np.linspace(0.0, C6_DURATION, self.n_intervals + 1)


def cooling_profile(rates: Any, settings: RecipeSettings | None = None) -> PiecewiseLinear:
    """The temperature profile (K) of cooling rates ``rates`` (K/min) from 323.15 K."""
    settings = as_optional(settings, "settings", RecipeSettings, RecipeSettings)
    rates = as_float_array(rates, "rates", ndim=None).ravel()
    if rates.size != settings.n_intervals:
        raise DimensionError(
            f"rates must hold {settings.n_intervals} finite cooling rates (K/min), got {rates}"
        )
    steps = np.diff(settings.knots) / 60.0 * rates
    return PiecewiseLinear(
        settings.knots, max(C6_TEMPERATURES) + np.concatenate([[0], np.cumsum(steps)])
    )


def _path_times() -> np.ndarray:
    return np.arange(PATH_INTERVAL, C6_DURATION + 1e-9, PATH_INTERVAL)


def _interval_integrator(model: ODEModel, fractions: np.ndarray) -> ca.Function:
    """(z, p = (θ, T_a, T_b, h)) ↦ (z(b), z at ``fractions``) over one linear-input interval.

    Scaled states z = x/σ in normalised time τ ∈ [0, 1] (the scaling of the
    model's own integrators); ``fractions`` are the output times in τ, the
    last one 1.
    """
    n_x, n_u = model.n_states, model.n_inputs
    z, theta = ca.SX.sym("z", n_x), ca.SX.sym("theta", model.n_params)
    start, end = ca.SX.sym("u_start", n_u), ca.SX.sym("u_end", n_u)
    length, tau = ca.SX.sym("h"), ca.SX.sym("tau")
    scale = ca.DM(model.state_scale)
    rhs = model.base_functions["rhs"](
        scale * z, start + tau * (end - start), model.parameter_function(theta)
    )
    dae = {
        "x": z,
        "t": tau,
        "p": ca.vertcat(theta, start, end, length),
        "ode": length * rhs / scale,
    }
    integrator = ca.integrator(
        f"{model.name}_recipe_interval",
        model.settings.method,
        dae,
        0.0,
        fractions.tolist(),
        model.settings.options(),
    )
    state = ca.MX.sym("state", n_x)
    parameters = ca.MX.sym("p", integrator.numel_in("p"))
    block = integrator(x0=state, p=parameters)["xf"]
    return ca.Function(f"{model.name}_recipe_step", [state, parameters], [block[:, -1], block])


def knot_trajectory(model: ODEModel, knots: Any, times: Any) -> ca.Function:
    """Function (z0, θ, T) ↦ scaled states at ``times`` of a piecewise linear input.

    T (knots × n_u) are the input's values at ``knots``; the integrator restarts
    only at the knots (where the slope jumps), with the samples inside each
    interval as output times, and intervals with the same sample pattern are
    chained by one ``mapaccum``. Built once per knots and times; CasADi
    differentiates it with respect to T, θ and z0.

    Parameters
    ----------
    model : ODEModel
    knots : array_like
        Strictly increasing knot times.
    times : array_like
        Sampling times in (knots[0], knots[-1]].

    Returns
    -------
    casadi.Function
        Inputs ``z0`` (n_x), ``theta`` (k), ``T`` (knots × n_u); output ``Z``
        (n_x × samples).
    """
    knots = as_float_array(knots, "knots")
    times = as_float_array(times, "times")
    if np.any(np.diff(knots) <= 0) or times.min() <= knots[0] or times.max() > knots[-1]:
        raise InputError(
            f"knots must increase and times lie in (knots[0], knots[-1]], got knots {knots}, "
            f"times in [{times.min():g}, {times.max():g}]"
        )
    n_x, n_u = model.n_states, model.n_inputs
    initial, theta = ca.MX.sym("z0", n_x), ca.MX.sym("theta", model.n_params)
    values = ca.MX.sym("T", knots.size, n_u)
    intervals = []
    for index, (left, right) in enumerate(itertools.pairwise(knots)):
        inside = times[(times > left) & (times <= right)]
        fractions = np.union1d(np.round((inside - left) / (right - left), 12), [1.0])
        # Which output columns are samples (the interval's end need not be one).
        picked = np.isin(np.round(left + fractions * (right - left), 9), np.round(times, 9))
        intervals.append((index, right - left, fractions, picked))
    state, blocks = initial, []
    for _, group in itertools.groupby(intervals, key=lambda item: item[2].tobytes()):
        group = list(group)
        step = _interval_integrator(model, group[0][2])
        firsts = [item[0] for item in group]
        columns = ca.vertcat(
            ca.repmat(theta, 1, len(group)),
            values[firsts, :].T,
            values[[i + 1 for i in firsts], :].T,
            ca.DM([item[1] for item in group]).T,
        )
        _, states = step.mapaccum(len(group))(state, columns)
        picked = np.concatenate([item[3] for item in group])
        blocks.append(states[:, [int(i) for i in np.flatnonzero(picked)]])
        state = states[:, -1]
    return ca.Function(
        f"{model.name}_knot_trajectory",
        [initial, theta, values],
        [ca.horzcat(*blocks)],
        ["z0", "theta", "T"],
        ["Z"],
    )


def recipe_quality(
    model: ODEModel,
    profile: PiecewiseLinear,
    theta: Any = None,
    nucleation_penalty: float = RecipeSettings.nucleation_penalty,
) -> dict[str, float]:
    """J, L10,s(t_f), φ_n(t_f) and the worst path constraints of a profile on a model.

    Parameters
    ----------
    model : ODEModel
        A C6 model (:func:`crystallization.c6_model`), e.g. a true plant's.
    profile : PiecewiseLinear
        Temperatures (K) over the 1800 s batch.
    theta : array_like, optional
        The model's θ (nominal by default).
    nucleation_penalty : float
        w of J (µm).

    Returns
    -------
    dict
        ``quality`` J (µm), ``size`` L10,s(t_f) (µm), ``nucleated`` φ_n(t_f),
        ``metastable_margin`` min (Cm − C) (g/g, < 0: the zone was left),
        ``min_supersaturation`` min S, ``max_cooling_rate`` (K/min).

    Raises
    ------
    InputError
        A profile outside the input bounds.
    """
    as_instance(model, "model", ODEModel)
    if not isinstance(profile, PiecewiseLinear):
        raise InputTypeError(f"profile must be a PiecewiseLinear, got {type(profile).__name__}")
    nucleation_penalty = as_number(nucleation_penalty, "nucleation_penalty", lower=0)
    outputs = model.simulate(profile, _path_times(), theta).outputs
    names = list(model.output_names)
    size = float(outputs[-1, names.index("L10")])
    nucleated = float(outputs[-1, names.index("nucleated_fraction")])
    return {
        "quality": size - nucleation_penalty * nucleated,
        "size": size,
        "nucleated": nucleated,
        "metastable_margin": float(outputs[:, names.index("metastable_margin")].min()),
        "min_supersaturation": float(outputs[:, names.index("S")].min()),
        "max_cooling_rate": float(-60.0 * profile.rates().min()),
    }


@dataclass(frozen=True)
class Recipe:
    """An optimised recipe.

    Attributes
    ----------
    rates : numpy.ndarray
        Cooling rates r_i (K/min, ≤ 0).
    profile : PiecewiseLinear
        The temperatures (K).
    quality : float
        J predicted by the model it was optimised on (µm).
    size, nucleated : float
        L10,s(t_f) (µm) and φ_n(t_f) predicted.
    status : str
        IPOPT's return status.
    iterations : int
    """

    rates: np.ndarray
    profile: PiecewiseLinear
    quality: float
    size: float
    nucleated: float
    status: str
    iterations: int


class RecipeOptimizer:
    """The recipe NLP of a C6 model, built once, solved for any θ.

    Parameters
    ----------
    model : ODEModel
        A C6 model (:func:`crystallization.c6_model`); θ are its free parameters.
    settings : RecipeSettings, optional

    Notes
    -----
    :meth:`solve` raises :class:`~casadi_oed.errors.InfeasibleDesignError`
    naming the constraint (metastable zone, minimum supersaturation, lowest
    temperature) when IPOPT ends infeasible, and
    :class:`~casadi_oed.errors.SolverError` with IPOPT's status otherwise.
    """

    def __init__(self, model: ODEModel, settings: RecipeSettings | None = None) -> None:
        if not isinstance(model, ODEModel):
            raise InputTypeError(f"model must be an ODEModel, got {type(model).__name__}")
        missing = {"L10", "nucleated_fraction", "metastable_margin", "S"} - set(model.output_names)
        if missing:
            raise InputError(f"model must be a C6 crystalliser; it lacks outputs {sorted(missing)}")
        self.model = model
        self.settings = as_optional(settings, "settings", RecipeSettings, RecipeSettings)
        self._build()

    def _build(self) -> None:
        s, model = self.settings, self.model
        rates = ca.MX.sym("rates", s.n_intervals)
        theta = ca.MX.sym("theta", model.n_params)
        steps = ca.DM(np.diff(s.knots) / 60.0) * rates
        temperatures = max(C6_TEMPERATURES) + ca.vertcat(0, ca.cumsum(steps))
        outputs = self._path_outputs(theta, temperatures)
        names = list(model.output_names)
        size = outputs[names.index("L10"), -1]
        nucleated = outputs[names.index("nucleated_fraction"), -1]
        quality = size - s.nucleation_penalty * nucleated
        smoothing = s.smoothing * ca.sumsqr(ca.diff(rates))
        # Scaled to O(1): one unit of the objective is 10 µm of J. J/10 is lifted
        # into a variable q with the equality J/10 − q = 0 among the constraints:
        # the objective's gradient is then free, and J's gradient is one more row
        # of the constraint Jacobian, whose forward sensitivities (one direction
        # per rate) are computed anyway; a separate objective gradient would cost
        # another (adjoint) pass through the integrators at every iteration.
        lifted = ca.MX.sym("quality_over_10")
        objective = -(lifted - smoothing / 10.0)
        # Rows named for the error messages; margins in units of 1e-3 g/g.
        self._groups = [
            ("metastable zone C <= Cm(T)", outputs[names.index("metastable_margin"), :].T / 1e-3),
            (
                f"supersaturation S >= {s.min_supersaturation:g}",
                (outputs[names.index("S"), :].T - s.min_supersaturation) / 1e-3,
            ),
            (f"temperature T >= {min(C6_TEMPERATURES)} K", temperatures - min(C6_TEMPERATURES)),
        ]
        constraints = ca.vertcat(*[g for _, g in self._groups], quality / 10.0 - lifted)
        self._sizes = [int(g.numel()) for _, g in self._groups]
        self._solver = ca.nlpsol(
            f"{model.name}_recipe",
            "ipopt",
            {"x": ca.vertcat(rates, lifted), "p": theta, "f": objective, "g": constraints},
            {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.sb": "yes",
                "ipopt.hessian_approximation": "limited-memory",
                "ipopt.max_iter": s.max_iterations,
                "ipopt.tol": s.tolerance,
                "calc_lam_p": False,
                "show_eval_warnings": False,
            },
        )
        self._evaluate = ca.Function("recipe_terms", [rates, theta], [quality, size, nucleated])
        self._outputs = ca.Function("recipe_outputs", [rates, theta], [outputs])

    def _path_outputs(self, theta: ca.MX, temperatures: ca.MX) -> ca.MX:
        """Outputs (n_y × path samples) of the knot-restarted trajectory (see the module)."""
        model, times = self.model, _path_times()
        knots = self.settings.knots
        z0, _ = model.initial_function(theta)
        states = knot_trajectory(model, knots, times)(z0, theta, temperatures)
        template = PiecewiseLinear(knots, np.zeros(knots.size))
        inputs = (ca.DM(template.weights_at(times)) @ temperatures).T
        no_sensitivities = ca.MX.zeros(model.n_states * model.n_params, times.size)
        outputs, _ = model.output_function.map(times.size)(states, no_sensitivities, inputs, theta)
        return outputs

    def path_outputs(self, rates: Any, theta: Any = None) -> np.ndarray:
        """The NLP's outputs at the path samples (every 60 s), one row per sample.

        Parameters
        ----------
        rates : array_like
            Cooling rates (K/min), one per interval.
        theta : array_like, optional
            The model's θ (nominal by default).
        """
        rates = as_float_array(rates, "rates", ndim=None).ravel()
        if rates.size != self.settings.n_intervals:
            raise DimensionError(
                f"rates must hold {self.settings.n_intervals} cooling rates, got {rates.size}"
            )
        return np.asarray(self._outputs(rates, self.model.check_theta(theta))).T

    def solve(self, theta: Any = None, start: Any = None) -> Recipe:
        """The optimal recipe for the model at θ (nominal by default).

        Parameters
        ----------
        theta : array_like, optional
        start : array_like, optional
            Starting cooling rates (K/min); linear cooling over the batch by default.

        Raises
        ------
        InfeasibleDesignError
            The constraints cannot hold (IPOPT ends at an infeasible point): names
            the most violated one.
        SolverError
            IPOPT failed otherwise (status attached).
        """
        s = self.settings
        theta = self.model.check_theta(theta)
        linear = -(max(C6_TEMPERATURES) - min(C6_TEMPERATURES)) / (C6_DURATION / 60.0)
        if start is None:
            start = np.full(s.n_intervals, max(linear, -s.max_cooling_rate))
        start = np.clip(as_float_array(start, "start", ndim=None).ravel(), -s.max_cooling_rate, 0.0)
        if start.size != s.n_intervals:
            raise InputError(f"start must hold {s.n_intervals} cooling rates, got {start.size}")
        # Inequalities g >= 0, then the lifted objective's equality.
        inequalities = sum(self._sizes)
        try:
            lifted = float(self._evaluate(start, theta)[0]) / 10.0
            result = self._solver(
                x0=np.append(start, lifted),
                p=theta,
                lbx=np.append(np.full(s.n_intervals, -s.max_cooling_rate), -np.inf),
                ubx=np.append(np.zeros(s.n_intervals), np.inf),
                lbg=np.zeros(inequalities + 1),
                ubg=np.append(np.full(inequalities, np.inf), 0.0),
            )
        except RuntimeError as error:
            raise SolverError(
                f"IPOPT could not evaluate the recipe NLP of {self.model.name}: {error}",
                solver="ipopt",
                status="evaluation_error",
            ) from error
        stats = self._solver.stats()
        status = str(stats["return_status"])
        rates = np.clip(np.asarray(result["x"]).ravel()[:-1], -s.max_cooling_rate, 0.0)
        values = np.asarray(result["g"]).ravel()
        worst, violation, offset = "none", 0.0, 0
        for (name, _), size in zip(self._groups, self._sizes, strict=True):
            excess = float(max(0.0, -values[offset : offset + size].min()))
            if excess > violation:
                worst, violation = name, excess
            offset += size
        if status not in _ACCEPTED:
            if violation > 1e-6 or status == "Infeasible_Problem_Detected":
                raise InfeasibleDesignError(
                    f"the recipe of {self.model.name} cannot meet its constraints: '{worst}' is "
                    f"violated by {violation:.3g} (scaled units) at IPOPT's last point (status "
                    f"{status}); relax it or raise max_cooling_rate",
                    constraint=worst,
                )
            raise SolverError(
                f"IPOPT did not solve the recipe of {self.model.name}: {status}",
                solver="ipopt",
                status=status,
            )
        quality, size, nucleated = (float(v) for v in self._evaluate(rates, theta))
        return Recipe(
            rates=rates,
            profile=cooling_profile(rates, s),
            quality=quality,
            size=size,
            nucleated=nucleated,
            status=status,
            iterations=int(stats.get("iter_count", 0)),
        )
