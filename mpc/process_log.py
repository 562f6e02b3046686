"""The record of a process closed loop (:class:`ProcessLog`) and its save/load.

One row per step t = 0..T−1: the true state x(t) at the start of the step, the
measurement y(t), the applied input u(t), the controller's state estimate, and
the solver record (wall time, iterations, status, success, objective, soft
penalty and largest slack). Arrays have shape (T, channels). Files are ``.npz``
or ``.json``, written atomically and without pickle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.files import file_fields, load_arrays, required, save_arrays

__all__ = ["PROCESS_LOG_ARRAYS", "ProcessLog"]

PROCESS_LOG_ARRAYS = (
    "time",
    "x",
    "y",
    "u",
    "x_estimate",
    "solve_time",
    "cpu_time",
    "iterations",
    "success",
    "objective",
    "penalty",
    "max_violation",
    "information_margin",
    "information_active",
    "information_slack",
)
#: Arrays added after the first files were written: a file without them reads as nan/False.
_LATER = ("information_margin", "information_active", "information_slack")
_KIND = "mpc.ProcessLog"


@dataclass
class ProcessLog:
    """A process closed loop, one row per step.

    Attributes
    ----------
    time : numpy.ndarray, shape (T,)
        Start of each step.
    x, x_estimate : numpy.ndarray, shape (T, n)
        True state and the state the controller was given.
    y : numpy.ndarray, shape (T, p)
        Measurement at the start of the step.
    u : numpy.ndarray, shape (T, m)
        Applied input.
    solve_time, cpu_time : numpy.ndarray, shape (T,)
        Wall and CPU time of the solver call (s).
    iterations, success, objective, penalty, max_violation : numpy.ndarray, shape (T,)
        IPOPT's iterations and success, the optimal cost, the soft-constraint penalty
        Σ ρ₁ ε + ρ₂ ε² and the largest slack.
    information_margin, information_slack : numpy.ndarray, shape (T,)
        With the information constraint (:mod:`mpc.process_information`): the margin
        λ_min(T (I_c(t) − R) Tᵀ) of the information collected up to step t and the
        relative shortfall of the informed NLP's plan; nan without it.
    information_active : numpy.ndarray of bool, shape (T,)
        Whether the informed NLP was solved at the step.
    status : list of str
        IPOPT's return status per step.
    names, units : dict
        Channel names and units per group (``"x"``, ``"u"``, ``"y"``).
    bounds : dict
        ``{"x": (lower, upper), "u": (lower, upper)}`` hard bounds for the plots.
    error : str or None
        Why the loop stopped early (the log then holds the steps before).
    """

    time: np.ndarray
    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    x_estimate: np.ndarray
    solve_time: np.ndarray
    cpu_time: np.ndarray
    iterations: np.ndarray
    success: np.ndarray
    objective: np.ndarray
    penalty: np.ndarray
    max_violation: np.ndarray
    information_margin: np.ndarray
    information_active: np.ndarray
    information_slack: np.ndarray
    status: list[str] = field(default_factory=list)
    names: dict[str, list[str]] = field(default_factory=dict)
    units: dict[str, list[str]] = field(default_factory=dict)
    bounds: dict[str, Any] = field(default_factory=dict)
    error: str | None = None

    @classmethod
    def from_rows(cls, rows: list[dict[str, Any]], sizes: dict[str, int], **details: Any):
        """A log from per-step dicts (possibly none: then every array has 0 rows)."""
        arrays = {}
        for name in PROCESS_LOG_ARRAYS:
            values = [row[name] for row in rows]
            if name in ("x", "y", "u", "x_estimate"):
                width = sizes["x" if name == "x_estimate" else name]
                arrays[name] = np.array(values, dtype=float).reshape(len(rows), width)
            elif name == "iterations":
                arrays[name] = np.array(values, dtype=int)
            elif name in ("success", "information_active"):
                arrays[name] = np.array(values, dtype=bool)
            else:
                arrays[name] = np.array(values, dtype=float)
        return cls(status=[row["status"] for row in rows], **arrays, **details)

    @property
    def n_steps(self) -> int:
        """Number T of steps recorded."""
        return int(self.time.size)

    @property
    def failures(self) -> np.ndarray:
        """Indices of the steps whose solve did not succeed."""
        return np.flatnonzero(~self.success)

    def bound_excess(self, group: str, index: int, upper: float) -> float:
        """max_t (value − upper)⁺ of channel ``index`` of ``group`` (``"x"``, ``"y"``, ``"u"``)."""
        if group not in ("x", "y", "u"):
            raise InputError(f"group must be 'x', 'y' or 'u', got {group!r}")
        values = getattr(self, group)
        if not 0 <= int(index) < values.shape[1]:
            raise InputError(f"index must be in [0, {values.shape[1]}), got {index!r}")
        return float(max(0.0, np.max(values[:, int(index)] - upper))) if self.n_steps else 0.0

    # -- persistence ------------------------------------------------------------------
    def _header(self) -> dict[str, Any]:
        bounds = {
            key: [[None if not np.isfinite(v) else float(v) for v in side] for side in value]
            for key, value in self.bounds.items()
        }
        return {
            "kind": _KIND,
            "version": 1,
            "status": list(self.status),
            "names": {k: list(v) for k, v in self.names.items()},
            "units": {k: list(v) for k, v in self.units.items()},
            "bounds": bounds,
            "error": self.error,
        }

    def save(self, path: str | Path) -> Path:
        """Write losslessly to ``.npz`` or ``.json`` (atomic replace; no pickle)."""
        arrays = {name: np.asarray(getattr(self, name)) for name in PROCESS_LOG_ARRAYS}
        return save_arrays(path, self._header(), arrays)

    @classmethod
    def load(cls, path: str | Path) -> ProcessLog:
        """Read a file written by :meth:`save`."""
        if not isinstance(path, str | Path):
            raise InputTypeError(f"path must be a str or Path, got {type(path).__name__}")
        if not Path(path).is_file():
            raise InputError(f"path {str(path)!r} is not a file (a saved {_KIND}, .npz or .json)")
        header, arrays = load_arrays(path, _KIND, versions=(1,), same_length=PROCESS_LOG_ARRAYS)
        for name in PROCESS_LOG_ARRAYS:
            if name in _LATER and name not in arrays:
                fill = False if name == "information_active" else np.nan
                arrays[name] = np.full(np.asarray(arrays["time"]).shape[0], fill)
            required(arrays, name, path, _KIND)
        with file_fields(f"path {str(path)!r}", _KIND):
            arrays["success"] = np.asarray(arrays["success"], dtype=bool)
            arrays["information_active"] = np.asarray(arrays["information_active"], dtype=bool)
            arrays["iterations"] = np.asarray(arrays["iterations"], dtype=int)
            bounds = {
                key: tuple(
                    np.array([np.nan if v is None else v for v in side], dtype=float)
                    for side in value
                )
                for key, value in header.get("bounds", {}).items()
            }
            for key, (lower, upper) in bounds.items():
                bounds[key] = (
                    np.where(np.isnan(lower), -np.inf, lower),
                    np.where(np.isnan(upper), np.inf, upper),
                )
            return cls(
                status=list(required(header, "status", path, _KIND)),
                names=header.get("names", {}),
                units=header.get("units", {}),
                bounds=bounds,
                error=header.get("error"),
                **arrays,
            )
