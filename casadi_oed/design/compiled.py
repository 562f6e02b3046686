"""A compiled design problem solved with some of its frequency blocks left out.

A gridded constraint of a design compiled once is built with spare frequency
slots (:class:`FrequencySlots`): refinement writes the added frequencies into
them as cvxpy Parameter values, and the slots not in use are removed from the
conic data handed to Clarabel (rows of their cones, columns of the variables
only they use). The solver thus receives exactly the problem a fresh build on
the current grid would compile, while cvxpy compiles once: a re-solve with new
Parameter values only re-applies the stored parametric map (DPP).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

__all__ = ["FrequencySlots", "SlotLayoutError", "assign", "solve_without_slots"]


class SlotLayoutError(RuntimeError):
    """The unused slots cannot be cut out of the conic data (an unexpected layout)."""


@dataclass
class FrequencySlots:
    """The per-frequency blocks of a gridded constraint built with spare room.

    Attributes
    ----------
    owned : list of list of (cvxpy.Variable, int or None)
        Per slot, the variable entries only that slot uses (``None``: the whole
        variable); they identify the slot's rows and columns in the conic data.
    active : int
        How many leading slots hold a frequency of the current grid.
    """

    owned: list[list[tuple[cp.Variable, int | None]]]
    active: int = 0

    @property
    def capacity(self) -> int:
        """How many frequencies fit without rebuilding."""
        return len(self.owned)


def assign(parameter: Any, value: np.ndarray) -> None:
    """``parameter.value = value`` for a value already checked (symmetrised where the
    Parameter is symmetric): cvxpy's own check of symmetry costs more than the
    re-applied compilation when hundreds of LMIs are refreshed."""
    value = np.asarray(value, dtype=float)
    if not isinstance(parameter, cp.Parameter) or value.shape != parameter.shape:
        parameter.value = value  # a Constant (non-parametric build) refuses; wrong shapes too
        return
    parameter._value = value


def _final_columns(inverse: list[Any]) -> tuple[dict[int, int], dict[int, int], dict[int, Any]]:
    """(offset, size) of every variable in the solver's x, keyed by the user's variable ids."""
    renamed: dict[int, int] = {}
    for item in inverse:
        if isinstance(item, tuple) and len(item) == 3 and isinstance(item[0], dict):
            renamed = {key: variable.id for key, variable in item[0].items()}
    final = [item for item in inverse if hasattr(item, "var_offsets")][-1]
    offsets = {key: final.var_offsets[renamed.get(key, key)] for key in renamed}
    sizes = {key: int(np.prod(final.var_shapes[renamed.get(key, key)])) for key in renamed}
    return offsets, sizes, final.var_offsets


def _slot_columns(inverse: list[Any], slots: list[FrequencySlots]) -> np.ndarray:
    offsets, sizes, final = _final_columns(inverse)
    columns = []
    for group in slots:
        for owned in group.owned[group.active :]:
            for variable, index in owned:
                if variable.id not in offsets:
                    if variable.id not in final:
                        raise SlotLayoutError(f"variable {variable.id} not in the conic data")
                    offsets[variable.id] = final[variable.id]
                    sizes[variable.id] = variable.size
                start = offsets[variable.id]
                if index is None:
                    columns.extend(range(start, start + sizes[variable.id]))
                else:
                    columns.append(start + index)
    return np.asarray(columns, dtype=int)


def _rows_to_drop(matrix: sp.csc_array, columns: np.ndarray, dims: Any) -> np.ndarray:
    """Rows of the cones the dropped columns live in: whole PSD cones, single
    zero/nonnegative rows whose every entry is in a dropped column."""
    touched = np.unique(matrix[:, columns].tocoo().row)
    rows = matrix.tocsr()
    dropped = np.zeros(matrix.shape[0], dtype=bool)
    dropped_columns = np.zeros(matrix.shape[1], dtype=bool)
    dropped_columns[columns] = True
    linear_end = dims.zero + dims.nonneg
    psd_start = linear_end + int(sum(dims.soc))
    starts = psd_start + np.concatenate([[0], np.cumsum([n * (n + 1) // 2 for n in dims.psd])])
    for row in touched:
        if row < linear_end:
            entries = rows.indices[rows.indptr[row] : rows.indptr[row + 1]]
            if not dropped_columns[entries].all():
                raise SlotLayoutError("a dropped variable appears in a row that stays")
            dropped[row] = True
        elif psd_start <= row < starts[-1]:
            cone = int(np.searchsorted(starts, row, side="right") - 1)
            dropped[starts[cone] : starts[cone + 1]] = True
        else:
            raise SlotLayoutError("a dropped variable appears in a cone other than PSD")
    return dropped


def _reduced_dims(dims: Any, dropped: np.ndarray) -> Any:
    reduced = copy.copy(dims)
    reduced.zero = int(dims.zero - dropped[: dims.zero].sum())
    linear_end = dims.zero + dims.nonneg
    reduced.nonneg = int(dims.nonneg - dropped[dims.zero : linear_end].sum())
    start = linear_end + int(sum(dims.soc))
    kept = []
    for n in dims.psd:
        size = n * (n + 1) // 2
        if not dropped[start : start + size].any():
            kept.append(n)
        start += size
    reduced.psd = kept
    return reduced


def solve_without_slots(
    problem: cp.Problem,
    slots: list[FrequencySlots],
    options: dict[str, Any],
    solver: str = cp.CLARABEL,
) -> None:
    """Solve ``problem`` with ``solver`` (a conic solver: Clarabel, SCS), leaving out
    every slot beyond ``active``.

    The variable values land where ``problem.solve`` would put them (the
    left-out variables are 0). Raises ``cvxpy.error.SolverError`` as
    ``problem.solve`` does, :class:`SlotLayoutError` if the conic data does not
    have the expected layout.
    """
    data, chain, inverse = problem.get_problem_data(solver, solver_opts=options)
    matrix, dims = sp.csc_array(data["A"]), data["dims"]
    columns = _slot_columns(inverse, slots)
    dropped = _rows_to_drop(matrix, columns, dims) if columns.size else np.zeros(0, bool)
    keep_columns = np.ones(matrix.shape[1], dtype=bool)
    keep_columns[columns] = False
    keep_rows = ~dropped if columns.size else np.ones(matrix.shape[0], dtype=bool)
    if np.any(np.asarray(data["c"])[columns] != 0):
        raise SlotLayoutError("a dropped variable appears in the objective")
    reduced = dict(data)
    reduced["A"] = sp.csc_matrix(matrix[keep_rows][:, keep_columns])
    reduced["b"] = np.asarray(data["b"])[keep_rows]
    reduced["c"] = np.asarray(data["c"])[keep_columns]
    reduced["dims"] = _reduced_dims(dims, ~keep_rows)
    if "P" in data:
        reduced["P"] = data["P"][keep_columns][:, keep_columns]
    result = chain.solver.solve_via_data(reduced, False, False, options, None)
    problem.unpack_results(_expanded(result, keep_rows, keep_columns), chain, inverse)


def _expanded(result: Any, keep_rows: np.ndarray, keep_columns: np.ndarray) -> Any:
    """The solver's solution with zeros where the left-out slots were."""

    def spread(values: Any, keep: np.ndarray) -> Any:
        if values is None:
            return None
        full = np.zeros(keep.size)
        full[keep] = np.asarray(values)
        return full

    if isinstance(result, dict):  # SCS: {"x", "y", "s", "info"}
        return result | {
            "x": spread(result["x"], keep_columns),
            "y": spread(result["y"], keep_rows),
            "s": spread(result["s"], keep_rows),
        }

    # No dual values: nothing reads them, and recovering them for every LMI takes
    # about as long as the re-applied compilation.
    return SimpleNamespace(
        x=spread(result.x, keep_columns),
        z=None,
        s=None,
        status=result.status,
        obj_val=result.obj_val,
        solve_time=result.solve_time,
        iterations=result.iterations,
    )
