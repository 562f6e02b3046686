"""Tests of casadi_oed.montecarlo: seeding, parallel paths, crash survival, NPZ files."""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path

import numpy as np
import pytest

from casadi_oed.errors import InputError, InputTypeError, MonteCarloError, OEDError
from casadi_oed.montecarlo import MonteCarloResult, run_monte_carlo

# Trial functions live at module level so that loky and dask can pickle them.


def draw(rng: np.random.Generator, index: int) -> dict:
    """A trial with array, scalar and integer outputs."""
    return {"x": rng.normal(size=(3, 2)), "s": rng.uniform(), "k": rng.integers(0, 10**9)}


def sample_mean(rng: np.random.Generator, index: int) -> dict:
    return {"mean": rng.standard_normal(100).mean()}


def crash_once(marker_dir: str, rng: np.random.Generator, index: int) -> dict:
    """Kill the worker process on the first attempt of run 3."""
    marker = Path(marker_dir) / "crashed"
    if index == 3 and not marker.exists():
        marker.touch()
        os._exit(1)
    return draw(rng, index)


def fail_two(rng: np.random.Generator, index: int) -> dict:
    if index == 2:
        raise ValueError("run two always fails")
    return draw(rng, index)


def not_a_mapping(rng: np.random.Generator, index: int) -> list:
    return [1.0, 2.0]


def assert_same(a: MonteCarloResult, b: MonteCarloResult) -> None:
    np.testing.assert_array_equal(a.indices, b.indices)
    assert len(a.runs) == len(b.runs)
    for ra, rb in zip(a.runs, b.runs, strict=True):
        assert list(ra) == list(rb)
        for key in ra:
            assert ra[key].dtype == rb[key].dtype
            assert ra[key].shape == rb[key].shape
            assert ra[key].tobytes() == rb[key].tobytes()


def test_serial_and_loky_are_bitwise_identical():
    serial = run_monte_carlo(draw, 12, seed=7, n_jobs=1, progress=False)
    parallel = run_monte_carlo(draw, 12, seed=7, n_jobs=2, progress=False)
    assert len(serial) == 12 and serial.failures == {}
    assert_same(serial, parallel)
    # runs are independent draws, and the seed matters
    x = serial.stack("x")
    assert x.shape == (12, 3, 2)
    assert len({row.tobytes() for row in x}) == 12
    other = run_monte_carlo(draw, 12, seed=8, n_jobs=1, progress=False)
    assert not np.array_equal(other.stack("x"), x)


def test_seeds_follow_seedsequence_spawn():
    root = np.random.SeedSequence(11)
    result = run_monte_carlo(draw, 4, seed=root, n_jobs=1, progress=False)
    again = run_monte_carlo(draw, 6, seed=root, n_jobs=1, progress=False)  # same children
    children = np.random.SeedSequence(11).spawn(4)
    for j, child in enumerate(children):
        expected = draw(np.random.default_rng(child), j)["x"]
        np.testing.assert_array_equal(result.runs[j]["x"], expected)
        np.testing.assert_array_equal(again.runs[j]["x"], expected)
    assert result.seed_entropy == 11


def test_sample_mean_of_standard_normals():
    n_runs, n_draws = 400, 100
    result = run_monte_carlo(sample_mean, n_runs, seed=2024, n_jobs=1, progress=False)
    means = result.stack("mean")
    assert means.shape == (n_runs,)
    # each mean has variance 1/n_draws; their average has standard error:
    standard_error = 1.0 / math.sqrt(n_draws * n_runs)
    assert abs(means.mean()) < 3 * standard_error
    # and the spread of the per-run means matches 1/sqrt(n_draws) (chi-square, 400 dof)
    assert abs(means.std(ddof=1) * math.sqrt(n_draws) - 1) < 3 * math.sqrt(1 / (2 * n_runs))


