"""Bad inputs to the printhead case study get a casadi_oed.errors exception naming the argument.

Each case asserts the exception class (a subclass of
:class:`~casadi_oed.errors.OEDError`, never a bare builtin) and that the message
names the argument. Every argument is checked before a long simulation or an
NLP runs, so the table runs in seconds (one one-channel head is built).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from casadi_oed.errors import DimensionError, InputError, InputTypeError
from inkjet import (
    STANDARD_PULSE,
    HeadParameters,
    ModelSet,
    Printhead,
    PulseBounds,
    PulseDesign,
    Resonance,
    design_pulses,
    design_robust_pulse,
    dod_curve,
    evaluate_pulses,
    identify_at,
    identify_channels,
    identify_sweep,
    jetting_instant,
    linearised_resonance,
    neighbour_effect,
    perturbed,
    placement_errors,
    pulse_signal,
    pulse_train,
    reference_output,
    run_steps,
)
from inkjet.identification import decimate, periodic_experiment
from inkjet.main import run_chapter
from tests.bad_input_tables import raises_named, table

RNG = np.random.default_rng(0)
B = np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
F = np.array([1.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0])


def build_world(folder: Path) -> SimpleNamespace:
    """Valid objects to spoil (a plain function so that a script can build it too)."""
    blocker = folder / "a_file"
    blocker.write_text("not a directory")
    model_set = ModelSet((40.0, 45.0), (0.1, 0.14), (20.0, 60.0), None, None, [])
    return SimpleNamespace(
        parameters=HeadParameters(),
        head=Printhead(n_channels=1),
        head3=Printhead(n_channels=3),
        bounds=PulseBounds(),
        model_set=model_set,
        design=PulseDesign(1),
        reference=np.zeros(1000),
        blocker=blocker,
    )


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """Valid objects to spoil, built once."""
    return build_world(tmp_path_factory.mktemp("inkjet_bad_inputs"))


def _costs(w: SimpleNamespace, **changes: Any) -> Any:
    arguments: dict[str, Any] = {
        "zeta": STANDARD_PULSE,
        "delay": 4.0,
        "models": [(B, F)],
        "cross": (B, F),
        "reference": w.reference,
    }
    arguments.update(changes)
    return w.design.costs(**arguments)


def _experiment(w: SimpleNamespace, **changes: Any) -> Any:
    head = changes.pop("head", None) or w.head3
    return periodic_experiment(head, 20.0, changes.pop("rng", RNG), **changes)


CASES = [
    # -- the simulator --------------------------------------------------------------------------
    (
        "HeadParameters density negative",
        lambda w: HeadParameters(density=-1000.0),
        InputError,
        ("density", "> 0"),
    ),
    (
        "HeadParameters density text",
        lambda w: HeadParameters(density="1000"),
        InputTypeError,
        ("density",),
    ),
    (
        "HeadParameters viscosity bool",
        lambda w: HeadParameters(viscosity=True),
        InputTypeError,
        ("viscosity",),
    ),
    (
        "HeadParameters speed_of_sound inf",
        lambda w: HeadParameters(speed_of_sound=np.inf),
        InputError,
        ("speed_of_sound",),
    ),
    (
        "HeadParameters n_segments fraction",
        lambda w: HeadParameters(n_segments=2.5),
        InputTypeError,
        ("n_segments",),
    ),
    (
        "HeadParameters n_segments text",
        lambda w: HeadParameters(n_segments="3"),
        InputTypeError,
        ("n_segments",),
    ),
    (
        "HeadParameters n_segments one",
        lambda w: HeadParameters(n_segments=1),
        InputError,
        ("n_segments", ">= 2"),
    ),
    (
        "HeadParameters n_segments negative",
        lambda w: HeadParameters(n_segments=-3),
        InputError,
        ("n_segments", ">= 2"),
    ),
    (
        "HeadParameters crosstalk too large",
        lambda w: HeadParameters(crosstalk=0.6),
        InputError,
        ("crosstalk",),
    ),
    (
        "HeadParameters misspelt keyword",
        lambda w: HeadParameters(densty=1000.0),
        InputTypeError,
        ("densty", "did you mean 'density'"),
    ),
    (
        "perturbed misspelt field",
        lambda w: perturbed(w.parameters, densty=1.1),
        InputError,
        ("densty", "did you mean 'density'"),
    ),
    (
        "perturbed factor text",
        lambda w: perturbed(w.parameters, density="1.1"),
        InputTypeError,
        ("density",),
    ),
    (
        "perturbed factor negative",
        lambda w: perturbed(w.parameters, density=-1.0),
        InputError,
        ("density",),
    ),
    (
        "perturbed parameters wrong type",
        lambda w: perturbed("head", density=1.1),
        InputTypeError,
        ("parameters",),
    ),
    (
        "Printhead n_channels zero",
        lambda w: Printhead(n_channels=0),
        InputError,
        ("n_channels",),
    ),
    (
        "Printhead n_channels fraction",
        lambda w: Printhead(n_channels=2.5),
        InputTypeError,
        ("n_channels",),
    ),
    (
        "Printhead n_channels bool",
        lambda w: Printhead(n_channels=True),
        InputTypeError,
        ("n_channels",),
    ),
    (
        "Printhead parameters wrong type",
        lambda w: Printhead({"density": 1000.0}),
        InputTypeError,
        ("parameters",),
    ),
    (
        "Printhead.simulate u rows",
        lambda w: w.head.simulate(np.zeros((2, 10))),
        DimensionError,
        ("u", "1 rows"),
    ),
    (
        "Printhead.simulate u text",
        lambda w: w.head.simulate("pulse"),
        InputTypeError,
        ("u",),
    ),
    (
        "Printhead.simulate u nan",
        lambda w: w.head.simulate(np.full(10, np.nan)),
        InputError,
        ("u",),
    ),
    (
        "Printhead.simulate x0 size",
        lambda w: w.head.simulate(np.zeros(10), x0=np.zeros(3)),
        DimensionError,
        ("x0",),
    ),
    (
        "Printhead.simulate x0 text",
        lambda w: w.head.simulate(np.zeros(10), x0="rest"),
        InputTypeError,
        ("x0",),
    ),
    (
        "Printhead.simulate parameters wrong type",
        lambda w: w.head.simulate(np.zeros(10), parameters={"density": 1.0}),
        InputTypeError,
        ("parameters",),
    ),
    (
        "Printhead.rest_state refill negative",
        lambda w: w.head.rest_state(-1.0),
        InputError,
        ("refill",),
    ),
    (
        "Printhead.rest_state refill text",
        lambda w: w.head.rest_state("full"),
        InputTypeError,
        ("refill",),
    ),
    (
        "Printhead.linearise refill text",
        lambda w: w.head.linearise("full"),
        InputTypeError,
        ("refill",),
    ),
    (
        "Printhead.linearise parameters wrong type",
        lambda w: w.head.linearise(0.0, parameters="default"),
        InputTypeError,
        ("parameters",),
    ),
    # -- pulses ---------------------------------------------------------------------------------
    (
        "PulseBounds lower short",
        lambda w: PulseBounds(lower=(0.0,) * 8),
        DimensionError,
        ("lower",),
    ),
    (
        "PulseBounds lower text",
        lambda w: PulseBounds(lower=("a",) * 9),
        InputTypeError,
        ("lower",),
    ),
    (
        "PulseBounds reversed",
        lambda w: PulseBounds(lower=(9.0,) * 9, upper=(1.0,) * 9),
        InputError,
        ("lower", "upper"),
    ),
    (
        "PulseBounds max_slew_rate negative",
        lambda w: PulseBounds(max_slew_rate=-1.0),
        InputError,
        ("max_slew_rate",),
    ),
    (
        "PulseBounds max_length text",
        lambda w: PulseBounds(max_length="14"),
        InputTypeError,
        ("max_length",),
    ),
    (
        "PulseBounds max_delay nan",
        lambda w: PulseBounds(max_delay=np.nan),
        InputError,
        ("max_delay",),
    ),
    (
        "PulseBounds max_length bool",
        lambda w: PulseBounds(max_length=True),
        InputTypeError,
        ("max_length",),
    ),
    (
        "PulseBounds misspelt keyword",
        lambda w: PulseBounds(max_slew=10.0),
        InputTypeError,
        ("max_slew", "did you mean 'max_slew_rate'"),
    ),
    (
        "PulseBounds.check zeta short",
        lambda w: w.bounds.check(STANDARD_PULSE[:8]),
        DimensionError,
        ("zeta",),
    ),
    (
        "PulseBounds.check zeta text",
        lambda w: w.bounds.check(["a"] * 9),
        InputTypeError,
        ("zeta",),
    ),
    (
        "PulseBounds.check delay text",
        lambda w: w.bounds.check(STANDARD_PULSE, "4"),
        InputTypeError,
        ("delay",),
    ),
    (
        "PulseBounds.check delay negative",
        lambda w: w.bounds.check(STANDARD_PULSE, -1.0),
        InputError,
        ("delay",),
    ),
    (
        "pulse_signal zeta short",
        lambda w: pulse_signal(STANDARD_PULSE[:4], np.zeros(3)),
        DimensionError,
        ("zeta",),
    ),
    (
        "pulse_signal zeta text",
        lambda w: pulse_signal("standard", np.zeros(3)),
        InputTypeError,
        ("zeta",),
    ),
    (
        "pulse_signal time text",
        lambda w: pulse_signal(STANDARD_PULSE, "now"),
        InputTypeError,
        ("time",),
    ),
    (
        "pulse_train overlapping",
        lambda w: pulse_train(STANDARD_PULSE, [0.0, 1.0], 100),
        InputError,
        ("overlap",),
    ),
    (
        "pulse_train n_samples negative",
        lambda w: pulse_train(STANDARD_PULSE, [0.0], -5),
        InputError,
        ("n_samples",),
    ),
    (
        "pulse_train n_samples fraction",
        lambda w: pulse_train(STANDARD_PULSE, [0.0], 2.5),
        InputTypeError,
        ("n_samples",),
    ),
    (
        "pulse_train starts text",
        lambda w: pulse_train(STANDARD_PULSE, "0", 100),
        InputTypeError,
        ("starts",),
    ),
    (
        "pulse_train amplitudes count",
        lambda w: pulse_train(STANDARD_PULSE, [0.0], 100, amplitudes=[1.0, 1.0]),
        DimensionError,
        ("amplitudes",),
    ),
    (
        "pulse_train delay text",
        lambda w: pulse_train(STANDARD_PULSE, [0.0], 100, delay="1"),
        InputTypeError,
        ("delay",),
    ),
    # -- the model set --------------------------------------------------------------------------
    (
        "Resonance frequency negative",
        lambda w: Resonance(-40.0, 0.1),
        InputError,
        ("frequency",),
    ),
    ("Resonance damping text", lambda w: Resonance(40.0, "low"), InputTypeError, ("damping",)),
    (
        "Resonance covariance shape",
        lambda w: Resonance(40.0, 0.1, np.eye(3)),
        DimensionError,
        ("covariance",),
    ),
    (
        "Resonance misspelt keyword",
        lambda w: Resonance(40.0, 0.1, covarance=np.eye(2)),
        InputTypeError,
        ("covarance", "did you mean 'covariance'"),
    ),
    (
        "ModelSet.grid zero",
        lambda w: w.model_set.grid(0, 2),
        InputError,
        ("n_frequency",),
    ),
    (
        "ModelSet.grid fraction",
        lambda w: w.model_set.grid(2.5, 2),
        InputTypeError,
        ("n_frequency",),
    ),
    (
        "ModelSet.grid text",
        lambda w: w.model_set.grid(2, "2"),
        InputTypeError,
        ("n_damping",),
    ),
    (
        "ModelSet.check_dod outside",
        lambda w: w.model_set.check_dod(10.0),
        InputError,
        ("dod_frequency",),
    ),
    (
        "ModelSet.check_dod text",
        lambda w: w.model_set.check_dod("20"),
        InputTypeError,
        ("dod_frequency",),
    ),
    (
        "ModelSet.contains text",
        lambda w: w.model_set.contains("40", 0.1),
        InputTypeError,
        ("frequency",),
    ),
    (
        "ModelSet.from_models too few",
        lambda w: ModelSet.from_models([]),
        InputError,
        ("models",),
    ),
    (
        "ModelSet.from_models confidence above one",
        lambda w: ModelSet.from_models([None, None], confidence=2.0),
        InputError,
        ("confidence",),
    ),
    (
        "ModelSet.from_models items wrong type",
        lambda w: ModelSet.from_models(["a", "b"]),
        InputTypeError,
        ("models",),
    ),
    (
        "linearised_resonance channels",
        lambda w: linearised_resonance(w.head3, 0.0),
        InputError,
        ("head", "one channel"),
    ),
    (
        "linearised_resonance head wrong type",
        lambda w: linearised_resonance("head", 0.0),
        InputTypeError,
        ("head",),
    ),
    # -- identification -------------------------------------------------------------------------
    (
        "periodic_experiment channels",
        lambda w: _experiment(w, head=w.head),
        InputError,
        ("head", "3 channels"),
    ),
    (
        "periodic_experiment rng seed",
        lambda w: _experiment(w, rng=0),
        InputTypeError,
        ("rng",),
    ),
    (
        "periodic_experiment noise_std negative",
        lambda w: _experiment(w, noise_std=-1.0),
        InputError,
        ("noise_std",),
    ),
    (
        "periodic_experiment duration negative",
        lambda w: _experiment(w, duration=-100.0),
        InputError,
        ("duration",),
    ),
    (
        "periodic_experiment jitter one",
        lambda w: _experiment(w, jitter=1.0),
        InputError,
        ("jitter",),
    ),
    (
        "periodic_experiment amplitude_spread text",
        lambda w: _experiment(w, amplitude_spread="0.1"),
        InputTypeError,
        ("amplitude_spread",),
    ),
    (
        "identify_at misspelt keyword",
        lambda w: identify_at(w.head3, 20.0, RNG, noise_sd=1.0),
        InputError,
        ("noise_sd", "did you mean 'noise_std'"),
    ),
    (
        "identify_at dod_frequency text",
        lambda w: identify_at(w.head3, "20", RNG),
        InputTypeError,
        ("dod_frequency",),
    ),
    (
        "identify_sweep one frequency",
        lambda w: identify_sweep(w.head3, [20.0], RNG),
        InputError,
        ("dod_frequencies",),
    ),
    (
        "identify_sweep frequencies text",
        lambda w: identify_sweep(w.head3, "20,30", RNG),
        InputTypeError,
        ("dod_frequencies",),
    ),
    ("decimate factor zero", lambda w: decimate(None, 0), InputError, ("factor",)),
    ("decimate factor fraction", lambda w: decimate(None, 2.5), InputTypeError, ("factor",)),
    ("decimate data wrong type", lambda w: decimate("data", 8), InputTypeError, ("data",)),
    # -- design ---------------------------------------------------------------------------------
    (
        "reference_output part_a_end negative",
        lambda w: reference_output(B, F, part_a_end=-1.0),
        InputError,
        ("part_a_end",),
    ),
    (
        "reference_output taper text",
        lambda w: reference_output(B, F, taper="1"),
        InputTypeError,
        ("taper",),
    ),
    (
        "reference_output b text",
        lambda w: reference_output("b", F),
        InputTypeError,
        ("b",),
    ),
    ("PulseDesign n_models zero", lambda w: PulseDesign(0), InputError, ("n_models",)),
    ("PulseDesign n_models fraction", lambda w: PulseDesign(1.5), InputTypeError, ("n_models",)),
    (
        "PulseDesign bounds wrong type",
        lambda w: PulseDesign(1, bounds=(0.0, 1.0)),
        InputTypeError,
        ("bounds",),
    ),
    (
        "PulseDesign max_iterations zero",
        lambda w: PulseDesign(1, max_iterations=0),
        InputError,
        ("max_iterations",),
    ),
    (
        "PulseDesign.costs model count",
        lambda w: _costs(w, models=[(B, F), (B, F)]),
        DimensionError,
        ("grid models",),
    ),
    (
        "PulseDesign.costs reference length",
        lambda w: _costs(w, reference=np.zeros(10)),
        DimensionError,
        ("reference",),
    ),
    (
        "PulseDesign.costs weight negative",
        lambda w: _costs(w, weight=-1.0),
        InputError,
        ("weight",),
    ),
    (
        "PulseDesign.costs weight text",
        lambda w: _costs(w, weight="1"),
        InputTypeError,
        ("weight",),
    ),
    (
        "PulseDesign.costs model order",
        lambda w: _costs(w, models=[(B[:3], F[:3])]),
        DimensionError,
        ("order",),
    ),
    (
        "PulseDesign.costs delay text",
        lambda w: _costs(w, delay="4"),
        InputTypeError,
        ("delay",),
    ),
    (
        "PulseDesign.solve_sequence no references",
        lambda w: w.design.solve_sequence([(B, F)], (B, F), []),
        InputError,
        ("references",),
    ),
    (
        "PulseDesign.solve zeta_init outside",
        lambda w: w.design.solve([(B, F)], (B, F), w.reference, zeta_init=np.zeros(9)),
        InputError,
        ("t_rR",),
    ),
    # -- evaluation -----------------------------------------------------------------------------
    (
        "dod_curve channels",
        lambda w: dod_curve(w.head3, STANDARD_PULSE, [20.0]),
        InputError,
        ("head", "one channel"),
    ),
    (
        "dod_curve frequencies empty",
        lambda w: dod_curve(w.head, STANDARD_PULSE, []),
        InputError,
        ("frequencies",),
    ),
    (
        "dod_curve frequencies negative",
        lambda w: dod_curve(w.head, STANDARD_PULSE, [-20.0]),
        InputError,
        ("frequencies",),
    ),
    (
        "dod_curve n_drops zero",
        lambda w: dod_curve(w.head, STANDARD_PULSE, [20.0], n_drops=0),
        InputError,
        ("n_drops",),
    ),
    (
        "dod_curve n_drops fraction",
        lambda w: dod_curve(w.head, STANDARD_PULSE, [20.0], n_drops=2.5),
        InputTypeError,
        ("n_drops",),
    ),
    (
        "dod_curve quiet text",
        lambda w: dod_curve(w.head, STANDARD_PULSE, [20.0], quiet="no"),
        InputTypeError,
        ("quiet",),
    ),
    (
        "dod_curve zeta text",
        lambda w: dod_curve(w.head, "standard", [20.0]),
        InputTypeError,
        ("zeta",),
    ),
    (
        "jetting_instant channels",
        lambda w: jetting_instant(w.head3, STANDARD_PULSE),
        InputError,
        ("head", "one channel"),
    ),
    (
        "jetting_instant zeta text",
        lambda w: jetting_instant(w.head, "standard"),
        InputTypeError,
        ("zeta",),
    ),
    (
        "jetting_instant no drop",
        lambda w: jetting_instant(w.head, np.array([2, 7, 2, 1, 0, 0.5, 0, 0.5, 0.0])),
        InputError,
        ("no drop",),
    ),
    (
        "neighbour_effect channels",
        lambda w: neighbour_effect(w.head, STANDARD_PULSE, 4.0),
        InputError,
        ("head", "3 channels"),
    ),
    (
        "neighbour_effect delay negative",
        lambda w: neighbour_effect(w.head3, STANDARD_PULSE, -4.0),
        InputError,
        ("delay",),
    ),
    (
        "placement_errors bitmap rows",
        lambda w: placement_errors(w.head, STANDARD_PULSE, 4.0, np.ones((3, 2), dtype=bool)),
        InputError,
        ("bitmap",),
    ),
    (
        "placement_errors line_frequency zero",
        lambda w: placement_errors(
            w.head, STANDARD_PULSE, 4.0, np.ones((1, 2), dtype=bool), line_frequency=0.0
        ),
        InputError,
        ("line_frequency",),
    ),
    (
        "placement_errors gap negative",
        lambda w: placement_errors(
            w.head, STANDARD_PULSE, 4.0, np.ones((1, 2), dtype=bool), gap=-1e-3
        ),
        InputError,
        ("gap",),
    ),
    (
        "placement_errors substrate_speed text",
        lambda w: placement_errors(
            w.head, STANDARD_PULSE, 4.0, np.ones((1, 2), dtype=bool), substrate_speed="1"
        ),
        InputTypeError,
        ("substrate_speed",),
    ),
    # -- the study ------------------------------------------------------------------------------
    (
        "run_steps rng seed",
        lambda w: run_steps(0, [20.0, 60.0], (2, 2)),
        InputTypeError,
        ("rng",),
    ),
    (
        "run_steps grid fraction",
        lambda w: run_steps(RNG, [20.0, 60.0], (2.5, 2)),
        InputError,
        ("grid",),
    ),
    (
        "run_steps dod_frequencies one",
        lambda w: run_steps(RNG, [20.0], (2, 2)),
        InputError,
        ("dod_frequencies",),
    ),
    (
        "run_steps parameters wrong type",
        lambda w: run_steps(RNG, [20.0, 60.0], (2, 2), parameters={"density": 1.0}),
        InputTypeError,
        ("parameters",),
    ),
    (
        "design_robust_pulse grid short",
        lambda w: design_robust_pulse([20.0, 60.0], (2,)),
        InputError,
        ("grid",),
    ),
    (
        "design_robust_pulse rng seed",
        lambda w: design_robust_pulse([20.0, 60.0], (2, 2), rng=0),
        InputTypeError,
        ("rng",),
    ),
    (
        "identify_channels heads wrong type",
        lambda w: identify_channels("heads", [20.0, 60.0], RNG),
        InputTypeError,
        ("heads",),
    ),
    (
        "design_pulses identification wrong type",
        lambda w: design_pulses("identification", w.head, (2, 2)),
        InputTypeError,
        ("identification",),
    ),
    (
        "evaluate_pulses designs wrong type",
        lambda w: evaluate_pulses("designs", None),
        InputTypeError,
        ("designs",),
    ),
    (
        "run_chapter output is a file",
        lambda w: run_chapter(w.blocker, RNG, [20.0, 60.0], (2, 2)),
        InputError,
        ("output", "a_file"),
    ),
    (
        "run_chapter output under a file",
        lambda w: run_chapter(w.blocker / "figures", RNG, [20.0, 60.0], (2, 2)),
        InputError,
        ("output", "a_file"),
    ),
]


def test_there_are_enough_cases():
    assert len(CASES) >= 60


@table(CASES)
def test_bad_input_raises_a_named_error(world, call, error, words):
    raises_named(world, call, error, words)
