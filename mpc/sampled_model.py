"""The sampled model the state estimators work on: x⁺ = F(x, u, p), y = h(x, u, p).

An :class:`EstimationModel` holds two CasADi functions over one sampling time
Ts, F (the state transition, with the input held constant over the interval)
and h (the measurement), and their exact Jacobians, which the extended Kalman
filter and the arrival-cost update of the moving-horizon estimator need. It is
built from

* a continuous-time ODE ẋ = f(x, u, p) (:meth:`EstimationModel.from_ode`),
  discretised by fixed-step Runge–Kutta 4 or by a CVODES integrator
  (:class:`Discretisation`) — the Jacobians of either are exact derivatives of
  the discrete map, by CasADi;
* a discrete map written by hand (:meth:`EstimationModel.from_map`);
* a :class:`mpc.ProcessModel` with a sampling time (:func:`estimation_model`),
  optionally with only some of its outputs measured.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import as_count, as_float_array, as_number
from casadi_oed.errors import DimensionError, InputError, InputTypeError

from .process_model import ProcessModel

__all__ = ["Discretisation", "EstimationModel", "estimation_model"]


class Discretisation(Enum):
    """How a continuous-time model becomes the sampled map F over Ts."""

    RK4 = "rk4"
    """Classical Runge–Kutta 4 with ``substeps`` equal steps per sample (an SX expression)."""
    CVODES = "cvodes"
    """CasADi's CVODES integrator (BDF, ``tolerance`` relative and absolute)."""


def _symbol(value: Any, name: str) -> ca.SX | ca.MX:
    """A CasADi column of pure symbols (possibly empty), or an error naming ``name``."""
    if isinstance(value, ca.SX | ca.MX) and (value.is_empty() or value.is_valid_input()):
        return ca.vec(value) if value.numel() else type(value)(0, 1)
    raise InputTypeError(
        f"{name} must be a CasADi SX or MX column of symbols, got {type(value).__name__}"
    )


def _expression(value: Any, name: str, kind: type) -> ca.SX | ca.MX:
    """A CasADi expression column of the same symbol type as the model's symbols."""
    if isinstance(value, float | int | np.ndarray | list | tuple) and not isinstance(value, bool):
        value = kind(ca.DM(np.asarray(value, dtype=float)))
    if not isinstance(value, kind):
        raise InputTypeError(
            f"{name} must be a CasADi {kind.__name__} expression (like the symbols), "
            f"got {type(value).__name__}"
        )
    return ca.vec(value)


def _names(value: Sequence[str] | None, n: int, prefix: str, name: str) -> tuple[str, ...]:
    if value is None:
        return tuple(f"{prefix}{i}" for i in range(n))
    if isinstance(value, str) or not all(isinstance(item, str) for item in value):
        raise InputTypeError(f"{name} must be a sequence of {n} names (text), got {value!r}")
    if len(value) != n:
        raise DimensionError(f"{name} must hold {n} names, got {len(value)}")
    return tuple(value)


def _rk4(f: ca.Function, x: Any, u: Any, p: Any, step: float, substeps: int) -> Any:
    """x after ``substeps`` RK4 steps of length step/substeps with u held."""
    h = step / substeps
    for _ in range(substeps):
        k1 = f(x, u, p)
        k2 = f(x + 0.5 * h * k1, u, p)
        k3 = f(x + 0.5 * h * k2, u, p)
        k4 = f(x + h * k3, u, p)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@dataclass(frozen=True, eq=False)
