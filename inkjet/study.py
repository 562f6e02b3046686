"""The printhead study as named steps, each returning a typed result (Bombois (2013), ch. 10).

1. :func:`identify_channels` — G_d and G_c identified over the DoD range and
   the model set D_DoD (§10.2), checked against the linearised simulator;
2. :func:`design_pulses` — the nominal and the robust pulse of (10.4), y_ref's
   part A ending at the jetting instant measured on the simulated head (§10.3),
   reached by continuation from a 1 µs taper
   (:meth:`inkjet.design.PulseDesign.solve_sequence`);
3. :func:`evaluate_pulses` — DoD curves, the channel at rest before each pulse,
   the neighbours' effect, perturbed heads and the printed bitmap (§10.4);
4. :func:`chapter_criteria` — every criterion, each a
   :class:`~casadi_oed.criteria.Criterion`.

:func:`run_steps` chains them into an :class:`InkjetChapter`;
:func:`design_robust_pulse` runs only steps 1 and 2 and returns the robust
pulse as a :class:`RobustPulseResult`. Neither writes a figure
(:mod:`inkjet.main` does).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from casadi_oed.checks import as_float_array
from casadi_oed.criteria import Criterion, format_summary
from casadi_oed.errors import InputError, InputTypeError
from casadi_oed.nonlinear.arguments import as_instance

from .design import CONTINUATION_TAPERS_US, DesignResult, PulseDesign, reference_output
from .evaluation import (
    DoDCurve,
    dod_curve,
    jetting_instant,
    neighbour_bitmap,
    neighbour_effect,
    placement_errors,
)
from .identification import ChannelModels, identify_sweep
from .model_set import ModelSet, Resonance, linearised_resonance
from .pulse import STANDARD_PULSE, PulseBounds
from .report import chapter_report
from .simulator import HeadParameters, Printhead, perturbed

__all__ = [
    "DEMO_DOD_FREQUENCIES",
    "DEMO_GRID",
    "EVALUATION_FREQUENCIES",
    "LIKE_FOR_LIKE_V_Q",
    "Heads",
    "Identification",
    "InkjetChapter",
    "PulseDesigns",
    "PulseEvaluation",
    "RobustPulseResult",
    "chapter_criteria",
    "design_pulses",
    "design_robust_pulse",
    "evaluate_pulses",
    "identify_channels",
    "run_steps",
]

DEMO_DOD_FREQUENCIES = (20.0, 30.0, 40.0, 60.0)
"""DoD frequencies [kHz] of the reduced run (the demo step)."""

DEMO_GRID = (3, 3)
"""Frequency × damping points of D_DoD the reduced run's robust design uses."""

EVALUATION_FREQUENCIES = np.arange(20.0, 70.1, 2.5)
"""DoD frequencies [kHz] of the evaluation's drop-speed curves."""

LIKE_FOR_LIKE_V_Q = 39.8
"""V_Q [V] the robust pulse, its voltages scaled, needs to jet its lone drop as
fast as the standard pulse's (measured on the simulator, full sweep with the
1 µs taper): beyond the driver's bound, so the spread ratio at equal lone-drop
speed is a measurement, not a criterion the design can be held to."""


@dataclass(frozen=True)
class Heads:
    """The simulated printheads of the study, all with the same physical numbers.

    Attributes
    ----------
    parameters : HeadParameters
    three, one, nine : Printhead
        Heads of 3 (identification, neighbours), 1 (drops) and 9 channels (bitmap).
    """

    parameters: HeadParameters
    three: Printhead
    one: Printhead
    nine: Printhead

    @classmethod
    def build(cls, parameters: HeadParameters | None = None) -> Heads:
        """The three heads of ``parameters`` (default :class:`HeadParameters`)."""
        parameters = HeadParameters() if parameters is None else parameters
        if not isinstance(parameters, HeadParameters):
            raise InputTypeError(
                f"parameters must be HeadParameters, got {type(parameters).__name__}"
            )
        return cls(parameters, *(Printhead(parameters, n) for n in (3, 1, 9)))


@dataclass(frozen=True)
class Identification:
    """Step 1: the channel models over the DoD range and D_DoD.

    Attributes
    ----------
    models : tuple of ChannelModels
        One per DoD frequency.
    model_set : ModelSet
        D_DoD.
    linearised : tuple of Resonance
        The simulator's first resonance linearised at each mean refill.
    contained : tuple of bool
        Whether D_DoD holds each linearised resonance.
    nominal, cross : tuple of numpy.ndarray
        (b, f) of the nominal G_d and of G_c.
    """

    models: tuple[ChannelModels, ...]
    model_set: ModelSet
    linearised: tuple[Resonance, ...]
    contained: tuple[bool, ...]
    nominal: tuple[np.ndarray, np.ndarray]
    cross: tuple[np.ndarray, np.ndarray]

    @property
    def direct_fits(self) -> list[float]:
        """Validation fit [%] of G_d per DoD frequency."""
        return [m.direct_fit for m in self.models]

    @property
    def cross_fits(self) -> list[float]:
        """Validation fit [%] of G_c per DoD frequency."""
        return [m.cross_fit for m in self.models]


