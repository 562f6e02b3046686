"""Files and Monte Carlo studies: bad input is a named error, concurrent saves never corrupt.

The table follows ``test_bad_inputs.py``: each case spoils a valid object or a saved
file and asserts the exception class (a :class:`~casadi_oed.errors.OEDError`) and the
words its message must contain (the argument, the user's path, what is allowed).
"""

from __future__ import annotations

import datetime
import json
import multiprocessing
import os
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import casadi_oed as oed
import mpc
from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.files import atomic_write, load_arrays, read_json, save_json
from casadi_oed.montecarlo import MonteCarloResult, run_monte_carlo
from tests.bad_input_tables import raises_named, table

OE22 = oed.OE(nb=2, nf=2, nk=1)
THETA = np.array([0.5, 0.3, -1.2, 0.5])
FIR2 = oed.FIR(nb=2, nk=1)


def square_trial(rng: np.random.Generator, index: int) -> dict[str, Any]:
    """A tiny Monte Carlo trial: the run's index and one draw."""
    return {"index": index, "draw": rng.standard_normal(2)}


def build_world(folder: Path) -> SimpleNamespace:
    """Valid objects and their saved files, to spoil in the cases."""
    rng = np.random.default_rng(0)
    data = oed.simulate(oed.Plant(OE22, THETA, 0.1), rng.standard_normal(200), rng=1)
    estimate = oed.identify(OE22, data)
    design = oed.least_costly_design(
        oed.Experiment(FIR2, [10.0, -9.0], 1.0, 500, setting="open"),
        [oed.ApplicationConstraint.moose2(np.eye(2), 100.0)],
        spectrum=oed.WhiteSpectrum(),
        cost=oed.ExcitationCost.input_power(),
    )
    model = mpc.LinearModel(np.array([[0.9]]), np.array([[1.0]]), np.array([[0.6]]))
    controller = mpc.MPC(model, mpc.MPCSettings(prediction_horizon=3))
    log = mpc.simulate_closed_loop(
        oed.Plant(oed.OE(1, 1, 1), [0.6, -0.9], 0.1), controller, 5, rng=0
    )
    study = run_monte_carlo(square_trial, 3, n_jobs=1, progress=False)
    (folder / "a_folder.json").mkdir()
    (folder / "a_file").write_text("not a folder")
    return SimpleNamespace(
        folder=folder,
        data=data,
        estimate=estimate,
        design=design,
        study=study,
        estimate_path=estimate.save(folder / "estimate.json"),
        dataset_json=data.save(folder / "dataset.json"),
        dataset_npz=data.save(folder / "dataset.npz"),
        design_path=design.save(folder / "design.json"),
        ellipsoid_path=estimate.ellipsoid().save(folder / "ellipsoid.json"),
        log_json=log.save(folder / "log.json"),
        log_npz=log.save(folder / "log.npz"),
        study_path=_saved(study, folder / "study.npz"),
    )


def _saved(study: MonteCarloResult, path: Path) -> Path:
    study.save(path)
    return path


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """The valid objects, built once."""
    return build_world(tmp_path_factory.mktemp("files_reliability"))


def _edited(world: SimpleNamespace, source: Path, name: str, edit: Callable[[dict], Any]) -> Path:
    content = json.loads(source.read_text())
    edit(content)
    target = world.folder / name
    target.write_text(json.dumps(content))
    return target


def _set(key: str, value: Any) -> Callable[[dict], None]:
    return lambda content: content.__setitem__(key, value)


def _drop(key: str) -> Callable[[dict], None]:
    return lambda content: content.pop(key)


def _shorten(name: str) -> Callable[[dict], None]:
    return lambda content: content["arrays"].__setitem__(name, content["arrays"][name][:-1])


