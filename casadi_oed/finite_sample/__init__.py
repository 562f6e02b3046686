"""Short data: non-asymptotic checks of an experiment design, and exact finite-sample regions.

Every design of Bombois (2013) chapter 7 uses the asymptotic covariance (6.7). With
short records that is an approximation whose error this subpackage measures and
removes:

- :mod:`~casadi_oed.finite_sample.probability` — :func:`validation_probability`: the
  probability that one experiment of a design validates the controller on the
  identified ellipsoid, by Monte Carlo (parallel, seeded), with its binomial interval;
- :mod:`~casadi_oed.finite_sample.loop` — :func:`short_data_design`: scale the
  excitation power (or N) of the asymptotic design until that probability reaches α;
- :mod:`~casadi_oed.finite_sample.sps` — :func:`sps_region`: the sign-perturbed-sums
  confidence region of Csáji, Campi and Weyer for ARX and FIR models, exact at every N;
- :mod:`~casadi_oed.finite_sample.coverage` — :func:`sps_coverage`: its coverage
  against the asymptotic ellipsoid's;
- :mod:`~casadi_oed.finite_sample.plots` — :func:`plot_sps_region`.
"""

from .coverage import CoverageResult, sps_coverage
from .loop import ScalingSettings, ScalingStep, ShortDataDesign, short_data_design
from .plots import plot_sps_region
from .probability import (
    RunSettings,
    ScaleBy,
    ValidationProbability,
    binomial_interval,
    scale_design,
    validation_probability,
)
from .sps import SPSRegion, SPSSettings, sps_region

__all__ = [
    "CoverageResult",
    "RunSettings",
    "SPSRegion",
    "SPSSettings",
    "ScaleBy",
    "ScalingSettings",
    "ScalingStep",
    "ShortDataDesign",
    "ValidationProbability",
    "binomial_interval",
    "plot_sps_region",
    "scale_design",
    "short_data_design",
    "sps_coverage",
    "sps_region",
    "validation_probability",
]
