"""The information constraint of an MPC producing its own excitation (Bombois (2013) §7.4, C.58).

Over an identification window of N samples the MPC must collect data informative
enough that the identified model meets the requirement (7.7),

    P_θ⁻¹ ⪰ R,     R = χ²_α(k)/(2γ) · V''   (the convention of Bombois (2013) (9.8)–(9.9)),

with V the user's application cost (``ApplicationConstraint(V'', γ, α)``, or
``ApplicationConstraint.moose2`` for N·I_F ⪰ γ χ²_α/2 · V''). P_θ⁻¹ is the
sample information (6.7) Σ_t ψ(t)ψ(t)ᵀ/σ_e², ψ(t) = ∂ŷ(t|t−1, θ)/∂θ at the
current estimate θ, from the model's CasADi sensitivities
(:meth:`casadi_oed.nonlinear.PredictionModel.sensitivity_function`).

At step t the MPC enforces, in its NLP (the default SCHEDULE pacing),

    I_c(t) + Σ_{k=1}^{N_p} m_k ψ(t+k) ψ(t+k)ᵀ / σ_e²  ⪰  β(t) (1 + δ) R    (soft),

* I_c(t): the information of the window samples collected so far (ψ up to t);
* ψ(t+k): along the *planned* inputs, the sensitivity propagated over the
  horizon from the current sensitivity state, future outputs replaced by their
  predictions (their noise contribution, ⪰ 0 in expectation, is left out — the
  M_e of Bombois (2013) §7.4);
* m_k = 1 for planned samples inside the window, 0 otherwise;
* β(t) = (window samples up to the end of the horizon) / ((1 − lead) N), at
  most 1: the information must stay on a linear schedule that completes
  ``lead``·N samples before the window ends. A receding horizon tends to plan
  the hard excitation at the end of its horizon and then postpone it, so the
  realised information lags the plans; the reserve absorbs the lag. δ
  (``backoff``) makes the soft constraint end at or above R.
* EXTRAPOLATE pacing instead requires I_c + φ(t) Σ m_k ψψᵀ/σ² ⪰ (1 + δ) R with
  φ(t) = (window samples still to come)/(planned window samples): the
  remaining samples are assumed to add information at the planned rate. Once
  the window end is inside the horizon, φ = 1 and β = 1 for both: this is the
  exact requirement at the end of the window.

Formulation. With T = (R + ε I)^{-1/2} (R may be singular), the whitened total
information M = T I_c Tᵀ + φ/σ² Σ m_k (Tψ_k)(Tψ_k)ᵀ and the scale
c = N/(φ · planned samples) (so that the plan's own contribution is O(1)),

    W(u, s) = c (M − β T R Tᵀ) + s T R Tᵀ  ⪰  0,     s ≥ 0,

with the slack s penalised by ρ₁ s + ρ₂ s² in the cost, so every step is
feasible; s is in units of one horizon's worth of information and is logged
as the relative shortfall s/(cβ) (0: the plan meets the target). The matrix
inequality is non-convex in the inputs (ψ is linear in u for a linear model,
so W is quadratic in u with the "wrong" sign for convexity). It is imposed
either through **all principal minors** of W ≥ 0 (exact for the PSD cone;
default for k ≤ 3 — for k = 2: W₁₁ ≥ 0, W₂₂ ≥ 0, det W ≥ 0) or through a
**Cholesky-factor slack** W = L Lᵀ, diag L ≥ 0 (default for k > 3; the more
reliable of the two on case C5). Zero excitation is a saddle (ψ ≡ 0 makes every
gradient of these polynomials in u vanish), so the solver is started from the
shifted previous plan or, when that one does not meet the target, from it plus
a ±``dither`` alternating pattern, whichever needs the smaller slack (or from
both with ``multistart``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import as_count, as_float_array, as_number
from casadi_oed.design.constraints import ApplicationConstraint
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.experiment import Experiment
from casadi_oed.nonlinear import PredictionModel, as_model
from casadi_oed.uncertainty import inverse_square_root

from .settings import InformationSettings, Pacing, PSDFormulation

__all__ = [
    "InformationConstraint",
    "InformationTracker",
    "experiment_predictor",
]


class InformationTracker:
    """The sample information Σ ψψᵀ/σ_e² (6.7) accumulated from data, step by step.

    Parameters
    ----------
    experiment : casadi_oed.Experiment
        θ at which ψ is evaluated, σ_e² and the window length N
        (``n_samples``; None: every sample from ``start`` on).
    model : PredictionModel, optional
        The predictor ψ is computed with (``n_params ≥ 1``). Default: the
        experiment's model (a PredictionModel), or the PolynomialModel of its
        structure.
    start : int
        First sample (step index) of the window.
    """

    def __init__(
        self, experiment: Experiment, *, model: PredictionModel | None = None, start: int = 0
    ) -> None:
        if not isinstance(experiment, Experiment):
            raise InputTypeError(
                f"experiment must be a casadi_oed.Experiment, got {type(experiment).__name__}"
            )
        model = experiment_predictor(experiment) if model is None else model
        if not isinstance(model, PredictionModel):
            raise InputTypeError(f"model must be a PredictionModel, got {type(model).__name__}")
        if model.n_params < 1:
            raise InputError("model has no parameters: there is no information to track")
        noise_variance = _noise_variance(experiment)
        _check_integer("start", start, 0)
        self.model, self.noise_variance = model, noise_variance
        self.start, self.n_samples = int(start), experiment.n_samples
        self.theta = model.check_theta(experiment.theta)
        self.history: list[tuple[float, float]] = []
        self._reset_state()

    def _reset_state(self) -> None:
        k = self.model.n_params
        self.t = 0
        self.z = self.model.initial_state()
        self.S = np.zeros(self.model.n_state * k)
        self.information = np.zeros((k, k))
        self._psi = self._current_psi()

    def in_window(self, t: int) -> bool:
        """Whether sample ``t`` belongs to the identification window."""
        end = np.inf if self.n_samples is None else self.start + self.n_samples
        return bool(self.start <= t < end)

    @property
    def end(self) -> float:
        """One past the last window sample (inf without a length)."""
        return np.inf if self.n_samples is None else self.start + self.n_samples

    def _current_psi(self) -> np.ndarray:
        out = self.model.sensitivity_function(self.z, self.S, 0.0, 0.0, self.theta)
        return np.asarray(out[3]).ravel()

    @property
    def psi(self) -> np.ndarray:
        """ψ(t) of the current sample (depends on the data before t only)."""
        return self._psi.copy()

    def current_information(self) -> np.ndarray:
        """Σ ψψᵀ/σ² over the window samples up to and including the current t."""
        if not self.in_window(self.t):
            return self.information.copy()
        return self.information + np.outer(self._psi, self._psi) / self.noise_variance

    def advance(self, y: float, u: float) -> None:
        """Record sample t (its ψ if in the window) and move to t + 1 with (y(t), u(t))."""
        y, u = as_number(y, "y"), as_number(u, "u")
        if self.in_window(self.t):
            self.information += np.outer(self._psi, self._psi) / self.noise_variance
        out = self.model.sensitivity_function(self.z, self.S, y, u, self.theta)
        self.z, self.S = np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()
        self.history.append((y, u))
        self.t += 1
        self._psi = self._current_psi()

    def set_theta(self, theta: Any) -> None:
        """Evaluate ψ at a new θ (e.g. a re-estimate): replays the recorded data."""
        history = list(self.history)
        self.theta = self.model.check_theta(theta)
        self.history = []
        self._reset_state()
        for y, u in history:
            self.advance(y, u)


def experiment_predictor(experiment: Experiment) -> PredictionModel:
    """The experiment's model in one-step-predictor form (its PolynomialModel at θ)."""
    if isinstance(experiment.model, PredictionModel):
        return experiment.model
    return as_model(experiment.plant)


