"""The crystallisation study's tables and JSON report parts (:mod:`crystallization.study`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .batches import LearningResult
from .closed_loop import ClosedLoopBatch
from .excitation import MultilevelComparison, MultilevelExcitation
from .ilc import ILCResult, tracking_error
from .informed import InformedStudy
from .plant import TruePlant

__all__ = [
    "format_table",
    "informed_report",
    "learning_table",
    "multilevel_report",
    "run_report",
]


def learning_table(
    learning: LearningResult, ilc: ILCResult, plant: TruePlant | None = None
) -> list[dict[str, Any]]:
    """Per batch: J on the plant, gap to J* and RMS(S − S_ref) for learning and ILC."""
    rows = []
    plant = plant or TruePlant()
    for index in range(max(len(learning.records), len(ilc.records))):
        row: dict[str, Any] = {"batch": index + 1}
        if index < len(learning.records):
            record = learning.records[index]
            row["learning_quality"] = record.achieved["quality"]
            row["learning_gap_percent"] = 100 * record.gap
            row["learning_tracking"] = tracking_error(plant, record.recipe.profile, ilc.reference)
            row["det_covariance"] = float(np.linalg.det(record.covariance))
        if index < len(ilc.records):
            record = ilc.records[index]
            row["ilc_quality"] = record.achieved["quality"]
            row["ilc_gap_percent"] = 100 * record.gap
            row["ilc_tracking"] = record.tracking_error
        rows.append(row)
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """The table of :func:`learning_table` as text, one batch a line."""
    lines = ["batch | learning J (gap %) | ILC J (gap %) | ILC RMS(S − S_ref)"]
    for row in rows:
        learning = (
            f"{row['learning_quality']:.2f} ({row['learning_gap_percent']:.2f})"
            if "learning_quality" in row
            else "—"
        )
        ilc = (
            f"{row['ilc_quality']:.2f} ({row['ilc_gap_percent']:.2f})"
            if "ilc_quality" in row
            else "—"
        )
        tracking = f"{row['ilc_tracking']:.2e}" if "ilc_tracking" in row else "—"
        lines.append(f"{row['batch']} | {learning} | {ilc} | {tracking}")
    return "\n".join(lines)


def run_report(run: ClosedLoopBatch) -> dict[str, Any]:
    """Tracking, bounds, solve time and information margin of one NMPC batch."""
    return {
        "tracking_error": run.tracking_error,
        "max_supersaturation": run.max_supersaturation,
        "max_cooling_rate": run.max_cooling_rate,
        "median_step_seconds": float(np.median(run.solve_times)),
        "failures": run.failures,
        "information_margin": run.margin,
    }


def informed_report(informed: InformedStudy | None) -> dict[str, Any] | None:
    """Reach, requirement multiples and variance ratios of the informed batch (or None)."""
    if informed is None:
        return None
    return {
        "old_requirement_reach": informed.old_reach,
        "growth_requirement_reach": informed.new_reach,
        "multiple_nominal": informed.multiple_nominal,
        "multiple_true": informed.multiple_true,
        "variance_ratios": informed.variance_ratios,
        "log_ratio_standard_error": informed.variance_standard_error,
    }


def multilevel_report(
    multilevel: MultilevelExcitation,
    comparison: MultilevelComparison,
    *,
    amplitude: float,
    runs: int,
) -> dict[str, Any]:
    """The multilevel design (levels recipe ± ``amplitude``) and its Monte Carlo covariances."""
    return {
        "amplitude": amplitude,
        "probabilities": multilevel.design.probabilities.tolist(),
        "offsets": multilevel.offsets.tolist(),
        "runs": runs,
        "failures": comparison.failures,
        "designed_covariance": comparison.designed_covariance.tolist(),
        "random_covariance": comparison.random_covariance.tolist(),
        "designed_prediction": comparison.designed_prediction.tolist(),
        "random_prediction": comparison.random_prediction.tolist(),
    }
