"""The printhead study's JSON report (:mod:`inkjet.study`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .design import CONTINUATION_TAPERS_US

__all__ = ["chapter_report"]


def chapter_report(chapter: Any, summary: str, files: Sequence[str] = ()) -> dict[str, Any]:
    """The numbers of every step of an :class:`~inkjet.study.InkjetChapter`, and its verdicts.

    Parameters
    ----------
    chapter : InkjetChapter
    summary : str
        Its one-line summary.
    files : sequence of str
        The figures written.
    """
    identification, designs, evaluation = (
        chapter.identification,
        chapter.designs,
        chapter.evaluation,
    )
    robust, nominal = designs.robust, designs.nominal
    spreads, relative = evaluation.spreads, evaluation.relative_spreads
    checked = [c for c in chapter.criteria if c.passed is not None]
    return {
        "summary": summary,
        "dod_frequencies_khz": [m.dod_frequency for m in identification.models],
        "direct_fits_percent": identification.direct_fits,
        "cross_fits_percent": identification.cross_fits,
        "identified_resonances": [
            [m.resonance.frequency, m.resonance.damping] for m in identification.models
        ],
        "linearised_resonances": [[r.frequency, r.damping] for r in identification.linearised],
        "model_set": {
            "frequency_khz": list(identification.model_set.frequency_bounds),
            "damping": list(identification.model_set.damping_bounds),
        },
        "spreads_m_per_s": spreads,
        "lone_drop_speed_m_per_s": evaluation.lone_speeds,
        "relative_spreads": relative,
        "like_for_like_ratio": relative["standard"] / relative["robust"],
        "jetting_instant_us": designs.jetting,
        "reference_tapers_us": list(CONTINUATION_TAPERS_US),
        "quiet_channel_spreads_m_per_s": evaluation.quiet,
        "neighbour_speed_change_m_per_s": evaluation.crosstalk,
        "spread_ratio": spreads["standard"] / spreads["robust"],
        "worst_case": {"robust": robust.worst_case, "nominal": designs.nominal_worst_case},
        "delay_us": {"robust": robust.delay, "nominal": nominal.delay},
        "robust_zeta": robust.zeta.tolist(),
        "nominal_zeta": nominal.zeta.tolist(),
        "perturbed_heads": evaluation.perturbations,
        "placement_rms_um": {k: v["rms_um"].tolist() for k, v in evaluation.placements.items()},
        "files": list(files),
        "reported": {c.name: c.detail for c in chapter.criteria if c.passed is None},
        "checks": {c.name: bool(c.passed) for c in checked},
        "checks_passed": int(sum(bool(c.passed) for c in checked)),
        "checks_total": len(checked),
    }
