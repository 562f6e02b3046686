"""Multivariable process models for the process MPC: states, algebraic states, inputs, outputs.

A :class:`ProcessModel` is

* continuous time: dx/dt = f(x, z, u, p), 0 = g(x, z, u, p), y = h(x, z, u, p), or
* discrete time: x⁺ = f(x, u, p), y = h(x, u, p),

with states x ∈ ℝⁿ, algebraic states z (continuous time only, optional), inputs
u ∈ ℝᵐ, parameters p and measured outputs y ∈ ℝᵖ, each channel named and with a
unit. It is built from CasADi SX or MX symbols and expressions (do-mpc's
``model.set_variable`` / ``set_rhs`` in one call), from matrices
(:meth:`ProcessModel.from_state_space`) or from an
:class:`~casadi_oed.nonlinear.ODEModel` (:meth:`ProcessModel.from_ode`). The
model holds no numbers except the nominal parameter values; the controller, the
simulator and the estimators compile their own CasADi Functions from
:attr:`ProcessModel.functions`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import as_float_array, as_number, check_keys
from casadi_oed.errors import DimensionError, InputError, InputTypeError

__all__ = ["CHANNELS", "ProcessModel", "as_channel_vector"]

#: The channel groups of a process model, in the order the Functions take them.
CHANNELS = ("x", "z", "u", "p", "y")
_WHAT = {
    "x": "state",
    "z": "algebraic state",
    "u": "input",
    "p": "parameter",
    "y": "output",
}
_TIMES = ("continuous", "discrete")


def as_channel_vector(value: Any, name: str, size: int, what: str) -> np.ndarray:
    """A finite vector of ``size`` entries (a scalar is refused unless size is 1).

    Raises
    ------
    DimensionError
        Naming ``name``, the shape given and the shape expected.
    """
    array = as_float_array(value, name, ndim=None)
    if array.size != size or array.ndim > 2 or (array.ndim == 2 and 1 not in array.shape):
        raise DimensionError(
            f"{name} has shape {array.shape} but the model has {size} {what}(s): "
            f"expected shape ({size},)"
        )
    return array.reshape(size).copy()


def _symbol_column(value: Any, name: str) -> ca.SX | ca.MX:
    if not isinstance(value, ca.SX | ca.MX):
        raise InputTypeError(
            f"{name} must be a CasADi SX or MX column of symbols, got {type(value).__name__}"
        )
    if value.shape[1] != 1 and value.numel() > 0:
        raise DimensionError(f"{name} must be a column (n, 1), got shape {value.shape}")
    if value.numel() > 0 and not value.is_valid_input():
        raise InputError(f"{name} must consist of purely symbolic entries (ca.SX.sym / ca.MX.sym)")
    return value


def _expression_column(value: Any, name: str, kind: type) -> ca.SX | ca.MX:
    if isinstance(value, list | tuple):
        if not value:
            return kind(0, 1)
        value = ca.vertcat(*value)
    if isinstance(value, int | float | np.ndarray | ca.DM):
        value = kind(ca.DM(np.asarray(value, dtype=float)))
    if not isinstance(value, ca.SX | ca.MX):
        raise InputTypeError(
            f"{name} must be a CasADi expression (or a list of them), got {type(value).__name__}"
        )
    if value.numel() > 0 and value.shape[1] != 1:
        if value.shape[0] != 1:
            raise DimensionError(f"{name} must be a column (n, 1), got shape {value.shape}")
        value = value.T
    return value


def _names_of(names: Mapping[str, Any], key: str, size: int, argument: str) -> tuple[str, ...]:
    given = names.get(key)
    if given is None:
        return tuple(f"{key}{i}" for i in range(size))
    empty_allowed = argument == "units"
    if isinstance(given, str) or not all(
        isinstance(item, str) and (item or empty_allowed) for item in given
    ):
        kind = "text" if empty_allowed else "non-empty text"
        raise InputTypeError(f"{argument}[{key!r}] must be a sequence of {kind}, got {given!r}")
    given = tuple(given)
    if len(given) != size:
        raise DimensionError(
            f"{argument}[{key!r}] has {len(given)} entries but the model has {size} {_WHAT[key]}(s)"
        )
    if argument == "names" and len(set(given)) != len(given):
        raise InputError(f"names[{key!r}] must be distinct, got {list(given)}")
    return given


class ProcessModel:
    """A multivariable ODE/DAE or discrete-time model with named channels and units.

    Parameters
    ----------
    x : casadi.SX or casadi.MX
        Column of state symbols (n, 1).
    u : casadi.SX or casadi.MX
        Column of input symbols (m, 1).
    rhs : casadi expression or list of expressions
        dx/dt = f(x, z, u, p) in continuous time, x⁺ = f(x, u, p) in discrete time (n entries).
    z : casadi.SX or casadi.MX, optional
        Column of algebraic state symbols (continuous time only).
    algebraic : casadi expression, optional
        Residuals g(x, z, u, p) = 0, as many as z.
    p : casadi.SX or casadi.MX, optional
        Column of parameter symbols.
    y : casadi expression, optional
        Measured outputs h(x, z, u, p) (default: every state, y = x).
    time : {"continuous", "discrete"}
        Whether ``rhs`` is a derivative or the next state.
    names, units : mapping, optional
        Per channel group (keys ``"x"``, ``"z"``, ``"u"``, ``"p"``, ``"y"``) a sequence of
        names / units, one per channel (default names x0, x1, ...; units empty).
    nominal : array_like, optional
        Nominal parameter values (default zeros), used when no parameters are given.

    Raises
    ------
    DimensionError
        When an expression's length does not match its symbols, naming both shapes.
    InputTypeError, InputError
        For a non-symbolic argument, an unknown ``time``, a typo'd ``names`` key.
    """

    def __init__(
        self,
        x: Any,
        u: Any,
        rhs: Any,
        *,
        z: Any = None,
        algebraic: Any = None,
        p: Any = None,
        y: Any = None,
        time: str = "continuous",
        names: Mapping[str, Sequence[str]] | None = None,
        units: Mapping[str, Sequence[str]] | None = None,
        nominal: Any = None,
    ) -> None:
        if time not in _TIMES:
            raise InputError(f"time must be 'continuous' or 'discrete', got {time!r}")
        self.time = time
        x = _symbol_column(x, "x")
        kind = type(x)
        empty = kind(0, 1)
        symbols = {
            "x": x,
            "u": _symbol_column(u, "u"),
            "z": empty if z is None else _symbol_column(z, "z"),
            "p": empty if p is None else _symbol_column(p, "p"),
        }
        for key, symbol in symbols.items():
            if symbol.numel() > 0 and type(symbol) is not kind:
                raise InputTypeError(
                    f"{key} is {type(symbol).__name__} but x is {kind.__name__}; use one kind"
                )
        if x.numel() == 0:
            raise DimensionError("x must have at least one state, got shape (0, 1)")
        self.symbols = symbols
        rhs = _expression_column(rhs, "rhs", kind)
        algebraic = empty if algebraic is None else _expression_column(algebraic, "algebraic", kind)
        y = x if y is None else _expression_column(y, "y", kind)
        self._check_sizes(rhs, algebraic, y)
        self.expressions = {"rhs": rhs, "algebraic": algebraic, "y": y}
        self._set_names(names or {}, units or {})
        self.nominal = (
            np.zeros(self.n_parameters)
            if nominal is None
            else as_channel_vector(nominal, "nominal", self.n_parameters, "parameter")
        )

    def _check_sizes(self, rhs: Any, algebraic: Any, y: Any) -> None:
        x, z = self.symbols["x"], self.symbols["z"]
        if rhs.numel() != x.numel():
            raise DimensionError(
                f"rhs has shape {rhs.shape} but x has shape {x.shape}: one equation per state"
            )
        if algebraic.numel() != z.numel():
            raise DimensionError(
                f"algebraic has shape {algebraic.shape} but z has shape {z.shape}: "
                "one residual per algebraic state"
            )
        if self.time == "discrete" and z.numel() > 0:
            raise InputError("z (algebraic states) is allowed in continuous time only")
        if y.numel() == 0:
            raise DimensionError("y must have at least one output, got shape (0, 1)")
        inputs = ca.vertcat(*[self.symbols[k] for k in ("x", "z", "u", "p")])
        for label, expression in (("rhs", rhs), ("algebraic", algebraic), ("y", y)):
            free = ca.symvar(expression)
            known = {s.name() for s in ca.symvar(inputs)} if inputs.numel() else set()
            stray = [s.name() for s in free if s.name() not in known]
            if stray:
                raise InputError(
                    f"{label} depends on symbols {stray} that are not among x, z, u, p"
                )

    def _set_names(self, names: Mapping[str, Any], units: Mapping[str, Any]) -> None:
        check_keys(names, "names", CHANNELS)
        check_keys(units, "units", CHANNELS)
        sizes = self.sizes
        self.names = {key: _names_of(names, key, sizes[key], "names") for key in CHANNELS}
        self.units = {
            key: (
                ("",) * sizes[key]
                if units.get(key) is None
                else _names_of(units, key, sizes[key], "units")
            )
            for key in CHANNELS
        }

    # -- sizes and names ------------------------------------------------------------------
    @property
    def sizes(self) -> dict[str, int]:
        """Number of channels per group, keys ``"x"``, ``"z"``, ``"u"``, ``"p"``, ``"y"``."""
        sizes = {key: int(symbol.numel()) for key, symbol in self.symbols.items()}
        sizes["y"] = int(self.expressions["y"].numel())
        return sizes

    @property
    def n_states(self) -> int:
        """Number n of states x."""
        return int(self.symbols["x"].numel())

    @property
    def n_algebraic(self) -> int:
        """Number of algebraic states z."""
        return int(self.symbols["z"].numel())

    @property
    def n_inputs(self) -> int:
        """Number m of inputs u."""
        return int(self.symbols["u"].numel())

    @property
    def n_parameters(self) -> int:
        """Number of parameters p."""
        return int(self.symbols["p"].numel())

    @property
    def n_outputs(self) -> int:
        """Number of measured outputs y."""
        return int(self.expressions["y"].numel())

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the states."""
        return self.names["x"]

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs."""
        return self.names["u"]

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the outputs."""
        return self.names["y"]

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the parameters."""
        return self.names["p"]

    @property
    def is_continuous(self) -> bool:
        """True for an ODE/DAE, False for a discrete-time map."""
        return self.time == "continuous"

    def index(self, group: str, name: str) -> int:
        """Position of channel ``name`` in ``group`` (``"x"``, ``"u"``, ...)."""
        check_keys({group: None}, "group", CHANNELS)
        if name not in self.names[group]:
            raise InputError(
                f"{name!r} is not a {_WHAT[group]} name; known: {list(self.names[group])}"
            )
        return self.names[group].index(name)

    # -- checks ---------------------------------------------------------------------------
    def check(self, value: Any, group: str, name: str) -> np.ndarray:
        """``value`` as a vector of the size of channel ``group``, or a DimensionError."""
        check_keys({group: None}, "group", CHANNELS)
        return as_channel_vector(value, name, self.sizes[group], _WHAT[group])

    def parameters_or_nominal(self, p: Any, name: str = "p") -> np.ndarray:
        """``p`` checked, or the nominal values when None."""
        return self.nominal.copy() if p is None else self.check(p, "p", name)

    # -- CasADi Functions ---------------------------------------------------------------
    @cached_property
    def functions(self) -> dict[str, ca.Function]:
        """``rhs`` (x, z, u, p) → f, ``algebraic`` (x, z, u, p) → g, ``output`` → y."""
        arguments = [self.symbols[k] for k in ("x", "z", "u", "p")]
        labels = ["x", "z", "u", "p"]
        return {
            key: ca.Function(key, arguments, [self.expressions[source]], labels, [key])
            for key, source in (("rhs", "rhs"), ("algebraic", "algebraic"), ("output", "y"))
        }

    def dae(self) -> dict[str, Any]:
        """The DAE dict of ``casadi.integrator`` with inputs and parameters stacked in ``p``."""
        if not self.is_continuous:
            raise InputError("dae() needs a continuous-time model; this one is discrete")
        s = self.symbols
        dae = {"x": s["x"], "p": ca.vertcat(s["u"], s["p"]), "ode": self.expressions["rhs"]}
        if self.n_algebraic:
            dae.update(z=s["z"], alg=self.expressions["algebraic"])
        return dae

    def step_function(self, t_step: float, *, method: str = "cvodes", tolerance: float = 1e-10):
        """CasADi Function (x0, u, p) → x(t_step) for u held over one step.

        Continuous time: a CasADi integrator (CVODES, or IDAS for a DAE) with the given
        relative and absolute tolerance; discrete time: the map itself (``t_step`` unused).
        """
        x, u, p = self.symbols["x"], self.symbols["u"], self.symbols["p"]
        labels = ["x0", "u", "p"]
        if not self.is_continuous:
            rhs = self.functions["rhs"](x, self.symbols["z"], u, p)
            return ca.Function("step", [x, u, p], [rhs], labels, ["xf"])
        t_step = as_number(t_step, "t_step", lower=0, lower_open=True)
        if method not in ("cvodes", "idas", "rk", "collocation"):
            raise InputError(
                f"method must be 'cvodes', 'idas', 'rk' or 'collocation', got {method!r}"
            )
        tolerance = as_number(tolerance, "tolerance", lower=0, lower_open=True)
        if self.n_algebraic and method == "cvodes":
            method = "idas"
        options = {"abstol": tolerance, "reltol": tolerance} if method in ("cvodes", "idas") else {}
        integrator = ca.integrator("plant", method, self.dae(), 0.0, float(t_step), options)
        xs = ca.MX.sym("x0", self.n_states)
        us = ca.MX.sym("u", self.n_inputs)
        ps = ca.MX.sym("p", self.n_parameters)
        out = integrator(x0=xs, p=ca.vertcat(us, ps))
        return ca.Function("step", [xs, us, ps], [out["xf"]], labels, ["xf"])

    # -- other constructors ---------------------------------------------------------------
    @classmethod
    def from_state_space(
        cls,
        a: Any,
        b: Any,
        c: Any = None,
        d: Any = None,
        *,
        time: str = "discrete",
        names: Mapping[str, Sequence[str]] | None = None,
        units: Mapping[str, Sequence[str]] | None = None,
    ) -> ProcessModel:
        """x⁺ = A x + B u (or dx/dt = A x + B u), y = C x + D u (default C = I, D = 0)."""
        a = as_float_array(a, "a", ndim=2)
        n = a.shape[0]
        if a.shape != (n, n):
            raise DimensionError(f"a has shape {a.shape} but must be square (n, n)")
        b = as_float_array(b, "b", ndim=2)
        if b.shape[0] != n:
            raise DimensionError(f"b has shape {b.shape} but a has shape {a.shape}: rows differ")
        m = b.shape[1]
        c = np.eye(n) if c is None else as_float_array(c, "c", ndim=2)
        if c.shape[1] != n:
            raise DimensionError(f"c has shape {c.shape} but a has shape {a.shape}: columns differ")
        d = np.zeros((c.shape[0], m)) if d is None else as_float_array(d, "d", ndim=2)
        if d.shape != (c.shape[0], m):
            raise DimensionError(
                f"d has shape {d.shape} but must be ({c.shape[0]}, {m}) from c {c.shape} "
                f"and b {b.shape}"
            )
        x, u = ca.SX.sym("x", n), ca.SX.sym("u", m)
        rhs = ca.DM(a) @ x + ca.DM(b) @ u
        y = ca.DM(c) @ x + ca.DM(d) @ u
        model = cls(x, u, rhs, y=y, time=time, names=names, units=units)
        model.matrices = {"a": a, "b": b, "c": c, "d": d}
        return model

    @classmethod
    def from_ode(
        cls,
        ode: Any,
        *,
        units: Mapping[str, Sequence[str]] | None = None,
    ) -> ProcessModel:
        """The continuous-time process model of an :class:`~casadi_oed.nonlinear.ODEModel`.

        Its parameters p are the ODE model's physical parameters (all of them, fixed
        ones included, in :attr:`ODEModel.all_parameter_names` order) with their nominal
        values; names come from the ODE model.
        """
        functions = getattr(ode, "base_functions", None)
        if not isinstance(functions, dict) or "rhs" not in functions:
            raise InputTypeError(
                f"ode must be a casadi_oed.nonlinear.ODEModel, got {type(ode).__name__}"
            )
        x = ca.SX.sym("x", ode.n_states)
        u = ca.SX.sym("u", ode.n_inputs)
        p = ca.SX.sym("p", len(ode.all_parameter_names))
        names = {
            "x": ode.state_names,
            "u": ode.input_names,
            "p": ode.all_parameter_names,
            "y": ode.output_names,
        }
        return cls(
            x,
            u,
            functions["rhs"](x, u, p),
            p=p,
            y=functions["output"](x, u, p),
            names=names,
            units=units,
            nominal=ode.nominal,
        )

    def __repr__(self) -> str:
        s = self.sizes
        return (
            f"ProcessModel({self.time}, n_x={s['x']}, n_z={s['z']}, n_u={s['u']}, "
            f"n_p={s['p']}, n_y={s['y']})"
        )
