"""The inkjet printhead case study (Bombois (2013), ch. 10): the first open, parametric
printhead benchmark — its physical numbers are documented in
:class:`inkjet.simulator.HeadParameters`, most of them assumed (no public printhead
data exists).

- :mod:`inkjet.simulator` — the symbolic CasADi channel-array simulator (direct
  dynamics, refill, cross-talk, drop model), :class:`~inkjet.simulator.Printhead`;
- :mod:`inkjet.pulse` — the trapezoidal pulse parametrisation ζ of Fig. 10.7 and
  its physical bounds;
- :mod:`inkjet.identification` — identification of G_d and G_c over the DoD range
  (10.2); :mod:`inkjet.model_set` — their first resonances and the model set D_DoD;
- :mod:`inkjet.design` — robust and nominal pulse design by IPOPT (10.4), its NLP
  and derivatives in :mod:`inkjet.design_problem`;
- :mod:`inkjet.evaluation`, :mod:`inkjet.plots` — DoD curves, printed bitmap,
  figures;
- :mod:`inkjet.study` — the chapter as named steps with typed results (its
  JSON report in :mod:`inkjet.report`), and
  :func:`~inkjet.study.design_robust_pulse`, the robust pulse in one call;
  :mod:`inkjet.main` — the driver that writes the figures, and the demo step.

``inkjet`` imports :mod:`casadi_oed`, never :mod:`crystallization`.
"""

from .design import DesignResult, PulseDesign, reference_output
from .evaluation import DoDCurve, dod_curve, jetting_instant, neighbour_effect, placement_errors
from .identification import ChannelModels, identify_at, identify_sweep
from .model_set import ModelSet, Resonance, linearised_resonance
from .pulse import STANDARD_PULSE, PulseBounds, pulse_signal, pulse_train
from .simulator import SAMPLING_TIME_US, HeadParameters, Printhead, perturbed
from .study import (
    InkjetChapter,
    RobustPulseResult,
    chapter_criteria,
    design_pulses,
    design_robust_pulse,
    evaluate_pulses,
    identify_channels,
    run_steps,
)

__all__ = [
    "SAMPLING_TIME_US",
    "STANDARD_PULSE",
    "ChannelModels",
    "DesignResult",
    "DoDCurve",
    "HeadParameters",
    "InkjetChapter",
    "ModelSet",
    "Printhead",
    "PulseBounds",
    "PulseDesign",
    "Resonance",
    "RobustPulseResult",
    "chapter_criteria",
    "design_pulses",
    "design_robust_pulse",
    "dod_curve",
    "evaluate_pulses",
    "identify_at",
    "identify_channels",
    "identify_sweep",
    "jetting_instant",
    "linearised_resonance",
    "neighbour_effect",
    "perturbed",
    "placement_errors",
    "pulse_signal",
    "pulse_train",
    "reference_output",
    "run_steps",
]
