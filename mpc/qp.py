"""The plain MPC as a convex QP: qpOASES through CasADi's ``qpsol``, built once, hot-started.

Without the information constraint and with a prediction that is affine in the
planned inputs (a :class:`~casadi_oed.nonlinear.LinearModel`, a
:class:`~casadi_oed.nonlinear.PolynomialModel`, or any model that is), the MPC
of :mod:`mpc.controller` is a convex quadratic program in x = (u, s): the cost is
a sum of weighted squares of affine functions of x plus σ₁ Σ s_k, the soft
output bounds ŷ(t+k) ≤ y_max + s_k and y_min − s_k ≤ ŷ(t+k) and the hard rate
bounds are affine in x, and the input bounds and s ≥ 0 are bounds on x. The QP
is the NLP of :mod:`mpc.controller` itself — the same CasADi expressions of the
cost and the constraints, the same bounds — handed to ``qpsol``, which reads
the Hessian, the gradient and the constraint Jacobian off them; with the
model's θ, the state, y(t), u(t−1) and the reference as parameters, a step
only evaluates these matrices at new numbers.

The solver is qpOASES (ships with the CasADi wheel), an online active-set
method: its solution is exact up to rounding (no interior-point tolerance), and
from the second call on it hot-starts from the previous step's active set,
which a receding horizon changes little. After a failed solve the next one
starts cold (a failed hot start leaves qpOASES's working set undefined).

:class:`QuadraticSolver` has the calling convention of a CasADi ``nlpsol``
(``x0``, ``p``, ``lbx``, ``ubx``, ``lbg``, ``ubg`` in — ``x0`` accepted and not
read, qpOASES starts from its previous working set; ``x``, ``f`` out) and
reports its outcome in IPOPT's words ("Solve_Succeeded", or ``"qpoases: "``
and the solver's own status when it fails), so a failed QP takes the same
fallback path as a failed NLP.
"""

from __future__ import annotations

import contextlib
import io
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.errors import InputTypeError

__all__ = ["QP_SOLVER", "QuadraticSolver", "is_quadratic_program"]

#: The CasADi ``qpsol`` plugin of the plain MPC.
QP_SOLVER = "qpoases"

_CONSTANT = ("lbx", "ubx", "lbg", "ubg")

# Dense (the condensed Hessian is), and semidefinite with regularisation: a
# linear slack penalty alone (σ₂ = 0) leaves the Hessian singular in the slacks.
_OPTIONS: dict[str, Any] = {
    "printLevel": "none",
    "sparse": False,
    "schur": False,
    "hessian_type": "semidef",
    "enableRegularisation": True,
    "error_on_fail": False,
    "print_time": False,
}


def is_quadratic_program(cost: ca.SX, constraints: ca.SX, variables: ca.SX) -> bool:
    """Whether ``cost`` is quadratic and ``constraints`` affine in ``variables``.

    Convexity is not checked: the MPC's cost is a non-negative combination of
    squares of its predictions and of the variables plus a linear slack term,
    so for it quadratic means convex.
    """
    if not bool(ca.is_quadratic(cost, variables)):
        return False
    return constraints.numel() == 0 or bool(ca.is_linear(constraints, variables))


