"""State estimation for the closed loop: the estimator protocol and the extended Kalman filter.

Every estimator has ``update(y, u) -> (x̂, p̂)``: ``y`` is the measurement y(t)
just taken, ``u`` the input u(t−1) held since the previous one (``None`` at the
first call: the prior is then the estimate *before* y(0)). A controller asks
for x̂(t|t) and p̂(t|t) and nothing else, so full state feedback
(:class:`FullStateFeedback`: y is x), the EKF (:class:`ExtendedKalmanFilter`)
and the moving-horizon estimator (:class:`mpc.MovingHorizonEstimator`) are
interchangeable in :func:`mpc.run_with_estimator`.

Uncertain parameters are estimated as constant augmented states, z = (x, p_e),
with an optional random walk p_e(t+1) = p_e(t) + w_p(t) (Simon (2006) §13.4;
the identification view of Bombois (2013) §6.1: p̂ comes with its covariance).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from casadi_oed.checks import check_positive_definite, known_fields
from casadi_oed.errors import DimensionError, InputError, InputTypeError, SolverError

from .sampled_model import EstimationModel, column, estimation_model

__all__ = [
    "EstimatorPrior",
    "EstimatorRecord",
    "ExtendedKalmanFilter",
    "FullStateFeedback",
    "NoiseCovariances",
    "StateEstimator",
]


@runtime_checkable
class StateEstimator(Protocol):
    """What the closed loop asks of an estimator."""

    def update(self, y: Any, u: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Take y(t) (after u(t−1) was applied; ``None`` at t = 0) and return (x̂(t|t), p̂)."""


@dataclass(frozen=True)
class EstimatorRecord:
    """One call of ``update``.

    Attributes
    ----------
    step : int
        t (0 for the first measurement).
    success : bool
        The estimator did what it should (False: a failed IPOPT solve, kept and reported).
    status : str
        "ok", or the solver's return status.
    iterations : int
        Solver iterations (0 for the filters).
    seconds : float
        Wall time of the update.
    cost : float
        EKF: the normalised innovation squared νᵀS⁻¹ν; MHE: the optimal cost.
    """

    step: int
    success: bool
    status: str
    iterations: int
    seconds: float
    cost: float