class EstimationModel:
    """x(t+1) = F(x(t), u(t), p), y(t) = h(x(t), u(t), p), sampled every Ts.

    Build it with :meth:`from_ode`, :meth:`from_map` or :func:`estimation_model`.

    Attributes
    ----------
    transition : casadi.Function
        F: (x, u, p) -> x⁺.
    output : casadi.Function
        h: (x, u, p) -> y.
    sampling_time : float
        Ts (the time unit of the model).
    state_names, input_names, parameter_names, output_names : tuple of str
    """

    transition: ca.Function
    output: ca.Function
    sampling_time: float
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    parameter_names: tuple[str, ...]
    output_names: tuple[str, ...]

    def __post_init__(self) -> None:
        for function, what in ((self.transition, "transition"), (self.output, "output")):
            if not isinstance(function, ca.Function) or function.n_in() != 3:
                raise InputTypeError(f"{what} must be a CasADi Function of (x, u, p)")
        object.__setattr__(self, "_jacobians", _jacobian_function(self.transition, self.output))

    @property
    def n_states(self) -> int:
        """n_x."""
        return int(self.transition.size1_in(0))

    @property
    def n_inputs(self) -> int:
        """n_u."""
        return int(self.transition.size1_in(1))

    @property
    def n_parameters(self) -> int:
        """n_p (all of them: the estimators fix some and may estimate others)."""
        return int(self.transition.size1_in(2))

    @property
    def n_outputs(self) -> int:
        """n_y."""
        return int(self.output.size1_out(0))

    def linearise(self, x: Any, u: Any, p: Any) -> tuple[np.ndarray, ...]:
        """F, ∂F/∂x, ∂F/∂p, h, ∂h/∂x, ∂h/∂p at (x, u, p) (h and its Jacobians at x, u, p)."""
        values = self._jacobians(x, u, p)  # type: ignore[attr-defined]
        return tuple(np.array(value.full(), dtype=float) for value in values)

    def step(self, x: Any, u: Any, p: Any) -> np.ndarray:
        """F(x, u, p) as a 1-D array."""
        return np.asarray(self.transition(x, u, p).full(), dtype=float).ravel()

    def measure(self, x: Any, u: Any, p: Any) -> np.ndarray:
        """h(x, u, p) as a 1-D array."""
        return np.asarray(self.output(x, u, p).full(), dtype=float).ravel()

    @classmethod
    def from_ode(
        cls,
        symbols: tuple[Any, Any, Any],
        ode: Any,
        output: Any,
        sampling_time: float,
        *,
        method: Discretisation = Discretisation.RK4,
        substeps: int = 4,
        tolerance: float = 1e-10,
        names: dict[str, Sequence[str]] | None = None,
    ) -> EstimationModel:
        """Sample ẋ = ode(x, u, p), y = output(x, u, p) with u held over Ts.

        Parameters
        ----------
        symbols : (x, u, p)
            CasADi columns of symbols (SX or MX; u and p may be empty).
        ode, output : CasADi expressions in the symbols
        sampling_time : float
            Ts > 0.
        method : Discretisation
        substeps : int
            RK4 steps per sample (RK4 only).
        tolerance : float
            CVODES relative and absolute tolerance (CVODES only).
        names : dict, optional
            ``{"states": [...], "inputs": [...], "parameters": [...], "outputs": [...]}``.
        """
        x, u, p, f, h = _parts(symbols, ode, output, "ode")
        ts = as_number(sampling_time, "sampling_time", lower=0.0, lower_open=True)
        if not isinstance(method, Discretisation):
            raise InputTypeError(f"method must be a Discretisation, got {method!r}")
        rhs = ca.Function("f", [x, u, p], [f])
        if method is Discretisation.RK4:
            steps = as_count(substeps, "substeps", 1)
            xs, us, ps = (ca.SX.sym(n, v.numel()) for n, v in (("x", x), ("u", u), ("p", p)))
            xf = _rk4(rhs, xs, us, ps, ts, steps)
        else:
            tol = as_number(tolerance, "tolerance", lower=0.0, lower_open=True)
            xs, us, ps = (ca.MX.sym(n, v.numel()) for n, v in (("x", x), ("u", u), ("p", p)))
            dae = {"x": x, "p": ca.vertcat(u, p), "ode": f}
            options = {"abstol": tol, "reltol": tol}
            integrator = ca.integrator("F", "cvodes", dae, 0.0, ts, options)
            xf = integrator(x0=xs, p=ca.vertcat(us, ps))["xf"]
        transition = ca.Function("F", [xs, us, ps], [xf], ["x", "u", "p"], ["x_next"])
        measurement = ca.Function("h", [x, u, p], [h], ["x", "u", "p"], ["y"])
        return cls._named(transition, measurement, ts, names)

    @classmethod
    def from_map(
        cls,
        symbols: tuple[Any, Any, Any],
        next_state: Any,
        output: Any,
        sampling_time: float,
        *,
        names: dict[str, Sequence[str]] | None = None,
    ) -> EstimationModel:
        """x⁺ = next_state(x, u, p), y = output(x, u, p), already discrete with period Ts."""
        x, u, p, f, h = _parts(symbols, next_state, output, "next_state")
        ts = as_number(sampling_time, "sampling_time", lower=0.0, lower_open=True)
        transition = ca.Function("F", [x, u, p], [f], ["x", "u", "p"], ["x_next"])
        measurement = ca.Function("h", [x, u, p], [h], ["x", "u", "p"], ["y"])
        return cls._named(transition, measurement, ts, names)

    @classmethod
    def _named(
        cls, transition: ca.Function, output: ca.Function, ts: float, names: Any
    ) -> EstimationModel:
        names = {} if names is None else names
        if not isinstance(names, dict):
            raise InputTypeError(f"names must be a dict, got {type(names).__name__}")
        allowed = ("states", "inputs", "parameters", "outputs")
        unknown = [key for key in names if key not in allowed]
        if unknown:
            raise InputError(f"names has unknown key(s) {unknown}; allowed: {allowed}")
        sizes = (transition.size1_in(0), transition.size1_in(1), transition.size1_in(2))
        sizes = (*sizes, output.size1_out(0))
        labels = [
            _names(names.get(key), n, prefix, f"names[{key!r}]")
            for key, n, prefix in zip(allowed, sizes, ("x", "u", "p", "y"), strict=True)
        ]
        return cls(transition, output, ts, *labels)


