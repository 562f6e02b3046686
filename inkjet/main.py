"""Chapter 10 of Bombois (2013) on the simulated printhead: the driver of :mod:`inkjet.study`.

``demo_step(run)`` is the reduced run for ``casadi-oed demo`` (DoD sweep at
20, 30, 40, 60 kHz, a 3 × 3 grid of D_DoD); ``python -m inkjet.main --output DIR``
runs the full sweep (20–70 kHz in 10 kHz steps, 4 × 4 grid). Both write the
figures and print one line that states every criterion as pass or FAIL with its
numbers, then the owner's like-for-like check (spread divided by the lone-drop
speed) as a measurement: the pulse bounds do not let the robust pulse jet its
lone drop as fast as the standard one (:data:`inkjet.study.LIKE_FOR_LIKE_V_Q`).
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

from .identification import simulate_model
from .plots import (
    plot_bode,
    plot_dod_curves,
    plot_paint,
    plot_placement,
    plot_pulses,
    plot_reference,
)
from .pulse import STANDARD_PULSE, pulse_signal
from .simulator import SAMPLING_TIME_US
from .study import DEMO_DOD_FREQUENCIES, DEMO_GRID, InkjetChapter, run_steps

__all__ = [
    "FULL_DOD_FREQUENCIES",
    "FULL_GRID",
    "INKJET_STEP",
    "demo_step",
    "main",
    "run_chapter",
    "write_figures",
]

FULL_DOD_FREQUENCIES = (20.0, 30.0, 40.0, 50.0, 60.0, 70.0)
"""DoD frequencies [kHz] of the full run."""

FULL_GRID = (4, 4)
"""Frequency × damping points of D_DoD in the full run's robust design."""


def write_figures(chapter: InkjetChapter, output: Path) -> list[str]:
    """The chapter's figures (paint, y_ref, DoD curves, pulses, Bode, bitmap) into ``output``."""
    identification, designs = chapter.identification, chapter.designs
    evaluation, jetting = chapter.evaluation, designs.jetting
    time = SAMPLING_TIME_US * np.arange(designs.reference.size)
    paint = chapter.heads.one.simulate(pulse_signal(STANDARD_PULSE, time)).y[0]
    b, f = identification.nominal
    on_model = {
        name: simulate_model(b, f, pulse_signal(zeta, time))
        for name, zeta in evaluation.pulses.items()
    }
    bode = [
        (f"G_d {m.dod_frequency:g} kHz", *_polynomials(m.direct)) for m in identification.models
    ]
    reference = plot_reference(
        time, on_model["standard"], designs.reference, jetting, {"robust": on_model["robust"]}
    )
    return [
        save_figure(plot_paint(time, paint, jetting), output / "inkjet_paint.png"),
        save_figure(reference, output / "inkjet_reference.png"),
        save_figure(plot_dod_curves(evaluation.curves), output / "inkjet_dod_curves.png"),
        save_figure(plot_pulses(evaluation.pulses), output / "inkjet_pulses.png"),
        save_figure(plot_bode([*bode, ("G_c", *identification.cross)]), output / "inkjet_bode.png"),
        save_figure(plot_placement(evaluation.placements), output / "inkjet_bitmap.png"),
    ]


def _polynomials(estimate: Any) -> tuple[np.ndarray, np.ndarray]:
    polynomials = estimate.structure.polynomials(estimate.theta)
    return polynomials["b"], polynomials["f"]


def run_chapter(
    output: Path,
    rng: np.random.Generator,
    dod_frequencies: list[float],
    grid: tuple[int, int],
) -> dict[str, Any]:
    """The whole chain (:func:`inkjet.study.run_steps`), its figures, its report.

    ``output`` is checked (and made) before the chain runs.
    """
    output = as_output_folder(output)
    output.mkdir(parents=True, exist_ok=True)
    chapter = run_steps(rng, dod_frequencies, tuple(grid))
    return chapter.report(write_figures(chapter, output))


def demo_step(run: Any) -> dict[str, Any]:
    """Reduced chapter 10 run for ``casadi-oed demo`` (4 DoD frequencies, 3 × 3 grid)."""
    return run_chapter(
        Path(run.output), run.step_rng("inkjet"), list(DEMO_DOD_FREQUENCIES), DEMO_GRID
    )


INKJET_STEP = DemoStep(
    "inkjet",
    demo_step,
    "printhead (Bombois (2013) ch. 10): G_d/G_c identified over DoD, robust vs standard pulse",
    order=70,
)


def main(argv: list[str] | None = None) -> int:
    """``python -m inkjet.main --output DIR [--seed S]``: the full reproduction."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--output", type=Path, required=True)
    parser.add_argument("--seed", type=int, default=0)
    arguments = parser.parse_args(argv)
    result = run_chapter(
        arguments.output,
        np.random.default_rng(arguments.seed),
        list(FULL_DOD_FREQUENCIES),
        FULL_GRID,
    )
    save_report(result, arguments.output / "inkjet_report.json")
    print(result["summary"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