def test_loky_survives_a_crashed_worker(tmp_path):
    trial = functools.partial(crash_once, str(tmp_path))
    result = run_monte_carlo(trial, 8, seed=3, n_jobs=2, retries=1, progress=False)
    assert (tmp_path / "crashed").exists()  # the worker did die
    assert result.failures == {}
    np.testing.assert_array_equal(result.indices, np.arange(8))
    assert_same(result, run_monte_carlo(draw, 8, seed=3, n_jobs=1, progress=False))


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_failing_run_is_recorded_and_others_kept(n_jobs):
    with pytest.warns(RuntimeWarning, match=r"runs \[2\]"):
        result = run_monte_carlo(fail_two, 6, seed=5, n_jobs=n_jobs, progress=False)
    assert list(result.failures) == [2]
    assert "ValueError: run two always fails" in result.failures[2]
    np.testing.assert_array_equal(result.indices, [0, 1, 3, 4, 5])
    assert len(result) == 5 and result.n_runs == 6
    full = run_monte_carlo(draw, 6, seed=5, n_jobs=1, progress=False)
    np.testing.assert_array_equal(result.stack("x"), full.stack("x")[[0, 1, 3, 4, 5]])

    with pytest.raises(MonteCarloError, match="ValueError") as info:
        run_monte_carlo(fail_two, 6, seed=5, n_jobs=n_jobs, progress=False, raise_on_failure=True)
    assert isinstance(info.value, OEDError) and isinstance(info.value, RuntimeError)
    assert list(info.value.result.failures) == [2]
    assert_same(info.value.result, result)


def test_dask_matches_serial():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    )
    try:
        with distributed.Client(cluster) as client:
            result = run_monte_carlo(draw, 10, seed=9, client=client, progress=False)
            with pytest.warns(RuntimeWarning):
                failing = run_monte_carlo(fail_two, 5, seed=9, client=client, progress=False)
    finally:
        cluster.close()
    assert_same(result, run_monte_carlo(draw, 10, seed=9, n_jobs=1, progress=False))
    assert list(failing.failures) == [2] and len(failing) == 4


def test_save_load_round_trip(tmp_path):
    with pytest.warns(RuntimeWarning):
        result = run_monte_carlo(fail_two, 5, seed=np.random.SeedSequence(4), progress=False)
    path = tmp_path / "mc.dat"  # saved exactly there, no suffix added
    result.save(path)
    loaded = MonteCarloResult.load(path)
    assert_same(result, loaded)
    assert loaded.failures == result.failures
    assert loaded.seed_entropy == result.seed_entropy == 4
    assert loaded.n_runs == 5 and loaded.seed_spawn_key == ()
    with np.load(path, allow_pickle=False) as data:  # no object arrays inside
        assert all(data[name].dtype != object for name in data.files)
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(InputError, match="not a saved MonteCarloResult"):
        MonteCarloResult.load(tmp_path / "other.npz")


def test_stack_errors():
    result = run_monte_carlo(draw, 2, n_jobs=1, progress=False)
    with pytest.raises(InputError, match="'missing'"):
        result.stack("missing")


@pytest.mark.filterwarnings("ignore:.*tasks which were still being processed")
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"n_runs": 0}, InputError, "n_runs=0"),
        ({"retries": -1}, InputError, "retries=-1"),
        ({"n_jobs": 0}, InputError, "n_jobs=0"),
        ({"seed": -3}, InputError, "seed=-3"),
        ({"n_runs": 2.5}, InputTypeError, "n_runs must be an integer"),
        ({"seed": "abc"}, InputTypeError, "seed must be an integer"),
        ({"trial": 3}, InputTypeError, "trial must be callable"),
        ({"trial": not_a_mapping}, InputTypeError, "got list"),
        ({"trial": not_a_mapping, "n_jobs": 2}, InputTypeError, "mapping"),
    ],
)
def test_bad_arguments(kwargs, error, match):
    args = {"trial": draw, "n_runs": 3, "n_jobs": 1, "progress": False} | kwargs
    with pytest.raises(error, match=match):
        run_monte_carlo(args.pop("trial"), args.pop("n_runs"), **args)


def crash_always(rng: np.random.Generator, index: int) -> dict:
    """Kill the worker process on every attempt of run 3."""
    if index == 3:
        os._exit(1)
    return draw(rng, index)


def test_loky_isolates_a_run_that_always_crashes():
    with pytest.warns(RuntimeWarning, match=r"runs \[3\]"):
        result = run_monte_carlo(crash_always, 8, seed=3, n_jobs=2, retries=1, progress=False)
    assert list(result.failures) == [3]
    assert "worker process died" in result.failures[3]
    np.testing.assert_array_equal(result.indices, [0, 1, 2, 4, 5, 6, 7])
    full = run_monte_carlo(draw, 8, seed=3, n_jobs=1, progress=False)
    np.testing.assert_array_equal(result.stack("x"), full.stack("x")[result.indices])