def _parts(symbols: Any, dynamics: Any, output: Any, what: str) -> tuple[Any, ...]:
    """Checked (x, u, p, dynamics, output) columns."""
    if not isinstance(symbols, tuple | list) or len(symbols) != 3:
        raise InputTypeError(
            f"symbols must be a tuple (x, u, p) of CasADi symbols, got {symbols!r}"
        )
    x, u, p = (_symbol(s, n) for s, n in zip(symbols, ("x", "u", "p"), strict=True))
    if x.numel() == 0:
        raise DimensionError("x must hold at least one state, got 0")
    kind = type(x)
    f = _expression(dynamics, what, kind)
    h = _expression(output, "output", kind)
    if f.numel() != x.numel():
        raise DimensionError(f"{what} must have {x.numel()} rows (one per state), got {f.numel()}")
    if h.numel() == 0:
        raise DimensionError("output must have at least one row, got 0")
    free = ca.symvar(ca.vertcat(f, h))
    known = {s.name() for s in ca.symvar(ca.vertcat(x, u, p))}
    extra = sorted({s.name() for s in free} - known)
    if extra:
        raise InputError(f"{what} and output use symbols not in (x, u, p): {extra}")
    return x, u, p, f, h


def _jacobian_function(transition: ca.Function, output: ca.Function) -> ca.Function:
    """(x, u, p) -> F, F_x, F_p, h, h_x, h_p, all exact (CasADi's derivatives of F and h)."""
    nx, nu, npar = (transition.size1_in(i) for i in range(3))
    sym = ca.MX if transition.is_a("MXFunction") or not transition.is_a("SXFunction") else ca.SX
    x, u, p = sym.sym("x", nx), sym.sym("u", nu), sym.sym("p", npar)
    f, h = transition(x, u, p), output(x, u, p)
    outputs = [f, ca.jacobian(f, x), ca.jacobian(f, p), h, ca.jacobian(h, x), ca.jacobian(h, p)]
    return ca.Function("linearised", [x, u, p], outputs)


