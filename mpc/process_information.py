"""The information constraint (7.7) of Bombois (2013) on the process MPC (several inputs, outputs).

Identification model. The process model's outputs are measured with independent
Gaussian noise of standard deviation σ_j on output j,

    y(t) = h(x(t; θ), u(t−1), p) + e(t),     e(t) ~ N(0, Σ_e),  Σ_e = diag(σ_j²),

x(t; θ) the model's state simulated from a known initial state x(t₀) with the
applied inputs (an output-error predictor: the state carries no noise), θ a subset
of the model's parameters p (named in :class:`ProcessInformation`). Its one-step
predictor is ŷ(t|t−1, θ) = h(x(t; θ), ...) and the Fisher information of N samples
is the time-domain sum (Bombois (2013) (6.7) for several outputs)

    P_θ⁻¹ = Σ_t ψ(t)ᵀ Σ_e⁻¹ ψ(t),     ψ(t) = ∂ŷ(t|t−1, θ)/∂θ  (p × k),

with ψ from the state sensitivities S(t) = ∂x(t)/∂θ: ψ = h_x S + h_θ. The
requirement is (7.7), P_θ⁻¹ ⪰ R, for R from the intended use
(:func:`accuracy_requirement` turns a required accuracy of each parameter into R).

In the NLP. At step t, with I_c(t) the information of the window samples up to t
(:class:`ProcessInformationTracker`, along the applied inputs, CVODES sensitivities),
the planned samples t+1..t+N_p add Σ_k m_k ψ_kᵀ Σ_e⁻¹ ψ_k, ψ_k along the plan, and
the constraint is the one of :mod:`mpc.information` (same pacing β(t), back-off,
slack, whitening T and PSD formulations): c (M − β T R Tᵀ) + s T R Tᵀ ⪰ 0. The
planned sensitivities are **exact for the transcription**: with the interval
equations defects(x̃_k, v_k, u_k, p) = 0 and x̃_{k+1} = end(x̃_k, v_k, u_k, p) of the
:class:`~mpc.transcription.Transcription`, the NLP carries S̃_k = ∂x̃_k/∂θ and
V_k = ∂v_k/∂θ as variables with the differentiated equations

    D_x S̃_k + D_v V_k + D_θ = 0,     S̃_{k+1} = E_x S̃_k + E_v V_k + E_θ,

S̃_0 = S(t)/σ_x from the tracker (the implicit-function theorem applied to the
transcription: for collocation these are the collocation equations of the
variational ODE). The rows are bilinear and local to one step, so the NLP stays
sparse. Only a nominal SX problem carries the constraint (no scenarios, no
algebraic states).

When the constraint is inactive (outside the window, or I_c(t) already meets
β(t) R) the controller solves the plain NLP — the very one of the plain MPC — so
that switching the constraint off reproduces the plain MPC exactly.

:func:`simulated_information` recomputes P_θ⁻¹ of a closed-loop record
independently — central finite differences of CVODES simulations at θ ± h —
for the checks of the tests and benchmarks. The NLP side is in
:mod:`mpc.process_information_nlp`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import as_float_array, check_fields, count, known_fields, optional
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.uncertainty import chi2_quantile, inverse_square_root

from .information import _check_requirement
from .process_model import ProcessModel
from .process_settings import ProcessSolverSettings
from .settings import InformationSettings, Sensitivities

__all__ = [
    "ProcessInformation",
    "ProcessInformationTracker",
    "accuracy_requirement",
    "margin_history",
    "simulated_information",
]


def accuracy_requirement(half_widths: Any, alpha: float = 0.95) -> np.ndarray:
    """R of (7.7) for a required accuracy: θ_i within ±δ_i jointly with probability α.

    The α-confidence ellipsoid {(θ − θ̂)ᵀ P⁻¹ (θ − θ̂) ≤ χ²_α(k)} lies inside the
    ellipsoid Σ_i ((θ_i − θ̂_i)/δ_i)² ≤ 1 if and only if P⁻¹ ⪰ χ²_α(k) diag(1/δ_i²).

    Parameters
    ----------
    half_widths : array_like, shape (k,)
        δ_i > 0, in the units of θ_i.
    alpha : float
        Confidence level in (0, 1).

    Returns
    -------
    numpy.ndarray, shape (k, k)
    """
    delta = as_float_array(half_widths, "half_widths")
    if np.any(delta <= 0):
        raise InputError(f"half_widths must be > 0, got {delta}")
    return chi2_quantile(alpha, delta.size) * np.diag(1.0 / delta**2)


def _positive_vector(value: Any, name: str) -> np.ndarray:
    array = np.atleast_1d(as_float_array(value, name, ndim=None)).ravel()
    if np.any(array <= 0):
        raise InputError(f"{name} must be standard deviations > 0, got {array}")
    array.setflags(write=False)
    return array


@known_fields
@dataclass(frozen=True)
class ProcessInformation:
    """The information constraint of :class:`mpc.ProcessMPC` (pass it to switch it on).

    Parameters
    ----------
    requirement : array_like, shape (k, k)
        R of P_θ⁻¹ ⪰ R (symmetric PSD, not zero), in the units of θ (e.g.
        :func:`accuracy_requirement`).
    parameters : tuple of str
        Names of θ among the model's parameters (k of them, distinct).
    noise : array_like, shape (p,) or scalar
        σ_j of the measurement noise per output (> 0).
    n_samples : int
        N, the window length (samples t₀ .. t₀ + N − 1).
    start : int
        t₀, the controller's step (since :meth:`mpc.ProcessMPC.reset`) of the first
        window sample.
    initial_state : array_like, optional
        The known x(t₀) of the predictor (default: the state given at step t₀).
    settings : InformationSettings
        Pacing, slack penalty, PSD formulation, back-off and lead of
        :mod:`mpc.information` (``sensitivities`` must be EXACT, ``multistart``
        False; no dither is used: ψ does not vanish at zero excitation here).
    solver : ProcessSolverSettings, optional
        IPOPT settings of the informed NLP (default: the controller's). With
        ``warm_start_duals`` the informed NLP restarts from the multipliers of its
        previous solve.
    horizon : int, optional
        N_I ≤ N: only the planned samples t+1..t+N_I count in the constraint (and only
        their sensitivities are in the NLP; default N). A shorter N_I makes the NLP
        smaller; the pacing then looks N_I steps ahead.
    """

    requirement: Any
    parameters: tuple[str, ...]
    noise: Any
    n_samples: int
    start: int = 0
    initial_state: Any = None
    settings: InformationSettings = field(default_factory=InformationSettings)
    solver: ProcessSolverSettings | None = None
    horizon: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "requirement", _check_requirement(self.requirement))
        self.requirement.setflags(write=False)
        names = self.parameters
        if isinstance(names, str) or not all(isinstance(n, str) for n in names):
            raise InputTypeError(f"parameters must be a tuple of names (str), got {names!r}")
        names = tuple(names)
        if not names or len(set(names)) != len(names):
            raise InputError(f"parameters must be distinct names, at least one, got {names!r}")
        if len(names) != self.requirement.shape[0]:
            raise DimensionError(
                f"requirement has shape {self.requirement.shape} but parameters names "
                f"{len(names)}: expected ({len(names)}, {len(names)})"
            )
        object.__setattr__(self, "parameters", names)
        object.__setattr__(self, "noise", _positive_vector(self.noise, "noise"))
        check_fields(
            self, {"n_samples": count(1), "start": count(0), "horizon": optional(count(1))}
        )
        if self.initial_state is not None:
            state = as_float_array(self.initial_state, "initial_state")
            state.setflags(write=False)
            object.__setattr__(self, "initial_state", state)
        if self.solver is not None and not isinstance(self.solver, ProcessSolverSettings):
            raise InputTypeError(
                f"solver must be a ProcessSolverSettings or None, got {type(self.solver).__name__}"
            )
        if not isinstance(self.settings, InformationSettings):
            raise InputTypeError(
                f"settings must be an InformationSettings, got {type(self.settings).__name__}"
            )
        if self.settings.sensitivities is not Sensitivities.EXACT or self.settings.multistart:
            raise InputError(
                "settings.sensitivities must be Sensitivities.EXACT and settings.multistart "
                "False for the process MPC (its planned sensitivities are exact and sparse)"
            )

    def indices(self, model: ProcessModel) -> np.ndarray:
        """Positions of θ in the model's parameter vector (a named error if one is unknown)."""
        known = model.parameter_names
        missing = [name for name in self.parameters if name not in known]
        if missing:
            raise InputError(f"parameters {missing} are not the model's parameters {list(known)}")
        return np.array([known.index(name) for name in self.parameters], dtype=int)

    def noise_of(self, model: ProcessModel) -> np.ndarray:
        """σ per output, fitted to the model's p outputs (a scalar is repeated)."""
        if self.noise.size == 1:
            return np.full(model.n_outputs, float(self.noise[0]))
        if self.noise.size != model.n_outputs:
            raise DimensionError(
                f"noise has shape {self.noise.shape} but the model has {model.n_outputs} "
                f"outputs: expected ({model.n_outputs},)"
            )
        return np.asarray(self.noise, dtype=float)


def output_sensitivity(model: ProcessModel, indices: np.ndarray) -> ca.Function:
    """(x, u, p, S) ↦ ψ = h_x S + h_θ (physical units; S = ∂x/∂θ, n × k)."""
    k, kind = indices.size, type(model.symbols["x"])
    x, u, p = (
        kind.sym("x", model.n_states),
        kind.sym("u", model.n_inputs),
        kind.sym("p", model.n_parameters),
    )
    sens = kind.sym("S", model.n_states, k)
    y = model.functions["output"](x, kind(0, 1), u, p)
    jac_p = ca.jacobian(y, p)
    psi = ca.jacobian(y, x) @ sens + ca.horzcat(*[jac_p[:, int(i)] for i in indices])
    return ca.Function("output_sensitivity", [x, u, p, sens], [psi])


class ProcessInformationTracker:
    """I_c: Σ ψ(t)ᵀ Σ_e⁻¹ ψ(t) over the window, along the applied inputs (CVODES sensitivities).

    Parameters
    ----------
    model : ProcessModel
    information : ProcessInformation
    t_step : float
        Sampling interval.
    p : array_like
        The parameter values ψ is evaluated at.
    x_initial : array_like, shape (n,)
        x(t₀), the predictor's known initial state.
    u_initial : array_like, shape (m,)
        u(t₀ − 1), the input held when y(t₀) is measured.
    """

    def __init__(
        self,
        model: ProcessModel,
        information: ProcessInformation,
        t_step: float,
        *,
        p: Any,
        x_initial: Any,
        u_initial: Any,
    ) -> None:
        self.model, self.indices = model, information.indices(model)
        self.weights = 1.0 / information.noise_of(model) ** 2
        self.n_samples = information.n_samples
        self.p = model.check(p, "p", "p")
        step = model.step_function(t_step)
        x, u, q = (
            ca.MX.sym("x", model.n_states),
            ca.MX.sym("u", model.n_inputs),
            ca.MX.sym("p", model.n_parameters),
        )
        end = step(x, u, q)
        # ∂x⁺/∂x and ∂x⁺/∂p through CVODES's forward sensitivities.
        self._step = ca.Function(
            "sensitivity_step", [x, u, q], [end, ca.jacobian(end, x), ca.jacobian(end, q)]
        )
        self._psi = output_sensitivity(model, self.indices)
        self.x = model.check(x_initial, "x", "x_initial")
        self.u = model.check(u_initial, "u", "u_initial")
        self.sensitivity = np.zeros((model.n_states, self.indices.size))
        self.samples = 0
        self.information = np.zeros((self.indices.size, self.indices.size))

    @property
    def psi(self) -> np.ndarray:
        """ψ(t) of the current sample (p × k)."""
        return np.asarray(self._psi(self.x, self.u, self.p, self.sensitivity))

    def current_information(self) -> np.ndarray:
        """I_c including the current sample t (if it is inside the window)."""
        if self.samples >= self.n_samples:
            return self.information.copy()
        psi = self.psi
        return self.information + psi.T @ (self.weights[:, None] * psi)

    def advance(self, u: Any) -> None:
        """Record sample t and move to t + 1 with the applied input u(t)."""
        u = self.model.check(u, "u", "u")
        self.information = self.current_information()
        self.samples += 1
        end, jac_x, jac_p = self._step(self.x, u, self.p)
        jac_p = np.asarray(jac_p)[:, self.indices]
        self.sensitivity = np.asarray(jac_x) @ self.sensitivity + jac_p
        self.x, self.u = np.asarray(end).ravel(), u


def simulated_information(
    model: ProcessModel,
    information: ProcessInformation,
    t_step: float,
    *,
    x_initial: Any,
    inputs: Any,
    p: Any = None,
    relative_step: float = 1e-5,
) -> np.ndarray:
    """P_θ⁻¹ of the window from a record of applied inputs, by finite differences of simulations.

    An independent path to the information (nothing shared with the MPC's
    transcription or with :class:`ProcessInformationTracker`): the model is
    simulated by CVODES (tolerance 1e-10) from ``x_initial`` with ``inputs`` at
    θ ± h_i e_i, h_i = ``relative_step`` · max(1, |θ_i|), and ψ(t) = (ŷ₊ − ŷ₋)/(2 h_i).

    Parameters
    ----------
    model : ProcessModel
    information : ProcessInformation
        θ, σ and N.
    t_step : float
    x_initial : array_like, shape (n,)
        x(t₀).
    inputs : array_like, shape (T, m)
        u(t₀ − 1), u(t₀), ..., u(t₀ + N − 2) (T ≥ N: the first row is the input held
        at the first measurement; e.g. ``log.u`` prefixed by u(t₀ − 1)).
    p : array_like, optional
        Parameter values (default nominal).

    Returns
    -------
    numpy.ndarray, shape (k, k)
    """
    indices = information.indices(model)
    sigma = information.noise_of(model)
    p = model.parameters_or_nominal(p)
    u = as_float_array(inputs, "inputs", ndim=2)
    n = information.n_samples
    if u.shape[1] != model.n_inputs or u.shape[0] < n:
        raise DimensionError(
            f"inputs has shape {u.shape} but expected at least ({n}, {model.n_inputs})"
        )
    step = model.step_function(t_step, tolerance=1e-10)
    output = model.functions["output"]

    def outputs(theta_p: np.ndarray) -> np.ndarray:
        x = model.check(x_initial, "x", "x_initial")
        rows = []
        for t in range(n):
            rows.append(np.asarray(output(x, ca.DM(0, 1), u[t], theta_p)).ravel())
            if t + 1 < n:
                x = np.asarray(step(x, u[t + 1], theta_p)).ravel()
        return np.array(rows)

    psi = np.zeros((n, model.n_outputs, indices.size))
    for column, index in enumerate(indices):
        h = relative_step * max(1.0, abs(p[index]))
        up, down = p.copy(), p.copy()
        up[index] += h
        down[index] -= h
        psi[:, :, column] = (outputs(up) - outputs(down)) / (2.0 * h)
    return np.einsum("tji,j,tjl->il", psi, 1.0 / sigma**2, psi)


def margin_history(
    model: ProcessModel,
    information: ProcessInformation,
    t_step: float,
    *,
    x_initial: Any,
    inputs: Any,
    p: Any = None,
) -> np.ndarray:
    """λ_min(T (I_c(t) − R) Tᵀ) after each window sample t, along recorded inputs.

    The margin the informed MPC logs, for any record (a plain or a stealth loop):
    the :class:`ProcessInformationTracker` replayed over ``inputs`` (u(t₀ − 1), u(t₀),
    ... as in :func:`simulated_information`).

    Returns
    -------
    numpy.ndarray, shape (min(T, N),)
    """
    u = as_float_array(inputs, "inputs", ndim=2)
    if u.shape[1] != model.n_inputs:
        raise DimensionError(f"inputs has shape {u.shape} but expected (T, {model.n_inputs})")
    requirement = np.asarray(information.requirement, dtype=float)
    transform = inverse_square_root(requirement, information.settings.regularisation)
    tracker = ProcessInformationTracker(
        model,
        information,
        t_step,
        p=model.parameters_or_nominal(p),
        x_initial=x_initial,
        u_initial=u[0],
    )
    margins = []
    for t in range(min(len(u), information.n_samples)):
        if t:
            tracker.advance(u[t])
        scaled = transform @ (tracker.current_information() - requirement) @ transform.T
        margins.append(float(np.linalg.eigvalsh(0.5 * (scaled + scaled.T)).min()))
    return np.array(margins)
