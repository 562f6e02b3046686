"""Reference problems with known answers and the Landau benchmark (``docs/cases.rst``).

- :mod:`~casadi_oed.cases.landau` — case C1, the Landau flexible transmission,
  its :class:`~casadi_oed.Plant`, noise level and identification controller;
- :mod:`~casadi_oed.cases.reference` — cases C2–C5 as data;
- :mod:`~casadi_oed.cases.reactor` — the reactor kinetics example of Pyomo.DoE,
  with an independent scipy integration of its information.

Data for tests, examples, benchmarks and the demo: no library module imports
this package (an import-linter contract in ``pyproject.toml``).
"""

from .landau import (
    LANDAU_CONTROLLER_DENOMINATOR,
    LANDAU_CONTROLLER_NUMERATOR,
    LANDAU_CONTROLLER_POLE_RADIUS,
    LANDAU_NOISE_VARIANCE,
    LANDAU_SAMPLING_TIME,
    LandauCase,
    landau,
    landau_controller,
    landau_controller_margins,
    landau_plant,
    tune_landau_controller,
)
from .reactor import ReactorCase, reactor_kinetics, reference_information
from .reference import (
    ApplicationConstraintCase,
    LeastCostlyCase,
    MPCInformationCase,
    WorstCaseCase,
    case_c2,
    case_c3,
    case_c4,
    case_c5,
)

__all__ = [
    "LANDAU_CONTROLLER_DENOMINATOR",
    "LANDAU_CONTROLLER_NUMERATOR",
    "LANDAU_CONTROLLER_POLE_RADIUS",
    "LANDAU_NOISE_VARIANCE",
    "LANDAU_SAMPLING_TIME",
    "ApplicationConstraintCase",
    "LandauCase",
    "LeastCostlyCase",
    "MPCInformationCase",
    "ReactorCase",
    "WorstCaseCase",
    "case_c2",
    "case_c3",
    "case_c4",
    "case_c5",
    "landau",
    "landau_controller",
    "landau_controller_margins",
    "landau_plant",
    "reactor_kinetics",
    "reference_information",
    "tune_landau_controller",
]
