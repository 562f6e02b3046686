"""Reading a saved :class:`~casadi_oed.montecarlo.MonteCarloResult` back, checking every field.

A study file is an ``.npz`` archive: a JSON ``meta`` string (format, version,
the output names of each run, the seed, the failures), the ``indices`` of the
successful runs and one array ``r{j}_{m}`` per output ``m`` of run ``j``. Whatever
is wrong with it (truncated, another kind of file, a newer version, a missing
field or run, indices that do not match the runs) is an :class:`InputError`
naming the file.
"""

from __future__ import annotations

import json
import numbers
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .files import check_version, file_fields, read_npz, required

__all__ = ["FORMAT", "VERSIONS", "load_fields"]

FORMAT = "casadi_oed.MonteCarloResult"
#: Format versions :func:`load_fields` reads (None: the first format, which had no version).
VERSIONS = (None, 1)


def _meta(path: Path, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    where = f"path {str(path)!r}"
    if "meta" not in arrays:
        raise InputError(
            f"{where} is not a saved MonteCarloResult ({FORMAT}): an .npz archive without "
            f"its metadata (arrays {sorted(arrays)[:10]})"
        )
    try:
        meta = json.loads(str(arrays["meta"][()]))
    except json.JSONDecodeError as error:
        raise InputError(
            f"{where} should hold a {FORMAT} whose metadata is JSON, found text that is not "
            f"valid JSON ({error.msg} at column {error.colno})"
        ) from error
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise InputError(f"{where} is not a saved MonteCarloResult ({FORMAT}): other metadata")
    check_version(path, meta, FORMAT, VERSIONS)
    return meta


def _indices(path: Path, arrays: dict[str, np.ndarray], n_keys: int, n_runs: int) -> np.ndarray:
    where = f"path {str(path)!r}"
    indices = required(arrays, "indices", path, FORMAT)
    if indices.ndim != 1 or indices.dtype.kind not in "iu":
        raise InputError(f"{where}: indices should be a 1-D integer array, found {indices.dtype}")
    if len(indices) != n_keys:
        raise InputError(
            f"{where}: indices has {len(indices)} entries but the file describes {n_keys} runs "
            "('keys'); they must match"
        )
    outside = [int(i) for i in indices if not 0 <= i < n_runs]
    if outside or len(set(indices.tolist())) != len(indices):
        detail = f"{outside[:5]} outside" if outside else "repeated values, not unique within"
        raise InputError(f"{where}: indices has {detail} [0, n_runs={n_runs})")
    return indices


def _failures(path: Path, stored: Any, n_runs: int, indices: np.ndarray) -> dict[int, str]:
    where = f"path {str(path)!r}"
    if not isinstance(stored, dict):
        raise InputError(f"{where}: failures should map run indices to text")
    failures = {}
    for key, text in stored.items():
        if not (isinstance(key, str) and key.isdigit() and isinstance(text, str)):
            raise InputError(
                f"{where}: failures should map run indices to error text, found {key!r}: "
                f"{type(text).__name__}"
            )
        failures[int(key)] = text
    clash = sorted(set(failures) & set(indices.tolist()))
    beyond = sorted(k for k in failures if k >= n_runs)
    if clash or beyond:
        raise InputError(
            f"{where}: failures lists runs {clash or beyond} that "
            f"{'also succeeded' if clash else f'are beyond n_runs={n_runs}'}"
        )
    return failures


def _seed(path: Path, meta: dict[str, Any]) -> tuple[Any, tuple[int, ...]]:
    entropy = required(meta, "seed_entropy", path, FORMAT)
    spawn_key = required(meta, "seed_spawn_key", path, FORMAT)
    with file_fields(f"path {str(path)!r}", FORMAT):
        if isinstance(entropy, list):
            entropy = tuple(int(e) for e in entropy)
        elif not isinstance(entropy, numbers.Integral) or isinstance(entropy, bool):
            raise TypeError(f"seed_entropy should be an integer, found {entropy!r}")
        return entropy, tuple(int(k) for k in spawn_key)


def load_fields(path: Path) -> dict[str, Any]:
    """The constructor arguments of the MonteCarloResult saved at ``path``, all checked."""
    arrays = read_npz(path, FORMAT)
    meta = _meta(path, arrays)
    where = f"path {str(path)!r}"
    keys = required(meta, "keys", path, FORMAT)
    if not isinstance(keys, list) or not all(
        isinstance(ks, list) and all(isinstance(k, str) for k in ks) for ks in keys
    ):
        raise InputError(f"{where}: 'keys' should list the output names of each run")
    n_runs = required(meta, "n_runs", path, FORMAT)
    if not isinstance(n_runs, int) or isinstance(n_runs, bool) or n_runs < 1:
        raise InputError(f"{where}: n_runs should be an integer >= 1, found {n_runs!r}")
    indices = _indices(path, arrays, len(keys), n_runs)
    failures = _failures(path, required(meta, "failures", path, FORMAT), n_runs, indices)
    entropy, spawn_key = _seed(path, meta)
    runs = []
    for j, names in enumerate(keys):
        runs.append(
            {name: required(arrays, f"r{j}_{m}", path, FORMAT) for m, name in enumerate(names)}
        )
    interrupted = meta.get("interrupted", False)
    if not isinstance(interrupted, bool):
        raise InputError(f"{where}: interrupted should be true or false, found {interrupted!r}")
    return {
        "runs": runs,
        "indices": indices,
        "failures": failures,
        "seed_entropy": entropy,
        "n_runs": n_runs,
        "seed_spawn_key": spawn_key,
        "interrupted": interrupted,
    }
