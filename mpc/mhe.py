"""Moving-horizon estimation with an arrival cost updated by the EKF covariance.

At time T the window holds the last n + 1 ≤ N + 1 measurements y(T−n..T) and the
n inputs between them. With z = (x, p_e) (states and estimated parameters, the
parameters constant over the window) IPOPT solves

    min  ½‖z(T−n) − z̄‖²_{P̄⁻¹} + ½ Σ_j ‖y(j) − h(x(j), u, p)‖²_{R⁻¹} + ½ Σ_j ‖w(j)‖²
    s.t. x(j+1) = F(x(j), u(j), p) + G w(j),  G Gᵀ = Q,  bounds on x and p_e,

an NLP built once per window length (once for good when the window is full) and
re-solved with the new data, warm-started from the previous solution shifted.

Arrival cost. When the window slides from T−N to T−N+1, (z̄, P̄) take one EKF
step: the Joseph-form measurement update with y(T−N), then the time update with
u(T−N), linearised at z̄ itself (the "filtering" update: the arrival cost is an
EKF running N samples behind, so the data that leave the window are counted
once; taking the MHE's smoothed z(T−N+1) as the new mean would count the window's
data again at every slide and make p̂ overconfident). The parameter block of P̄
grows by Q_p per step (constant parameters when Q_p = 0).

The reported covariance of (x̂(T), p̂) is the EKF covariance recursion run along
the MHE's estimates: each step, the time update linearised at the new solution's
z(T−1) and the measurement update at its z(T). On a linear model without bounds
it is the Kalman filter's P(T|T), and the MHE's estimate is the Kalman filter's.
"""

from __future__ import annotations

import time
import warnings
from collections import deque
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from casadi_oed.checks import check_fields, count, flag, known_fields, number
from casadi_oed.errors import DimensionError, InputError, InputTypeError, SolverError

from .estimation import AugmentedModel, EstimatorPrior, EstimatorRecord, NoiseCovariances
from .process_settings import FailurePolicy
from .sampled_model import column, estimation_model

__all__ = ["MHESettings", "MovingHorizonEstimator"]


@known_fields
@dataclass(frozen=True)
class MHESettings:
    """Settings of :class:`MovingHorizonEstimator`.

    Parameters
    ----------
    horizon : int
        N ≥ 1, sampling intervals in a full window (N + 1 measurements).
    max_iterations : int
        IPOPT's max_iter.
    tolerance : float
        IPOPT's tol.
    exact_hessian : bool
        Exact Hessian (True) or IPOPT's limited-memory quasi-Newton (for CVODES models).
    on_failure : FailurePolicy
        RECORD: keep the warm start (the previous estimate predicted), record the
        failed step and warn; RAISE: raise :class:`casadi_oed.errors.SolverError`
        naming the step and IPOPT's status (the policy of the process MPC).
    """

    horizon: int = 10
    max_iterations: int = 100
    tolerance: float = 1e-8
    exact_hessian: bool = True
    on_failure: FailurePolicy = FailurePolicy.RECORD

    def __post_init__(self) -> None:
        check_fields(
            self,
            {
                "horizon": count(1),
                "max_iterations": count(1),
                "tolerance": number(lower=0.0, lower_open=True),
                "exact_hessian": flag(),
            },
        )
        if not isinstance(self.on_failure, FailurePolicy):
            raise InputTypeError(
                f"on_failure must be a FailurePolicy (RECORD or RAISE), got {self.on_failure!r}"
            )