def estimation_model(
    model: Any,
    sampling_time: float | None = None,
    *,
    measured: Sequence[str] | None = None,
    **options: Any,
) -> EstimationModel:
    """The :class:`EstimationModel` of a :class:`mpc.ProcessModel` sampled every Ts.

    Parameters
    ----------
    model : ProcessModel or EstimationModel
        An EstimationModel is returned as it is (``sampling_time`` and ``measured``
        must then be None). A process model must be an ODE or discrete-time
        (the estimators refuse algebraic states, like do-mpc's EKF).
    sampling_time : float
        Ts of a continuous-time model (ignored for a discrete-time one: its map is F).
    measured : sequence of str, optional
        The names of the model outputs actually measured (default: all of them).
    **options
        ``method``, ``substeps``, ``tolerance`` of :meth:`EstimationModel.from_ode`.
    """
    if isinstance(model, EstimationModel):
        if measured is not None or options:
            raise InputError(
                "measured and discretisation options need a ProcessModel, not an "
                "EstimationModel (already sampled)"
            )
        return model
    if not isinstance(model, ProcessModel):
        raise InputTypeError(
            f"model must be an mpc.ProcessModel or mpc.EstimationModel, got {type(model).__name__}"
        )
    if model.n_algebraic:
        raise InputError(
            f"model has {model.n_algebraic} algebraic states; the estimators take ODE or "
            "discrete-time models (eliminate z first)"
        )
    y, output_names = _measured(model, measured)
    names = {
        "states": model.state_names,
        "inputs": model.input_names,
        "parameters": model.parameter_names,
        "outputs": output_names,
    }
    s = model.symbols
    symbols = (s["x"], s["u"], s["p"])
    rhs = model.expressions["rhs"]
    if not model.is_continuous:
        ts = 1.0 if sampling_time is None else sampling_time
        if options:
            raise InputError(
                f"a discrete-time model takes no discretisation options, got {options}"
            )
        return EstimationModel.from_map(symbols, rhs, y, ts, names=names)
    if sampling_time is None:
        raise InputError("sampling_time must be given for a continuous-time model, got None")
    unknown = sorted(set(options) - {"method", "substeps", "tolerance"})
    if unknown:
        raise InputError(
            f"options has unknown key(s) {unknown}; allowed: 'method', 'substeps', 'tolerance'"
        )
    return EstimationModel.from_ode(symbols, rhs, y, sampling_time, names=names, **options)


def _measured(model: Any, measured: Sequence[str] | None) -> tuple[Any, tuple[str, ...]]:
    """The output expression rows (and names) of the measured outputs."""
    y, names = model.expressions["y"], tuple(model.output_names)
    if measured is None:
        return y, names
    if isinstance(measured, str) or not all(isinstance(name, str) for name in measured):
        raise InputTypeError(f"measured must be a sequence of output names, got {measured!r}")
    unknown = [name for name in measured if name not in names]
    if unknown or not measured or len(set(measured)) != len(measured):
        raise InputError(
            f"measured must name distinct outputs of the model, got {list(measured)}; "
            f"outputs: {names}"
        )
    rows = [names.index(name) for name in measured]
    return ca.vertcat(*[y[row] for row in rows]), tuple(measured)


def column(value: Any, n: int, name: str) -> np.ndarray:
    """A finite 1-D array of length ``n``, or an error naming ``name`` and both lengths."""
    array = as_float_array(np.ravel(value) if np.ndim(value) == 2 else value, name)
    if array.size != n:
        raise DimensionError(f"{name} must have {n} entries, got {array.size}")
    return array
