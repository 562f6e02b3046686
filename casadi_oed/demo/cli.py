"""Command line: ``casadi-oed demo`` runs the whole chain on the Landau benchmark.

``python -m casadi_oed demo`` is the same command (:mod:`casadi_oed.__main__`).

``casadi-oed demo --list`` shows the registered steps (``casadi_oed``'s own and
those other packages add through the ``casadi_oed.demo_steps`` entry points);
``--steps a,b`` runs a subset (with the steps they need).

A flag given a value it cannot use (a negative seed, an output path under a file,
a folder that cannot be written, a step that does not exist) is a usage error:
the usage line and a message naming the flag on stderr, exit status 2, nothing
run, no traceback.
"""

from __future__ import annotations

import argparse
import difflib
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from .. import __version__

__all__ = ["main"]


def _step_names(text: str) -> list[str]:
    return [name.strip() for name in text.split(",") if name.strip()]


def _folder(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder, got an empty path")
    return Path(text)


def _parsers() -> tuple[argparse.ArgumentParser, argparse.ArgumentParser]:
    """The ``casadi-oed`` parser and its ``demo`` subparser."""
    parser = argparse.ArgumentParser(
        prog="casadi-oed",
        description="Identification for control and least costly experiment design.",
    )
    parser.add_argument("--version", action="version", version=f"casadi-oed {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    demo = commands.add_parser(
        "demo",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        help="the whole chain on the Landau benchmark, with plots and a JSON report",
        description=(
            "Closed-loop identification of the Landau benchmark with its uncertainty, "
            "validation of a controller designed from the model, least costly experiment "
            "design, and the steps other installed packages register (mpc, ...). Writes "
            "PNG figures and report.json into --output."
        ),
    )
    demo.add_argument(
        "--output",
        type=_folder,
        default=Path("demo-output"),
        help="folder for PNGs and report.json",
    )
    demo.add_argument("--samples", type=int, default=2000, help="experiment length N")
    demo.add_argument("--seed", type=int, default=0, help="seed of every random draw")
    demo.add_argument(
        "--steps",
        type=_step_names,
        default=None,
        help="comma-separated steps to run (default all; required steps are added)",
    )
    demo.add_argument(
        "--quick",
        action="store_true",
        help="reduced sizes for a fast check of the whole chain (mpc window N = 3000)",
    )
    demo.add_argument("--list", action="store_true", help="list the demo steps and exit")
    demo.add_argument(
        "--quiet", action="store_true", help="no progress lines on stderr (the summary stays)"
    )
    return parser, demo


def _progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _suggest(name: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _steps_problem(wanted: list[str] | None, steps: Sequence[str]) -> str | None:
    if wanted is None:
        return None
    if not wanted:
        return (
            f"--steps names no step, so nothing was run; give comma-separated names from: "
            f"{', '.join(steps)}"
        )
    unknown = [name for name in wanted if name not in steps]
    if unknown:
        hints = "".join(_suggest(name, steps) for name in unknown[:1])
        return (
            f"--steps: unknown step(s) {', '.join(unknown)}{hints}; available: {', '.join(steps)}"
        )
    return None


def _output_problem(output: Path) -> str | None:
    """Why ``output`` cannot be the demo's folder, found before any step runs."""
    if output.exists() and not output.is_dir():
        return f"--output {str(output)!r} is a file, not a folder"
    blocker = next((p for p in output.parents if p.exists() and not p.is_dir()), None)
    if blocker is not None:
        return f"--output {str(output)!r}: {str(blocker)!r} is a file, not a folder"
    try:
        output.mkdir(parents=True, exist_ok=True)
        descriptor, probe = tempfile.mkstemp(dir=output, prefix=".casadi-oed-", suffix=".tmp")
        os.close(descriptor)
        os.unlink(probe)
    except OSError as error:
        return f"--output {str(output)!r} cannot be written: {error.strerror or error}"
    return None


def _usage_problem(arguments: argparse.Namespace, steps: Sequence[str]) -> str | None:
    """The first flag of ``arguments`` whose value the demo cannot use, as a message."""
    if arguments.samples < 100:
        return f"--samples must be >= 100, got {arguments.samples}"
    if arguments.seed < 0:
        return f"--seed must be >= 0 (a numpy seed), got {arguments.seed}"
    return _steps_problem(arguments.steps, steps) or _output_problem(arguments.output)


def _usage_error(parser: argparse.ArgumentParser, message: str) -> int:
    """Report a usage error as argparse does (usage line, then ``prog: error: ...``)."""
    parser.print_usage(sys.stderr)
    print(f"{parser.prog}: error: {message}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``casadi-oed`` console script; returns the exit status.

    Values argparse itself refuses (a missing command, ``--seed abc``) end in
    :class:`SystemExit` with status 2, as ``--help`` and ``--version`` end in
    status 0; values the demo cannot use return 2; failed steps return 1; an
    interrupt (Ctrl-C) returns 130.
    """
    parser, demo = _parsers()
    arguments = parser.parse_args(argv)
    if arguments.command != "demo":
        return 0
    from .registry import available_steps, run_demo

    steps = available_steps()
    if arguments.list:
        for name, step in steps.items():
            needs = f" (needs {', '.join(step.requires)})" if step.requires else ""
            print(f"{name:16s} {step.description}{needs}")
        return 0
    problem = _usage_problem(arguments, list(steps))
    if problem is not None:
        return _usage_error(demo, problem)
    try:
        report = run_demo(
            arguments.output,
            n_samples=arguments.samples,
            seed=arguments.seed,
            steps=arguments.steps,
            progress=None if arguments.quiet else _progress,
            quick=arguments.quick,
        )
    except KeyboardInterrupt:
        print("casadi-oed demo: interrupted; the steps that finished left their figures in "
              f"{arguments.output}", file=sys.stderr)  # fmt: skip
        return 130
    print(f"casadi-oed demo: report and figures written to {arguments.output.resolve()}")
    for step in report["steps"]:
        print(f"  {step}: {report['steps'][step]['summary']}")
    if report["failed_steps"]:
        print(f"casadi-oed demo: failed steps: {', '.join(report['failed_steps'])}",
              file=sys.stderr)  # fmt: skip
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