def _bounds(value: Any, n: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of length n (default ±inf), lower ≤ upper, or an error naming them."""
    if value is None:
        return np.full(n, -np.inf), np.full(n, np.inf)
    if not isinstance(value, tuple | list) or len(value) != 2:
        raise InputTypeError(f"{name} must be a pair (lower, upper) of arrays, got {value!r}")
    pair = []
    for side, item in zip(("lower", "upper"), value, strict=True):
        array = np.asarray(item, dtype=float) if not isinstance(item, str) else None
        if array is None or array.dtype.kind != "f":
            raise InputTypeError(f"{name} {side} must be numeric, got {item!r}")
        array = np.broadcast_to(array, (n,)) if array.size in (1, n) else None
        if array is None or np.isnan(array).any():
            raise DimensionError(f"{name} {side} must have 1 or {n} entries (no NaN), got {item!r}")
        pair.append(np.array(array, dtype=float))
    if np.any(pair[0] > pair[1]):
        raise InputError(f"{name} must have lower <= upper, got {pair[0]} and {pair[1]}")
    return pair[0], pair[1]


def _noise_factor(Q: np.ndarray) -> np.ndarray:
    """G with G Gᵀ = Q, one column per positive eigenvalue (none when Q = 0)."""
    values, vectors = np.linalg.eigh(Q)
    keep = values > 1e-14 * max(1.0, values.max(initial=0.0))
    return vectors[:, keep] * np.sqrt(values[keep])


class _WindowProblem:
    """The MHE NLP for a window of n intervals, built once, solved many times."""

    def __init__(self, augmented: AugmentedModel, n: int, settings: MHESettings) -> None:
        model = augmented.model
        kind = ca.SX if model.transition.is_a("SXFunction") else ca.MX
        nx, ne, ny, nu = augmented.n_x, augmented.n_e, model.n_outputs, model.n_inputs
        nz = nx + ne
        G = _noise_factor(augmented.noise.process)
        nw = G.shape[1]
        X, W, pe = kind.sym("X", nx, n + 1), kind.sym("W", nw, n), kind.sym("pe", ne)
        zbar, L = kind.sym("zbar", nz), kind.sym("L", nz, nz)
        Y, U = kind.sym("Y", ny, n + 1), kind.sym("U", nu, max(n, 1))
        fixed = kind.sym("p", model.n_parameters)
        where = {int(i): k for k, i in enumerate(augmented.estimated)}
        p = ca.vertcat(*[pe[where[i]] if i in where else fixed[i] for i in range(fixed.numel())])
        Rinv = np.linalg.cholesky(np.linalg.inv(augmented.R)).T  # Rinvᵀ Rinv = R⁻¹
        arrival = L @ (ca.vertcat(X[:, 0], pe) - zbar)
        cost = 0.5 * ca.sumsqr(arrival) + 0.5 * ca.sumsqr(W)
        defects = []
        for j in range(n + 1):
            held = U[:, max(j - 1, 0)]
            cost += 0.5 * ca.sumsqr(Rinv @ (Y[:, j] - model.output(X[:, j], held, p)))
            if j < n:
                step = model.transition(X[:, j], U[:, j], p)
                defects.append(X[:, j + 1] - step - (G @ W[:, j] if nw else 0))
        self.shapes = (nx, ne, nw, n)
        variables = ca.vertcat(ca.vec(X), ca.vec(W), pe)
        data = ca.vertcat(zbar, ca.vec(L), ca.vec(Y), ca.vec(U), fixed)
        nlp = {"x": variables, "p": data, "f": cost, "g": ca.vertcat(*defects)}
        self.cost = ca.Function("J", [variables, data], [cost])
        options = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": settings.max_iterations,
            "ipopt.tol": settings.tolerance,
            "error_on_fail": False,
        }
        if not settings.exact_hessian:
            options["ipopt.hessian_approximation"] = "limited-memory"
        self.solver = ca.nlpsol(f"mhe_{n}", "ipopt", nlp, options)
        self.n_constraints = nx * n

    def bounds(self, state: tuple, parameter: tuple) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx of the stacked variables (X column-major, W free, p_e)."""
        _nx, _ne, nw, n = self.shapes
        lower = np.concatenate([np.tile(state[0], n + 1), np.full(nw * n, -np.inf), parameter[0]])
        upper = np.concatenate([np.tile(state[1], n + 1), np.full(nw * n, np.inf), parameter[1]])
        return lower, upper

    def split(self, solution: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X of shape (nx, n+1), p_e) of a stacked solution."""
        nx, ne, _nw, n = self.shapes
        X = solution[: nx * (n + 1)].reshape((n + 1, nx)).T
        return X, solution[solution.size - ne :]

    def stack(self, X: np.ndarray, pe: np.ndarray) -> np.ndarray:
        """Initial guess from (X, p_e), process noises zero."""
        _nx, _ne, nw, n = self.shapes
        return np.concatenate([X.T.ravel(), np.zeros(nw * n), pe])


class MovingHorizonEstimator:
    """Moving-horizon estimator of states and uncertain parameters, solved by IPOPT.

    Parameters
    ----------
    model : EstimationModel or ProcessModel
        See :func:`mpc.estimation_model`.
    prior : EstimatorPrior
        z̄ and P̄ of the first window's arrival cost.
    noise : NoiseCovariances
    settings : MHESettings, optional
    state_bounds, parameter_bounds : (lower, upper), optional
        Bounds on every x(j) of the window and on the estimated parameters
        (scalars or one entry per state / estimated parameter; ±inf allowed).
    sampling_time : float, optional
        Ts of a continuous-time process model.

    Attributes
    ----------
    records : list of EstimatorRecord
        One per :meth:`update`, IPOPT's status and iterations; failed solves have
        ``success`` False (see :attr:`failures`).
    """

    def __init__(
        self,
        model: Any,
        prior: EstimatorPrior,
        noise: NoiseCovariances,
        *,
        settings: MHESettings | None = None,
        state_bounds: Any = None,
        parameter_bounds: Any = None,
        sampling_time: float | None = None,
    ) -> None:
        self.settings = MHESettings() if settings is None else settings
        if not isinstance(self.settings, MHESettings):
            raise InputTypeError(
                f"settings must be an mpc.MHESettings, got {type(self.settings).__name__}"
            )
        self.model = estimation_model(model, sampling_time)
        self.augmented = AugmentedModel(self.model, prior, noise)
        aug = self.augmented
        self._state_bounds = _bounds(state_bounds, aug.n_x, "state_bounds")
        self._parameter_bounds = _bounds(parameter_bounds, aug.n_e, "parameter_bounds")
        self.zbar, self.Pbar = aug.z0.copy(), aug.P0.copy()
        self._y: deque[np.ndarray] = deque()
        self._u: deque[np.ndarray] = deque()
        self._problems: dict[int, _WindowProblem] = {}
        self._X = aug.z0[: aug.n_x, None].copy()
        self._pe = aug.z0[aug.n_x :].copy()
        self.z, self.P = aug.z0.copy(), aug.P0.copy()
        self.records: list[EstimatorRecord] = []

    def update(self, y: Any, u: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Add y(t) (and u(t−1), ``None`` only at the first call), solve the window."""
        start = time.perf_counter()
        y = column(y, self.model.n_outputs, "y")
        if (u is None) != (not self._y):
            raise InputError(
                "u must be None at the first update and the input held since the previous "
                f"measurement afterwards, got {u!r} at step {len(self.records)}"
            )
        if u is not None:
            u = column(u, self.model.n_inputs, "u")
            guess = self.model.step(self._X[:, -1], u, self.augmented.parameters(self._pe))
            self._X = np.column_stack([self._X, guess])
            self._u.append(u)
        self._y.append(y)
        if len(self._y) > self.settings.horizon + 1:
            self._slide()
        record = self._solve(start)
        self.records.append(record)
        return self.state, self.parameters

    def _slide(self) -> None:
        """Move the window start one step: the arrival cost by one EKF step, drop the oldest."""
        aug = self.augmented
        step = aug.riccati(self.zbar, self.Pbar, self._y[0], self._u[0])
        self.zbar, self.Pbar = step[2], 0.5 * (step[3] + step[3].T)
        self._y.popleft()
        self._u.popleft()
        self._X = self._X[:, 1:]

    def _problem(self, n: int) -> _WindowProblem:
        if n not in self._problems:
            self._problems[n] = _WindowProblem(self.augmented, n, self.settings)
        return self._problems[n]

    def _solve(self, start: float) -> EstimatorRecord:
        """Solve the current window; record (and act on) the result."""
        n = len(self._u)
        problem = self._problem(n)
        aug = self.augmented
        factor = np.linalg.cholesky(np.linalg.inv(self.Pbar)).T  # factorᵀ factor = P̄⁻¹
        inputs = np.column_stack(self._u) if n else np.zeros((self.model.n_inputs, 1))
        data = np.concatenate(
            [
                self.zbar,
                factor.T.ravel(),
                np.column_stack(self._y).T.ravel(),
                inputs.T.ravel(),
                aug.prior.parameters,
            ]
        )
        lbx, ubx = problem.bounds(self._state_bounds, self._parameter_bounds)
        guess = np.clip(problem.stack(self._X, self._pe), lbx, ubx)
        zeros = np.zeros(problem.n_constraints)
        result = problem.solver(x0=guess, p=data, lbx=lbx, ubx=ubx, lbg=zeros, ubg=zeros)
        stats = problem.solver.stats()
        status, success = str(stats.get("return_status", "unknown")), bool(stats["success"])
        step = len(self.records)
        if success:
            self._X, self._pe = problem.split(np.asarray(result["x"].full()).ravel())
        elif self.settings.on_failure is FailurePolicy.RAISE:
            raise SolverError(f"MHE step {step}: IPOPT returned {status}", "ipopt", status)
        else:
            warnings.warn(
                f"MHE step {step}: IPOPT returned {status}; the warm start is kept",
                RuntimeWarning,
                stacklevel=3,
            )
        self.z, self.P = self._filtered()
        cost = float(result["f"]) if success else float("nan")
        iterations = int(stats.get("iter_count", 0))
        elapsed = time.perf_counter() - start
        return EstimatorRecord(step, success, status, iterations, elapsed, cost)

    def _filtered(self) -> tuple[np.ndarray, np.ndarray]:
        """z(T) and its covariance: one EKF step from P(T−1|T−1) along the solution."""
        aug, n = self.augmented, len(self._u)
        z = np.concatenate([self._X[:, -1], self._pe])
        if not n:
            return z, aug.correct(z, self.P, self._y[-1], np.zeros(self.model.n_inputs))[1]
        previous = np.concatenate([self._X[:, -2], self._pe])
        _, A, _, _ = aug.linearise(previous, self._u[-1])
        predicted = A @ self.P @ A.T + aug.Qz
        return z, aug.correct(z, predicted, self._y[-1], self._u[-1])[1]

    @property
    def state(self) -> np.ndarray:
        """x̂(T|T)."""
        return self.z[: self.augmented.n_x].copy()

    @property
    def parameters(self) -> np.ndarray:
        """p̂: all parameters, the estimated ones at the window's estimate."""
        return self.augmented.parameters(self.z[self.augmented.n_x :])

    @property
    def covariance(self) -> np.ndarray:
        """Covariance of (x̂(T), p̂_e) (see the module text)."""
        return self.P.copy()

    @property
    def failures(self) -> list[EstimatorRecord]:
        """The records of the failed solves."""
        return [record for record in self.records if not record.success]
