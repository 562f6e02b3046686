"""Checks at the entry points of :mod:`mpc`: signals, bounds, predictor stability, IPOPT.

* :func:`as_signal` — a finite real signal (a scalar or a vector); text and
  booleans are refused even when numpy would convert them (``"1.5"`` is not a
  reference, ``True`` is not 1.0);
* :func:`as_bounds` — a pair (lower, upper) of real numbers, ±inf allowed;
* :func:`check_predictor` — the one-step predictor of a model must be stable
  (Bombois (2013) §6.1: the predictor ŷ = H⁻¹G u + (1 − H⁻¹) y filters the data
  through 1/C and 1/F of a polynomial model, through A − K C of a state-space
  innovations model); an unstable one turns every measurement into an
  exploding prediction, and an MPC built on it diverges;
* :func:`available_linear_solvers` — the linear solvers the installed IPOPT
  really has (probed once per process, MUMPS ships in the CasADi wheel), so a
  :class:`mpc.SolverSettings` naming another is refused at construction.
"""

from __future__ import annotations

import functools
import math
import subprocess
import sys
from typing import Any

import numpy as np

from casadi_oed.checks import as_float_array
from casadi_oed.errors import DimensionError, InputError, InputTypeError, UnstableModelError
from casadi_oed.nonlinear import LinearModel, PolynomialModel, PredictionModel
from casadi_oed.polynomials import max_root_modulus

__all__ = [
    "IPOPT_LINEAR_SOLVERS",
    "as_bounds",
    "as_generator",
    "as_signal",
    "available_linear_solvers",
    "check_linear_solver",
    "check_predictor",
]

#: The values IPOPT's ``linear_solver`` option knows (which of them work depends on
#: the libraries the installed IPOPT was built with and can load).
IPOPT_LINEAR_SOLVERS = (
    "mumps",
    "ma27",
    "ma57",
    "ma77",
    "ma86",
    "ma97",
    "pardiso",
    "pardisomkl",
    "spral",
    "wsmp",
)


def _is_text_or_flag(item: Any) -> bool:
    return isinstance(item, str | bytes | bool | np.bool_ | np.str_ | np.bytes_)


def as_signal(value: Any, name: str) -> np.ndarray:
    """A non-text, non-boolean finite float vector (a scalar becomes one sample).

    Raises
    ------
    InputTypeError
        Text or booleans (alone, or inside a list or array).
    InputError, DimensionError
        NaN/inf, or more than one dimension.
    """
    if type(value) is float and math.isfinite(value):  # the common cases, checked cheaply
        return np.array([value])
    if (
        isinstance(value, np.ndarray)
        and value.dtype == np.float64
        and value.ndim == 1
        and np.isfinite(value).all()
    ):
        return value
    if _is_text_or_flag(value):
        raise InputTypeError(
            f"{name} must be a number or an array of numbers, got {type(value).__name__} {value!r}"
        )
    if isinstance(value, np.ndarray) and value.dtype.kind in "bUSO":
        if value.dtype.kind != "O" or any(_is_text_or_flag(v) for v in value.ravel()):
            raise InputTypeError(f"{name} must be numeric, got an array of {value.dtype}")
    if isinstance(value, list | tuple):
        try:
            items = np.ravel(np.asarray(value, dtype=object))
        except ValueError:  # ragged: the float conversion below names it
            items = np.zeros(0)
        if any(_is_text_or_flag(item) for item in items):
            raise InputTypeError(f"{name} must hold numbers only, got {value!r}")
    array = np.atleast_1d(as_float_array(value, name, ndim=None))
    if array.ndim != 1:
        raise DimensionError(f"{name} must be a scalar or a vector, got shape {array.shape}")
    return array


