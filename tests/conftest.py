"""Shared test configuration: headless plotting, one BLAS thread per worker, the main job run
once for the session, and the tests that share a fixture kept on one worker."""

import contextlib
import io
import json
import os
from pathlib import Path
from types import SimpleNamespace

import matplotlib
import pytest
from threadpoolctl import threadpool_limits

matplotlib.use("Agg")

# The pytest-xdist workers share the machine's cores (one worker per core): one BLAS
# thread each, in this process and in the examples, builds and Monte Carlo workers it
# starts. Several BLAS threads per worker contend for the cores, and the many small
# matrix products of the tests then run several times slower.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")
BLAS_LIMIT = threadpool_limits(limits=1, user_api="blas")

#: The main job as the tests run it: ``casadi-oed demo --samples 1500 --seed 3 --quick``.
MAIN_JOB_ARGUMENTS = ("--samples", "1500", "--seed", "3", "--quick")


@pytest.fixture(scope="session")
def main_job(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """One run of ``casadi-oed demo`` through its CLI, shared by the tests that check it.

    The whole chain runs once per session (the demo, CLI and ``mpc`` step tests
    read its report, files and printed output) at the reduced size of ``--quick``
    (the ``mpc`` window N = 3000, see :mod:`mpc.demo`) and N = 1500 identification
    samples.

    Returns
    -------
    types.SimpleNamespace
        ``status`` (the exit status), ``output`` (the folder), ``report`` (the
        parsed ``report.json``), ``out`` and ``err`` (what the CLI printed).
    """
    from casadi_oed.demo.cli import main

    output = tmp_path_factory.mktemp("main_job")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(["demo", "--output", str(output), *MAIN_JOB_ARGUMENTS])
    report = json.loads((output / "report.json").read_text())
    return SimpleNamespace(
        status=status, output=output, report=report, out=out.getvalue(), err=err.getvalue()
    )


#: Test files whose tests are independent and long: spread over the workers one by one.
SPREAD_FILES = ("test_examples.py",)
#: Seconds each work unit (an xdist group, or an ungrouped test) took in a recorded run:
#: the order in which the workers are given them. Refresh with
#: ``CASADI_OED_RECORD_DURATIONS=tests/durations.json python -m pytest``.
DURATIONS_FILE = Path(__file__).with_name("durations.json")
#: Seconds assumed for a work unit the file does not know (a new test).
UNKNOWN_DURATION = 1.0


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Keep the tests that share a fixture on one pytest-xdist worker, longest units first.

    With ``--dist loadgroup`` a group runs on a single worker. The tests that
    read the shared main job form one group, so the session fixture (the whole
    demo) runs once, not once per worker; the other tests are grouped by file,
    so that a module-scoped fixture (a reference closed loop, a Monte Carlo
    study several tests read) is also computed once — split over two workers,
    each computed its own copy. The examples are units of their own.

    The workers take the units in collection order (``--no-loadscope-reorder``:
    xdist's own order, by number of tests, started the longest example and the
    main job after 400 s of a 615 s run and left one worker idle for the last
    40 s). The units are put longest first by their recorded durations, the
    longest-processing-time rule.
    """
    durations = _recorded_durations()
    expected = {}
    for item in items:
        unit = _unit(item)
        item.add_marker(pytest.mark.xdist_group(unit))
        expected[id(item)] = durations.get(unit, UNKNOWN_DURATION)
    items.sort(key=lambda item: -expected[id(item)])  # stable: collection order within a unit


def _unit(item: pytest.Item) -> str:
    """The work unit of a test: its xdist group, or the test itself."""
    if "main_job" in getattr(item, "fixturenames", ()):
        return "main_job"
    if item.path.name in SPREAD_FILES:
        return item.nodeid
    return item.nodeid.split("::")[0]


def _recorded_durations() -> dict[str, float]:
    if not DURATIONS_FILE.is_file():
        return {}
    return {str(k): float(v) for k, v in json.loads(DURATIONS_FILE.read_text()).items()}


_MEASURED: dict[str, float] = {}


def pytest_runtest_setup(item: pytest.Item) -> None:
    # Reports carry their user properties to the controlling process, not their items.
    item.user_properties.append(("work_unit", _unit(item)))


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    unit = dict(report.user_properties).get("work_unit")
    if unit is not None:
        _MEASURED[unit] = _MEASURED.get(unit, 0.0) + report.duration


def pytest_sessionfinish(session: pytest.Session) -> None:
    target = os.environ.get("CASADI_OED_RECORD_DURATIONS")
    if target and _MEASURED and not hasattr(session.config, "workerinput"):
        ordered = dict(sorted(_MEASURED.items(), key=lambda pair: -pair[1]))
        rounded = {unit: round(seconds, 1) for unit, seconds in ordered.items()}
        Path(target).write_text(json.dumps(rounded, indent=1) + "\n")
