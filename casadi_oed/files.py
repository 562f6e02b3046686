"""Saving results: JSON/NPZ only (never pickle), written atomically.

A file is first written next to its destination and then renamed over it, so
a crash or a full disk never leaves a user's earlier result half overwritten.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from .errors import InputError

__all__ = [
    "atomic_write",
    "field_error",
    "file_fields",
    "load_arrays",
    "read_json",
    "required",
    "save_arrays",
    "save_json",
]


def atomic_write(path: str | Path, writer: Callable[[IO[bytes]], Any]) -> Path:
    """Call ``writer(handle)`` on a temporary file, then rename it to ``path``."""
    path = Path(path)
    temporary = path.with_name(path.name + ".partial")
    try:
        with open(temporary, "wb") as handle:
            writer(handle)
        temporary.replace(path)
    finally:
        temporary.unlink(missing_ok=True)
    return path


def save_json(path: str | Path, content: dict[str, Any]) -> Path:
    """Write ``content`` as JSON to a ``.json`` path (floats round-trip exactly)."""
    path = Path(path)
    if path.suffix != ".json":
        raise InputError(f"path must end in .json, got {path.name!r}")
    text = json.dumps(content).encode()
    return atomic_write(path, lambda handle: handle.write(text))


def _what(content: Any) -> str:
    """What a decoded file holds, for error messages."""
    if isinstance(content, dict):
        kind = content.get("kind")
        return f"a {kind}" if isinstance(kind, str) else "a JSON object without a 'kind' field"
    return f"a JSON {type(content).__name__}"


def _check_kind(path: Path, content: Any, kind: str) -> dict[str, Any]:
    if not isinstance(content, dict) or content.get("kind") != kind:
        raise InputError(f"path {str(path)!r} should hold a {kind}, found {_what(content)}")
    return content


def _decode(path: Path, text: str, kind: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(
            f"path {str(path)!r} should hold a {kind} as JSON, found text that is not valid "
            f"JSON (truncated or edited? {error.msg} at line {error.lineno}, column "
            f"{error.colno})"
        ) from error


def _read_text(path: Path, kind: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise InputError(
            f"path {str(path)!r} should hold a {kind} as JSON text, found binary data"
        ) from error


def read_json(path: str | Path, kind: str) -> dict[str, Any]:
    """Read a JSON file written by :func:`save_json` and check its ``kind`` field.

    Raises
    ------
    InputError
        If the file is not valid JSON (e.g. truncated) or does not hold a ``kind``;
        the message names the file, the kind expected and what was found.
    FileNotFoundError
        If there is no such file.
    """
    path = Path(path)
    return _check_kind(path, _decode(path, _read_text(path, kind), kind), kind)


def required(content: dict[str, Any], key: str, path: Any, kind: str) -> Any:
    """``content[key]``, or an InputError naming the file, the kind and the missing field."""
    if key not in content:
        raise InputError(
            f"path {str(path)!r} should hold a {kind} with a {key!r} field, found fields "
            f"{sorted(content)}"
        )
    return content[key]


@contextmanager
def file_fields(source: Any, kind: str) -> Iterator[None]:
    """Turn what goes wrong while rebuilding a ``kind`` from stored fields into an
    :class:`InputError` naming ``source`` (a path or "content"): a missing nested key,
    a field of the wrong type, or a value the result type rejects (e.g. a covariance
    edited to be indefinite), with the original error chained."""
    try:
        yield
    except InputError as error:
        if str(source) in str(error):
            raise
        raise InputError(f"{source} does not hold a valid {kind}: {error}") from error
    except (KeyError, IndexError, TypeError, ValueError) as error:
        what = f"missing field {error}" if isinstance(error, KeyError) else str(error)
        raise InputError(f"{source} does not hold a valid {kind}: {what}") from error


def field_error(path: Any, kind: str, key: str, error: Exception) -> InputError:
    """An InputError for a field of a file that does not have the expected form."""
    return InputError(f"path {str(path)!r}: field {key!r} of the {kind} is not valid: {error}")


def _json_array(values: np.ndarray) -> Any:
    """Nested lists for JSON; non-finite floats become ``null`` (JSON has no NaN)."""
    if values.dtype == bool:
        return values.tolist()
    array = values.astype(float)
    return np.where(np.isfinite(array), array, None).tolist()


def _from_json(values: Any) -> np.ndarray:
    array = np.array(values, dtype=object)
    return np.where(array == None, np.nan, array).astype(float)  # noqa: E711


def save_arrays(path: str | Path, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
    """Write named arrays and a JSON ``header`` to ``.npz`` (binary) or ``.json`` (text).

    Both reload bit for bit (JSON floats use Python's shortest round-trip repr;
    non-finite values are written as ``null`` and read back as NaN).
    """
    path = Path(path)
    if path.suffix == ".npz":
        text = json.dumps(header)
        return atomic_write(path, lambda handle: np.savez(handle, header=text, **arrays))
    if path.suffix == ".json":
        content = dict(header, arrays={k: _json_array(np.asarray(v)) for k, v in arrays.items()})
        encoded = json.dumps(content, allow_nan=False).encode()
        return atomic_write(path, lambda handle: handle.write(encoded))
    raise InputError(f"path must end in .npz or .json, got {path.name!r}")


def load_arrays(path: str | Path, kind: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a file of :func:`save_arrays` (never with pickle); check its ``kind``.

    Raises
    ------
    InputError
        If the file is truncated or corrupt, holds another kind of result, lacks
        a field, or holds an object array (which would need pickle); the message
        names the file, the kind expected and what was found.
    """
    path = Path(path)
    if path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as archive:
                if "header" not in archive.files:
                    raise InputError(
                        f"path {str(path)!r} should hold a {kind}, found an .npz archive "
                        f"without a header (arrays {sorted(archive.files)})"
                    )
                header = _check_kind(path, _decode(path, str(archive["header"]), kind), kind)
                arrays = {k: archive[k] for k in archive.files if k != "header"}
        except (zipfile.BadZipFile, EOFError, OSError) as error:
            if isinstance(error, FileNotFoundError):
                raise
            raise InputError(
                f"path {str(path)!r} should hold a {kind} as an .npz archive, found a "
                f"truncated or corrupt file ({error})"
            ) from error
        except ValueError as error:
            if isinstance(error, InputError):
                raise
            raise InputError(
                f"path {str(path)!r} should hold a {kind} with numeric arrays, found an "
                f"array that cannot be read without pickle ({error})"
            ) from error
    elif path.suffix == ".json":
        header = _check_kind(path, _decode(path, _read_text(path, kind), kind), kind)
        stored = required(header, "arrays", path, kind)
        if not isinstance(stored, dict):
            raise field_error(path, kind, "arrays", TypeError("expected an object of arrays"))
        try:
            arrays = {k: _from_json(v) for k, v in stored.items()}
        except (TypeError, ValueError) as error:
            raise field_error(path, kind, "arrays", error) from error
        header = {k: v for k, v in header.items() if k != "arrays"}
    else:
        raise InputError(f"path must end in .npz or .json, got {path.name!r}")
    for name, array in arrays.items():
        if array.dtype.kind not in "biuf":
            raise InputError(
                f"path {str(path)!r}: array {name!r} of the {kind} should be numeric, "
                f"found dtype {array.dtype}"
            )
    return header, arrays
