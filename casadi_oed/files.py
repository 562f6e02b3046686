"""Saving results: JSON/NPZ only (never pickle), written atomically.

A file is first written to a temporary file of a unique name in its destination
folder, flushed to disk and then renamed over the destination, so a crash, a full
disk or another process saving to the same path never leaves a reader with a
half-written or mixed file, and never destroys a user's earlier result.
Loaders check the kind of result, its format version and the lengths of its
arrays; every error names the user's path.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
import zipfile
from collections.abc import Callable, Collection, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from .errors import InputError, InputTypeError

__all__ = [
    "atomic_write",
    "check_destination",
    "check_version",
    "field_error",
    "file_fields",
    "json_text",
    "load_arrays",
    "read_json",
    "read_npz",
    "required",
    "save_arrays",
    "save_json",
    "save_report",
]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


# Read once: the temporary file is created private (0600); the saved file gets the
# permissions an ordinary ``open(path, "w")`` would have given it.
_FILE_MODE = 0o666 & ~_umask()


def _mode_of(path: Path) -> int:
    """The permissions the saved file keeps: those of the file it replaces, if any."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        return _FILE_MODE


def check_destination(path: str | Path, name: str = "path") -> Path:
    """``path`` as a Path a file can be written to, or an InputError naming it.

    Refused: a path that is an existing folder, a path whose folder does not exist
    or is a file. ``name`` is the argument named in the message.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{name}={str(path)!r} is a folder; give the path of a file in it")
    folder = path.parent
    if not folder.exists():
        blocker = next((p for p in folder.parents if p.exists() and not p.is_dir()), None)
        if blocker is not None:
            raise InputError(f"{name}={str(path)!r}: {str(blocker)!r} is a file, not a folder")
        raise InputError(f"{name}={str(path)!r}: the folder {str(folder)!r} does not exist")
    if not folder.is_dir():
        raise InputError(f"{name}={str(path)!r}: {str(folder)!r} is a file, not a folder")
    return path


def _sync_folder(folder: Path) -> None:
    """Make the rename itself durable (best effort: not every system can open a folder)."""
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(descriptor)
    finally:
        os.close(descriptor)


def atomic_write(path: str | Path, writer: Callable[[IO[bytes]], Any]) -> Path:
    """Call ``writer(handle)`` on a temporary file, then rename it to ``path``.

    The temporary file has a unique name in the folder of ``path`` (so processes
    saving to one path at once never share it); it is flushed and synced to disk
    before :func:`os.replace` puts it in place in one step, and removed if anything
    fails. A reader sees the earlier file or the new one, never a mix.

    Raises
    ------
    InputError
        If ``path`` is a folder, or its folder does not exist or is a file.
    OSError
        What the writer or the system raised (e.g. a full disk); a system error
        names ``path``, never the temporary file.
    """
    path = check_destination(path)
    try:
        descriptor, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as error:
        error.filename, error.filename2 = str(path), None
        raise
    try:
        with os.fdopen(descriptor, "wb") as handle:
            writer(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(name, _mode_of(path))
        os.replace(name, path)
    except BaseException as error:
        Path(name).unlink(missing_ok=True)
        if isinstance(error, OSError) and name in (error.filename, error.filename2):
            error.filename, error.filename2 = str(path), None
        raise
    _sync_folder(path.parent)
    return path


def _json_problem(value: Any, where: str) -> tuple[str, Any] | None:
    """The first place in ``value`` JSON cannot hold exactly, and the value found there."""
    if value is None or isinstance(value, str | bool):
        return None
    if isinstance(value, float):  # numpy.float64 is a float and writes exactly
        return None if math.isfinite(value) else (where, value)
    if isinstance(value, int):
        return None
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, str):
                return f"{where} key {key!r}", key
            found = _json_problem(item, f"{where}[{key!r}]")
            if found is not None:
                return found
        return None
    if isinstance(value, list | tuple):
        for index, item in enumerate(value):
            found = _json_problem(item, f"{where}[{index}]")
            if found is not None:
                return found
        return None
    return where, value


def json_text(content: dict[str, Any], path: Any, *, indent: int | None = None) -> str:
    """``content`` as standard JSON text (``allow_nan=False``), or a named error.

    Raises
    ------
    InputError
        If a float in ``content`` is NaN or infinite (standard JSON has neither).
    InputTypeError
        If ``content`` holds a value JSON cannot hold (a date, a set, bytes, a numpy
        scalar other than float64, an object) or a dict key that is not a string.
        Both messages name the file and the key, e.g. ``metadata['when']``.
    """
    for key, value in content.items():
        found = _json_problem(value, key)
        if found is None:
            continue
        where, bad = found
        prefix = f"cannot save to {str(path)!r}: {where}"
        if isinstance(bad, float):
            raise InputError(
                f"{prefix} is {bad!r}; JSON has no NaN or infinity (store None, or a finite number)"
            )
        if " key " in where:
            raise InputTypeError(f"{prefix} is a {type(bad).__name__}; keys must be str")
        raise InputTypeError(
            f"{prefix} = {bad!r} is a {type(bad).__name__}, which JSON cannot hold; allowed: "
            "str, int, float, bool, None, and lists and dicts (str keys) of them (convert "
            "numpy scalars with int() or float())"
        )
    return json.dumps(content, allow_nan=False, indent=indent)


def save_json(path: str | Path, content: dict[str, Any]) -> Path:
    """Write ``content`` as JSON to a ``.json`` path (floats round-trip exactly)."""
    path = Path(path)
    if path.suffix != ".json":
        raise InputError(f"path must end in .json, got {path.name!r}")
    text = json_text(content, path).encode()
    return atomic_write(path, lambda handle: handle.write(text))


def _report_value(value: Any) -> Any:
    if isinstance(value, float) and not np.isfinite(value):
        return str(value)  # "nan", "inf", "-inf": visible, and still standard JSON
    if isinstance(value, dict):
        return {key: _report_value(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_report_value(item) for item in value]
    return value


def save_report(report: dict[str, Any], path: str | Path) -> Path:
    """Write a study's report as indented standard JSON, atomically.

    A report is the toolbox's own output at the end of a long run, so a
    non-finite float does not abort the write (the run would be lost): it is
    written as the string ``"nan"``, ``"inf"`` or ``"-inf"``, which standard JSON
    readers accept and a reader of the report sees. Any other value JSON cannot
    hold is a named error (:func:`json_text`).
    """
    path = Path(path)
    content = _report_value(report)
    text = json_text(content, path, indent=2).encode()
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
    if path.is_dir():
        raise InputError(f"path {str(path)!r} is a folder; it should be a file holding a {kind}")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise InputError(
            f"path {str(path)!r} should hold a {kind} as JSON text, found binary data"
        ) from error


def check_version(
    path: Any, content: dict[str, Any], kind: str, versions: Collection[int | None]
) -> int | None:
    """The ``version`` field of ``content``, or an InputError if this code cannot read it.

    ``versions`` lists the format versions the loader reads; ``None`` among them
    accepts files without a ``version`` field (the first format of a kind that had none).
    The message names the file, the version found and the versions supported.
    """
    version = content.get("version")
    known = sorted(v for v in versions if v is not None)
    if (version is None and None in versions) or (
        isinstance(version, int) and not isinstance(version, bool) and version in versions
    ):
        return version
    found = "no format version" if "version" not in content else f"format version {version!r}"
    newer = isinstance(version, int) and not isinstance(version, bool) and version > max(known)
    hint = " (written by a newer casadi-oed? update it to read this file)" if newer else ""
    raise InputError(
        f"path {str(path)!r} holds a {kind} of {found}; this casadi-oed reads versions "
        f"{known}{hint}"
    )


def read_json(
    path: str | Path, kind: str, *, versions: Collection[int | None] | None = None
) -> dict[str, Any]:
    """Read a JSON file written by :func:`save_json` and check its ``kind`` field.

    Parameters
    ----------
    path : str or Path
        The file.
    kind : str
        The ``kind`` field it must hold.
    versions : collection of int or None, optional
        Format versions the caller reads (see :func:`check_version`); not checked
        if omitted.

    Raises
    ------
    InputError
        If the file is not valid JSON (e.g. truncated), does not hold a ``kind``,
        is of another format version or is a folder; the message names the file,
        the kind expected and what was found.
    FileNotFoundError
        If there is no such file.
    """
    path = Path(path)
    content = _check_kind(path, _decode(path, _read_text(path, kind), kind), kind)
    if versions is not None:
        check_version(path, content, kind, versions)
    return content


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
        text = json_text(header, path)
        return atomic_write(path, lambda handle: np.savez(handle, header=text, **arrays))
    if path.suffix == ".json":
        json_text(header, path)  # names what the header cannot hold; arrays are clean
        content = dict(header, arrays={k: _json_array(np.asarray(v)) for k, v in arrays.items()})
        encoded = json.dumps(content, allow_nan=False).encode()
        return atomic_write(path, lambda handle: handle.write(encoded))
    raise InputError(f"path must end in .npz or .json, got {path.name!r}")


def read_npz(path: str | Path, kind: str) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, read without pickle.

    Raises
    ------
    InputError
        If the file is a folder, is not an intact ``.npz`` archive (truncated, text)
        or holds an array that needs pickle; the message names the file and ``kind``.
    FileNotFoundError
        If there is no such file.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"path {str(path)!r} is a folder; it should be a file holding a {kind}")
    try:
        with np.load(path, allow_pickle=False) as archive:
            if not isinstance(archive, np.lib.npyio.NpzFile):
                raise InputError(
                    f"path {str(path)!r} should hold a {kind} as an .npz archive, found a "
                    "single .npy array"
                )
            return {name: archive[name] for name in archive.files}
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
            f"path {str(path)!r} should hold a {kind} as an .npz archive of numeric arrays, "
            f"found a file that cannot be read without pickle (text, or an object array)"
        ) from error


def _check_lengths(path: Path, kind: str, arrays: dict[str, np.ndarray], names: Any) -> None:
    lengths = {n: len(arrays[n]) for n in names if n in arrays and np.ndim(arrays[n]) > 0}
    if len(set(lengths.values())) > 1:
        first = next(iter(lengths))
        odd = next(n for n in lengths if lengths[n] != lengths[first])
        raise InputError(
            f"path {str(path)!r}: array {odd!r} of the {kind} has {lengths[odd]} entries but "
            f"{first!r} has {lengths[first]}; all of {sorted(lengths)} must have the same length"
        )


def load_arrays(
    path: str | Path,
    kind: str,
    *,
    versions: Collection[int | None] | None = None,
    same_length: Collection[str] = (),
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a file of :func:`save_arrays` (never with pickle); check its ``kind``.

    Parameters
    ----------
    path : str or Path
        An ``.npz`` or ``.json`` file.
    kind : str
        The ``kind`` field its header must hold.
    versions : collection of int or None, optional
        Format versions the caller reads (see :func:`check_version`).
    same_length : collection of str, optional
        Arrays that, where present, must have the same length (first axis).

    Raises
    ------
    InputError
        If the file is truncated or corrupt, holds another kind of result or
        format version, lacks a field, holds arrays of different lengths among
        ``same_length`` or an object array (which would need pickle); the message
        names the file, the kind expected and what was found.
    """
    path = Path(path)
    if path.suffix == ".npz":
        arrays = read_npz(path, kind)
        if "header" not in arrays:
            raise InputError(
                f"path {str(path)!r} should hold a {kind}, found an .npz archive "
                f"without a header (arrays {sorted(arrays)})"
            )
        header = _check_kind(path, _decode(path, str(arrays.pop("header")), kind), kind)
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
    if versions is not None:
        check_version(path, header, kind, versions)
    for name, array in arrays.items():
        if array.dtype.kind not in "biuf":
            raise InputError(
                f"path {str(path)!r}: array {name!r} of the {kind} should be numeric, "
                f"found dtype {array.dtype}"
            )
    _check_lengths(path, kind, arrays, same_length)
    return header, arrays
