"""The record of a closed-loop run (:class:`ClosedLoopLog`) and its save/load.

One entry per step: y, u, the excitation r, the reference, the noise, what the
controller saw, the solver status, time, iterations and fallback, the output and
information slacks, and the information accumulated so far. Files are ``.npz`` or
``.json``, written atomically and without pickle.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.experiment import Dataset
from casadi_oed.files import file_fields, load_arrays, required, save_arrays
from casadi_oed.uncertainty import information_margin

__all__ = ["LOG_ARRAYS", "ClosedLoopLog"]

LOG_ARRAYS = (
    "y",
    "u",
    "r",
    "reference",
    "noise",
    "feedback",
    "controller_output",
    "success",
    "solve_time",
    "iterations",
    "output_slack",
    "information_slack",
)


@dataclass
class ClosedLoopLog:
    """Everything recorded by :func:`simulate_closed_loop` (one entry per step).

    Attributes
    ----------
    y, u, r, reference, noise : numpy.ndarray, shape (n,)
        Output, applied input, excitation (0 if none), reference r_ref(t), noise e(t).
    feedback : numpy.ndarray
        The output the controller saw (y, or y − G_init r under stealth).
    controller_output : numpy.ndarray
        The controller's own output (u − r).
    status, fallback : list of str
        Solver status and fallback of each step ("n/a" for non-MPC controllers).
    success : numpy.ndarray of bool
    solve_time : numpy.ndarray
        Wall time of the controller call, seconds.
    iterations : numpy.ndarray
        IPOPT iterations (0 for non-MPC controllers).
    output_slack : numpy.ndarray
        Largest planned output-bound violation (0 if none).
    information_slack : numpy.ndarray
        Relative shortfall of the information constraint (nan when inactive).
    information : numpy.ndarray, shape (n, k, k) or None
        Information of the window samples up to t (6.7).
    requirement : numpy.ndarray, shape (k, k) or None
        R of the information constraint, when there is one.
    metadata : dict
    sampling_time : float or None
        Ts in s (None: unspecified, frequencies in rad/sample).
    noise_variance : float or None
        σ_e² of the noise when it is known (drawn by the simulation), else None.
    """

    y: np.ndarray
    u: np.ndarray
    r: np.ndarray
    reference: np.ndarray
    noise: np.ndarray
    feedback: np.ndarray
    controller_output: np.ndarray
    status: list[str]
    fallback: list[str]
    success: np.ndarray
    solve_time: np.ndarray
    iterations: np.ndarray
    output_slack: np.ndarray
    information_slack: np.ndarray
    information: np.ndarray | None = None
    requirement: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    sampling_time: float | None = None
    noise_variance: float | None = None

    @classmethod
    def empty(
        cls,
        n_steps: int,
        *,
        metadata: dict[str, Any] | None = None,
        sampling_time: float | None = None,
        noise_variance: float | None = None,
    ) -> ClosedLoopLog:
        """A log of ``n_steps`` steps to fill in: zeros, ``success`` true, slacks nan."""
        arrays = {name: np.zeros(n_steps) for name in LOG_ARRAYS}
        arrays.update(
            success=np.ones(n_steps, dtype=bool),
            iterations=np.zeros(n_steps, dtype=int),
            information_slack=np.full(n_steps, np.nan),
        )
        return cls(
            status=["n/a"] * n_steps,
            fallback=[""] * n_steps,
            metadata=dict(metadata or {}),
            sampling_time=sampling_time,
            noise_variance=noise_variance,
            **arrays,
        )

    def head(self, n_steps: int) -> ClosedLoopLog:
        """The first ``n_steps`` steps (a copy): what a run had done when it stopped."""
        part = slice(0, n_steps)
        return replace(
            self,
            status=self.status[part],
            fallback=self.fallback[part],
            information=None if self.information is None else self.information[part].copy(),
            metadata=dict(self.metadata),
            **{name: getattr(self, name)[part].copy() for name in LOG_ARRAYS},
        )

    @property
    def n_steps(self) -> int:
        """Number of steps."""
        return int(self.y.size)

    def tracking_cost(self, start: int = 0, stop: int | None = None) -> float:
        """Σ (y − r_ref)² over steps [start, stop)."""
        return float(np.sum((self.y - self.reference)[start:stop] ** 2))

    def information_margin(self) -> np.ndarray:
        """λ_min(T (I(t) − R) Tᵀ) per step (≥ 0: requirement met; needs both arrays)."""
        if self.information is None or self.requirement is None:
            raise InputError("the log holds no information and requirement to compare")
        return np.asarray(information_margin(self.information, self.requirement))

    def output_violation(self, bounds: tuple[float, float], noise_free: bool = True) -> np.ndarray:
        """How far y (or y − e, ``noise_free``) leaves ``bounds`` per step (0 inside)."""
        y = self.y - self.noise if noise_free else self.y
        return np.maximum(0.0, np.maximum(y - bounds[1], bounds[0] - y))

    def dataset(self, start: int = 0, stop: int | None = None) -> Dataset:
        """The identification data (u, y) of steps [start, stop) as a casadi_oed Dataset.

        It carries r, the noise, Ts and, when the simulation drew the noise, σ_e².
        """
        part = slice(start, stop)
        known = {}
        if self.noise_variance is not None:
            known["noise_variance"] = self.noise_variance
        return Dataset(
            self.u[part],
            self.y[part],
            self.r[part],
            self.noise[part],
            sampling_time=self.sampling_time,
            **known,
        )

    def summary(self) -> dict[str, Any]:
        """Counts and statistics for reports (JSON-ready)."""
        times = self.solve_time
        out = {
            "n_steps": self.n_steps,
            "tracking_cost": self.tracking_cost(),
            "failures": int(np.sum(~self.success)),
            "fallbacks": {name: self.fallback.count(name) for name in set(self.fallback) if name},
            "solve_time_median": float(np.median(times)),
            "solve_time_p95": float(np.percentile(times, 95)),
            "max_output_slack": float(self.output_slack.max()),
        }
        if self.information is not None and self.requirement is not None:
            out["final_information_margin"] = float(self.information_margin()[-1])
        return out

    # -- persistence ---------------------------------------------------------------------
    def _header(self) -> dict[str, Any]:
        return {
            "kind": "mpc.ClosedLoopLog",
            "version": 1,
            "status": self.status,
            "fallback": self.fallback,
            "metadata": self.metadata,
            "sampling_time": self.sampling_time,
            "noise_variance": self.noise_variance,
        }

    def _arrays(self) -> dict[str, np.ndarray]:
        arrays = {name: np.asarray(getattr(self, name)) for name in LOG_ARRAYS}
        for name in ("information", "requirement"):
            if getattr(self, name) is not None:
                arrays[name] = np.asarray(getattr(self, name))
        return arrays

    def save(self, path: str | Path) -> Path:
        """Write losslessly to ``.npz`` or ``.json`` (atomic replace; no pickle).

        JSON writes non-finite numbers as ``null`` (restored as nan).
        """
        return save_arrays(path, self._header(), self._arrays())

    @classmethod
    def load(cls, path: str | Path) -> ClosedLoopLog:
        """Read a file written by :meth:`save`."""
        kind = "mpc.ClosedLoopLog"
        if not isinstance(path, str | Path):
            raise InputTypeError(f"path must be a str or Path, got {type(path).__name__}")
        if not Path(path).is_file():
            raise InputError(f"path {str(path)!r} is not a file (a saved {kind}, .npz or .json)")
        header, arrays = load_arrays(path, kind, versions=(1,), same_length=LOG_ARRAYS)
        source = f"path {str(path)!r}"
        for name in LOG_ARRAYS:
            required(arrays, name, path, kind)
        with file_fields(source, kind):
            arrays["success"] = np.asarray(arrays["success"], dtype=bool)
            arrays["iterations"] = np.asarray(arrays["iterations"], dtype=int)
            return cls(
                status=list(required(header, "status", path, kind)),
                fallback=list(required(header, "fallback", path, kind)),
                metadata=header.get("metadata", {}),
                sampling_time=header.get("sampling_time"),
                noise_variance=header.get("noise_variance"),
                **arrays,
            )
