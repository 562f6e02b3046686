"""The example scripts run headless and pass their own self-checks."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.py"))


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_and_writes_figures(script, tmp_path):
    environment = dict(os.environ, MPLBACKEND="Agg")
    result = subprocess.run(
        [sys.executable, str(script), str(tmp_path)],
        capture_output=True,
        text=True,
        env=environment,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert any(tmp_path.glob("*.png"))
    # A failed validation is stated loudly and never followed by "passed".
    if "FAILED" in result.stdout:
        assert "passed" not in result.stdout.split("FAILED", 1)[1], result.stdout[-2000:]


def test_there_are_examples():
    assert len(EXAMPLES) >= 2
