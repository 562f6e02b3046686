"""Keeping a loop good over its lifetime (Bombois (2013), chapter 8).

- :mod:`~casadi_oed.diagnosis.admissible` — the admissible set D_adm(C)
  (Definition 1), membership and the a-posteriori reliability of a decision;
- :mod:`~casadi_oed.diagnosis.decision` — the diagnosis test (8.2)–(8.5) and its
  detection / false-alarm rates (Monte Carlo and asymptotic);
- :mod:`~casadi_oed.diagnosis.scenarios` — the two-scenario initialisation
  (8.3, footnote 7) from routine closed-loop data;
- :mod:`~casadi_oed.diagnosis.joint` — the joint diagnosis/re-identification
  design (8.16) with the detection constraint (8.17), its inputs checked once in
  :class:`~casadi_oed.diagnosis.JointSettings` (:mod:`~casadi_oed.diagnosis.joint_settings`);
- :mod:`~casadi_oed.diagnosis.monitoring` — variance monitoring and the Harris index.
"""

from .admissible import (
    AdmissibleSet,
    DecisionReliability,
    EmptyAdmissibleSetError,
    best_case_performance,
)
from .decision import Diagnosis, RateEstimate, diagnose, diagnosis_rate, predicted_rate
from .detection import DetectionConstraint
from .joint import JointDesign, JointOptions, joint_design, separate_designs
from .joint_settings import JointSettings
from .monitoring import (
    ARFit,
    HarrisIndex,
    VarianceCheck,
    fit_ar,
    harris_index,
    monitor_variances,
)
from .scenarios import (
    PartialEstimate,
    TwoScenarios,
    fixed_part_estimate,
    two_scenario_initialisation,
)

__all__ = [
    "ARFit",
    "AdmissibleSet",
    "DecisionReliability",
    "DetectionConstraint",
    "Diagnosis",
    "EmptyAdmissibleSetError",
    "HarrisIndex",
    "JointDesign",
    "JointOptions",
    "JointSettings",
    "PartialEstimate",
    "RateEstimate",
    "TwoScenarios",
    "VarianceCheck",
    "best_case_performance",
    "diagnose",
    "diagnosis_rate",
    "fit_ar",
    "fixed_part_estimate",
    "harris_index",
    "joint_design",
    "monitor_variances",
    "predicted_rate",
    "separate_designs",
    "two_scenario_initialisation",
]