def identify_channels(
    heads: Heads, dod_frequencies: Sequence[float], rng: np.random.Generator
) -> Identification:
    """Identify G_d and G_c at each DoD frequency and build D_DoD (§10.2)."""
    as_instance(heads, "heads", Heads)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        models, model_set = identify_sweep(heads.three, dod_frequencies, rng)
    linear = tuple(linearised_resonance(heads.one, m.mean_refill) for m in models)
    nominal = model_set.nominal.structure.polynomials(model_set.nominal.theta)
    cross = model_set.cross.structure.polynomials(model_set.cross.theta)
    return Identification(
        models=tuple(models),
        model_set=model_set,
        linearised=linear,
        contained=tuple(model_set.contains(r.frequency, r.damping) for r in linear),
        nominal=(nominal["b"], nominal["f"]),
        cross=(cross["b"], cross["f"]),
    )


@dataclass(frozen=True)
class PulseDesigns:
    """Step 2: the nominal and the robust pulse of (10.4).

    Attributes
    ----------
    jetting : float
        Jetting instant [µs] of the standard pulse, where y_ref's part A ends.
    references : tuple of numpy.ndarray
        y_ref of each continuation stage (:data:`~inkjet.design.CONTINUATION_TAPERS_US`).
    nominal, robust : DesignResult
        The designs on the nominal model and on the grid of D_DoD.
    nominal_worst_case : float
        The nominal pulse's worst J over the grid.
    """

    jetting: float
    references: tuple[np.ndarray, ...]
    nominal: DesignResult
    robust: DesignResult
    nominal_worst_case: float

    @property
    def reference(self) -> np.ndarray:
        """The y_ref designed for (the last stage's)."""
        return self.references[-1]


def design_pulses(
    identification: Identification, head: Printhead, grid: tuple[int, int]
) -> PulseDesigns:
    """The nominal and the robust pulse on an ``grid`` of D_DoD (§10.3, (10.4))."""
    as_instance(identification, "identification", Identification)
    as_instance(head, "head", Printhead)
    grid = _check_grid(grid)
    b, f = identification.nominal
    # Part A of y_ref ends at the jetting instant of this head, measured on the
    # simulator as Bombois (2013) §10.3 measures its own (≈ 15 µs) on the real head.
    jetting = jetting_instant(head, STANDARD_PULSE)
    # Continuation: the hard split (the last y_ref) from the tapered one's optimum;
    # from the standard pulse IPOPT can stop on it in a minimum that misses drops.
    references = tuple(
        reference_output(b, f, part_a_end=jetting, taper=taper) for taper in CONTINUATION_TAPERS_US
    )
    cross = identification.cross
    nominal_stages = PulseDesign(1).solve_sequence([(b, f)], cross, references)
    nominal = nominal_stages[-1]
    model_set = identification.model_set
    grid_models = [model_set.model(*point) for point in model_set.grid(*grid)]
    problem = PulseDesign(len(grid_models))
    robust = problem.solve_sequence(
        grid_models,
        cross,
        references,
        zeta_init=nominal_stages[0].zeta,
        delay_init=nominal_stages[0].delay,
    )[-1]
    nominal_worst = float(
        problem.costs(nominal.zeta, nominal.delay, grid_models, cross, references[-1]).max()
    )
    return PulseDesigns(jetting, references, nominal, robust, nominal_worst)


