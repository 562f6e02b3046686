"""Iterative learning control of the supersaturation (Bombois (2013) §9.5, C.48, C.54).

The alternative to model learning that C.54 compares it with: no kinetics are
re-estimated; the cooling rates are corrected from batch to batch so that the
plant's supersaturation follows a reference S_ref(t) — the supersaturation
the recipe optimised on the nominal model predicts (controlling S rather than
T is what makes a recipe robust to kinetic errors).

Lifted form. Over a batch the cooling rates r (n values) map to the
supersaturation at the 30 measurement times, S = F(r); the measured S_k of
batch k is computed from the measured concentration and the known
temperature, S = (C − Cs(T))/Cs(T). Linearised about the current rates on the
nominal model, G_k = ∂F/∂r (exact CasADi sensitivities), the update is the
norm-optimal ILC step

    r_{k+1} = r_k + Δ,   Δ = argmin ‖S_ref − S_k − G_k Δ‖² + λ ‖Δ‖²
              s.t. −r_max ≤ r_k + Δ ≤ 0,  T(t_f) ≥ 303.15 K,

a small convex QP (cvxpy + Clarabel). λ trades convergence speed against
the amplification of the measurement noise (σ_C = 1e-3 g/g is σ_S ≈ 0.007,
a quarter of S): the fit of n rates to 30 samples averages it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import cvxpy as cp
import numpy as np

from casadi_oed.checks import as_count, as_float_array, as_number
from casadi_oed.design.solvers import ACCEPTED, solve_with_clarabel
from casadi_oed.errors import DimensionError, InputError, InputTypeError, SolverError
from casadi_oed.nonlinear import Batch, ODEModel, PiecewiseLinear
from casadi_oed.nonlinear.arguments import as_instance, as_optional

from .model import C6_DURATION, C6_TEMPERATURES, solubility
from .plant import TruePlant, learning_model
from .recipe import (
    PATH_INTERVAL,
    Recipe,
    RecipeOptimizer,
    RecipeSettings,
    cooling_profile,
    recipe_quality,
)

__all__ = ["ILCRecord", "ILCResult", "SupersaturationILC", "measured_supersaturation", "run_ilc"]


def measured_supersaturation(batch: Batch) -> np.ndarray:
    """S at the sampling times from the measured C (first column) and the profile's T."""
    if not isinstance(batch, Batch):
        raise InputTypeError(f"batch must be a Batch, got {type(batch).__name__}")
    times = batch.experiment.sampling_times
    celsius = batch.experiment.profile(times)[:, 0] - 273.15
    saturation = solubility(celsius)
    return (batch.measurements[:, 0] - saturation) / saturation


class SupersaturationILC:
    """The lifted, linearisation-based ILC of the supersaturation.

    Parameters
    ----------
    model : ODEModel
        The C6 model that provides the lifted Jacobian G (at ``theta``).
    reference : array_like, shape (30,)
        S_ref at t = 60, 120, …, 1800 s.
    settings : RecipeSettings, optional
        The rate limit and the number of intervals (shared with the recipe).
    input_weight : float
        λ, on Δ in (K/min)².
    theta : array_like, optional
        The model's θ (nominal by default).
    """

    def __init__(
        self,
        model: ODEModel,
        reference: Any,
        settings: RecipeSettings | None = None,
        input_weight: float = 1e-2,
        theta: Any = None,
    ) -> None:
        if not isinstance(model, ODEModel):
            raise InputTypeError(f"model must be an ODEModel, got {type(model).__name__}")
        self.settings = as_optional(settings, "settings", RecipeSettings, RecipeSettings)
        self.times = np.arange(PATH_INTERVAL, C6_DURATION + 1e-9, PATH_INTERVAL)
        self.reference = as_float_array(reference, "reference", ndim=None).ravel()
        if self.reference.size != self.times.size:
            raise DimensionError(
                f"reference must hold {self.times.size} finite supersaturations, "
                f"got {self.reference.size}"
            )
        self.input_weight = as_number(input_weight, "input_weight", lower=0)
        self.model, self.theta = model, model.check_theta(theta)
        n = self.settings.n_intervals
        rates = ca.MX.sym("rates", n)
        steps = ca.DM(np.diff(self.settings.knots) / 60.0) * rates
        temperatures = max(C6_TEMPERATURES) + ca.vertcat(0, ca.cumsum(steps))
        template = cooling_profile(np.full(n, -0.5), self.settings)
        outputs, _ = model.symbolic_samples(template, self.times, self.theta, temperatures)
        supersaturation = outputs[model.output_names.index("S"), :].T
        self._lifted = ca.Function(
            "lifted_supersaturation",
            [rates],
            [supersaturation, ca.jacobian(supersaturation, rates)],
        )

    def lifted(self, rates: Any) -> tuple[np.ndarray, np.ndarray]:
        """Model S(t_i) and G = ∂S/∂r at the cooling rates ``rates`` (K/min)."""
        values, jacobian = self._lifted(np.asarray(rates, dtype=float))
        return np.asarray(values).ravel(), np.asarray(jacobian)

    def update(self, rates: Any, measured: Any) -> np.ndarray:
        """r_{k+1} from r_k and the measured S_k (see the module docstring).

        Raises
        ------
        SolverError
            The QP did not solve (Clarabel's status attached).
        """
        s = self.settings
        rates = as_float_array(rates, "rates", ndim=None).ravel()
        if rates.size != s.n_intervals:
            raise DimensionError(f"rates must hold {s.n_intervals} values, got {rates.size}")
        measured = as_float_array(measured, "measured", ndim=None).ravel()
        if measured.size != self.times.size:
            raise DimensionError(
                f"measured must hold {self.times.size} values, got {measured.size}"
            )
        _, jacobian = self.lifted(rates)
        error = self.reference - measured
        step = cp.Variable(rates.size)
        lengths = np.diff(s.knots) / 60.0
        drop = max(C6_TEMPERATURES) - min(C6_TEMPERATURES)
        # Scaled so that one unit is a supersaturation error of 0.001.
        residual = (error - jacobian @ step) / 1e-3
        objective = cp.sum_squares(residual) + self.input_weight / 1e-6 * cp.sum_squares(step)
        new = rates + step
        constraints = [new >= -s.max_cooling_rate, new <= 0, lengths @ new >= -drop]
        problem = cp.Problem(cp.Minimize(objective), constraints)
        status = solve_with_clarabel(problem)
        if status not in ACCEPTED:
            raise SolverError(
                f"the ILC update QP did not solve: {status}", solver="clarabel", status=status
            )
        return np.clip(rates + np.asarray(step.value), -s.max_cooling_rate, 0.0)


