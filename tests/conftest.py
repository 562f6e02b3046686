"""Shared test configuration: headless plotting, one BLAS thread per worker, the main job run
once for the session, and the tests that share a fixture kept on one worker."""

import contextlib
import io
import json
import os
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


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Keep the tests that share a fixture on one pytest-xdist worker.

    With ``--dist loadgroup`` a group runs on a single worker. The tests that
    read the shared main job form one group, so the session fixture (the whole
    demo) runs once, not once per worker; the other tests are grouped by file,
    so that a module-scoped fixture (a reference closed loop, a Monte Carlo
    study several tests read) is also computed once — split over two workers,
    each computed its own copy.
    """
    for item in items:
        if "main_job" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("main_job"))
        elif item.path.name not in SPREAD_FILES:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
    # xdist takes the largest groups first and, among groups of one size, the first
    # collected: the main job and the long single tests (the examples) come first.
    items.sort(key=_start_order)


def _start_order(item: pytest.Item) -> int:
    if "main_job" in getattr(item, "fixturenames", ()):
        return 0
    if item.get_closest_marker("slow") is not None or item.path.name in SPREAD_FILES:
        return 1
    return 2
