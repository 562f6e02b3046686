"""Discrete-time CasADi models in one-step-predictor form (estimation, design, :mod:`mpc`).

Every model here is written as the *one-step predictor* of its output,

    ŷ(t) = h(z(t), θ),             z(t+1) = f(z(t), y(t), u(t), θ),

where the predictor state z(t) summarises the data y(0..t−1), u(0..t−1) and
ŷ(t) = ŷ(t | t−1, θ). The MPC needs nothing else:

* **prediction** over the horizon iterates the predictor with the future outputs
  replaced by their predictions (y(t+k) := ŷ(t+k)), i.e. with the future
  innovations set to zero: this is the optimal k-step predictor of the model
  (for a state-space model with Kalman gain K, the Kalman predictor);
* **the information** of Bombois (2013), (6.7), Σ ψψᵀ/σ_e², uses ψ(t) = ∂ŷ(t|t−1, θ)/∂θ
  with the data (y, u) held fixed, propagated through the sensitivity
  S(t) = ∂z(t)/∂θ by CasADi Jacobians of f and h
  (:meth:`PredictionModel.sensitivity_function`);
* **a true system** is the same object: y(t) = h(z(t), θ0) + e(t) reproduces
  y = G u + H e from rest exactly (the predictor inverts H).

Models are strictly proper (no direct feedthrough from u(t) to y(t): the MPC
measures y(t) and then chooses u(t)); polynomial models need nk ≥ 1.

Three kinds:

* :class:`LinearModel` — x(t+1) = A x + B u + K e, y = C x + e (innovations
  form; K = 0 is an output-error model whose predictor is a simulation);
* :class:`PolynomialModel` — any :mod:`casadi_oed` structure (ARX, ARMAX, OE,
  BJ, FIR) at a parameter θ, e.g. an identified :class:`casadi_oed.Estimate`,
  or a transfer function G (with optional noise model H);
* :class:`NonlinearModel` — CasADi state update x(t+1) = f(x, u, θ) and output
  y = g(x, θ) + e (output error: the predictor simulates the model).

Conventions (docs/conventions.rst): discrete time, polynomials in z⁻¹ ascending, θ in
the order a, b, c, d, f of :mod:`casadi_oed.structures`.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from ..checks import as_float_array
from ..errors import DimensionError, InputError, InputTypeError
from ..experiment import Plant
from ..identification import Estimate
from ..models import ParametricModel
from ..polynomials import tf_to_polynomials
from ..structures import BJ, PolynomialStructure

__all__ = [
    "LinearModel",
    "NonlinearModel",
    "NumericPredictor",
    "PolynomialModel",
    "PredictionModel",
    "as_model",
]


class PredictionModel(ParametricModel):
    """A strictly proper discrete-time model in one-step-predictor form.

    Subclasses define :meth:`update` and :meth:`output` with CasADi operations,
    so that the same code evaluates numbers and builds the MPC's symbolic NLP.
    """

    #: Whether the predictor uses the measured output (False: output-error
    #: model, the predictor is a simulation of the model from the inputs).
    uses_measurement: bool = True

    @property
    @abstractmethod
    def n_state(self) -> int:
        """Dimension of the predictor state z."""

    @property
    def n_params(self) -> int:
        """Number k of parameters θ (0 for a fixed model)."""
        return int(self.theta.size)

    @property
    @abstractmethod
    def theta(self) -> np.ndarray:
        """The parameter values the model holds (used when none are passed)."""

    @property
    def nominal_theta(self) -> np.ndarray:
        """The θ the model holds (:attr:`theta`)."""
        return self.theta

    @abstractmethod
    def update(self, z: Any, y: Any, u: Any, theta: Any) -> Any:
        """z(t+1) = f(z(t), y(t), u(t), θ) (CasADi-compatible)."""

    @abstractmethod
    def output(self, z: Any, theta: Any) -> Any:
        """ŷ(t | t−1) = h(z(t), θ) (CasADi-compatible, scalar)."""

    def initial_state(self) -> np.ndarray:
        """z(0): the model at rest (all past signals zero)."""
        return np.zeros(self.n_state)

    # -- compiled functions -------------------------------------------------------
    def _symbols(self) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        z = ca.SX.sym("z", self.n_state)
        y, u = ca.SX.sym("y"), ca.SX.sym("u")
        theta = ca.SX.sym("theta", self.n_params)
        return z, y, u, theta

    @cached_property
    def step_function(self) -> ca.Function:
        """CasADi Function (z, y, u, θ) ↦ (z(t+1), ŷ(t))."""
        z, y, u, theta = self._symbols()
        return ca.Function(
            "predictor_step",
            [z, y, u, theta],
            [ca.vec(self.update(z, y, u, theta)), self.output(z, theta)],
            ["z", "y", "u", "theta"],
            ["z_next", "y_hat"],
        )

    @cached_property
    def sensitivity_function(self) -> ca.Function:
        """CasADi Function (z, S, y, u, θ) ↦ (z(t+1), S(t+1), ŷ(t), ψ(t)).

        S = ∂z/∂θ (n_state × k, column-major vector), ψ(t) = ∂ŷ(t)/∂θ =
        h_z S + h_θ, S(t+1) = f_z S + f_θ with (y, u) held fixed (data).
        """
        z, y, u, theta = self._symbols()
        k = self.n_params
        if k == 0:
            raise InputError("the model has no parameters θ: there is no sensitivity to compute")
        sens_in = ca.SX.sym("S", self.n_state * k)
        sens = ca.reshape(sens_in, self.n_state, k)
        z_next = ca.vec(self.update(z, y, u, theta))
        y_hat = self.output(z, theta)
        s_next = ca.jacobian(z_next, z) @ sens + ca.jacobian(z_next, theta)
        psi = ca.jacobian(y_hat, z) @ sens + ca.jacobian(y_hat, theta)
        outputs = [z_next, ca.vec(s_next), y_hat, ca.vec(psi)]
        return ca.Function(
            "predictor_sensitivity",
            [z, sens_in, y, u, theta],
            outputs,
            ["z", "S", "y", "u", "theta"],
            ["z_next", "S_next", "y_hat", "psi"],
        )

    def numeric_predictor(self, theta: Any = None) -> NumericPredictor:
        """The predictor at a fixed θ (the model's own if None) as numbers.

        The closed-loop simulator and the MPC's state update step it once per
        sample; it is built once per θ (the last one is kept).
        """
        cached = self.__dict__.get("_numeric_predictor")
        if cached is not None and cached.holds(self.theta if theta is None else theta):
            return cached
        theta = self.check_theta(theta)
        predictor = NumericPredictor(self, theta)
        self.__dict__["_numeric_predictor"] = predictor
        return predictor

    def check_theta(self, theta: Any, name: str = "theta") -> np.ndarray:
        """θ as a float vector of length :attr:`n_params` (the model's own if None)."""
        if theta is None:
            return self.theta
        theta = as_float_array(np.atleast_1d(theta), name)
        if theta.size != self.n_params:
            raise DimensionError(
                f"{name} must have {self.n_params} entries for this model, got {theta.size}"
            )
        return theta

    def check_state(self, state: Any, name: str = "state") -> np.ndarray:
        """z as a float vector of length :attr:`n_state`."""
        state = as_float_array(np.atleast_1d(state), name)
        if state.size != self.n_state:
            raise DimensionError(
                f"{name} must have {self.n_state} entries for this model, got {state.size}"
            )
        return state

    def simulate(
        self, u: Any, noise: Any = None, theta: Any = None, state: Any = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Open-loop y = ŷ + e for the inputs ``u`` (the model as a true system).

        Returns
        -------
        y, y_hat : numpy.ndarray, shape (N,)
            Output with noise, and its one-step prediction.
        """
        u = as_float_array(u, "u")
        e = np.zeros_like(u) if noise is None else as_float_array(noise, "noise")
        if e.size != u.size:
            raise DimensionError(f"noise has {e.size} samples but u has {u.size}")
        predictor = self.numeric_predictor(theta)
        z = self.initial_state() if state is None else self.check_state(state)
        y, y_hat = np.empty_like(u), np.empty_like(u)
        for t in range(u.size):
            y_hat[t] = predictor.output(z)
            y[t] = y_hat[t] + e[t]
            z = predictor.update(z, y[t], u[t])
        return y, y_hat


class NumericPredictor:
    """A :class:`PredictionModel` at a fixed θ, stepped with numbers.

    ``output(z)`` is ŷ(t | t−1) and ``update(z, y, u)`` is z(t+1). When the
    predictor is affine in (z, y, u) at this θ — every :class:`LinearModel` and
    :class:`PolynomialModel`, and a :class:`NonlinearModel` whose maps happen to
    be affine — it is reduced once to

        z(t+1) = F z + g_y y + g_u u + f_0,      ŷ(t) = h z + h_0,

    read off CasADi's Jacobian of the step (constant, hence exact, for an affine
    map), and stepped by numpy: a CasADi Function call costs about 0.1 ms, the
    matrix step a few µs, and closed loops step once per sample. Otherwise the
    model's :attr:`~PredictionModel.step_function` is called.

    Parameters
    ----------
    model : PredictionModel
    theta : numpy.ndarray
        θ, already checked against the model.
    """

    def __init__(self, model: PredictionModel, theta: np.ndarray) -> None:
        self.theta = np.array(theta, dtype=float)
        self._step = model.step_function
        z, y, u, _ = model._symbols()
        z_next, y_hat = self._step(z, y, u, ca.DM(self.theta))
        signals, outputs = ca.vertcat(z, y, u), ca.vertcat(z_next, y_hat)
        jacobian = ca.jacobian(outputs, signals)
        #: Whether the step is affine in (z, y, u) (then stepped by its matrices).
        self.affine = not ca.depends_on(jacobian, signals)
        if self.affine:
            parts = ca.Function("affine_parts", [signals], [jacobian, outputs])
            matrix, offset = (np.array(v, dtype=float) for v in parts(np.zeros(signals.numel())))
            n = model.n_state
            self._f, self._g_y, self._g_u = matrix[:n, :n], matrix[:n, n], matrix[:n, n + 1]
            self._f0, self._h, self._h0 = offset[:n, 0], matrix[n, :n], float(offset[n, 0])

    def holds(self, theta: Any) -> bool:
        """Whether ``theta`` is an array equal to this predictor's θ (so it can be reused)."""
        return (
            isinstance(theta, np.ndarray)
            and theta.shape == self.theta.shape
            and bool(np.array_equal(theta, self.theta))
        )

    def output(self, z: np.ndarray) -> float:
        """ŷ(t | t−1) from the predictor state z(t)."""
        if self.affine:
            return float(self._h @ z) + self._h0
        return float(self._step(z, 0.0, 0.0, self.theta)[1])

    def update(self, z: np.ndarray, y: float, u: float) -> np.ndarray:
        """z(t+1) from z(t) and the measured y(t) and applied u(t)."""
        if self.affine:
            return self._f @ z + (self._g_y * y + self._g_u * u + self._f0)
        return np.asarray(self._step(z, y, u, self.theta)[0], dtype=float).ravel()


class LinearModel(PredictionModel):
    """x(t+1) = A x + B u + K e, y = C x + e, in predictor form (innovations form).

    The predictor state is x̂(t | t−1): x̂(t+1) = A x̂ + B u + K (y − C x̂),
    ŷ = C x̂. ``K = None`` (or 0) is an output-error model: the predictor
    simulates the model and ignores y.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    C : array_like, shape (n,) or (1, n)
    K : array_like, shape (n,), optional
        Kalman (innovations) gain.
    """

    def __init__(self, A: Any, B: Any, C: Any, K: Any = None) -> None:
        a = as_float_array(np.atleast_2d(A), "A", ndim=2)
        n = a.shape[0]
        if a.shape != (n, n):
            raise DimensionError(f"A must be square, got shape {a.shape}")
        b = as_float_array(np.ravel(B), "B")
        c = as_float_array(np.ravel(C), "C")
        k = np.zeros(n) if K is None else as_float_array(np.ravel(K), "K")
        for name, value in (("B", b), ("C", c), ("K", k)):
            if value.size != n:
                raise DimensionError(f"{name} must have {n} entries to match A, got {value.size}")
        self.A, self.B, self.C, self.K = a, b, c, k
        self.uses_measurement = bool(np.any(k != 0.0))

    @classmethod
    def from_state_space(cls, system: Any, K: Any = None) -> LinearModel:
        """A discrete SISO ``control.StateSpace`` (D = 0) with an optional Kalman gain K."""
        import control

        if not isinstance(system, control.StateSpace):
            raise InputTypeError(
                f"system must be a control.StateSpace, got {type(system).__name__}"
            )
        if not system.isdtime(strict=True):
            raise InputError("system must be discrete time (dt=True or dt > 0)")
        if system.ninputs != 1 or system.noutputs != 1:
            raise DimensionError(f"system must be SISO, got {system.noutputs}x{system.ninputs}")
        if np.any(np.asarray(system.D) != 0.0):
            raise InputError(
                f"system must be strictly proper (D = 0) for MPC, got D = {np.ravel(system.D)}"
            )
        return cls(system.A, system.B, system.C, K)

    @property
    def n_state(self) -> int:
        """n, the order of A."""
        return int(self.A.shape[0])

    @property
    def theta(self) -> np.ndarray:
        """No parameters (an empty vector)."""
        return np.zeros(0)

    def update(self, z: Any, y: Any, u: Any, theta: Any) -> Any:
        """x̂(t+1) = A x̂ + B u + K (y − C x̂)."""
        innovation = y - ca.dot(ca.DM(self.C), z) if self.uses_measurement else 0.0
        return ca.DM(self.A) @ z + ca.DM(self.B) * u + ca.DM(self.K) * innovation

    def output(self, z: Any, theta: Any) -> Any:
        """ŷ = C x̂."""
        return ca.dot(ca.DM(self.C), z)


def _term(coefficients: Any, values: list[Any]) -> Any:
    """Σ_i coefficients[i] · values[i] (0 for an empty sum)."""
    total: Any = 0.0
    for coefficient, value in zip(coefficients, values, strict=True):
        total = total + coefficient * value
    return total


class PolynomialModel(PredictionModel):
    """A :mod:`casadi_oed` polynomial structure at θ, in one-step-predictor form.

    A y = B/F u + C/D e (Bombois (2013) §6.1) has the predictor ŷ = y − ε with
    w = (B/F) u, v = A y − w, ε = (D/C) v, realised by the shift-register
    state z = [y(t−1..t−na), u(t−1..t−nk−nb+1), w(t−1..t−nf), v(t−1..t−nd),
    ε(t−1..t−nc)], so that

        ŷ(t) = −Σ a_i y(t−i) + w(t) − Σ d_i v(t−i) + Σ c_i ε(t−i),
        w(t) = Σ b_j u(t−nk−j+1) − Σ f_i w(t−i).

    z(0) = 0 is the start at rest assumed by
    :meth:`casadi_oed.PolynomialStructure.prediction_error_and_gradient`, and ψ
    of :meth:`PredictionModel.sensitivity_function` equals its ψ = −∂ε/∂θ.
    For OE (and FIR) ŷ = w: the predictor simulates B/F u.

    Parameters
    ----------
    structure : casadi_oed.PolynomialStructure
        ARX, ARMAX, OE, BJ or FIR, with nk ≥ 1.
    theta : array_like, shape (k,)
        Parameter values in the structure's θ order.
    """

    def __init__(self, structure: PolynomialStructure, theta: Any) -> None:
        if not isinstance(structure, PolynomialStructure):
            raise InputTypeError(
                f"structure must be a casadi_oed PolynomialStructure, "
                f"got {type(structure).__name__}"
            )
        if structure.nk < 1:
            raise InputError(
                f"structure must be strictly proper (nk >= 1) for MPC, got nk={structure.nk}"
            )
        self.structure = structure
        self._theta = structure.check_theta(theta)
        s = structure
        self._lags = {
            "y": s.na,
            "u": s.nk + s.nb - 1,
            "w": s.nf,
            "v": s.nd,
            "e": s.nc,
        }
        self.uses_measurement = bool(s.na or s.nc or s.nd)

    @classmethod
    def from_estimate(cls, estimate: Estimate) -> PolynomialModel:
        """The model of an identified :class:`casadi_oed.Estimate` (at θ̂)."""
        if not isinstance(estimate, Estimate):
            raise InputTypeError(f"estimate must be an Estimate, got {type(estimate).__name__}")
        return cls(estimate.structure, estimate.theta)

    @classmethod
    def from_transfer_function(cls, plant: Any, noise: Any = None) -> PolynomialModel:
        """A transfer function G (and noise model H, default 1) as a fixed BJ model.

        Parameters
        ----------
        plant : control.TransferFunction (dt=True) or (num, den) in z⁻¹
            Strictly proper G.
        noise : control.TransferFunction or (num, den), optional
            Monic, stable and inversely stable H (H(∞) = 1).
        """
        numerator, denominator = tf_to_polynomials(plant, "plant")
        nonzero = np.flatnonzero(np.abs(numerator) > 0.0)
        if nonzero.size == 0:
            raise InputError("plant must not be identically zero")
        nk = int(nonzero[0])
        if nk < 1:
            raise InputError("plant must be strictly proper (a delay of at least one sample)")
        b = np.trim_zeros(numerator[nk:], "b")
        f = np.trim_zeros(denominator, "b")
        c, d = np.ones(1), np.ones(1)
        if noise is not None:
            c, d = tf_to_polynomials(noise, "noise")
            if abs(c[0] - 1.0) > 1e-12:
                raise InputError(f"noise must be monic (H(inf) = 1), got leading {c[0]}")
            c, d = np.trim_zeros(c, "b"), np.trim_zeros(d, "b")
        structure = BJ(nb=b.size, nc=c.size - 1, nd=d.size - 1, nf=f.size - 1, nk=nk)
        theta = np.concatenate([b, c[1:], d[1:], f[1:]])
        return cls(structure, theta)

    @property
    def n_state(self) -> int:
        """na + (nk + nb − 1) + nf + nd + nc."""
        return int(sum(self._lags.values()))

    @property
    def theta(self) -> np.ndarray:
        """θ the model was built with."""
        return self._theta.copy()

    def _split(self, z: Any) -> dict[str, list[Any]]:
        parts, start = {}, 0
        for name, size in self._lags.items():
            parts[name] = [z[start + i] for i in range(size)]
            start += size
        return parts

    def _coefficients(self, theta: Any) -> dict[str, list[Any]]:
        s, out, start = self.structure, {}, 0
        for letter in ("a", "b", "c", "d", "f"):
            count = getattr(s, f"n{letter}")
            out[letter] = [theta[start + i] for i in range(count)]
            start += count
        return out

    def _signals(self, z: Any, theta: Any) -> tuple[dict[str, list[Any]], dict, Any, Any]:
        past, p = self._split(z), self._coefficients(theta)
        nk = self.structure.nk
        u_terms = [past["u"][nk - 1 + j] for j in range(self.structure.nb)]
        w = _term(p["b"], u_terms) - _term(p["f"], past["w"])
        y_hat = -_term(p["a"], past["y"]) + w - _term(p["d"], past["v"]) + _term(p["c"], past["e"])
        return past, p, w, y_hat

    def output(self, z: Any, theta: Any) -> Any:
        """ŷ(t) = −Σ a_i y(t−i) + w(t) − Σ d_i v(t−i) + Σ c_i ε(t−i)."""
        return self._signals(z, theta)[3]

    def update(self, z: Any, y: Any, u: Any, theta: Any) -> Any:
        """Shift in y(t), u(t), w(t), v(t) = A y − w and ε(t) = (D/C) v."""
        past, p, w, _ = self._signals(z, theta)
        v = y + _term(p["a"], past["y"]) - w
        eps = v + _term(p["d"], past["v"]) - _term(p["c"], past["e"])
        new = {"y": y, "u": u, "w": w, "v": v, "e": eps}
        state = []
        for name, size in self._lags.items():
            if size:
                state += [new[name], *past[name][: size - 1]]
        return ca.vertcat(*state) if state else ca.SX(0, 1)


class NonlinearModel(PredictionModel):
    """An output-error CasADi model x(t+1) = f(x, u, θ), y = g(x, θ) + e.

    The predictor is the simulation of the model (ŷ = g(x̂), x̂ driven by the
    inputs only), which is the optimal predictor when the only noise is white
    and on the output.

    Parameters
    ----------
    update : casadi.Function or callable
        ``update(x, u, theta) -> x_next`` (column of ``n_state``); a Python
        callable must accept CasADi SX arguments.
    output : casadi.Function or callable
        ``output(x, theta) -> y`` (scalar).
    n_state : int
        Dimension of x.
    theta : array_like, optional
        Nominal parameter values (length k, may be empty).
    initial_state : array_like, optional
        x(0) (default zero).
    """

    uses_measurement = False

    def __init__(
        self,
        update: Callable[..., Any],
        output: Callable[..., Any],
        n_state: int,
        theta: Any = (),
        initial_state: Any = None,
    ) -> None:
        if not callable(update) or not callable(output):
            raise InputTypeError("update and output must be casadi.Function objects or callables")
        if isinstance(n_state, bool) or not isinstance(n_state, int | np.integer) or n_state < 1:
            raise InputError(f"n_state must be a positive integer, got {n_state!r}")
        self._update, self._output, self._n = update, output, int(n_state)
        self._theta = as_float_array(np.atleast_1d(np.asarray(theta, dtype=float)), "theta")
        self._x0 = (
            np.zeros(self._n)
            if initial_state is None
            else as_float_array(np.atleast_1d(initial_state), "initial_state")
        )
        if self._x0.size != self._n:
            raise DimensionError(
                f"initial_state must have n_state={self._n} entries, got {self._x0.size}"
            )
        probe = self.step_function  # fails early on inconsistent sizes
        if probe.size1_out(0) != self._n:
            raise DimensionError(
                f"update must return {self._n} states, returns {probe.size1_out(0)}"
            )

    @property
    def n_state(self) -> int:
        """Dimension of x."""
        return self._n

    @property
    def theta(self) -> np.ndarray:
        """Nominal θ."""
        return self._theta.copy()

    def initial_state(self) -> np.ndarray:
        """x(0)."""
        return self._x0.copy()

    def update(self, z: Any, y: Any, u: Any, theta: Any) -> Any:
        """x(t+1) = f(x, u, θ) (y is not used)."""
        return self._update(z, u, theta)

    def output(self, z: Any, theta: Any) -> Any:
        """ŷ = g(x, θ)."""
        return self._output(z, theta)


def as_model(model: Any) -> PredictionModel:
    """Accept a :class:`PredictionModel`, an :class:`~casadi_oed.Estimate`, a
    :class:`~casadi_oed.Plant` (its G and H at θ0) or a transfer function G."""
    if isinstance(model, PredictionModel):
        return model
    if isinstance(model, Estimate):
        return PolynomialModel.from_estimate(model)
    if isinstance(model, Plant):
        return PolynomialModel(model.structure, model.theta)
    try:
        return PolynomialModel.from_transfer_function(model)
    except (InputTypeError, InputError) as error:
        raise InputTypeError(
            f"model must be a PredictionModel (LinearModel, PolynomialModel, NonlinearModel), "
            f"an Estimate, a Plant or a strictly proper transfer function; got "
            f"{type(model).__name__} ({error})"
        ) from error
