"""The steps of ``casadi-oed demo``, how they are found, and the run they share.

A step is a :class:`DemoStep`: a name, a function of the :class:`DemoRun`, the
steps it needs first and a place in the order. ``casadi_oed``'s own steps (the
Landau chain) are listed here; packages built on ``casadi_oed`` — ``mpc``,
``crystallization``, ``inkjet`` — add theirs through the entry-point group
``casadi_oed.demo_steps`` (their ``pyproject.toml`` entry names a
:class:`DemoStep` object), so that ``casadi_oed`` never imports them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ..checks import as_flag
from ..errors import InputError, InputTypeError, OEDError
from ..files import save_report
from .identification import EXPERIMENT, IDENTIFICATION
from .lifetime import LIFETIME
from .run import DemoRun, DemoStep
from .validation_design import DESIGN, VALIDATION

__all__ = ["ENTRY_POINT_GROUP", "available_steps", "run_demo"]

#: Entry-point group through which other packages register demo steps.
ENTRY_POINT_GROUP = "casadi_oed.demo_steps"


def available_steps() -> dict[str, DemoStep]:
    """Every registered step by name, in run order (built-in and entry points)."""
    steps = {step.name: step for step in (EXPERIMENT, IDENTIFICATION, VALIDATION, DESIGN, LIFETIME)}
    for entry in metadata.entry_points(group=ENTRY_POINT_GROUP):
        step = entry.load()
        if not isinstance(step, DemoStep):
            raise InputTypeError(
                f"entry point {entry.name!r} of {ENTRY_POINT_GROUP!r} ({entry.value}) must be "
                f"a casadi_oed.demo.DemoStep, got {type(step).__name__}"
            )
        steps.setdefault(step.name, step)
    return dict(sorted(steps.items(), key=lambda item: (item[1].order, item[0])))


def _plan(steps: dict[str, DemoStep], wanted: Sequence[str] | None) -> list[str]:
    if wanted is None:
        return list(steps)
    unknown = [name for name in wanted if name not in steps]
    if unknown:
        raise InputError(f"steps {unknown} are not demo steps; available: {', '.join(steps)}")
    chosen: set[str] = set()

    def add(name: str) -> None:
        if name not in chosen:
            chosen.add(name)
            for requirement in steps[name].requires:
                add(requirement)

    for name in wanted:
        add(name)
    return [name for name in steps if name in chosen]


def run_demo(
    output: str | Path,
    *,
    n_samples: int = 2000,
    seed: int = 0,
    steps: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
    quick: bool = False,
) -> dict[str, Any]:
    """Run the demo steps and write their figures and ``report.json`` into ``output``.

    Parameters
    ----------
    output : str or Path
        Folder (created if needed). Existing files of the same names are replaced;
        nothing else in it is touched.
    n_samples : int
        Length N of the Landau identification experiment.
    seed : int
        Seed of every random draw, so a run is reproducible.
    steps : sequence of str, optional
        Names of the steps to run (default all, see :func:`available_steps`);
        the steps they require are added.
    progress : callable, optional
        Called with a line of text before each step (the CLI prints it).
    quick : bool
        Reduced sizes for a fast check (:attr:`DemoRun.quick`; ``--quick`` of the
        CLI): the ``mpc`` step identifies over N = 3000 samples instead of 4000.
        The report records it under ``"quick"``.

    Returns
    -------
    dict
        The report (also written to ``output/report.json``). A step that raises
        a :class:`~casadi_oed.errors.OEDError` (a solver that does not converge,
        data that cannot be used) is reported as failed, with the error, in its
        summary and in ``report["failed_steps"]``; the steps that need it are
        skipped, the others still run.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 100:
        raise InputError(f"n_samples must be an integer >= 100, got {n_samples!r}")
    quick = as_flag(quick, "quick")
    registry = available_steps()
    plan = _plan(registry, steps)
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    run = DemoRun(output, seed, n_samples, np.random.default_rng(seed), quick=quick)
    failed: list[str] = []
    for index, name in enumerate(plan, start=1):
        missing = [need for need in registry[name].requires if need in failed]
        if missing:
            failed.append(name)
            run.reports[name] = _failure(f"not run: it needs {', '.join(missing)}, which failed")
            continue
        if progress is not None:
            progress(f"[{index}/{len(plan)}] {name}: {registry[name].description}")
        try:
            run.reports[name] = registry[name].run(run)
        except OEDError as error:  # a solver or data failure: say so, run the others
            failed.append(name)
            run.reports[name] = _failure(f"{type(error).__name__}: {error}")
    report: dict[str, Any] = {
        "case": "C1 Landau flexible transmission",
        "seed": seed,
        "n_samples": n_samples,
        "quick": quick,
    }
    if run.estimate is not None:
        report["identified_structure"] = run.estimate.structure.to_dict()
    report["steps"] = run.reports
    report["failed_steps"] = failed
    save_report(report, output / "report.json")
    return report


def _failure(reason: str) -> dict[str, Any]:
    return {"summary": f"FAILED — {reason}", "failed": True, "files": []}
