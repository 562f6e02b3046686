"""Ctrl-C in a Monte Carlo study: the finished runs are kept and the study stops promptly.

A child process runs a study whose trials leave a mark file when they finish; once
some marks exist the test sends SIGINT, to the child alone (``kill -INT pid``) or to
its whole process group as a terminal's Ctrl-C does (the workers get it too).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from casadi_oed.montecarlo import MonteCarloResult, run_monte_carlo

REPOSITORY = Path(__file__).resolve().parents[2]
N_RUNS = 400

CHILD = textwrap.dedent(
    """
    import functools, json, os, sys, time
    from pathlib import Path
    from casadi_oed.montecarlo import run_monte_carlo

    def trial(folder, rng, index):
        time.sleep(0.1)
        value = float(rng.standard_normal())
        Path(folder, f"done{index}").touch()
        return {"index": index, "value": value}

    def workers_left():
        # loky workers of this process still alive (terminated ones are gone in seconds)
        deadline = time.monotonic() + 5.0
        while True:
            left = []
            for entry in Path("/proc").iterdir():
                try:
                    stat = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                    command = (entry / "cmdline").read_bytes()
                except (OSError, IndexError):
                    continue
                if int(stat[1]) == os.getpid() and stat[0] != "Z" and b"popen_loky" in command:
                    left.append(entry.name)
            if not left or time.monotonic() > deadline:
                return len(left)
            time.sleep(0.1)

    if __name__ == "__main__":
        folder, n_jobs, checkpoint = sys.argv[1], int(sys.argv[2]), sys.argv[3]
        try:
            run_monte_carlo(
                functools.partial(trial, folder), N_RUNS, n_jobs=n_jobs, progress=False,
                checkpoint=checkpoint,
            )
        except KeyboardInterrupt as stop:
            result = stop.result
            print(json.dumps({"indices": result.indices.tolist(), "message": str(stop),
                              "interrupted": result.interrupted,
                              "workers_left": workers_left()}), flush=True)
            raise
    """
).replace("N_RUNS", str(N_RUNS))


def _marks(folder: Path) -> set[int]:
    return {int(p.name[4:]) for p in folder.glob("done*")}


def _wait_for_marks(child: subprocess.Popen, folder: Path, count: int) -> set[int]:
    deadline = time.monotonic() + 180.0
    while len(_marks(folder)) < count:
        assert child.poll() is None, child.communicate()
        assert time.monotonic() < deadline, "the study did not start in time"
        time.sleep(0.05)
    return _marks(folder)


def _group_is_gone(group: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(group, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize(
    ("n_jobs", "to_group"),
    [(1, False), (1, True), (2, False), (2, True)],
    ids=["serial", "serial-ctrl-c", "parallel", "parallel-ctrl-c"],
)
def test_sigint_keeps_the_finished_runs_and_stops_promptly(tmp_path, n_jobs, to_group):
    script = tmp_path / "study.py"
    script.write_text(CHILD)
    marks, checkpoint = tmp_path / "marks", tmp_path / "partial.npz"
    marks.mkdir()
    environment = {**os.environ, "PYTHONPATH": str(REPOSITORY)}
    child = subprocess.Popen(
        [sys.executable, str(script), str(marks), str(n_jobs), str(checkpoint)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=environment,
        start_new_session=True,  # its own process group: a group SIGINT is a Ctrl-C
        # As from a shell: a test runner's worker (pytest-xdist) may ignore SIGINT, and an
        # ignored signal is inherited, so Python would install no KeyboardInterrupt handler.
        preexec_fn=_default_sigint,
    )
    try:
        seen = _wait_for_marks(child, marks, 6)
        sent = time.monotonic()
        (os.killpg if to_group else os.kill)(child.pid, signal.SIGINT)
        stdout, stderr = child.communicate(timeout=60)
        stopped_after = time.monotonic() - sent
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    assert child.returncode == -signal.SIGINT, stderr[-3000:]
    assert stopped_after < 10.0, f"took {stopped_after:.1f} s to stop"
    assert _group_is_gone(child.pid, 10.0), "worker processes outlived the interrupted study"
    report = json.loads(stdout.strip().splitlines()[-1])
    kept = set(report["indices"])
    assert report["interrupted"] and "interrupted after" in report["message"]
    assert report["workers_left"] == 0, "the workers kept running after the interrupt"
    assert 1 <= len(kept) < N_RUNS
    assert kept <= _marks(marks)  # only runs that really finished
    if n_jobs == 1:  # serially only the run in progress can be lost
        assert len(kept) >= len(seen) - 1
    saved = MonteCarloResult.load(checkpoint)
    assert saved.interrupted and saved.n_runs == N_RUNS
    np.testing.assert_array_equal(saved.indices, report["indices"])
    np.testing.assert_array_equal(saved.stack("index"), saved.indices)
    assert "KeyboardInterrupt: Monte Carlo study interrupted" in stderr


def _interrupting_trial(rng: np.random.Generator, index: int) -> dict[str, float]:
    if index == 3:
        raise KeyboardInterrupt
    return {"value": float(rng.standard_normal())}


def test_an_interrupt_in_this_process_attaches_the_finished_runs(tmp_path):
    checkpoint = tmp_path / "partial.npz"
    with pytest.raises(KeyboardInterrupt) as caught:
        run_monte_carlo(_interrupting_trial, 10, n_jobs=1, progress=False, checkpoint=checkpoint)
    result = caught.value.result
    assert type(caught.value) is KeyboardInterrupt  # an uncaught one ends with SIGINT status
    assert result.interrupted and result.indices.tolist() == [0, 1, 2]
    complete = run_monte_carlo(_interrupting_trial, 3, n_jobs=1, progress=False)
    np.testing.assert_array_equal(result.stack("value"), complete.stack("value"))
    assert MonteCarloResult.load(checkpoint).indices.tolist() == [0, 1, 2]
    assert "3 of 10 runs" in str(caught.value) and "partial.npz" in str(caught.value)