def _npz_edited(
    world: SimpleNamespace, source: Path, name: str, edit: Callable[[dict], Any]
) -> Path:
    """A copy of an .npz file whose arrays (and JSON header, as a dict) ``edit`` changes."""
    with np.load(source, allow_pickle=False) as archive:
        arrays = {k: archive[k] for k in archive.files}
    header_name = "meta" if "meta" in arrays else "header"
    arrays[header_name] = json.loads(str(arrays[header_name]))
    edit(arrays)
    if isinstance(arrays.get(header_name), dict):
        arrays[header_name] = np.array(json.dumps(arrays[header_name]))
    target = world.folder / name
    with open(target, "wb") as handle:
        np.savez(handle, **arrays)
    return target


def _meta(edit: Callable[[dict], Any]) -> Callable[[dict], None]:
    return lambda arrays: edit(arrays["meta"])


def _header(edit: Callable[[dict], Any]) -> Callable[[dict], None]:
    return lambda arrays: edit(arrays["header"])


def _truncated(world: SimpleNamespace, source: Path, name: str) -> Path:
    content = source.read_bytes()
    target = world.folder / name
    target.write_bytes(content[: len(content) // 2])
    return target


def _text_file(world: SimpleNamespace, name: str) -> Path:
    target = world.folder / name
    target.write_text("plain text, not a saved result")
    return target


def _with_metadata(world: SimpleNamespace, metadata: dict, name: str) -> Path:
    data = oed.Dataset(world.data.u, world.data.y, metadata=metadata)
    return data.save(world.folder / name)


def _estimate_with_metadata(world: SimpleNamespace, metadata: dict) -> Path:
    estimate = oed.Estimate(
        structure=OE22,
        theta=world.estimate.theta,
        covariance=world.estimate.covariance,
        noise_variance=world.estimate.noise_variance,
        n_samples=world.estimate.n_samples,
        metadata=metadata,
    )
    return estimate.save(world.folder / "estimate_metadata.json")


def _mc(world: SimpleNamespace, **options: Any) -> MonteCarloResult:
    return run_monte_carlo(square_trial, 2, **{"n_jobs": 1, "progress": False, **options})


CASES = [
    # -- metadata JSON cannot hold: named at save time, nothing written ---------------------
    (
        "dataset-metadata-datetime",
        lambda w: _with_metadata(w, {"when": datetime.date(2024, 1, 1)}, "m1.json"),
        InputTypeError,
        ["metadata", "'when'", "date", "m1.json"],
    ),
    (
        "dataset-metadata-nan",
        lambda w: _with_metadata(w, {"gain": float("nan")}, "m2.json"),
        InputError,
        ["metadata", "'gain'", "nan", "m2.json"],
    ),
    (
        "dataset-metadata-inf-npz",
        lambda w: _with_metadata(w, {"gain": float("inf")}, "m3.npz"),
        InputError,
        ["metadata", "'gain'", "inf", "m3.npz"],
    ),
    (
        "dataset-metadata-numpy-integer",
        lambda w: _with_metadata(w, {"count": np.int64(3)}, "m4.json"),
        InputTypeError,
        ["metadata", "'count'", "int64"],
    ),
    (
        "dataset-metadata-integer-key",
        lambda w: _with_metadata(w, {1: "one"}, "m5.json"),
        InputTypeError,
        ["metadata", "1", "str"],
    ),
    (
        "dataset-metadata-nested-object",
        lambda w: _with_metadata(w, {"run": {"tool": object()}}, "m6.json"),
        InputTypeError,
        ["metadata", "'run'", "'tool'", "object"],
    ),
    (
        "dataset-metadata-set",
        lambda w: _with_metadata(w, {"tags": {"a", "b"}}, "m7.npz"),
        InputTypeError,
        ["metadata", "'tags'", "set"],
    ),
    (
        "dataset-metadata-nan-in-list",
        lambda w: _with_metadata(w, {"gains": [1.0, float("nan")]}, "m8.json"),
        InputError,
        ["metadata", "'gains'", "[1]", "nan"],
    ),
    (
        "estimate-metadata-bytes",
        lambda w: _estimate_with_metadata(w, {"raw": b"\x00"}),
        InputTypeError,
        ["metadata", "'raw'", "bytes"],
    ),
    (
        "estimate-metadata-nan",
        lambda w: _estimate_with_metadata(w, {"fit_percent": float("nan")}),
        InputError,
        ["metadata", "'fit_percent'", "nan"],
    ),
    # -- where a file goes: the user's path is named, never a temporary file ----------------
    (
        "save-onto-a-folder",
        lambda w: w.data.save(w.folder / "a_folder.json"),
        InputError,
        ["a_folder.json", "folder"],
    ),
    (
        "save-into-a-missing-folder",
        lambda w: w.estimate.save(w.folder / "missing" / "estimate.json"),
        InputError,
        ["missing", "estimate.json", "does not exist"],
    ),
    (
        "save-under-a-file",
        lambda w: w.design.save(w.folder / "a_file" / "design.json"),
        InputError,
        ["a_file", "design.json", "not a folder"],
    ),
    (
        "ellipsoid-save-onto-a-folder",
        lambda w: w.estimate.ellipsoid().save(w.folder / "a_folder.json"),
        InputError,
        ["a_folder.json"],
    ),
    (
        "study-save-into-a-missing-folder",
        lambda w: w.study.save(w.folder / "missing" / "study.npz"),
        InputError,
        ["missing", "study.npz"],
    ),
    (
        "estimate-load-a-folder",
        lambda w: oed.Estimate.load(w.folder / "a_folder.json"),
        InputError,
        ["a_folder.json", "folder"],
    ),
    (
        "dataset-load-a-folder",
        lambda w: oed.Dataset.load(w.folder / "a_folder.json"),
        InputError,
        ["a_folder.json", "folder"],
    ),
    # -- format versions: a newer or unknown one is refused, naming what is supported ------
    (
        "estimate-newer-version",
        lambda w: oed.Estimate.load(_edited(w, w.estimate_path, "v1.json", _set("version", 99))),
        InputError,
        ["v1.json", "version 99", "[1]"],
    ),
    (
        "estimate-version-as-text",
        lambda w: oed.Estimate.load(_edited(w, w.estimate_path, "v2.json", _set("version", "1"))),
        InputError,
        ["v2.json", "version '1'"],
    ),
    (
        "estimate-version-missing",
        lambda w: oed.Estimate.load(_edited(w, w.estimate_path, "v3.json", _drop("version"))),
        InputError,
        ["v3.json", "version"],
    ),
    (
        "design-newer-version",
        lambda w: oed.Design.load(_edited(w, w.design_path, "v4.json", _set("version", 4))),
        InputError,
        ["v4.json", "version 4", "[2, 3]"],
    ),
    (
        "dataset-json-newer-version",
        lambda w: oed.Dataset.load(_edited(w, w.dataset_json, "v5.json", _set("version", 2))),
        InputError,
        ["v5.json", "version 2", "[1]"],
    ),
    (
        "dataset-npz-newer-version",
        lambda w: oed.Dataset.load(
            _npz_edited(w, w.dataset_npz, "v6.npz", _header(_set("version", 5)))
        ),
        InputError,
        ["v6.npz", "version 5"],
    ),
    (
        "ellipsoid-newer-version",
        lambda w: oed.Ellipsoid.load(_edited(w, w.ellipsoid_path, "v7.json", _set("version", 7))),
        InputError,
        ["v7.json", "version 7"],
    ),
    (
        "log-newer-version",
        lambda w: mpc.ClosedLoopLog.load(_edited(w, w.log_json, "v8.json", _set("version", 2))),
        InputError,
        ["v8.json", "version 2", "[1]"],
    ),
    (
        "study-newer-version",
        lambda w: MonteCarloResult.load(
            _npz_edited(w, w.study_path, "v9.npz", _meta(_set("version", 9)))
        ),
        InputError,
        ["v9.npz", "version 9", "[1]"],
    ),
    # -- arrays of inconsistent lengths -----------------------------------------------------
    (
        "dataset-json-short-y",
        lambda w: oed.Dataset.load(_edited(w, w.dataset_json, "l1.json", _shorten("y"))),
        InputError,
        ["l1.json", "u has 200", "y has 199"],
    ),
    (
        "dataset-json-short-r",
        lambda w: oed.Dataset.load(_edited(w, w.dataset_json, "l2.json", _shorten("noise"))),
        InputError,
        ["l2.json", "noise has shape (199,)"],
    ),
    (
        "dataset-npz-short-u",
        lambda w: oed.Dataset.load(
            _npz_edited(w, w.dataset_npz, "l3.npz", lambda a: a.__setitem__("u", a["u"][:-1]))
        ),
        InputError,
        ["l3.npz", "u has 199"],
    ),
    (
        "log-json-short-u",
        lambda w: mpc.ClosedLoopLog.load(_edited(w, w.log_json, "l4.json", _shorten("u"))),
        InputError,
        ["l4.json", "'u'", "4", "5"],
    ),
    (
        "log-npz-short-success",
        lambda w: mpc.ClosedLoopLog.load(
            _npz_edited(
                w, w.log_npz, "l5.npz", lambda a: a.__setitem__("success", a["success"][:-1])
            )
        ),
        InputError,
        ["l5.npz", "'success'", "4"],
    ),
    (
        "study-indices-longer-than-runs",
        lambda w: MonteCarloResult.load(
            _npz_edited(w, w.study_path, "l6.npz", lambda a: a.__setitem__("indices", np.arange(4)))
        ),
        InputError,
        ["l6.npz", "indices", "4", "3"],
    ),
    # -- Monte Carlo files: what is wrong and which file ------------------------------------
    (
        "study-truncated",
        lambda w: MonteCarloResult.load(_truncated(w, w.study_path, "s1.npz")),
        InputError,
        ["s1.npz", "MonteCarloResult", "truncated or corrupt"],
    ),
    (
        "study-text-file",
        lambda w: MonteCarloResult.load(_text_file(w, "s2.npz")),
        InputError,
        ["s2.npz", "MonteCarloResult"],
    ),
    (
        "study-from-a-dataset-file",
        lambda w: MonteCarloResult.load(w.dataset_npz),
        InputError,
        ["dataset.npz", "MonteCarloResult"],
    ),
    (
        "study-meta-without-keys",
        lambda w: MonteCarloResult.load(
            _npz_edited(w, w.study_path, "s3.npz", _meta(_drop("keys")))
        ),
        InputError,
        ["s3.npz", "'keys'"],
    ),
    (
        "study-meta-without-failures",
        lambda w: MonteCarloResult.load(
            _npz_edited(w, w.study_path, "s4.npz", _meta(_drop("failures")))
        ),
        InputError,
        ["s4.npz", "'failures'"],
    ),
    (
        "study-meta-not-json",
        lambda w: MonteCarloResult.load(
            _npz_edited(w, w.study_path, "s5.npz", lambda a: a.__setitem__("meta", np.array("{")))
        ),
        InputError,
        ["s5.npz", "JSON"],
    ),
    (
        "study-missing-run-array",
        lambda w: MonteCarloResult.load(
            _npz_edited(w, w.study_path, "s6.npz", lambda a: a.pop("r1_0"))
        ),
        InputError,
        ["s6.npz", "r1_0"],
    ),
    (
        "study-failure-index-not-integer",
        lambda w: MonteCarloResult.load(
            _npz_edited(w, w.study_path, "s7.npz", _meta(_set("failures", {"x": "boom"})))
        ),
        InputError,
        ["s7.npz", "failures", "'x'"],
    ),
    (
        "study-index-beyond-n-runs",
        lambda w: MonteCarloResult.load(
            _npz_edited(
                w, w.study_path, "s8.npz", lambda a: a.__setitem__("indices", np.array([0, 1, 7]))
            )
        ),
        InputError,
        ["s8.npz", "indices", "7", "n_runs"],
    ),
    (
        "study-load-a-folder",
        lambda w: MonteCarloResult.load(w.folder / "a_folder.json"),
        InputError,
        ["a_folder.json", "folder"],
    ),
    # -- Monte Carlo arguments --------------------------------------------------------------
    (
        "mc-progress-text",
        lambda w: _mc(w, progress="no"),
        InputTypeError,
        ["progress", "'no'"],
    ),
    (
        "mc-raise-on-failure-number",
        lambda w: _mc(w, raise_on_failure=1),
        InputTypeError,
        ["raise_on_failure"],
    ),
    (
        "mc-unknown-backend",
        lambda w: _mc(w, backend="lokky"),
        InputError,
        ["backend", "'lokky'", "loky"],
    ),
    (
        "mc-checkpoint-missing-folder",
        lambda w: _mc(w, checkpoint=w.folder / "missing" / "partial.npz"),
        InputError,
        ["checkpoint", "missing"],
    ),
    (
        "mc-checkpoint-not-a-path",
        lambda w: _mc(w, checkpoint=3),
        InputTypeError,
        ["checkpoint", "3"],
    ),
    (
        "mc-checkpoint-a-folder",
        lambda w: _mc(w, checkpoint=w.folder / "a_folder.json"),
        InputError,
        ["checkpoint", "a_folder.json"],
    ),
    (
        "mc-negative-seed",
        lambda w: _mc(w, seed=-1),
        InputError,
        ["seed", "-1"],
    ),
    (
        "mc-zero-jobs",
        lambda w: _mc(w, n_jobs=0),
        InputError,
        ["n_jobs"],
    ),
    (
        "mc-runs-as-float",
        lambda w: run_monte_carlo(square_trial, 2.0, n_jobs=1, progress=False),
        InputTypeError,
        ["n_runs"],
    ),
    (
        "mc-stack-unknown-key",
        lambda w: w.study.stack("drw"),
        InputError,
        ["'drw'", "draw"],
    ),
]


def test_there_are_enough_cases():
    assert len(CASES) >= 40


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    assert ".tmp" not in raises_named(world, call, error, words)


def test_a_refused_metadata_writes_nothing_and_keeps_the_earlier_file(world):
    path = world.folder / "kept.json"
    world.data.save(path)
    before = path.read_bytes()
    with pytest.raises(InputError):
        _with_metadata(world, {"gain": float("nan")}, "kept.json")
    assert path.read_bytes() == before
    assert sorted(p.name for p in world.folder.glob(".kept.json*")) == []


def test_every_saved_file_loads_back(world):
    loaded = MonteCarloResult.load(world.study_path)
    assert loaded.n_runs == 3 and not loaded.interrupted
    np.testing.assert_array_equal(loaded.stack("draw"), world.study.stack("draw"))
    assert oed.Dataset.load(world.dataset_npz).metadata == world.data.metadata
    assert mpc.ClosedLoopLog.load(world.log_json).u.shape == (5,)
    assert oed.Ellipsoid.load(world.ellipsoid_path).chi2 == world.estimate.ellipsoid().chi2


def test_files_without_a_version_from_writers_that_never_wrote_one_still_load(world):
    ellipsoid = _edited(world, world.ellipsoid_path, "unversioned.json", _drop("version"))
    assert oed.Ellipsoid.load(ellipsoid).chi2 == world.estimate.ellipsoid().chi2
    study = _npz_edited(world, world.study_path, "unversioned.npz", _meta(_drop("version")))
    assert MonteCarloResult.load(study).n_runs == 3


def test_json_files_are_standard_json(world):
    for path in (world.estimate_path, world.design_path, world.dataset_json, world.log_json):
        text = path.read_text()
        assert "NaN" not in text and "Infinity" not in text
        json.loads(text, parse_constant=_refuse_constant)


def _refuse_constant(name: str) -> None:
    pytest.fail(f"non-standard JSON constant {name}")


def test_errors_of_the_writer_keep_the_earlier_file_and_no_temporary(tmp_path):
    path = tmp_path / "result.json"
    path.write_text("earlier result")

    def failing_writer(handle):
        handle.write(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(path, failing_writer)
    assert path.read_text() == "earlier result"
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]


def test_a_system_error_names_the_users_path_not_the_temporary_file(tmp_path, monkeypatch):
    import casadi_oed.files as files

    def refuse(source, target):
        raise PermissionError(13, "Permission denied", str(source), str(target))

    monkeypatch.setattr(files.os, "replace", refuse)
    path = tmp_path / "result.json"
    with pytest.raises(PermissionError) as caught:
        save_json(path, {"kind": "thing"})
    assert str(path) in str(caught.value) and ".tmp" not in str(caught.value)
    assert list(tmp_path.iterdir()) == []


def test_a_replaced_file_keeps_its_permissions_and_a_new_one_gets_the_usual(tmp_path):
    kept = save_json(tmp_path / "kept.json", {"kind": "thing"})
    kept.chmod(0o640)
    save_json(kept, {"kind": "thing", "again": True})
    assert kept.stat().st_mode & 0o777 == 0o640
    mask = os.umask(0o022)
    os.umask(mask)
    fresh = save_json(tmp_path / "fresh.json", {"kind": "thing"})
    assert fresh.stat().st_mode & 0o777 == 0o666 & ~mask


def test_read_and_load_check_the_version_they_are_given(tmp_path):
    path = save_json(tmp_path / "thing.json", {"kind": "thing", "version": 3})
    assert read_json(path, "thing", versions=(2, 3))["version"] == 3
    with pytest.raises(InputError, match=r"version 3.*\[1, 2\]"):
        read_json(path, "thing", versions=(1, 2))
    with pytest.raises(InputError, match=r"'y'.*2.*'u'.*3"):
        load_arrays(_arrays_file(tmp_path), "thing", versions=(1,), same_length=("u", "y"))


def _arrays_file(folder: Path) -> Path:
    path = folder / "arrays.npz"
    header = json.dumps({"kind": "thing", "version": 1})
    np.savez(path, header=header, u=np.zeros(3), y=np.zeros(2))
    return path


# -- two processes saving to one path while a third reads -----------------------------------

_SIZE = 5_000


def _contents(writer: int) -> dict[str, Any]:
    """The complete content writer ``writer`` saves (large enough to take several writes)."""
    return {"kind": "casadi_oed.Test", "writer": writer, "values": [float(writer)] * _SIZE}


def _keep_saving(path: str, writer: int, stop: Any) -> None:
    content = _contents(writer)
    while not stop.is_set():
        save_json(path, content)


def test_two_concurrent_writers_never_corrupt_what_a_reader_reads(tmp_path):
    path = tmp_path / "shared.json"
    save_json(path, _contents(0))
    context = multiprocessing.get_context("fork")
    stop = context.Event()
    writers = [context.Process(target=_keep_saving, args=(str(path), w, stop)) for w in (1, 2)]
    for process in writers:
        process.start()
    seen: dict[int, int] = {}
    try:
        deadline = time.monotonic() + 60.0
        while (sum(seen.values()) < 300 or not {1, 2} <= set(seen)) and time.monotonic() < deadline:
            content = read_json(path, "casadi_oed.Test")
            writer = content["writer"]
            assert content == _contents(writer)
            seen[writer] = seen.get(writer, 0) + 1
    finally:
        stop.set()
        for process in writers:
            process.join(timeout=30)
    assert all(process.exitcode == 0 for process in writers)
    assert sum(seen.values()) >= 300
    assert {1, 2} <= set(seen), f"reads per writer: {seen}"
    assert [p.name for p in tmp_path.iterdir()] == ["shared.json"]