@dataclass(frozen=True)
class ILCRecord:
    """One ILC batch: rates applied, plant quality, gap to J*, tracking error."""

    number: int
    rates: np.ndarray
    profile: PiecewiseLinear
    achieved: dict[str, float]
    gap: float
    tracking_error: float
    batch: Batch


@dataclass(frozen=True)
class ILCResult:
    """ILC batch by batch.

    Attributes
    ----------
    records : list of ILCRecord
    reference : numpy.ndarray
        S_ref.
    nominal_recipe : Recipe
        The recipe on the nominal model, whose S is S_ref and whose rates start the ILC.
    optimum_quality : float
        J* (the recipe optimised with the true kinetics, on the plant).
    """

    records: list[ILCRecord]
    reference: np.ndarray
    nominal_recipe: Recipe
    optimum_quality: float

    @property
    def gaps(self) -> np.ndarray:
        """Relative gap to J* per batch."""
        return np.array([r.gap for r in self.records])

    @property
    def tracking_errors(self) -> np.ndarray:
        """RMS of the plant's (noise-free) S − S_ref per batch."""
        return np.array([r.tracking_error for r in self.records])


def tracking_error(plant: TruePlant, profile: PiecewiseLinear, reference: np.ndarray) -> float:
    """RMS of the plant's noise-free S − ``reference`` at t = 60 … 1800 s."""
    times = np.arange(PATH_INTERVAL, C6_DURATION + 1e-9, PATH_INTERVAL)
    model = plant.model
    supersaturation = model.simulate(profile, times).outputs[:, model.output_names.index("S")]
    return float(np.sqrt(np.mean((supersaturation - reference) ** 2)))


def run_ilc(
    n_batches: int,
    *,
    rng: np.random.Generator,
    optimum_quality: float,
    plant: TruePlant | None = None,
    model: ODEModel | None = None,
    recipe_settings: RecipeSettings | None = None,
    input_weight: float = 1e-2,
    nominal_recipe: Recipe | None = None,
) -> ILCResult:
    """``n_batches`` of supersaturation ILC on the plant, from the nominal recipe.

    Parameters
    ----------
    n_batches : int
    rng : numpy.random.Generator
        Measurement noise.
    optimum_quality : float
        J* for the gaps (from :func:`crystallization.batches.plant_optimum`).
    plant, model, recipe_settings : optional
        Defaults as :func:`crystallization.batches.batch_to_batch`.
    input_weight : float
        λ of :class:`SupersaturationILC`.
    nominal_recipe : Recipe, optional
        The recipe optimised on the nominal model (solved here if not given).
    """
    n_batches = as_count(n_batches, "n_batches", 1)
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    optimum_quality = as_number(optimum_quality, "optimum_quality")
    if optimum_quality == 0:
        raise InputError("optimum_quality must be non-zero: the gaps are relative to |J*|")
    input_weight = as_number(input_weight, "input_weight", lower=0)
    plant = as_optional(plant, "plant", TruePlant, TruePlant)
    model = as_optional(model, "model", ODEModel, learning_model)
    if nominal_recipe is not None:
        as_instance(nominal_recipe, "nominal_recipe", Recipe)
    optimizer = RecipeOptimizer(model, recipe_settings)
    nominal = optimizer.solve() if nominal_recipe is None else nominal_recipe
    times = np.arange(PATH_INTERVAL, C6_DURATION + 1e-9, PATH_INTERVAL)
    reference = model.simulate(nominal.profile, times).outputs[:, model.output_names.index("S")]
    controller = SupersaturationILC(model, reference, optimizer.settings, input_weight)
    penalty = optimizer.settings.nucleation_penalty
    rates, records = nominal.rates.copy(), []
    for number in range(1, int(n_batches) + 1):
        profile = cooling_profile(rates, optimizer.settings)
        batch = plant.run(profile, rng=rng)
        achieved = recipe_quality(plant.model, profile, nucleation_penalty=penalty)
        records.append(
            ILCRecord(
                number=number,
                rates=rates.copy(),
                profile=profile,
                achieved=achieved,
                gap=(optimum_quality - achieved["quality"]) / abs(optimum_quality),
                tracking_error=tracking_error(plant, profile, reference),
                batch=batch,
            )
        )
        rates = controller.update(rates, measured_supersaturation(batch))
    return ILCResult(
        records=records,
        reference=reference,
        nominal_recipe=nominal,
        optimum_quality=optimum_quality,
    )
