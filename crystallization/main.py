"""The crystallisation study of Bombois (2013) §9.5: the driver of :mod:`crystallization.study`.

``python -m crystallization.main --output DIR [--seed S]`` runs the whole
study (:func:`crystallization.study.run_steps`) and writes its figures and
``crystallization_report.json``: batch-to-batch learning against ILC, the
crystalliser under :class:`mpc.MPC` with the nominal, the learned and (full
run only) the information-constrained kinetics, and (full run only) the
designed excitations of the C6b kinetics.

``demo_step(run)`` is the reduced run of ``casadi-oed demo`` (learning, ILC
and NMPC without the information constraint, four ILC batches); its summary
states every criterion, pass or FAIL, and after them the numbers without a
target as "reported".
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from casadi_oed.demo import DemoStep
from casadi_oed.files import save_report
from casadi_oed.nonlinear.arguments import as_output_folder
from casadi_oed.plotting import save_figure

from .plots import (
    plot_closed_loop_batch,
    plot_ellipsoids,
    plot_excitation,
    plot_ilc,
    plot_multilevel,
    plot_objective,
    plot_trajectories,
)
from .study import CrystallizationStudy, run_steps

__all__ = [
    "CRYSTALLIZATION_STEP",
    "demo_step",
    "main",
    "run_study",
    "write_figures",
]


def write_figures(study: CrystallizationStudy, output: Path) -> list[str]:
    """The study's figures into ``output``; returns their file names."""
    learning, ilc, plant = study.batches.learning, study.batches.ilc, study.case.plant
    figures = [
        save_figure(
            plot_trajectories(learning, plant), output / "crystallization_trajectories.png"
        ),
        save_figure(plot_objective(learning, ilc), output / "crystallization_objective.png"),
        save_figure(plot_ellipsoids(learning), output / "crystallization_ellipsoids.png"),
        save_figure(plot_ilc(ilc, plant), output / "crystallization_ilc.png"),
        save_figure(
            plot_closed_loop_batch(study.closed_loop.runs),
            output / "crystallization_closed_loop.png",
        ),
    ]
    excitation = study.excitation
    if excitation is not None:
        figures.append(
            save_figure(
                plot_excitation(excitation.study, excitation.recipe),
                output / "crystallization_excitation.png",
            )
        )
        figures.append(
            save_figure(
                plot_multilevel(
                    excitation.multilevel, excitation.comparison, excitation.parameter_names
                ),
                output / "crystallization_multilevel.png",
            )
        )
    return figures


def run_study(
    output: Path,
    rng: np.random.Generator,
    *,
    n_batches: int = 5,
    ilc_batches: int = 5,
    full: bool = True,
) -> dict[str, Any]:
    """The study; writes the figures into ``output`` and returns the report (see the module).

    ``output`` is checked (and made) before the study runs, so that a path that
    cannot hold the figures does not cost the minutes of the study.
    """
    output = as_output_folder(output)
    output.mkdir(parents=True, exist_ok=True)
    study = run_steps(rng, n_batches=n_batches, ilc_batches=ilc_batches, full=full)
    return study.report(write_figures(study, output))


def demo_step(run: Any) -> dict[str, Any]:
    """Reduced study for ``casadi-oed demo``: 5 learning batches, 4 ILC batches, plain NMPC."""
    return run_study(
        Path(run.output), run.step_rng("crystallization"), n_batches=5, ilc_batches=4, full=False
    )


CRYSTALLIZATION_STEP = DemoStep(
    "crystallization",
    demo_step,
    "crystalliser (Bombois (2013) §9.5): batch-to-batch learning vs ILC on a mis-specified "
    "plant, NMPC",
    order=60,
)


def main(argv: list[str] | None = None) -> int:
    """``python -m crystallization.main --output DIR [--seed S]``: the full study."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--output", type=Path, required=True)
    parser.add_argument("--seed", type=int, default=0)
    arguments = parser.parse_args(argv)
    result = run_study(arguments.output, np.random.default_rng(arguments.seed), full=True)
    save_report(result, arguments.output / "crystallization_report.json")
    print(result["table_text"])
    print(result["summary"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