def _matrix(value: Any, n: int, name: str, *, definite: bool) -> np.ndarray:
    """A symmetric n×n matrix, positive definite (or semidefinite), or an error naming it."""
    matrix = np.atleast_2d(np.asarray(value, dtype=float)) if _numeric(value) else value
    if not isinstance(matrix, np.ndarray):
        size = f" {n}x{n}" if n >= 0 else " square"
        raise InputTypeError(f"{name} must be a numeric{size} matrix, got {type(value).__name__}")
    if matrix.shape != (n, n):
        raise DimensionError(f"{name} must be {n}x{n}, got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise InputError(f"{name} must be finite, got NaN or infinite entries")
    if n == 0:
        return matrix
    if not np.allclose(matrix, matrix.T, rtol=1e-10, atol=1e-14 * np.abs(matrix).max()):
        raise InputError(f"{name} must be symmetric, got an asymmetric {n}x{n} matrix")
    if definite:
        return check_positive_definite(matrix, name)
    smallest = np.linalg.eigvalsh(matrix).min()
    if smallest < -1e-12 * max(1.0, np.abs(matrix).max()):
        raise InputError(f"{name} must be positive semidefinite, got eigenvalue {smallest:.3g}")
    return 0.5 * (matrix + matrix.T)


def _numeric(value: Any) -> bool:
    if isinstance(value, str | bytes | bool):
        return False
    try:
        return np.asarray(value).dtype.kind in "biuf"
    except (TypeError, ValueError):
        return False


@known_fields
@dataclass(frozen=True)
class EstimatorPrior:
    """What is known before the first measurement.

    Parameters
    ----------
    state : array_like, shape (n_x,)
        x̂(0) before y(0).
    state_covariance : array_like, shape (n_x, n_x)
        Its covariance P_x(0) (positive definite).
    parameters : array_like, shape (n_p,)
        Values of all model parameters (the estimated ones: their prior means).
    estimated : sequence of int or str
        Which parameters are estimated (indices into p, or names); empty: none.
    parameter_covariance : array_like, shape (n_e, n_e), optional
        Prior covariance of the estimated ones (required when some are estimated).
    """

    state: Any
    state_covariance: Any
    parameters: Any = ()
    estimated: Sequence[int | str] = ()
    parameter_covariance: Any = None

    def __post_init__(self) -> None:
        state = column(self.state, np.size(self.state), "state")
        object.__setattr__(self, "state", state)
        covariance = _matrix(self.state_covariance, state.size, "state_covariance", definite=True)
        object.__setattr__(self, "state_covariance", covariance)
        parameters = column(self.parameters, np.size(self.parameters), "parameters")
        object.__setattr__(self, "parameters", parameters)
        if isinstance(self.estimated, str) or not isinstance(self.estimated, Sequence):
            raise InputTypeError(
                "estimated must be a sequence of parameter indices or names, "
                f"got {self.estimated!r}"
            )
        object.__setattr__(self, "estimated", tuple(self.estimated))
        n_e = len(self.estimated)
        if n_e and self.parameter_covariance is None:
            raise InputError("parameter_covariance must be given when parameters are estimated")
        if self.parameter_covariance is not None:
            matrix = _matrix(self.parameter_covariance, n_e, "parameter_covariance", definite=True)
            object.__setattr__(self, "parameter_covariance", matrix)


@known_fields
@dataclass(frozen=True)
class NoiseCovariances:
    """Covariances of the noises the estimators assume.

    x(t+1) = F(x, u, p) + w(t), y(t) = h(x, u, p) + v(t), w ~ N(0, process),
    v ~ N(0, measurement), and p_e(t+1) = p_e(t) + w_p(t), w_p ~ N(0, parameter_walk).

    Parameters
    ----------
    process : array_like, shape (n_x, n_x)
        Q (positive semidefinite).
    measurement : array_like, shape (n_y, n_y)
        R (positive definite).
    parameter_walk : array_like, shape (n_e, n_e), optional
        Q_p (positive semidefinite; default zero: constant parameters).
    """

    process: Any
    measurement: Any
    parameter_walk: Any = None

    def __post_init__(self) -> None:
        process = np.atleast_2d(self.process) if _numeric(self.process) else self.process
        n_x = process.shape[0] if isinstance(process, np.ndarray) else -1
        object.__setattr__(self, "process", _matrix(self.process, n_x, "process", definite=False))
        measurement = self.measurement
        n_y = np.atleast_2d(measurement).shape[0] if _numeric(measurement) else -1
        object.__setattr__(
            self, "measurement", _matrix(measurement, n_y, "measurement", definite=True)
        )
        if self.parameter_walk is not None:
            walk = self.parameter_walk
            n_e = np.atleast_2d(walk).shape[0] if _numeric(walk) else -1
            matrix = _matrix(walk, n_e, "parameter_walk", definite=False)
            object.__setattr__(self, "parameter_walk", matrix)


class AugmentedModel:
    """The model in z = (x, p_e) with the prior and noise of an estimator, dimensions checked.

    Shared by the EKF and the MHE (its arrival-cost update is one EKF step).
    """

    def __init__(self, model: EstimationModel, prior: Any, noise: Any) -> None:
        if not isinstance(prior, EstimatorPrior):
            raise InputTypeError(f"prior must be an mpc.EstimatorPrior, got {type(prior).__name__}")
        if not isinstance(noise, NoiseCovariances):
            raise InputTypeError(
                f"noise must be an mpc.NoiseCovariances, got {type(noise).__name__}"
            )
        n_x, n_p, n_y = model.n_states, model.n_parameters, model.n_outputs
        _same(prior.state.size, n_x, "prior.state", "states")
        _same(prior.parameters.size, n_p, "prior.parameters", "parameters")
        _same(noise.process.shape[0], n_x, "noise.process", "states")
        _same(noise.measurement.shape[0], n_y, "noise.measurement", "outputs")
        self.model, self.prior, self.noise = model, prior, noise
        self.estimated = _indices(prior.estimated, model.parameter_names)
        n_e = self.estimated.size
        walk = np.zeros((n_e, n_e)) if noise.parameter_walk is None else noise.parameter_walk
        _same(walk.shape[0], n_e, "noise.parameter_walk", "estimated parameters")
        self.n_x, self.n_e = n_x, n_e
        self.z0 = np.concatenate([prior.state, prior.parameters[self.estimated]])
        self.P0 = _block(prior.state_covariance, prior.parameter_covariance, n_e)
        self.Qz = _block(noise.process, walk, n_e)
        self.R = noise.measurement

    def parameters(self, estimated: np.ndarray) -> np.ndarray:
        """All of p, the estimated entries replaced by ``estimated``."""
        p = self.prior.parameters.copy()
        p[self.estimated] = estimated
        return p

    def linearise(self, z: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
        """F_z(z, u), A_z, h(z), C_z (of the augmented model) at (z, u)."""
        n_x, n_e = self.n_x, self.n_e
        f, fx, fp, h, hx, hp = self.model.linearise(z[:n_x], u, self.parameters(z[n_x:]))
        e = self.estimated
        A = np.block([[fx, fp[:, e]], [np.zeros((n_e, n_x)), np.eye(n_e)]])
        C = np.hstack([hx, hp[:, e]])
        return np.concatenate([f.ravel(), z[n_x:]]), A, h.ravel(), C

    def riccati(self, z: np.ndarray, P: np.ndarray, y: np.ndarray, u: np.ndarray):
        """One EKF step from z(t|t−1), P: correct with y(t), then predict with u(t).

        Returns (z(t|t), P(t|t), z(t+1|t), P(t+1|t), ν, S).
        """
        filtered, covariance, innovation, S = self.correct(z, P, y, u)
        predicted, A, _, _ = self.linearise(filtered, u)
        return filtered, covariance, predicted, A @ covariance @ A.T + self.Qz, innovation, S

    def correct(self, z: np.ndarray, P: np.ndarray, y: np.ndarray, u: np.ndarray):
        """Joseph-form measurement update: (z(t|t), P(t|t), ν, S)."""
        _, _, h, C = self.linearise(z, u)
        S = C @ P @ C.T + self.R
        try:
            factor = np.linalg.cholesky(0.5 * (S + S.T))
        except np.linalg.LinAlgError:
            raise SolverError(
                "EKF innovation covariance C P Cᵀ + R is not positive definite",
                "EKF",
                "innovation covariance",
            ) from None
        gain = np.linalg.solve(factor.T, np.linalg.solve(factor, C @ P)).T
        innovation = y - h
        keep = np.eye(P.shape[0]) - gain @ C
        covariance = keep @ P @ keep.T + gain @ self.R @ gain.T
        return z + gain @ innovation, 0.5 * (covariance + covariance.T), innovation, S


def _same(got: int, expected: int, name: str, what: str) -> None:
    if got != expected:
        raise DimensionError(f"{name} has {got} entries but the model has {expected} {what}")


def _block(first: np.ndarray, second: np.ndarray | None, n_e: int) -> np.ndarray:
    n = first.shape[0]
    matrix = np.zeros((n + n_e, n + n_e))
    matrix[:n, :n] = first
    if n_e:
        matrix[n:, n:] = second
    return matrix


def _indices(estimated: tuple[int | str, ...], names: tuple[str, ...]) -> np.ndarray:
    """Indices into p of the estimated parameters (names or integers), distinct."""
    indices = []
    for item in estimated:
        if isinstance(item, str):
            if item not in names:
                raise InputError(f"estimated names unknown parameter {item!r}; parameters: {names}")
            indices.append(names.index(item))
        elif isinstance(item, int | np.integer) and not isinstance(item, bool):
            if not 0 <= item < len(names):
                raise InputError(
                    f"estimated index {item} out of range 0..{len(names) - 1} (parameters {names})"
                )
            indices.append(int(item))
        else:
            raise InputTypeError(f"estimated entries must be indices or names, got {item!r}")
    if len(set(indices)) != len(indices):
        raise InputError(f"estimated lists a parameter twice: {estimated}")
    return np.array(indices, dtype=int)


class ExtendedKalmanFilter:
    """Discrete-time extended Kalman filter on the sampled model (Simon (2006) §13.2).

    Time update with the exact Jacobian A = ∂F/∂z of the sampled map at z(t−1|t−1),
    P(t|t−1) = A P Aᵀ + Q_z; measurement update at z(t|t−1) with C = ∂h/∂z and the
    Joseph form P(t|t) = (I − K C) P (I − K C)ᵀ + K R Kᵀ (positive semidefinite by
    construction). On a linear model it is the Kalman filter.

    Parameters
    ----------
    model : EstimationModel or process model
        See :func:`mpc.estimation_model`.
    prior : EstimatorPrior
    noise : NoiseCovariances
    sampling_time : float, optional
        Ts for a continuous-time process model.
    """

    def __init__(
        self,
        model: Any,
        prior: EstimatorPrior,
        noise: NoiseCovariances,
        *,
        sampling_time: float | None = None,
    ) -> None:
        self.model = estimation_model(model, sampling_time)
        self.augmented = AugmentedModel(self.model, prior, noise)
        self.z = self.augmented.z0.copy()
        self.P = self.augmented.P0.copy()
        self.records: list[EstimatorRecord] = []
        self._u = np.zeros(self.model.n_inputs)

    def update(self, y: Any, u: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """Predict over the last interval with ``u`` (skipped when ``None``), correct with ``y``."""
        start = time.perf_counter()
        y = column(y, self.model.n_outputs, "y")
        if u is not None:
            self._u = column(u, self.model.n_inputs, "u")
            self.z, A, _, _ = self.augmented.linearise(self.z, self._u)
            self.P = A @ self.P @ A.T + self.augmented.Qz
        self.z, self.P, innovation, S = self.augmented.correct(self.z, self.P, y, self._u)
        nis = float(innovation @ np.linalg.solve(S, innovation))
        elapsed = time.perf_counter() - start
        self.records.append(EstimatorRecord(len(self.records), True, "ok", 0, elapsed, nis))
        return self.state, self.parameters

    @property
    def state(self) -> np.ndarray:
        """x̂(t|t)."""
        return self.z[: self.augmented.n_x].copy()

    @property
    def parameters(self) -> np.ndarray:
        """p̂: all parameters, the estimated ones at their current estimate."""
        return self.augmented.parameters(self.z[self.augmented.n_x :])

    @property
    def covariance(self) -> np.ndarray:
        """P(t|t) of z = (x, p_e)."""
        return self.P.copy()


class FullStateFeedback:
    """The estimator of a loop that measures the whole state: x̂ = y, p̂ the given values.

    Parameters
    ----------
    n_states : int
        n_x (y must have n_x entries).
    parameters : array_like
        p handed to the controller.
    """

    def __init__(self, n_states: int, parameters: Any = ()) -> None:
        if not isinstance(n_states, int | np.integer) or isinstance(n_states, bool) or n_states < 1:
            raise InputError(f"n_states must be an integer >= 1, got {n_states!r}")
        self.n_states = int(n_states)
        self._parameters = column(parameters, np.size(parameters), "parameters")
        self.records: list[EstimatorRecord] = []

    def update(self, y: Any, u: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """x̂ = y (the measured state)."""
        state = column(y, self.n_states, "y")
        self.records.append(EstimatorRecord(len(self.records), True, "ok", 0, 0.0, 0.0))
        return state, self._parameters.copy()