@dataclass(frozen=True)
class PulseEvaluation:
    """Step 3: the pulses on the simulated heads.

    Attributes
    ----------
    pulses : dict of str to numpy.ndarray
        ζ of the standard, nominal and robust pulse.
    curves : dict of str to DoDCurve
        Drop speeds over :data:`EVALUATION_FREQUENCIES`.
    quiet : dict of str to float
        Spread [m/s] with the channel put at rest before every pulse (refill kept).
    crosstalk : dict of str to float
        Change [m/s] of the robust (and standard) drop when both neighbours jet.
    perturbations : dict of str to dict
        Spreads of the standard and robust pulse on heads with one number ±10 %.
    placements : dict of str to dict
        :func:`~inkjet.evaluation.placement_errors` of the bitmap.
    """

    pulses: dict[str, np.ndarray]
    curves: dict[str, DoDCurve]
    quiet: dict[str, float]
    crosstalk: dict[str, float]
    perturbations: dict[str, dict[str, float]]
    placements: dict[str, dict[str, np.ndarray]]

    @property
    def spreads(self) -> dict[str, float]:
        """Spread of the drop speeds [m/s] per pulse."""
        return {name: curve.spread for name, curve in self.curves.items()}

    @property
    def lone_speeds(self) -> dict[str, float]:
        """Speed of a lone drop [m/s] per pulse."""
        return {name: curve.lone_speed for name, curve in self.curves.items()}

    @property
    def relative_spreads(self) -> dict[str, float]:
        """Spread divided by the lone-drop speed per pulse."""
        return {name: curve.relative_spread for name, curve in self.curves.items()}


def _perturbed_spreads(heads: Heads, zeta: np.ndarray) -> dict[str, dict[str, float]]:
    perturbations = {}
    for name in ("speed_of_sound", "viscosity", "nozzle_radius"):
        for factor in (0.9, 1.1):
            head = perturbed(heads.parameters, **{name: factor})
            standard = dod_curve(
                heads.one, STANDARD_PULSE, EVALUATION_FREQUENCIES, parameters=head
            ).spread
            designed = dod_curve(heads.one, zeta, EVALUATION_FREQUENCIES, parameters=head).spread
            perturbations[f"{name}x{factor}"] = {
                "standard": standard,
                "robust": designed,
                "ratio": standard / designed,
            }
    return perturbations


def evaluate_pulses(designs: PulseDesigns, heads: Heads) -> PulseEvaluation:
    """DoD curves, mechanism, neighbours, perturbed heads and the printed bitmap (§10.4)."""
    as_instance(designs, "designs", PulseDesigns)
    as_instance(heads, "heads", Heads)
    robust = designs.robust
    pulses = {"standard": STANDARD_PULSE, "nominal": designs.nominal.zeta, "robust": robust.zeta}
    frequencies = EVALUATION_FREQUENCIES
    curves = {name: dod_curve(heads.one, zeta, frequencies) for name, zeta in pulses.items()}
    # Mechanism: the same DoD curves with the channel put at rest before every pulse
    # (refill kept): what is left is the refill effect, the rest is residual oscillation.
    quiet = {
        name: dod_curve(heads.one, zeta, frequencies[::2], quiet=True).spread
        for name, zeta in pulses.items()
        if name != "nominal"
    }
    crosstalk = {
        "t_a = 0": neighbour_effect(heads.three, robust.zeta, 0.0),
        f"t_a = {robust.delay:.2f} µs": neighbour_effect(heads.three, robust.zeta, robust.delay),
        "standard, t_a = 0": neighbour_effect(heads.three, STANDARD_PULSE, 0.0),
    }
    perturbations = _perturbed_spreads(heads, robust.zeta)
    bitmap = neighbour_bitmap()
    placements = {
        "standard, t_a = 0": placement_errors(heads.nine, STANDARD_PULSE, 0.0, bitmap),
        "robust, t_a = 0": placement_errors(heads.nine, robust.zeta, 0.0, bitmap),
        f"robust, t_a = {robust.delay:.2f} µs": placement_errors(
            heads.nine, robust.zeta, robust.delay, bitmap
        ),
    }
    return PulseEvaluation(pulses, curves, quiet, crosstalk, perturbations, placements)


def _identification_criteria(identification: Identification) -> list[Criterion]:
    direct, cross, contained = (
        identification.direct_fits,
        identification.cross_fits,
        identification.contained,
    )
    # Targets, not probabilities: the validation fits are 95.9–97.5 % (G_d) and
    # 96.4–97.5 % (G_c) over the demo's seeds 0–9, limited by the linear model's
    # error on the nonlinear channel, not by the noise (inkjet.identification.NOISE_STD).
    return [
        Criterion("fit G_d >= 95%", min(direct) >= 95, f"min {min(direct):.1f}%"),
        Criterion("fit G_c >= 95%", min(cross) >= 95, f"min {min(cross):.1f}%"),
        Criterion(
            "D_DoD contains linearised", all(contained), f"{sum(contained)}/{len(contained)}"
        ),
    ]


