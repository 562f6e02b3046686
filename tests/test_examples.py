"""The example scripts run headless and pass their own self-checks."""

from pathlib import Path

import pytest

from tests.example_runner import run_example

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.py"))


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_and_writes_figures(script, tmp_path):
    # A process of its own, as `python examples/NAME.py FOLDER` (tests/example_runner.py).
    result = run_example(script, tmp_path, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert any(tmp_path.glob("*.png"))
    # A failed validation is stated loudly and never followed by "passed".
    if "FAILED" in result.stdout:
        assert "passed" not in result.stdout.split("FAILED", 1)[1], result.stdout[-2000:]


def test_there_are_examples():
    assert len(EXAMPLES) >= 2


def test_an_example_runs_in_a_fresh_process_and_its_failure_is_seen(tmp_path):
    # The runner must report what a fresh interpreter would: __main__, argv, the
    # exit code and the traceback of an uncaught exception, and no state of the
    # process that ran the example before.
    script = tmp_path / "probe.py"
    script.write_text(
        "import sys\n"
        "import casadi_oed\n"
        "assert __name__ == '__main__'\n"
        "print('argv', sys.argv[1], 'marker', getattr(casadi_oed, '_probe_marker', None))\n"
        "casadi_oed._probe_marker = 'set'\n"
        "if len(sys.argv) > 1 and sys.argv[1].endswith('fail'):\n"
        "    raise RuntimeError('probe failed')\n"
        "sys.exit(3)\n"
    )
    first = run_example(script, tmp_path, timeout=60)
    assert first.returncode == 3
    assert f"argv {tmp_path} marker None" in first.stdout
    again = run_example(script, tmp_path, timeout=60)
    assert again.returncode == 3 and "marker None" in again.stdout
    failing = tmp_path / "fail"
    failing.mkdir()
    broken = run_example(script, failing, timeout=60)
    assert broken.returncode == 1 and "RuntimeError: probe failed" in broken.stderr
