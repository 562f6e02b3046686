"""Command line: ``casadi-oed demo`` runs the whole chain on the Landau benchmark.

``python -m casadi_oed demo`` is the same command (:mod:`casadi_oed.__main__`).

``casadi-oed demo --list`` shows the registered steps (``casadi_oed``'s own and
those other packages add through the ``casadi_oed.demo_steps`` entry points);
``--steps a,b`` runs a subset (with the steps they need).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .. import __version__

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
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
        "--output", type=Path, default=Path("demo-output"), help="folder for PNGs and report.json"
    )
    demo.add_argument("--samples", type=int, default=2000, help="experiment length N")
    demo.add_argument("--seed", type=int, default=0, help="seed of every random draw")
    demo.add_argument(
        "--steps",
        type=lambda text: [name.strip() for name in text.split(",") if name.strip()],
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
    return parser


def _progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``casadi-oed`` console script; returns the exit status."""
    arguments = _parser().parse_args(argv)
    if arguments.command == "demo":
        from .registry import available_steps, run_demo

        steps = available_steps()
        if arguments.list:
            for name, step in steps.items():
                needs = f" (needs {', '.join(step.requires)})" if step.requires else ""
                print(f"{name:16s} {step.description}{needs}")
            return 0
        unknown = [name for name in arguments.steps or () if name not in steps]
        if unknown:
            print(
                f"casadi-oed demo: unknown step(s) {', '.join(unknown)}; "
                f"available: {', '.join(steps)}",
                file=sys.stderr,
            )
            return 2
        if arguments.samples < 100:
            print(
                f"casadi-oed demo: --samples must be >= 100, got {arguments.samples}",
                file=sys.stderr,
            )
            return 2
        report = run_demo(
            arguments.output,
            n_samples=arguments.samples,
            seed=arguments.seed,
            steps=arguments.steps,
            progress=None if arguments.quiet else _progress,
            quick=arguments.quick,
        )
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
