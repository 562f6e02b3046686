"""Run an example script in a fresh process, without paying the imports every time.

Each example runs as ``python examples/NAME.py FOLDER`` would: in a process of
its own, ``__name__ == "__main__"``, ``sys.argv`` and ``sys.path[0]`` as the
interpreter sets them, its output and exit code kept. The process is forked
from a multiprocessing *forkserver* that has imported numpy, CasADi, cvxpy,
python-control, matplotlib and the packages once: importing them took about
3.5 s of every example's run (the 18 examples' tests took 226 s before, 197 s after).
The server itself is single-threaded (one BLAS thread, nothing else started),
so forking it is safe; each example still starts from the state a fresh
import leaves, nothing of another example or of the test process.
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import runpy
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

#: Imported by the server once, before it forks the first example.
PRELOAD = [
    "numpy",
    "scipy.signal",
    "casadi",
    "cvxpy",
    "control",
    "matplotlib.pyplot",
    "casadi_oed",
    "mpc",
    "crystallization",
    "inkjet",
]


@dataclass(frozen=True)
class Finished:
    """What the example's process left: its exit code and its two streams."""

    returncode: int | None
    stdout: str
    stderr: str


def _context() -> multiprocessing.context.BaseContext:
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(PRELOAD)
    return context


def _main(script: str, folder: str, stdout: str, stderr: str) -> None:
    """The example's process: the streams to files, then the script as __main__."""
    for path, descriptor in ((stdout, 1), (stderr, 2)):
        with open(path, "w") as handle:
            os.dup2(handle.fileno(), descriptor)
    sys.argv = [script, folder]
    sys.path.insert(0, str(Path(script).parent))
    code = 0
    try:
        runpy.run_path(script, run_name="__main__")
    except SystemExit as stop:
        code = _exit_code(stop.code)
    except BaseException:
        traceback.print_exc()
        code = 1
    _stop_idle_workers()
    # Leave as an interpreter does (exit handlers, then exit), not as a multiprocessing
    # child, which would wait for every child process it has.
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _stop_idle_workers() -> None:
    """Stop joblib's reusable worker pool if the example started one.

    Its idle workers live for 300 s; a plain interpreter leaves without waiting for
    them, but loky's exit handler in a forked process joined them (the reactor
    example took 314 s instead of 92)."""
    reusable = sys.modules.get("joblib.externals.loky.reusable_executor")
    executor = getattr(reusable, "_executor", None)
    if executor is not None:
        executor.shutdown(wait=True, kill_workers=True)


def _exit_code(code: object) -> int:
    """The exit status ``sys.exit(code)`` gives an interpreter."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr)
    return 1


def run_example(script: Path, folder: Path, timeout: float) -> Finished:
    """Run ``script`` with ``folder`` as its argument, as a fresh interpreter would."""
    os.environ["MPLBACKEND"] = "Agg"  # the server inherits it when it starts
    streams = folder / ".example-stdout", folder / ".example-stderr"
    process = _context().Process(
        target=_main, args=(str(script), str(folder), *(str(s) for s in streams))
    )
    process.start()
    process.join(timeout)
    if process.is_alive():
        process.kill()
        process.join()
    texts = [s.read_text() if s.exists() else "" for s in streams]
    for stream in streams:
        stream.unlink(missing_ok=True)
    return Finished(process.exitcode, *texts)
