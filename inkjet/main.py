"""Chapter 10 reproduction: identification, robust pulse, evaluation on the simulator.

``demo_step(run)`` is the reduced run for ``casadi-oed demo`` (DoD sweep at
20, 30, 40, 60 kHz, a 3 × 3 grid of D_DoD); ``python -m inkjet.main --output DIR``
runs the full sweep (20–70 kHz in 10 kHz steps, 4 × 4 grid). Both print one
line that states every criterion of issue 12 as pass or FAIL with its numbers,
plus the owner's like-for-like check (spread divided by the lone-drop speed).
y_ref's part A ends at the jetting instant measured on the simulated head
(:func:`inkjet.evaluation.jetting_instant`) with the seed's hard split, reached
by continuation from a 1 µs taper (:meth:`inkjet.design.PulseDesign.solve_sequence`);
see the README's decisions.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from casadi_oed.demo import DemoStep

from .design import CONTINUATION_TAPERS_US, PulseDesign, reference_output
from .identification import identify_sweep, simulate_model
from .evaluation import (
    dod_curve,
    jetting_instant,
    neighbour_effect,
    placement_errors,
    neighbour_bitmap,
)
from .simulator import SAMPLING_TIME_US, HeadParameters, Printhead, perturbed
from .model_set import linearised_resonance
from .plots import (
    plot_bode,
    plot_dod_curves,
    plot_paint,
    plot_placement,
    plot_pulses,
    plot_reference,
)
from .pulse import STANDARD_PULSE, pulse_signal

__all__ = ["INKJET_STEP", "demo_step", "format_summary", "main", "run_chapter"]


def _save(figure: Any, path: Path) -> str:
    import matplotlib.pyplot as plt

    figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(figure)
    return path.name


def format_summary(checks: list[tuple[str, bool, str]]) -> str:
    """One line: every criterion as ``name: pass (numbers)`` or ``name: FAIL (numbers)``.

    Parameters
    ----------
    checks : list of (name, passed, measured numbers)
    """
    return "; ".join(f"{name}: {'pass' if ok else 'FAIL'} ({text})" for name, ok, text in checks)


def run_chapter(
    output: Path, rng: np.random.Generator, dod_frequencies: list[float], grid: tuple[int, int]
) -> dict[str, Any]:
    """The whole chain; returns the measured numbers and a one-line summary."""
    parameters = HeadParameters()
    head3, head1, head9 = (Printhead(parameters, n) for n in (3, 1, 9))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        models, model_set = identify_sweep(head3, dod_frequencies, rng)
    direct_fits = [m.direct_fit for m in models]
    cross_fits = [m.cross_fit for m in models]
    linear = [linearised_resonance(head1, m.mean_refill) for m in models]
    contained = [model_set.contains(r.frequency, r.damping) for r in linear]
    nominal = model_set.nominal.structure.polynomials(model_set.nominal.theta)
    cross_poly = model_set.cross.structure.polynomials(model_set.cross.theta)
    cross = (cross_poly["b"], cross_poly["f"])
    # Part A of y_ref ends at the jetting instant of this head, measured on the
    # simulator as the seed measured its own (≈ 15 µs) on the real head.
    jetting = jetting_instant(head1, STANDARD_PULSE)
    # Continuation: the hard split (the last y_ref) from the tapered one's optimum;
    # from the standard pulse IPOPT can stop on it in a minimum that misses drops.
    references = [
        reference_output(nominal["b"], nominal["f"], part_a_end=jetting, taper=taper)
        for taper in CONTINUATION_TAPERS_US
    ]
    reference = references[-1]
    nominal_stages = PulseDesign(1).solve_sequence(
        [(nominal["b"], nominal["f"])], cross, references
    )
    nominal_design = nominal_stages[-1]
    grid_models = [model_set.model(*point) for point in model_set.grid(*grid)]
    robust_problem = PulseDesign(len(grid_models))
    robust = robust_problem.solve_sequence(
        grid_models,
        cross,
        references,
        zeta_init=nominal_stages[0].zeta,
        delay_init=nominal_stages[0].delay,
    )[-1]
    nominal_worst = float(
        robust_problem.costs(
            nominal_design.zeta, nominal_design.delay, grid_models, cross, reference
        ).max()
    )
    pulses = {"standard": STANDARD_PULSE, "nominal": nominal_design.zeta, "robust": robust.zeta}
    frequencies = np.arange(20.0, 70.1, 2.5)
    curves = {name: dod_curve(head1, zeta, frequencies) for name, zeta in pulses.items()}
    spreads = {name: curve.spread for name, curve in curves.items()}
    lone = {name: curve.lone_speed for name, curve in curves.items()}
    relative = {name: curve.relative_spread for name, curve in curves.items()}
    # Mechanism: the same DoD curves with the channel put at rest before every pulse
    # (refill kept): what is left is the refill effect, the rest is residual oscillation.
    quiet = {
        name: dod_curve(head1, zeta, frequencies[::2], quiet=True).spread
        for name, zeta in pulses.items()
        if name != "nominal"
    }
    crosstalk = {
        "t_a = 0": neighbour_effect(head3, robust.zeta, 0.0),
        f"t_a = {robust.delay:.2f} µs": neighbour_effect(head3, robust.zeta, robust.delay),
        "standard, t_a = 0": neighbour_effect(head3, STANDARD_PULSE, 0.0),
    }
    perturbations = {}
    for name in ("speed_of_sound", "viscosity", "nozzle_radius"):
        for factor in (0.9, 1.1):
            head = perturbed(parameters, **{name: factor})
            standard = dod_curve(head1, STANDARD_PULSE, frequencies, parameters=head).spread
            designed = dod_curve(head1, robust.zeta, frequencies, parameters=head).spread
            perturbations[f"{name}x{factor}"] = {
                "standard": standard,
                "robust": designed,
                "ratio": standard / designed,
            }
    bitmap = neighbour_bitmap()
    placements = {
        "standard, t_a = 0": placement_errors(head9, STANDARD_PULSE, 0.0, bitmap),
        "robust, t_a = 0": placement_errors(head9, robust.zeta, 0.0, bitmap),
        f"robust, t_a = {robust.delay:.2f} µs": placement_errors(
            head9, robust.zeta, robust.delay, bitmap
        ),
    }
    time = SAMPLING_TIME_US * np.arange(reference.size)
    paint = head1.simulate(pulse_signal(STANDARD_PULSE, time)).y[0]
    on_model = {
        name: simulate_model(nominal["b"], nominal["f"], pulse_signal(zeta, time))
        for name, zeta in pulses.items()
    }
    figures = [
        _save(plot_paint(time, paint, jetting), output / "inkjet_paint.png"),
        _save(
            plot_reference(
                time,
                on_model["standard"],
                reference,
                jetting,
                {"robust": on_model["robust"]},
            ),
            output / "inkjet_reference.png",
        ),
        _save(plot_dod_curves(curves), output / "inkjet_dod_curves.png"),
        _save(plot_pulses(pulses), output / "inkjet_pulses.png"),
        _save(
            plot_bode(
                [
                    (
                        f"G_d {m.dod_frequency:g} kHz",
                        m.direct.structure.polynomials(m.direct.theta)["b"],
                        m.direct.structure.polynomials(m.direct.theta)["f"],
                    )
                    for m in models
                ]
                + [("G_c", *cross)]
            ),
            output / "inkjet_bode.png",
        ),
        _save(plot_placement(placements), output / "inkjet_bitmap.png"),
    ]
    ratio = spreads["standard"] / spreads["robust"]
    like_for_like = relative["standard"] / relative["robust"]
    delay_key = f"t_a = {robust.delay:.2f} µs"
    advantage = [v["ratio"] for v in perturbations.values()]
    checks = [
        ("fit G_d >= 95%", min(direct_fits) >= 95, f"min {min(direct_fits):.1f}%"),
        ("fit G_c >= 95%", min(cross_fits) >= 95, f"min {min(cross_fits):.1f}%"),
        ("D_DoD contains linearised", all(contained), f"{sum(contained)}/{len(contained)}"),
        (
            "spread ratio >= 4",
            ratio >= 4,
            f"{spreads['standard']:.2f}->{spreads['robust']:.2f} m/s, x{ratio:.2f}; "
            f"robust at rest before each pulse {quiet['robust']:.2f} m/s",
        ),
        (
            "robust pulse jets every drop",
            curves["robust"].missing == 0,
            f"{curves['robust'].missing} of {curves['robust'].speeds.size} missing",
        ),
        (
            "spread/lone-drop speed ratio >= 4 (owner's like-for-like check)",
            like_for_like >= 4,
            f"lone drop {lone['standard']:.2f} vs {lone['robust']:.2f} m/s; "
            f"{relative['standard']:.3f}->{relative['robust']:.3f}, x{like_for_like:.2f}",
        ),
        (
            "robust wc <= nominal wc",
            robust.worst_case <= nominal_worst + 1e-9,
            f"{robust.worst_case:.3f} vs {nominal_worst:.3f}",
        ),
        (
            "robust spread < nominal",
            spreads["robust"] < spreads["nominal"],
            f"{spreads['robust']:.2f} vs {spreads['nominal']:.2f} m/s",
        ),
        (
            "perturbed ±10% heads keep advantage",
            min(advantage) > 1,
            f"standard/robust {min(advantage):.2f}-{max(advantage):.2f}",
        ),
        (
            "t_a reduces the neighbours' effect",
            crosstalk[delay_key] < crosstalk["t_a = 0"],
            f"t_a = {robust.delay:.2f} µs (seed 7.93 µs; nominal design "
            f"{nominal_design.delay:.2f} µs): neighbours change the robust drop by "
            f"{crosstalk['t_a = 0']:.2f} m/s at t_a = 0, {crosstalk[delay_key]:.2f} m/s at t_a "
            f"(removed {crosstalk['t_a = 0'] - crosstalk[delay_key]:.2f})",
        ),
        (
            "spread is residual oscillation",
            quiet["standard"] < 0.25 * spreads["standard"],
            f"standard {spreads['standard']:.2f} m/s, channel at rest before each pulse "
            f"{quiet['standard']:.2f} m/s",
        ),
    ]
    summary = format_summary(checks)
    summary += (
        f"; y_ref part A ends at the jetting instant {jetting:.1f} µs (seed ≈ 15 µs), "
        f"taper {CONTINUATION_TAPERS_US[-1]:g} µs reached from "
        + ", ".join(f"{t:g}" for t in CONTINUATION_TAPERS_US[:-1])
        + " µs"
    )
    return {
        "summary": summary,
        "dod_frequencies_khz": list(map(float, dod_frequencies)),
        "direct_fits_percent": direct_fits,
        "cross_fits_percent": cross_fits,
        "identified_resonances": [[r.resonance.frequency, r.resonance.damping] for r in models],
        "linearised_resonances": [[r.frequency, r.damping] for r in linear],
        "model_set": {
            "frequency_khz": list(model_set.frequency_bounds),
            "damping": list(model_set.damping_bounds),
        },
        "spreads_m_per_s": spreads,
        "lone_drop_speed_m_per_s": lone,
        "relative_spreads": relative,
        "like_for_like_ratio": like_for_like,
        "jetting_instant_us": jetting,
        "reference_tapers_us": list(CONTINUATION_TAPERS_US),
        "quiet_channel_spreads_m_per_s": quiet,
        "neighbour_speed_change_m_per_s": crosstalk,
        "spread_ratio": ratio,
        "worst_case": {"robust": robust.worst_case, "nominal": nominal_worst},
        "delay_us": {"robust": robust.delay, "nominal": nominal_design.delay},
        "robust_zeta": robust.zeta.tolist(),
        "nominal_zeta": nominal_design.zeta.tolist(),
        "perturbed_heads": perturbations,
        "placement_rms_um": {k: v["rms_um"].tolist() for k, v in placements.items()},
        "files": figures,
        "checks": {name: bool(ok) for name, ok, _ in checks},
        "checks_passed": int(sum(ok for _, ok, _ in checks)),
        "checks_total": len(checks),
    }


def demo_step(run: Any) -> dict[str, Any]:
    """Reduced chapter 10 run for ``casadi-oed demo`` (4 DoD frequencies, 3 × 3 grid)."""
    return run_chapter(Path(run.output), run.step_rng("inkjet"), [20.0, 30.0, 40.0, 60.0], (3, 3))


INKJET_STEP = DemoStep(
    "inkjet",
    demo_step,
    "printhead (seed ch. 10): G_d/G_c identified over DoD, robust vs standard pulse",
    order=70,
)


def main(argv: list[str] | None = None) -> int:
    """``python -m inkjet.main --output DIR [--seed S]``: the full reproduction."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--output", type=Path, required=True)
    parser.add_argument("--seed", type=int, default=0)
    arguments = parser.parse_args(argv)
    arguments.output.mkdir(parents=True, exist_ok=True)
    result = run_chapter(
        arguments.output,
        np.random.default_rng(arguments.seed),
        [20.0, 30.0, 40.0, 50.0, 60.0, 70.0],
        (4, 4),
    )
    (arguments.output / "inkjet_report.json").write_text(json.dumps(result, indent=2))
    print(result["summary"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