def _noise_variance(experiment: Experiment) -> float:
    """σ_e² of a single-output experiment (> 0: the information is σ_e²-weighted)."""
    variance = experiment.noise_variance
    if not (np.isfinite(variance) and variance > 0):
        raise InputError(f"experiment.noise_variance must be finite and > 0, got {variance!r}")
    return float(variance)


def _check_integer(name: str, value: Any, minimum: int) -> None:
    as_count(value, name, minimum)


@dataclass
class InformationTerms:
    """What the information constraint adds to one MPC NLP (built symbolically)."""

    variables: ca.SX
    lower: np.ndarray
    upper: np.ndarray
    parameters: ca.SX
    constraints: ca.SX
    constraint_lower: np.ndarray
    constraint_upper: np.ndarray
    cost: ca.SX
    slack_index: int
    whitened_information: ca.Function  # (U-part of x, all parameters) -> M (k x k)


class InformationConstraint:
    """Bombois (2013), (7.7) after an N-sample window, embedded in an :class:`mpc.MPC`.

    Parameters
    ----------
    requirement : ApplicationConstraint or array_like, shape (k, k)
        R of P_θ⁻¹ ⪰ R. An :class:`~casadi_oed.ApplicationConstraint` gives
        ``R = requirement.requirement(k)`` in its own convention (Bombois (2013)
        (9.8) by default, MOOSE2 with :meth:`~casadi_oed.ApplicationConstraint.moose2`).
    experiment : casadi_oed.Experiment
        σ_e² used in Σ ψψᵀ/σ_e² and the window length N (``n_samples``, required).
    start : int
        Step index of the first window sample (default 0).
    settings : InformationSettings, optional

    Notes
    -----
    ψ is evaluated at the MPC model's θ (the current estimate); after
    :meth:`mpc.MPC.update_parameters` the collected information is recomputed
    at the new θ from the recorded data.
    """

    def __init__(
        self,
        requirement: ApplicationConstraint | Any,
        experiment: Experiment,
        *,
        start: int = 0,
        settings: InformationSettings | None = None,
    ) -> None:
        settings = InformationSettings() if settings is None else settings
        if not isinstance(settings, InformationSettings):
            raise InputTypeError(
                f"settings must be an InformationSettings, got {type(settings).__name__}"
            )
        if not isinstance(experiment, Experiment):
            raise InputTypeError(
                f"experiment must be a casadi_oed.Experiment, got {type(experiment).__name__}"
            )
        n_samples = experiment.n_samples
        if n_samples is None:
            raise InputError("experiment.n_samples (the window length N) is required")
        _check_integer("experiment.n_samples", n_samples, 1)
        _check_integer("start", start, 0)
        self.settings, self.experiment = settings, experiment
        self.noise_variance = _noise_variance(experiment)
        self.n_samples, self.start = int(n_samples), int(start)
        self._source = requirement
        self.requirement: np.ndarray | None = None
        if not isinstance(requirement, ApplicationConstraint):
            self.requirement = _check_requirement(requirement)
        self.tracker: InformationTracker | None = None

    # -- binding to a model --------------------------------------------------------
    def attach(self, model: PredictionModel) -> None:
        """Bind to the MPC's model (called by :class:`mpc.MPC`)."""
        k = model.n_params
        if k < 1:
            raise InputError(
                "the MPC model has no parameters θ; the information constraint needs a "
                "parametrised model (PolynomialModel, or NonlinearModel with theta)"
            )
        if isinstance(self._source, ApplicationConstraint):
            self.requirement = self._source.requirement(k)
        if self.requirement is None or self.requirement.shape != (k, k):
            shape = None if self.requirement is None else self.requirement.shape
            raise DimensionError(f"requirement must be {k}x{k} for this model, got {shape}")
        self.k = k
        self.transform = inverse_square_root(self.requirement, self.settings.regularisation)
        # The NLP aims at (1 + backoff) R, so that the slack's trade-off at the end
        # of the window does not leave the achieved information just short of R.
        whitened = self.transform @ self.requirement @ self.transform.T
        self.whitened_requirement = (1.0 + self.settings.backoff) * 0.5 * (whitened + whitened.T)
        formulation = self.settings.formulation
        if formulation is None:
            formulation = PSDFormulation.MINORS if k <= 3 else PSDFormulation.CHOLESKY
        if formulation is PSDFormulation.MINORS and k > 4:
            raise InputError(f"PSDFormulation.MINORS is limited to k <= 4 parameters, k = {k}")
        self.formulation = formulation
        # ψ at the MPC model's θ (the current estimate), whatever θ the experiment states.
        self.tracker = InformationTracker(self.experiment, model=model, start=self.start)
        self.tracker.set_theta(model.theta)

    def _require_tracker(self) -> InformationTracker:
        if self.tracker is None:
            raise InputError("the information constraint is not attached to an MPC yet")
        return self.tracker

    # -- bookkeeping -----------------------------------------------------------------
    @property
    def collected(self) -> np.ndarray:
        """I_c: information of the window samples recorded so far, (6.7)."""
        return self._require_tracker().information.copy()

    def margin(self, information: Any = None) -> float:
        """λ_min(T (I − R) Tᵀ): ≥ 0 when I ⪰ R (default I: the collected information)."""
        information = self.collected if information is None else np.asarray(information)
        scaled = self.transform @ (information - self.requirement) @ self.transform.T
        return float(np.linalg.eigvalsh(0.5 * (scaled + scaled.T)).min())

    def schedule(self, t: int, horizon: int) -> tuple[np.ndarray, float, float, float]:
        """Mask m_k (k = 1..N_p), factor φ, requirement fraction β and scale c at step t.

        φ = 0 when no planned sample is in the window (the constraint is off).
        c = N / (φ · planned samples) puts the planned contribution on the scale 1.
        """
        steps = t + np.arange(1, horizon + 1)
        mask = ((steps >= self.start) & (steps < self.start + self.n_samples)).astype(float)
        planned = float(mask.sum())
        if planned == 0.0:
            return mask, 0.0, 1.0, 1.0
        if self.settings.pacing is Pacing.EXTRAPOLATE:
            remaining = float(max(0, self.start + self.n_samples - max(t + 1, self.start)))
            factor, fraction = max(remaining / planned, 1.0), 1.0
        else:
            last = int(steps[mask > 0][-1])
            target = max(1.0, (1.0 - self.settings.lead) * self.n_samples)
            factor, fraction = 1.0, min(1.0, (last - self.start + 1) / target)
        return mask, factor, fraction, self.n_samples / (factor * planned)

    def dither(self, bounds: tuple[float, float], size: int) -> np.ndarray:
        """The ±alternating start pattern (centred in the input range)."""
        low, high = bounds
        if self.settings.dither is not None:
            amplitude = self.settings.dither
        elif np.isfinite(low) and np.isfinite(high):
            amplitude = 0.5 * (high - low) / 2.0
        else:
            amplitude = 1.0
        return amplitude * (-1.0) ** np.arange(size)

    @staticmethod
    def _unpack(values: np.ndarray, horizon: int) -> tuple[float, float]:
        """(β, c) from a parameter vector of :meth:`parameter_values`."""
        return float(values[horizon + 1]), float(values[horizon + 2])

    def start_slack(self, whitened: np.ndarray, values: np.ndarray, horizon: int) -> float:
        """Smallest slack s with c (M − β T R Tᵀ) + s T R Tᵀ ⪰ 0 for a whitened M."""
        fraction, scale = self._unpack(values, horizon)
        w, vectors = np.linalg.eigh(0.5 * (whitened + whitened.T))
        floor = 1e-12 * max(1.0, float(np.abs(w).max()))
        root_inv = (vectors / np.sqrt(np.maximum(w, floor))) @ vectors.T
        ratio = root_inv @ self.whitened_requirement @ root_inv
        largest = float(np.linalg.eigvalsh(0.5 * (ratio + ratio.T)).max())
        reachable = np.inf if largest <= 0 else 1.0 / largest
        return float(scale * max(0.0, fraction - reachable))

    def relative_slack(self, slack: float, values: np.ndarray, horizon: int) -> float:
        """The shortfall s / (c β): the plan meets (1 − that) of β R."""
        fraction, scale = self._unpack(values, horizon)
        return float(slack / (scale * fraction))

    # -- the symbolic terms of the NLP --------------------------------------------------
    def build(self, inputs: ca.SX, psi: list[ca.SX], base_parameters: ca.SX) -> InformationTerms:
        """Constraint W(u, s) ⪰ 0 and the slack penalty, for planned sensitivities ψ_k.

        ``psi[k-1]`` is ψ(t+k) as an SX column (function of ``inputs`` and
        ``base_parameters``). W = c (M − β T R Tᵀ) + s T R Tᵀ with the whitened
        total information M = T I_c Tᵀ + φ/σ² Σ m_k (Tψ_k)(Tψ_k)ᵀ; the added
        parameters are [mask (N_p), φ, β, c, vec(T I_c Tᵀ)].
        """
        k, horizon = self.k, len(psi)
        mask = ca.SX.sym("info_mask", horizon)
        factor, fraction = ca.SX.sym("info_factor"), ca.SX.sym("info_fraction")
        scale = ca.SX.sym("info_scale")
        collected = ca.SX.sym("info_collected", k * k)
        planned = self._planned(psi, mask)
        total = ca.reshape(collected, k, k) + factor / self.noise_variance * planned
        requirement = ca.DM(self.whitened_requirement)
        slack = ca.SX.sym("info_slack")
        matrix = scale * (total - fraction * requirement) + slack * requirement
        variables, lower, upper = [slack], [0.0], [np.inf]
        constraints: list[ca.SX] = []
        if self.formulation is PSDFormulation.MINORS:
            for size in range(1, k + 1):
                for rows in itertools.combinations(range(k), size):
                    index = list(rows)
                    constraints.append(ca.det(matrix[index, index]))
            g_low, g_up = np.zeros(len(constraints)), np.full(len(constraints), np.inf)
        else:
            entries = ca.SX.sym("info_cholesky", k * (k + 1) // 2)
            factor_matrix = ca.SX.zeros(k, k)
            position = 0
            for column in range(k):
                for row in range(column, k):
                    factor_matrix[row, column] = entries[position]
                    lower.append(0.0 if row == column else -np.inf)
                    upper.append(np.inf)
                    position += 1
            residual = matrix - factor_matrix @ factor_matrix.T
            constraints = [residual[row, column] for column in range(k) for row in range(column, k)]
            variables.append(entries)
            g_low = g_up = np.zeros(len(constraints))
        settings = self.settings
        parameters = ca.vertcat(mask, factor, fraction, scale, collected)
        return InformationTerms(
            variables=ca.vertcat(*variables),
            lower=np.array(lower),
            upper=np.array(upper),
            parameters=parameters,
            constraints=ca.vertcat(*constraints),
            constraint_lower=g_low,
            constraint_upper=g_up,
            cost=settings.slack_weight * slack + settings.slack_quadratic_weight * slack**2,
            slack_index=0,
            whitened_information=ca.Function(
                "whitened_information", [inputs, base_parameters, parameters], [total]
            ),
        )

    def _planned(self, psi: list[ca.SX], mask: ca.SX) -> ca.SX:
        """Σ m_k (Tψ_k)(Tψ_k)ᵀ (a subclass may lift it into variables)."""
        transform = ca.DM(self.transform)
        planned = ca.SX.zeros(self.k, self.k)
        for index, column in enumerate(psi):
            whitened = transform @ column
            planned += mask[index] * (whitened @ whitened.T)
        return planned

    def parameter_values(self, t: int, horizon: int) -> tuple[np.ndarray, bool]:
        """[mask, φ, β, c, vec(T I_c(t) Tᵀ)] at step t, and whether the constraint is active.

        Inactive when no planned sample is in the window or when the information
        collected up to t already meets β R (then every plan meets it).
        """
        tracker = self._require_tracker()
        mask, factor, fraction, scale = self.schedule(t, horizon)
        collected = tracker.current_information()
        whitened = self.transform @ collected @ self.transform.T
        whitened = 0.5 * (whitened + whitened.T)
        shortfall = whitened - fraction * self.whitened_requirement
        met = float(np.linalg.eigvalsh(0.5 * (shortfall + shortfall.T)).min()) >= 0.0
        active = factor > 0.0 and not met
        values = np.concatenate([mask, [factor, fraction, scale], whitened.ravel(order="F")])
        return values, active

    def initial_variables(
        self, whitened: np.ndarray, values: np.ndarray, horizon: int
    ) -> np.ndarray:
        """Start values [s, (L)] for a plan whose whitened total information is ``whitened``."""
        fraction, scale = self._unpack(values, horizon)
        slack = self.start_slack(whitened, values, horizon) + 1e-3
        if self.formulation is PSDFormulation.MINORS:
            return np.array([slack])
        requirement = self.whitened_requirement
        matrix = scale * (whitened - fraction * requirement) + slack * requirement
        w, vectors = np.linalg.eigh(0.5 * (matrix + matrix.T))
        clipped = (vectors * np.maximum(w, 1e-8)) @ vectors.T
        factor = np.linalg.cholesky(0.5 * (clipped + clipped.T))
        entries = [factor[row, column] for column in range(self.k) for row in range(column, self.k)]
        return np.concatenate([[slack], entries])


def _check_requirement(requirement: Any) -> np.ndarray:
    matrix = as_float_array(requirement, "requirement", ndim=2)
    if matrix.shape[0] != matrix.shape[1]:
        raise DimensionError(f"requirement must be square, got shape {matrix.shape}")
    matrix = 0.5 * (matrix + matrix.T)
    values = np.linalg.eigvalsh(matrix)
    if values.min() < -1e-9 * max(1.0, float(np.abs(values).max())):
        raise InputError(
            f"requirement must be positive semidefinite, smallest eigenvalue {values.min():.3g}"
        )
    if values.max() <= 0:
        raise InputError("requirement must not be zero (nothing would be required)")
    return matrix
