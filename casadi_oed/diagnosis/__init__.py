"""Keeping a loop good over its lifetime (seed chapter 8).

- :mod:`~casadi_oed.diagnosis.admissible` — the admissible set D_adm(C)
  (Definition 1), membership and the a-posteriori reliability of a decision;
- :mod:`~casadi_oed.diagnosis.decision` — the diagnosis test (8.2)–(8.5) and its
  detection / false-alarm rates (Monte Carlo and asymptotic);
- :mod:`~casadi_oed.diagnosis.scenarios` — the two-scenario initialisation
  (8.3, footnote 7) from routine closed-loop data;
"""

from .admissible import (
    AdmissibleSet,
    DecisionReliability,
    EmptyAdmissibleSetError,
    best_case_performance,
)
from .decision import Diagnosis, RateEstimate, diagnose, diagnosis_rate, predicted_rate
from .scenarios import (
    PartialEstimate,
    TwoScenarios,
    fixed_part_estimate,
    two_scenario_initialisation,
)

__all__ = [
    "AdmissibleSet",
    "DecisionReliability",
    "Diagnosis",
    "EmptyAdmissibleSetError",
    "PartialEstimate",
    "RateEstimate",
    "TwoScenarios",
    "best_case_performance",
    "diagnose",
    "diagnosis_rate",
    "fixed_part_estimate",
    "predicted_rate",
    "two_scenario_initialisation",
]
