"""The crystalliser under :class:`mpc.MPC`: supersaturation tracking with the nonlinear model.

:func:`sampled_model` turns the C6 :class:`~casadi_oed.nonlinear.ODEModel` —
the very object the kinetics are estimated with — into the discrete-time
:class:`~casadi_oed.nonlinear.NonlinearModel` that :class:`mpc.MPC` predicts
with: the temperature is held over each sampling interval (60 s, a
zero-order hold), the scaled states z = x/σ are advanced by ``substeps``
fourth-order Runge–Kutta steps of the model's own right-hand side and
parameter map θ ↦ p, and the held temperature is kept as a last state so that
the output, the supersaturation S = (C − Cs(T))/Cs(T), is a function of the
state (the MPC's models are strictly proper). Its θ are the model's free
parameters, so the MPC's information constraint (Bombois (2013) (7.7), :mod:`mpc.information`)
asks for information on the same kinetics the batch-to-batch learning estimates.

:func:`run_closed_loop` runs one batch: at every sample the true plant
(:class:`~crystallization.plant.TruePlant`, stepped by an :class:`mpc.Simulator`:
one CVODES call per 60 s hold, from the state the previous one reached) gives S
with noise; the MPC gets the plant's state (state feedback: the moments and C are
taken as known, e.g. from a state estimator — a simplification; the measured
S then does not enter the prediction) and the preview of S_ref, and returns the
next temperature. Past the end of the batch the preview is
:func:`batch_reference`'s: the recipe's final temperature held. The input bounds
303.15–323.15 K are hard; the metastable zone enters as the soft output bound
S ≤ S_max = 0.073, the metastable limit at 323.15 K and the smallest one over
the temperature range (a conservative constant bound, since the MPC's output
bounds are constants); monotone cooling at most 1.5 K/min is a hard bound on
the moves (``MPCSettings.rate_bounds``), and the log reports the largest
cooling rate that occurred.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import as_count, as_float_array, as_number
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.experiment import Experiment
from casadi_oed.nonlinear import NonlinearModel, ODEModel, PiecewiseLinear
from casadi_oed.nonlinear.arguments import as_instance, as_optional
from mpc import MPC, InformationConstraint, InformationSettings, MPCSettings, Simulator
from mpc.dimensions import check_shapes

from .model import C6_DURATION, C6_TEMPERATURES, metastable_limit, solubility
from .plant import TruePlant
from .recipe import RecipeSettings

__all__ = [
    "METASTABLE_SUPERSATURATION",
    "TRACKING_HORIZON",
    "ClosedLoopBatch",
    "batch_reference",
    "run_closed_loop",
    "sampled_model",
    "tracking_settings",
]

SAMPLING_INTERVAL = 60.0
#: Prediction horizon N_p of :func:`tracking_settings` (samples of 60 s).
TRACKING_HORIZON = 8


def _smallest_metastable_supersaturation() -> float:
    celsius = np.linspace(*(t - 273.15 for t in C6_TEMPERATURES), 201)
    saturation = solubility(celsius)
    return float(np.min((metastable_limit(celsius) - saturation) / saturation))


#: (Cm − Cs)/Cs at its smallest over 303.15–323.15 K (at 323.15 K): S ≤ this keeps C ≤ Cm.
METASTABLE_SUPERSATURATION = _smallest_metastable_supersaturation()


def sampled_model(
    model: ODEModel, interval: float = SAMPLING_INTERVAL, substeps: int = 4
) -> NonlinearModel:
    """The C6 model sampled every ``interval`` s under a held temperature (see the module).

    Parameters
    ----------
    model : ODEModel
        A C6 model (:func:`crystallization.c6_model`); its θ become the MPC model's θ.
    interval : float
        Sampling interval (s).
    substeps : int
        Runge–Kutta steps per interval.

    Returns
    -------
    NonlinearModel
        State (z, T) with z = x/σ, input T (K), output S, θ nominal.
    """
    if not isinstance(model, ODEModel):
        raise InputTypeError(f"model must be an ODEModel, got {type(model).__name__}")
    if "S" not in model.output_names or model.n_inputs != 1:
        raise InputError("model must be a C6 crystalliser (one input T, an output S)")
    interval = as_number(interval, "interval", lower=0, lower_open=True)
    substeps = as_count(substeps, "substeps", 1)
    scale = ca.DM(model.state_scale)
    rhs, output = model.base_functions["rhs"], model.base_functions["output"]
    parameters = model.parameter_function
    n_x, h = model.n_states, float(interval) / int(substeps)
    row = list(model.output_names).index("S")

    def update(state: Any, u: Any, theta: Any) -> Any:
        z, p = state[:n_x], parameters(theta)

        def slope(value: Any) -> Any:
            return rhs(scale * value, u, p) / scale

        for _ in range(int(substeps)):
            k1 = slope(z)
            k2 = slope(z + 0.5 * h * k1)
            k3 = slope(z + 0.5 * h * k2)
            k4 = slope(z + h * k3)
            z = z + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.vertcat(z, u)

    def measured(state: Any, theta: Any) -> Any:
        return output(scale * state[:n_x], state[n_x], parameters(theta))[row]

    initial = np.asarray(model.base_functions["initial_state"](model.nominal)).ravel()
    return NonlinearModel(
        update,
        measured,
        n_x + 1,
        theta=model.nominal_theta,
        initial_state=np.concatenate([initial / model.state_scale, [max(C6_TEMPERATURES)]]),
    )


def tracking_settings(horizon: int = TRACKING_HORIZON) -> MPCSettings:
    """MPC settings of the supersaturation tracking (weights in units of S = 0.001, 1 K)."""
    horizon = as_count(horizon, "horizon", 1)
    return MPCSettings(
        prediction_horizon=horizon,
        output_weight=1e6,
        rate_weight=0.5,
        input_bounds=(min(C6_TEMPERATURES), max(C6_TEMPERATURES)),
        output_bounds=(0.0, METASTABLE_SUPERSATURATION),
        # Monotone cooling at most r_max = 1.5 K/min: each 60 s move in [−1.5, 0] K.
        rate_bounds=(-RecipeSettings.max_cooling_rate * SAMPLING_INTERVAL / 60.0, 0.0),
        slack_weight=1e6,
        slack_quadratic_weight=1e8,
    )


def batch_reference(
    model: ODEModel, profile: PiecewiseLinear, theta: Any = None, horizon: int = TRACKING_HORIZON
) -> np.ndarray:
    """S_ref of a recipe at 60 … 1800 s, then ``horizon`` samples with its last T held.

    Over its last ``horizon`` steps the MPC predicts past the end of the batch.
    Holding S at its final value there (the MPC pads a short preview so) needs
    ever faster cooling as the crystals grow: for a learned recipe that ends
    near 38 °C cooling at 1 K/min, the plan past the batch runs at the
    1.5 K/min limit into the 30 °C bound, and the optimum gives up the tracking
    of the batch's last minutes for that unreachable tail (RMS(S − S_ref) 1.2e-3
    with the learned kinetics, against 1e-5 – 6e-5 on the other recipes). The
    tail here is what the model predicts with the recipe's final temperature
    held: reachable by holding T, so the last minutes are tracked like the rest.

    Parameters
    ----------
    model : ODEModel
        The C6 model whose S is the reference.
    profile : PiecewiseLinear
        The recipe's temperature profile over 0 … 1800 s.
    theta : array_like, optional
        θ of ``model`` (nominal by default).
    horizon : int
        Samples past the batch end (the MPC's prediction horizon).

    Returns
    -------
    numpy.ndarray, shape (30 + horizon,)
        The batch's 30 values (as ``model.simulate`` gives them), then the tail.
    """
    if not isinstance(profile, PiecewiseLinear):
        raise InputTypeError(f"profile must be a PiecewiseLinear, got {type(profile).__name__}")
    horizon = as_count(horizon, "horizon", 1)
    row = list(model.output_names).index("S")
    times = np.arange(SAMPLING_INTERVAL, C6_DURATION + 1e-9, SAMPLING_INTERVAL)
    batch = model.simulate(profile, times, theta).outputs[:, row]
    # The recipe's final temperature held past the batch end.
    end = C6_DURATION + horizon * SAMPLING_INTERVAL
    held = PiecewiseLinear(
        np.append(profile.times, end), np.vstack([profile.values, profile.values[-1:]])
    )
    after = np.arange(1, horizon + 1) * SAMPLING_INTERVAL + C6_DURATION
    tail = model.simulate(held, np.concatenate([times, after]), theta).outputs[times.size :, row]
    return np.concatenate([batch, tail])


@dataclass(frozen=True)
class ClosedLoopBatch:
    """One closed-loop batch.

    Attributes
    ----------
    times : numpy.ndarray
        t = 60 … 1800 s (the samples after each move).
    temperatures : numpy.ndarray
        T applied on [t − 60, t).
    supersaturation : numpy.ndarray
        The plant's noise-free S at ``times``.
    reference : numpy.ndarray
    tracking_error : float
        RMS of S − S_ref.
    max_cooling_rate : float
        Largest |ΔT| per minute applied (K/min).
    max_supersaturation : float
    solve_times : numpy.ndarray
        Seconds per MPC step.
    information : numpy.ndarray or None
        Information collected by the MPC's information constraint (σ_S² given).
    margin : float or None
        λ_min of the whitened excess over the requirement (≥ 0: met).
    failures : int
        Steps whose solve failed (fallback used).
    """

    times: np.ndarray
    temperatures: np.ndarray
    supersaturation: np.ndarray
    reference: np.ndarray
    tracking_error: float
    max_cooling_rate: float
    max_supersaturation: float
    solve_times: np.ndarray
    information: np.ndarray | None
    margin: float | None
    failures: int


def run_closed_loop(
    model: ODEModel,
    reference: Any,
    *,
    rng: np.random.Generator,
    plant: TruePlant | None = None,
    theta: Any = None,
    noise_std: float = 1e-3,
    settings: MPCSettings | None = None,
    requirement: Any = None,
    information_settings: InformationSettings | None = None,
) -> ClosedLoopBatch:
    """One batch of the plant under the MPC tracking ``reference`` (S from 60 s on).

    Parameters
    ----------
    model : ODEModel
        The C6 model of the MPC (its θ the kinetics, e.g. the learned ones).
    reference : array_like, shape (30,) or (30 + k,)
        S_ref at 60 … 1800 s; values past 1800 s are the preview the MPC's
        horizon sees beyond the batch (:func:`batch_reference`; without them
        the MPC holds the last value).
    rng : numpy.random.Generator
        Noise of the measured S.
    plant : TruePlant, optional
    theta : array_like, optional
        θ of the MPC's model (nominal by default).
    noise_std : float
        σ_S of the measured supersaturation.
    settings : MPCSettings, optional
        :func:`tracking_settings` by default.
    requirement : array_like, shape (k, k), optional
        Required information R (Bombois (2013) (7.7)) over the batch: adds the
        :class:`mpc.InformationConstraint`, so the MPC excites the kinetics itself.
    information_settings : InformationSettings, optional
        Its settings (default: a ±1 K start pattern and a 30 % reserve at the
        end of the batch, ``lead = 0.3``: a receding horizon of 8 min plans the
        excitation late and then postpones it).
    """
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    plant = as_optional(plant, "plant", TruePlant, TruePlant)
    noise_std = as_number(noise_std, "noise_std", lower=0)
    if settings is not None:
        as_instance(settings, "settings", MPCSettings)
    if information_settings is not None:
        as_instance(information_settings, "information_settings", InformationSettings)
    times = np.arange(SAMPLING_INTERVAL, C6_DURATION + 1e-9, SAMPLING_INTERVAL)
    reference = as_float_array(reference, "reference", ndim=None).ravel()
    if reference.size < times.size:
        raise DimensionError(
            f"reference must hold at least {times.size} values, got {reference.size}"
        )
    sampled = sampled_model(model)
    theta = model.check_theta(theta)
    information = None
    if requirement is not None:
        information = InformationConstraint(
            requirement,
            Experiment(sampled, theta, noise_std**2, times.size),
            settings=information_settings or InformationSettings(dither=1.0, lead=0.3),
        )
    controller = MPC(sampled, settings or tracking_settings(), information)
    controller.update_parameters(theta)
    controller.reset(previous_input=max(C6_TEMPERATURES))
    # The plant's noise-free S; the sensor's noise is added where the MPC reads it.
    simulator = Simulator(
        plant.model,
        sampling_time=SAMPLING_INTERVAL,
        initial_input=max(C6_TEMPERATURES),
        output="S",
    )
    check_shapes(controller, "the MPC", simulator, "the plant")
    temperatures, supersaturation, solve_times, failures = [], [], [], 0
    state, measured = sampled.initial_state(), simulator.reset()
    scale = plant.model.state_scale
    for step in range(times.size):
        controller.set_state(state)
        u = controller.step(measured + noise_std * rng.standard_normal(), reference[step:])
        solve_times.append(controller.last_solution.solve_time)
        failures += int(not controller.last_solution.success)
        temperatures.append(u)
        measured = simulator.step(u)
        supersaturation.append(measured)
        state = np.concatenate([simulator.state / scale, [u]])
    return _batch(
        times,
        temperatures,
        supersaturation,
        reference[: times.size],
        solve_times,
        failures,
        information,
    )


def _batch(
    times: np.ndarray,
    temperatures: list[float],
    supersaturation: list[float],
    reference: np.ndarray,
    solve_times: list[float],
    failures: int,
    information: InformationConstraint | None,
) -> ClosedLoopBatch:
    temperatures = np.asarray(temperatures)
    supersaturation = np.asarray(supersaturation)
    steps = np.diff(np.concatenate([[max(C6_TEMPERATURES)], temperatures]))
    collected = margin = None
    if information is not None:
        collected, margin = information.collected, information.margin()
    return ClosedLoopBatch(
        times=times,
        temperatures=temperatures,
        supersaturation=supersaturation,
        reference=reference,
        tracking_error=float(np.sqrt(np.mean((supersaturation - reference) ** 2))),
        max_cooling_rate=float(np.max(-steps) / (SAMPLING_INTERVAL / 60.0)),
        max_supersaturation=float(supersaturation.max()),
        solve_times=np.asarray(solve_times),
        information=collected,
        margin=margin,
        failures=failures,
    )