def _like_for_like(evaluation: PulseEvaluation) -> Criterion:
    """The spread ratio at equal lone-drop speed: measured, with why it has no target."""
    lone, relative = evaluation.lone_speeds, evaluation.relative_spreads
    ratio = relative["standard"] / relative["robust"]
    return Criterion(
        "spread/lone-drop speed ratio (owner's like-for-like check, no target within the "
        "pulse bounds)",
        None,
        f"lone drop {lone['standard']:.2f} vs {lone['robust']:.2f} m/s; "
        f"{relative['standard']:.3f}->{relative['robust']:.3f}, x{ratio:.2f}; the robust pulse's "
        "Q part damps the first mode at the jetting instant and slows the drop: jetting it as "
        f"fast as the standard pulse needs V_Q ≈ {LIKE_FOR_LIKE_V_Q:g} V, beyond the "
        f"{PulseBounds().upper[-1]:g} V bound",
    )


def chapter_criteria(
    identification: Identification, designs: PulseDesigns, evaluation: PulseEvaluation
) -> tuple[Criterion, ...]:
    """Every criterion of the study, in the order the summary states them."""
    spreads, curves, quiet = evaluation.spreads, evaluation.curves, evaluation.quiet
    robust, nominal_worst = designs.robust, designs.nominal_worst_case
    crosstalk = evaluation.crosstalk
    ratio = spreads["standard"] / spreads["robust"]
    delay_key = f"t_a = {robust.delay:.2f} µs"
    advantage = [v["ratio"] for v in evaluation.perturbations.values()]
    return (
        *_identification_criteria(identification),
        Criterion(
            "spread ratio >= 4",
            ratio >= 4,
            f"{spreads['standard']:.2f}->{spreads['robust']:.2f} m/s, x{ratio:.2f}; "
            f"robust at rest before each pulse {quiet['robust']:.2f} m/s",
        ),
        Criterion(
            "robust pulse jets every drop",
            curves["robust"].missing == 0,
            f"{curves['robust'].missing} of {curves['robust'].speeds.size} missing",
        ),
        _like_for_like(evaluation),
        Criterion(
            "robust wc <= nominal wc",
            robust.worst_case <= nominal_worst + 1e-9,
            f"{robust.worst_case:.3f} vs {nominal_worst:.3f}",
        ),
        Criterion(
            "robust spread < nominal",
            spreads["robust"] < spreads["nominal"],
            f"{spreads['robust']:.2f} vs {spreads['nominal']:.2f} m/s",
        ),
        Criterion(
            "perturbed ±10% heads keep advantage",
            min(advantage) > 1,
            f"standard/robust {min(advantage):.2f}-{max(advantage):.2f}",
        ),
        Criterion(
            "t_a reduces the neighbours' effect",
            crosstalk[delay_key] < crosstalk["t_a = 0"],
            f"t_a = {robust.delay:.2f} µs (Bombois (2013): 7.93 µs; nominal design "
            f"{designs.nominal.delay:.2f} µs): neighbours change the robust drop by "
            f"{crosstalk['t_a = 0']:.2f} m/s at t_a = 0, {crosstalk[delay_key]:.2f} m/s at t_a "
            f"(removed {crosstalk['t_a = 0'] - crosstalk[delay_key]:.2f})",
        ),
        Criterion(
            "spread is residual oscillation",
            quiet["standard"] < 0.25 * spreads["standard"],
            f"standard {spreads['standard']:.2f} m/s, channel at rest before each pulse "
            f"{quiet['standard']:.2f} m/s",
        ),
    )


@dataclass(frozen=True)
class InkjetChapter:
    """The whole study: every step's result and the criteria.

    Attributes
    ----------
    heads : Heads
    identification : Identification
    designs : PulseDesigns
    evaluation : PulseEvaluation
    criteria : tuple of Criterion
    """

    heads: Heads
    identification: Identification
    designs: PulseDesigns
    evaluation: PulseEvaluation
    criteria: tuple[Criterion, ...]

    def summary(self) -> str:
        """One line: every criterion, the measurements, then how y_ref was reached."""
        return (
            format_summary(self.criteria)
            + f"; y_ref part A ends at the jetting instant {self.designs.jetting:.1f} µs "
            f"(Bombois (2013): ≈ 15 µs), taper {CONTINUATION_TAPERS_US[-1]:g} µs reached from "
            + ", ".join(f"{t:g}" for t in CONTINUATION_TAPERS_US[:-1])
            + " µs"
        )

    def report(self, files: Sequence[str] = ()) -> dict[str, Any]:
        """The JSON-ready numbers of every step, the summary and the verdicts."""
        return chapter_report(self, self.summary(), files)


def _check_grid(grid: Any) -> tuple[int, int]:
    if (
        not isinstance(grid, tuple | list)
        or len(grid) != 2
        or not all(isinstance(n, int | np.integer) and not isinstance(n, bool) for n in grid)
        or min(grid) < 1
    ):
        raise InputError(f"grid must be two integers >= 1 (frequency, damping), got {grid!r}")
    return int(grid[0]), int(grid[1])


