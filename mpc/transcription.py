"""How :class:`mpc.ProcessMPC` turns a process model into NLP constraints, one step at a time.

A transcription is a small strategy object: given the model, the step Δt and the
state scale σ it compiles ONE CasADi Function for one sampling interval,

    (x̃_k, v_k, u_k, p) ↦ (defects, x̃_end),

where x̃ = x/σ, v_k are the transcription's own variables on that interval
(collocation states, algebraic states), ``defects`` must vanish and x̃_end is
the state the model reaches at the end of the step; the controller adds the
continuity x̃_{k+1} = x̃_end. :meth:`Transcription.inner_indices` says which entries
of v_k are states and algebraic values inside the step, where the hard bounds are
imposed too (none for shooting).

* :class:`Collocation` — orthogonal collocation on finite elements (Radau or
  Legendre roots, degree d, E elements per step; do-mpc's ``collocation``
  discretisation): in element i of length h = Δt/E with states x_{i,0..d},
  h f(x_{ij}, z_{ij}, u, p) = Σ_r C_{rj} x_{ir} (j = 1..d), 0 = g(x_{ij}, z_{ij}, u, p)
  and x_{i+1,0} = Σ_r D_r x_{ir}, with C the derivatives and D the end values of the
  Lagrange basis on the roots τ_0 = 0, τ_1..τ_d.
* :class:`MultipleShooting` — the step is integrated (CVODES or IDAS through
  ``casadi.integrator``, or an explicit RK4 in the model's own symbols).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import check_fields, count, known_fields, number
from casadi_oed.errors import InputError, InputTypeError

from .process_model import ProcessModel

__all__ = [
    "Collocation",
    "CollocationSettings",
    "MultipleShooting",
    "ShootingSettings",
    "Transcription",
    "collocation_coefficients",
]

_ROOTS = ("radau", "legendre")
_METHODS = ("cvodes", "rk4")


def collocation_coefficients(degree: int, roots: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """τ (d + 1 points, τ_0 = 0), C (derivative matrix, C[r, j] = L_r'(τ_j)) and D = L_r(1)."""
    tau = np.array([0.0, *ca.collocation_points(int(degree), roots)])
    size = degree + 1
    c_matrix, d_vector = np.zeros((size, size)), np.zeros(size)
    for j in range(size):
        others = np.delete(tau, j)
        basis = np.poly1d(others, r=True) / np.prod(tau[j] - others)
        d_vector[j] = basis(1.0)
        derivative = basis.deriv()
        c_matrix[j] = derivative(tau)
    return tau, c_matrix, d_vector


@known_fields
@dataclass(frozen=True)
class CollocationSettings:
    """Orthogonal collocation: ``roots`` ("radau" or "legendre"), ``degree`` d ≥ 1 and
    ``elements`` E ≥ 1 finite elements per sampling interval."""

    degree: int = 2
    elements: int = 1
    roots: str = "radau"

    def __post_init__(self) -> None:
        check_fields(self, {"degree": count(1), "elements": count(1)})
        if self.roots not in _ROOTS:
            raise InputError(f"roots must be 'radau' or 'legendre', got {self.roots!r}")


@known_fields
@dataclass(frozen=True)
class ShootingSettings:
    """Multiple shooting: ``method`` "cvodes" (CasADi's CVODES, IDAS for a DAE, with
    ``tolerance`` as relative and absolute tolerance) or "rk4" (``substeps`` explicit
    RK4 steps per interval, ODE only)."""

    method: str = "cvodes"
    tolerance: float = 1e-10
    substeps: int = 4

    def __post_init__(self) -> None:
        check_fields(self, {"tolerance": number(lower=0.0, lower_open=True), "substeps": count(1)})
        if self.method not in _METHODS:
            raise InputError(f"method must be 'cvodes' or 'rk4', got {self.method!r}")


class Transcription(ABC):
    """A discretisation of the model over one sampling interval (see the module docstring)."""

    @abstractmethod
    def interval(self, model: ProcessModel, t_step: float, scales: dict[str, np.ndarray]) -> Any:
        """The interval Function (x̃_k, v_k, u_k, p) → (defects, x̃_end)."""

    @abstractmethod
    def inner_indices(self, model: ProcessModel) -> tuple[np.ndarray, np.ndarray]:
        """Indices into v_k of the states (rows of n) and algebraic values inside the step."""

    @abstractmethod
    def n_variables(self, model: ProcessModel) -> int:
        """Size of v_k."""

    @abstractmethod
    def initial_variables(self, model: ProcessModel, x_scaled: np.ndarray, z_scaled: np.ndarray):
        """A guess of v_k with every inner state at ``x_scaled`` and algebraic at ``z_scaled``."""

    def symbol_kind(self, model: ProcessModel) -> type:
        """``casadi.SX`` or ``casadi.MX``: the kind the NLP is built in."""
        return type(model.symbols["x"])

    def describe(self) -> str:
        """A one-line description for logs."""
        return repr(self)


def _check_model(model: Any) -> ProcessModel:
    if not isinstance(model, ProcessModel):
        raise InputTypeError(f"model must be a ProcessModel, got {type(model).__name__}")
    return model


class Collocation(Transcription):
    """Orthogonal collocation on finite elements (see the module docstring)."""

    def __init__(self, settings: CollocationSettings | None = None) -> None:
        settings = CollocationSettings() if settings is None else settings
        if not isinstance(settings, CollocationSettings):
            raise InputTypeError(
                f"settings must be a CollocationSettings, got {type(settings).__name__}"
            )
        self.settings = settings
        self.tau, self.c_matrix, self.d_vector = collocation_coefficients(
            settings.degree, settings.roots
        )

    def n_variables(self, model: ProcessModel) -> int:
        """(E − 1) n element starts + E d (n + n_z) collocation values."""
        s = self.settings
        n, n_z = model.n_states, model.n_algebraic
        return (s.elements - 1) * n + s.elements * s.degree * (n + n_z)

    def initial_variables(self, model: ProcessModel, x_scaled: np.ndarray, z_scaled: np.ndarray):
        """Every element start and collocation state at x̃, every algebraic value at z̃."""
        s, parts = self.settings, []
        for element in range(s.elements):
            if element > 0:
                parts.append(x_scaled)
            parts.extend([x_scaled] * s.degree)
            parts.extend([z_scaled] * s.degree)
        return np.concatenate(parts) if parts else np.zeros(0)

    def interval(self, model: ProcessModel, t_step: float, scales: dict[str, np.ndarray]) -> Any:
        """The collocation equations of one interval as a Function."""
        model = _check_model(model)
        s = self.settings
        kind = self.symbol_kind(model)
        n, n_z = model.n_states, model.n_algebraic
        sx, sz = ca.DM(scales["x"]), ca.DM(scales["z"])
        x0 = kind.sym("x0", n)
        v = kind.sym("v", self.n_variables(model))
        u = kind.sym("u", model.n_inputs)
        p = kind.sym("p", model.n_parameters)
        rhs, alg = model.functions["rhs"], model.functions["algebraic"]
        h = float(t_step) / s.elements
        defects = []
        offset, start, end = 0, x0, x0
        for element in range(s.elements):
            if element > 0:
                new_start = v[offset : offset + n]
                offset += n
                defects.append(new_start - end)
                start = new_start
            points = [start]
            for _ in range(s.degree):
                points.append(v[offset : offset + n])
                offset += n
            z_points = []
            for _ in range(s.degree):
                z_points.append(v[offset : offset + n_z])
                offset += n_z
            for j in range(1, s.degree + 1):
                slope = sum(self.c_matrix[r, j] * points[r] for r in range(s.degree + 1))
                x_phys, z_phys = sx * points[j], sz * z_points[j - 1]
                defects.append(h * rhs(x_phys, z_phys, u, p) / sx - slope)
                if n_z:
                    defects.append(alg(x_phys, z_phys, u, p))
            end = sum(self.d_vector[r] * points[r] for r in range(s.degree + 1))
        return ca.Function(
            "collocation",
            [x0, v, u, p],
            [ca.vertcat(*defects), end],
            ["x0", "v", "u", "p"],
            ["defects", "x_end"],
        )

    def inner_indices(self, model: ProcessModel) -> tuple[np.ndarray, np.ndarray]:
        """Indices into v_k of the inner states (rows of n) and algebraic values (rows of n_z)."""
        s, n, n_z = self.settings, model.n_states, model.n_algebraic
        states, algebraic, offset = [], [], 0
        for element in range(s.elements):
            if element > 0:
                states.append(np.arange(offset, offset + n))
                offset += n
            for _ in range(s.degree):
                states.append(np.arange(offset, offset + n))
                offset += n
            for _ in range(s.degree):
                algebraic.append(np.arange(offset, offset + n_z))
                offset += n_z
        return (
            np.array(states, dtype=int).reshape(len(states), n),
            np.array(algebraic, dtype=int).reshape(len(algebraic), n_z),
        )

    def __repr__(self) -> str:
        s = self.settings
        return f"Collocation({s.roots}, degree={s.degree}, elements={s.elements})"


class MultipleShooting(Transcription):
    """Multiple shooting: each interval integrated by CVODES/IDAS or explicit RK4."""

    def __init__(self, settings: ShootingSettings | None = None) -> None:
        settings = ShootingSettings() if settings is None else settings
        if not isinstance(settings, ShootingSettings):
            raise InputTypeError(
                f"settings must be a ShootingSettings, got {type(settings).__name__}"
            )
        self.settings = settings

    def symbol_kind(self, model: ProcessModel) -> type:
        """MX: the NLP calls the interval Function once per step instead of inlining it
        (inlined RK4 substeps make the exact Hessian of an SX graph grow very large)."""
        return ca.MX

    def n_variables(self, model: ProcessModel) -> int:
        """None: the integrator carries the step."""
        return 0

    def initial_variables(self, model: ProcessModel, x_scaled: np.ndarray, z_scaled: np.ndarray):
        """Empty."""
        return np.zeros(0)

    def interval(self, model: ProcessModel, t_step: float, scales: dict[str, np.ndarray]) -> Any:
        """x̃_end from the integrator (or the discrete-time map) as a Function."""
        model = _check_model(model)
        integrated = self.settings.method == "cvodes" and model.is_continuous
        kind = ca.MX if integrated else type(model.symbols["x"])
        n = model.n_states
        sx = ca.DM(scales["x"])
        x0 = kind.sym("x0", n)
        v = kind.sym("v", 0)
        u = kind.sym("u", model.n_inputs)
        p = kind.sym("p", model.n_parameters)
        if not model.is_continuous:
            end = model.functions["rhs"](sx * x0, kind(0, 1), u, p) / sx
        elif self.settings.method == "rk4":
            if model.n_algebraic:
                raise InputError("method 'rk4' integrates ODEs only; use 'cvodes' for a DAE")
            end = self._rk4(model, float(t_step), sx * x0, u, p) / sx
        else:
            step = model.step_function(t_step, tolerance=self.settings.tolerance)
            end = step(sx * x0, u, p) / sx
        return ca.Function(
            "shooting",
            [x0, v, u, p],
            [kind(0, 1), end],
            ["x0", "v", "u", "p"],
            ["defects", "x_end"],
        )

    def inner_indices(self, model: ProcessModel) -> tuple[np.ndarray, np.ndarray]:
        """No inner points."""
        return np.zeros((0, model.n_states), dtype=int), np.zeros((0, model.n_algebraic), dtype=int)

    def _rk4(self, model: ProcessModel, t_step: float, x: Any, u: Any, p: Any) -> Any:
        rhs = model.functions["rhs"]
        z = type(x)(0, 1)
        h = t_step / self.settings.substeps
        for _ in range(self.settings.substeps):
            k1 = rhs(x, z, u, p)
            k2 = rhs(x + h / 2 * k1, z, u, p)
            k3 = rhs(x + h / 2 * k2, z, u, p)
            k4 = rhs(x + h * k3, z, u, p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    def __repr__(self) -> str:
        s = self.settings
        return f"MultipleShooting({s.method})"