class QuadraticSolver:
    """The MPC's QP, solved by ``qpsol`` with the calling convention of an ``nlpsol``.

    Parameters
    ----------
    problem : dict
        ``{"x": ..., "p": ..., "f": ..., "g": ...}`` in CasADi SX, f convex
        quadratic and g affine in x (see :func:`is_quadratic_program`).
    max_iterations : int
        Bound on qpOASES's working-set changes per solve (``nWSR``).

    Notes
    -----
    One instance keeps qpOASES's memory between calls: calls in sequence
    hot-start from each other.
    """

    def __init__(self, problem: dict[str, ca.SX], *, max_iterations: int = 500) -> None:
        # The problem is kept as a CasADi Function, which pickles (SX does not):
        # a controller can be sent to the workers of a parallel Monte Carlo.
        self._definition = ca.Function(
            "mpc_qp_problem", [problem["x"], problem["p"]], [problem["f"], problem["g"]]
        )
        self._options = {**_OPTIONS, "nWSR": max(int(max_iterations), 1)}
        self._start()

    def _start(self) -> None:
        self._solver = self._build()
        self._names: tuple[str, ...] = tuple(self._solver.name_in())
        # An input left out takes the solver's default (−inf/+inf bounds, zero
        # multipliers); a positional call must spell it out.
        self._defaults = {
            name: ca.DM(self._solver.sparsity_in(i), self._solver.default_in(i))
            for i, name in enumerate(self._names)
        }
        self._cache: dict[str, tuple[Any, ca.DM]] = {}
        self._stats: dict[str, Any] = {"return_status": "not solved", "iter_count": 0}

    def restart(self) -> None:
        """Forget the working set: the next solve starts cold, as the first one did.

        A controller reset calls this, so the same MPC run twice gives the same
        moves to the last bit (a hot start from the previous run's working set
        would differ by rounding).
        """
        self._start()

    def __getstate__(self) -> dict[str, Any]:
        return {"definition": self._definition, "options": self._options}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._definition, self._options = state["definition"], state["options"]
        self._start()

    def _build(self) -> ca.Function:
        definition = self._definition
        x = ca.SX.sym("x", definition.size1_in(0))
        p = ca.SX.sym("p", definition.size1_in(1))
        f, g = definition(x, p)
        # qpOASES prints its copyright notice (through CasADi's Python stdout)
        # whenever it allocates a problem, whatever its print level: when the
        # Function is built and at its first call.
        self._fresh = True
        with contextlib.redirect_stdout(io.StringIO()):
            return ca.qpsol("mpc_qp", QP_SOLVER, {"x": x, "p": p, "f": f, "g": g}, self._options)

    def __call__(self, **arguments: Any) -> dict[str, Any]:
        """Solve at ``p`` within the bounds; keyword arguments as for ``nlpsol``.

        Returns
        -------
        dict
            ``x`` (numpy array) and ``f`` (float) of the solution.

        Raises
        ------
        RuntimeError
            What CasADi raises when the matrices cannot be evaluated (NaN, ...).
        """
        values = self._inputs(arguments)
        try:
            if self._fresh:
                with contextlib.redirect_stdout(io.StringIO()):
                    outputs = self._solver.call(values)
                self._fresh = False
            else:
                outputs = self._solver.call(values)
        except RuntimeError:
            self._failed("exception")
            raise
        raw = self._solver.stats()
        iterations = int(raw.get("iter_count", 0) or 0)
        if bool(raw.get("success", False)):
            self._stats = {"return_status": "Solve_Succeeded", "iter_count": iterations}
        else:
            self._failed(str(raw.get("return_status", "unknown")), iterations)
        return {"x": np.array(outputs[0].nonzeros()), "f": float(outputs[1])}

    def _inputs(self, arguments: dict[str, Any]) -> list[ca.DM]:
        # Converting a numpy array to a DM costs tens of microseconds, as much as
        # qpOASES's hot start itself: the bounds, the same arrays at every step
        # (the controller never changes them in place), are converted once per
        # array object.
        unknown = set(arguments) - set(self._names)
        if unknown:
            raise InputTypeError(
                f"QuadraticSolver got unknown argument(s) {sorted(unknown)}; allowed: {self._names}"
            )
        values = []
        for name in self._names:
            value = arguments.get(name)
            if value is None or name == "x0":
                # qpOASES hot-starts from its own working set: it reads no primal start.
                values.append(self._defaults[name])
                continue
            if name in _CONSTANT:
                cached = self._cache.get(name)
                if cached is None or cached[0] is not value:
                    cached = self._cache[name] = (value, ca.DM(np.asarray(value, dtype=float)))
                values.append(cached[1])
            else:
                values.append(np.asarray(value, dtype=float))  # CasADi's own conversion
        return values

    def _failed(self, status: str, iterations: int = 0) -> None:
        self._stats = {"return_status": f"{QP_SOLVER}: {status}", "iter_count": iterations}
        self._solver = self._build()  # a fresh memory: the next solve starts cold

    def stats(self) -> dict[str, Any]:
        """``return_status`` ("Solve_Succeeded" or the failure) and ``iter_count``."""
        return dict(self._stats)