def as_generator(rng: Any, name: str = "rng") -> np.random.Generator:
    """A numpy Generator from a Generator, a seed (integer >= 0) or None (fresh entropy)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is not None and (
        isinstance(rng, bool | np.bool_) or not isinstance(rng, int | np.integer)
    ):
        raise InputTypeError(
            f"{name} must be a numpy Generator, an integer seed >= 0 or None, "
            f"got {type(rng).__name__} {rng!r}"
        )
    if rng is not None and rng < 0:
        raise InputError(f"{name} must be a numpy Generator or an integer seed >= 0, got {rng}")
    return np.random.default_rng(rng)


def as_bounds(value: Any, name: str) -> tuple[float, float]:
    """(lower, upper) real numbers with lower < upper; ±inf means no bound.

    Raises
    ------
    InputTypeError
        Not a pair, or an entry that is text, a boolean or not a real number.
    InputError
        NaN, or lower >= upper.
    """
    pair = tuple(value) if isinstance(value, list | tuple | np.ndarray) else None
    if pair is None or len(pair) != 2:
        raise InputTypeError(
            f"{name} must be a pair (lower, upper) of numbers, got {type(value).__name__} {value!r}"
        )
    for item in pair:
        if _is_text_or_flag(item) or not isinstance(item, int | float | np.integer | np.floating):
            raise InputTypeError(
                f"{name} must be a pair (lower, upper) of numbers, got {value!r} "
                f"(entry {item!r} is {type(item).__name__})"
            )
    low, high = float(pair[0]), float(pair[1])
    if np.isnan(low) or np.isnan(high) or not low < high:
        raise InputError(
            f"{name} must be (lower, upper) with lower < upper (±inf for none), got {value!r}"
        )
    return low, high


def check_predictor(model: PredictionModel, theta: Any = None) -> None:
    """Refuse a model whose one-step predictor is unstable (at ``theta``, default its own).

    A polynomial model's predictor has the poles of C and F; a
    :class:`~casadi_oed.nonlinear.LinearModel` those of A − K C (A for an
    output-error model, K = 0). A nonlinear model is not checked here (its
    stability depends on the trajectory); :func:`mpc.simulate_closed_loop`
    reports a loop that diverges.

    Raises
    ------
    UnstableModelError
        Naming the polynomial (or matrix) and its largest root modulus (≥ 1).
    """
    if isinstance(model, PolynomialModel):
        theta = model.theta if theta is None else theta
        polynomials = model.structure.polynomials(np.asarray(theta, dtype=float))
        for letter, role in (("c", "noise model numerator"), ("f", "plant denominator")):
            radius = max_root_modulus(np.asarray(polynomials[letter], dtype=float))
            if radius >= 1.0:
                raise UnstableModelError(
                    f"the model's one-step predictor is unstable: the {role} "
                    f"{letter.upper()} = {np.round(polynomials[letter], 6).tolist()} has a root "
                    f"of modulus {radius:.6g} >= 1 (the predictor filters the data through "
                    f"1/{letter.upper()}); theta = {np.asarray(theta).tolist()}"
                )
    elif isinstance(model, LinearModel):
        transition = model.A - np.outer(model.K, model.C)
        radius = float(np.max(np.abs(np.linalg.eigvals(transition))))
        if radius >= 1.0:
            what = "A − K C" if model.uses_measurement else "A (output-error model, K = 0)"
            raise UnstableModelError(
                f"the model's one-step predictor is unstable: {what} has an eigenvalue of "
                f"modulus {radius:.6g} >= 1"
            )


#: One solve of a one-variable NLP: exit status 0 when ``sys.argv[1]`` works.
_PROBE = """
import sys
import casadi as ca
x = ca.SX.sym("x")
options = {"print_time": False, "error_on_fail": False, "ipopt.print_level": 0,
           "ipopt.sb": "yes", "ipopt.linear_solver": sys.argv[1]}
solver = ca.nlpsol("probe", "ipopt", {"x": x, "f": (x - 1.0) ** 2}, options)
solver(x0=0.0)
sys.exit(0 if solver.stats().get("return_status") == "Solve_Succeeded" else 1)
"""


def _probes(names: tuple[str, ...]) -> dict[str, bool]:
    """Whether each linear solver works, each tried in a child process of its own.

    After a solver IPOPT cannot load, the next solve in the same process may crash
    it: a child process contains that.
    """
    children = {
        name: subprocess.Popen(
            [sys.executable, "-c", _PROBE, name],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for name in names
    }
    found = {}
    for name, child in children.items():
        try:
            found[name] = child.wait(timeout=300) == 0
        except subprocess.TimeoutExpired:
            child.kill()
            found[name] = False
    return found


@functools.cache
def _works(name: str) -> bool:
    return name == "mumps" or _probes((name,))[name]


@functools.cache
def available_linear_solvers() -> tuple[str, ...]:
    """The entries of :data:`IPOPT_LINEAR_SOLVERS` the installed IPOPT can use (cached).

    MUMPS ships with CasADi; the others are probed once per process.
    """
    found = _probes(IPOPT_LINEAR_SOLVERS[1:])
    return ("mumps", *(name for name in IPOPT_LINEAR_SOLVERS[1:] if found[name]))


def check_linear_solver(value: Any, name: str = "linear_solver") -> str:
    """An IPOPT linear solver that works here (lower case), or an error listing those that do."""
    if not isinstance(value, str):
        raise InputTypeError(
            f"{name} must be the name of an IPOPT linear solver (text), "
            f"got {type(value).__name__} {value!r}"
        )
    solver = value.strip().lower()
    if solver not in IPOPT_LINEAR_SOLVERS:
        raise InputError(
            f"{name} {value!r} is not an IPOPT linear solver; IPOPT knows "
            f"{', '.join(IPOPT_LINEAR_SOLVERS)}, of which this installation has "
            f"{', '.join(available_linear_solvers())}"
        )
    if not _works(solver):
        raise InputError(
            f"{name} {value!r} is not available in the installed IPOPT (its library is "
            f"missing); available: {', '.join(available_linear_solvers())}"
        )
    return solver
