"""``casadi-oed demo`` with flags it cannot use: a usage error naming the flag, nothing run.

Each case runs the command in-process through ``main(argv)`` with the demo itself
replaced by a recorder (a case that slipped through would otherwise run the whole
chain): the exit status is 2, stderr has argparse's ``usage:`` line and names the
flag, there is no traceback, and the demo was not started.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from casadi_oed.demo import registry
from casadi_oed.demo.cli import main

REPOSITORY = Path(__file__).resolve().parents[3]


def _recorder(calls: list[dict[str, Any]]) -> Callable[..., dict[str, Any]]:
    """Stands in for ``run_demo``: records the call and does what it does before a step."""

    def run_demo(
        output: Any, *, n_samples: int, seed: int, steps: Any, progress: Any, quick: bool = False
    ) -> dict:
        calls.append(
            {"output": output, "n_samples": n_samples, "seed": seed, "steps": steps, "quick": quick}
        )
        registry._plan(registry.available_steps(), steps)
        Path(output).mkdir(parents=True, exist_ok=True)
        np.random.default_rng(seed)
        return {"steps": {}, "failed_steps": []}

    return run_demo


@pytest.fixture()
def cli(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture):
    """Run ``casadi-oed demo`` in-process; returns (status, stderr, calls of the demo)."""
    calls: list[dict[str, Any]] = []
    monkeypatch.setattr(registry, "run_demo", _recorder(calls))
    (tmp_path / "a_file").write_text("not a folder")

    def run(arguments: list[str]) -> SimpleNamespace:
        try:
            status = main(arguments)
        except SystemExit as stop:
            status = stop.code
        captured = capsys.readouterr()
        return SimpleNamespace(status=status, err=captured.err, out=captured.out, calls=calls)

    return SimpleNamespace(run=run, folder=tmp_path)


def _demo(*flags: str) -> Callable[[Path], list[str]]:
    """Arguments of ``demo`` with ``flags``, writing into a fresh folder unless they say."""

    def arguments(folder: Path) -> list[str]:
        output = [] if "--output" in flags else ["--output", str(folder / "out")]
        return ["demo", *output, *flags]

    return arguments


def _output(relative: str) -> Callable[[Path], list[str]]:
    return lambda folder: ["demo", "--output", str(folder / relative)]


CASES = [
    ("seed-negative", _demo("--seed", "-1"), ["--seed", "-1", ">= 0"]),
    ("seed-text", _demo("--seed", "abc"), ["--seed", "abc"]),
    ("seed-fraction", _demo("--seed", "1.5"), ["--seed", "1.5"]),
    ("seed-missing-value", _demo("--seed"), ["--seed"]),
    ("samples-too-few", _demo("--samples", "10"), ["--samples", ">= 100", "10"]),
    ("samples-negative", _demo("--samples", "-5"), ["--samples", "-5"]),
    ("samples-text", _demo("--samples", "many"), ["--samples", "many"]),
    ("samples-exponent", _demo("--samples", "2e3"), ["--samples", "2e3"]),
    ("steps-only-a-comma", _demo("--steps", ","), ["--steps", "nothing was run", "identification"]),
    ("steps-empty", _demo("--steps", ""), ["--steps", "nothing was run"]),
    ("steps-misspelt", _demo("--steps", "identifcation"), ["--steps", "'identification'"]),
    ("steps-one-unknown", _demo("--steps", "experiment,typo"), ["--steps", "typo", "available"]),
    ("steps-missing-value", _demo("--steps"), ["--steps"]),
    ("output-onto-a-file", _output("a_file"), ["--output", "a_file", "is a file"]),
    ("output-under-a-file", _output("a_file/out"), ["--output", "a_file", "is a file"]),
    ("output-deep-under-a-file", _output("a_file/a/b"), ["--output", "a_file", "is a file"]),
    (
        "output-unwritable",
        lambda folder: ["demo", "--output", "/sys/casadi-oed-demo"],
        ["--output", "/sys/casadi-oed-demo", "cannot be written"],
    ),
    ("output-empty", _demo("--output", ""), ["--output", "empty"]),
    ("output-missing-value", _demo("--output"), ["--output"]),
    ("flag-misspelt", _demo("--sed", "3"), ["--sed"]),
    ("list-given-a-value", _demo("--list", "yes"), ["yes"]),
    ("quiet-given-a-value", _demo("--quiet=no"), ["--quiet"]),
    ("command-misspelt", lambda folder: ["dmeo"], ["dmeo", "demo"]),
    ("command-missing", lambda folder: [], ["command"]),
]


@pytest.mark.parametrize(("arguments", "words"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_flag_it_cannot_use_is_a_usage_error_naming_it(cli, arguments, words):
    result = cli.run(arguments(cli.folder))
    assert result.status == 2, result.err
    assert "usage: casadi-oed" in result.err
    assert "error:" in result.err and "Traceback" not in result.err
    for word in words:
        assert word in result.err, f"{word!r} not in {result.err!r}"
    assert result.calls == [], "the demo was started"
    assert not (cli.folder / "out").exists()


def test_there_are_enough_cases():
    assert len(CASES) >= 20


def test_valid_flags_reach_the_demo_and_leave_no_probe_file(cli):
    result = cli.run(
        _demo("--steps", "identification,", "--seed", "0", "--samples", "100")(cli.folder)
    )
    assert result.status == 0, result.err
    (call,) = result.calls
    assert call["steps"] == ["identification"] and call["seed"] == 0
    assert call["n_samples"] == 100 and call["quick"] is False
    assert list((cli.folder / "out").iterdir()) == []


def test_usage_errors_of_the_installed_command_have_no_traceback(tmp_path):
    environment = {**os.environ, "PYTHONPATH": str(REPOSITORY)}
    for flags, word in ((["--seed", "-1"], "--seed"), (["--steps", ","], "--steps")):
        command = [sys.executable, "-m", "casadi_oed", "demo", "--output", str(tmp_path), *flags]
        result = subprocess.run(command, capture_output=True, text=True, env=environment)
        assert result.returncode == 2, result.stderr
        assert word in result.stderr and "Traceback" not in result.stderr
        assert not (tmp_path / "report.json").exists()


def test_ctrl_c_during_the_demo_ends_with_status_130_and_no_traceback(cli, monkeypatch):
    def interrupted(*arguments: Any, **options: Any) -> dict:
        raise KeyboardInterrupt

    monkeypatch.setattr(registry, "run_demo", interrupted)
    result = cli.run(_demo("--steps", "experiment")(cli.folder))
    assert result.status == 130
    assert "interrupted" in result.err and "Traceback" not in result.err