def _check_frequencies(dod_frequencies: Any) -> None:
    """At least two DoD frequencies, checked before the heads are built."""
    if as_float_array(dod_frequencies, "dod_frequencies", ndim=None).size < 2:
        raise InputError("dod_frequencies must list at least two frequencies [kHz]")


def _check_rng(rng: Any) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng


def run_steps(
    rng: np.random.Generator,
    dod_frequencies: Sequence[float] = DEMO_DOD_FREQUENCIES,
    grid: tuple[int, int] = DEMO_GRID,
    *,
    parameters: HeadParameters | None = None,
) -> InkjetChapter:
    """Identify, design, evaluate and judge: the study without its figures.

    Parameters
    ----------
    rng : numpy.random.Generator
        Noise of the identification experiments.
    dod_frequencies : sequence of float
        DoD frequencies [kHz] identified (at least two).
    grid : (int, int)
        Frequency × damping points of D_DoD the robust design uses.
    parameters : HeadParameters, optional
        The simulated head (default :class:`HeadParameters`).

    Returns
    -------
    InkjetChapter
    """
    grid, rng = _check_grid(grid), _check_rng(rng)
    _check_frequencies(dod_frequencies)
    heads = Heads.build(parameters)
    identification = identify_channels(heads, dod_frequencies, rng)
    designs = design_pulses(identification, heads.one, grid)
    evaluation = evaluate_pulses(designs, heads)
    criteria = chapter_criteria(identification, designs, evaluation)
    return InkjetChapter(heads, identification, designs, evaluation, criteria)


@dataclass(frozen=True)
class RobustPulseResult:
    """The robust pulse of (10.4) and what it was designed from.

    Attributes
    ----------
    zeta : numpy.ndarray, shape (9,)
        The pulse ζ (:data:`~inkjet.pulse.PULSE_NAMES`).
    delay : float
        t_a [µs], the even channels' delay.
    worst_case : float
        Its worst J over the grid of D_DoD.
    nominal_worst_case : float
        The nominal pulse's worst J over the same grid (≥ ``worst_case``).
    designs : PulseDesigns
        Both designs, the jetting instant and y_ref.
    identification : Identification
        The channel models and D_DoD.
    """

    zeta: np.ndarray
    delay: float
    worst_case: float
    nominal_worst_case: float
    designs: PulseDesigns
    identification: Identification


def design_robust_pulse(
    dod_frequencies: Sequence[float] = DEMO_DOD_FREQUENCIES,
    grid: tuple[int, int] = DEMO_GRID,
    *,
    rng: np.random.Generator | None = None,
    parameters: HeadParameters | None = None,
) -> RobustPulseResult:
    """Identify the printhead over its DoD range and design its robust pulse (§10.2–10.3).

    Runs the identification experiments on the simulated head, builds D_DoD and
    solves the worst-case problem (10.4) on a ``grid`` of it, by continuation
    from a 1 µs taper of y_ref to the hard split at the jetting instant. No
    figure is written and nothing is evaluated on the DoD curves
    (:func:`run_steps` does both).

    Parameters
    ----------
    dod_frequencies : sequence of float
        DoD frequencies [kHz] at which G_d and G_c are identified (at least two).
    grid : (int, int)
        Frequency × damping points of D_DoD in the worst case.
    rng : numpy.random.Generator, optional
        Noise of the identification experiments (default seed 0).
    parameters : HeadParameters, optional
        The simulated head (default :class:`HeadParameters`).

    Returns
    -------
    RobustPulseResult

    Examples
    --------
    >>> import numpy as np
    >>> from inkjet import design_robust_pulse
    >>> pulse = design_robust_pulse([20.0, 60.0], (2, 2), rng=np.random.default_rng(0))
    >>> pulse.zeta.shape
    (9,)
    >>> bool(pulse.worst_case <= pulse.nominal_worst_case + 1e-9)
    True
    """
    grid = _check_grid(grid)
    rng = np.random.default_rng(0) if rng is None else _check_rng(rng)
    _check_frequencies(dod_frequencies)
    heads = Heads.build(parameters)
    identification = identify_channels(heads, dod_frequencies, rng)
    designs = design_pulses(identification, heads.one, grid)
    robust = designs.robust
    return RobustPulseResult(
        zeta=robust.zeta,
        delay=robust.delay,
        worst_case=robust.worst_case,
        nominal_worst_case=designs.nominal_worst_case,
        designs=designs,
        identification=identification,
    )
