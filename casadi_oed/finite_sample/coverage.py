"""Coverage of confidence regions at small N: SPS against the asymptotic ellipsoid, by Monte Carlo.

The asymptotic ellipsoid (6.8) of Bombois (2013) contains θ0 with probability α only
as N → ∞ (the covariance (6.7) is estimated, the χ² quantile assumes it known); the
sign-perturbed-sums region (:mod:`~casadi_oed.finite_sample.sps`) has coverage exactly
1 − q/m at every N. :func:`sps_coverage` measures both on the same records.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import as_float_array
from ..errors import DimensionError, InputError, InputTypeError, NotInformativeError, SolverError
from ..experiment import Plant, simulate
from ..identification import identify
from ..montecarlo import run_monte_carlo
from .probability import RunSettings, binomial_interval
from .sps import SPSSettings, _structure_orders, sps_region

__all__ = ["CoverageResult", "sps_coverage"]


@dataclass(frozen=True)
class CoverageResult:
    """How often each region contained θ0.

    Attributes
    ----------
    n_runs : int
    nominal : float
        1 − q/m, the SPS confidence (also the level of the asymptotic ellipsoid).
    sps, ellipsoid, bounding : int
        Runs whose SPS region, asymptotic ellipsoid, SPS bounding ellipsoid (FIR;
        −1 for ARX; an unbounded one counts as containing θ0) contained θ0.
    bounded : int
        Runs whose bounding ellipsoid was finite (FIR; −1 for ARX).
    confidence : float
        Level of the intervals.
    """

    n_runs: int
    nominal: float
    sps: int
    ellipsoid: int
    bounding: int
    bounded: int
    confidence: float

    def interval(self, name: str) -> tuple[float, float]:
        """Clopper–Pearson interval of the coverage of ``"sps"``, ``"ellipsoid"`` or
        ``"bounding"``."""
        if name not in ("sps", "ellipsoid", "bounding"):
            raise InputError(f"name must be 'sps', 'ellipsoid' or 'bounding', got {name!r}")
        return binomial_interval(max(getattr(self, name), 0), self.n_runs, self.confidence)

    def standard_error(self, probability: float | None = None) -> float:
        """√(p(1 − p)/n) at ``probability`` (default the nominal coverage)."""
        p = self.nominal if probability is None else probability
        return float(np.sqrt(p * (1.0 - p) / self.n_runs))


@dataclass(frozen=True)
class _CoverageTrial:
    plant: Plant
    r: np.ndarray
    settings: SPSSettings

    def __call__(self, rng: np.random.Generator, index: int) -> dict[str, Any]:
        structure, theta = self.plant.structure, self.plant.theta
        data = simulate(self.plant, self.r, rng=rng)
        region = sps_region(structure, data, settings=self.settings, rng=rng)
        try:
            ellipsoid = identify(structure, data).ellipsoid(self.settings.confidence)
            in_ellipsoid = bool(ellipsoid.contains(theta))
        except (NotInformativeError, SolverError):
            in_ellipsoid = False
        bounding, bounded = -1, -1
        if structure.na == 0:
            bounded = int(region.bounded)  # an unbounded outer ellipsoid contains θ0
            bounding = int(not bounded or region.bounding_ellipsoid().contains(theta))
        return {
            "sps": region.contains(theta),
            "ellipsoid": in_ellipsoid,
            "bounding": bounding,
            "bounded": bounded,
        }


def sps_coverage(
    plant: Plant,
    r: Any,
    *,
    settings: SPSSettings | None = None,
    runs: RunSettings | None = None,
) -> CoverageResult:
    """Coverage of the SPS region and of the asymptotic ellipsoid on records of ``plant``.

    Each run simulates the experiment with input ``r`` (the same every run: SPS is
    exact conditionally on the input) and fresh Gaussian noise, builds the SPS
    region (fresh signs) and the ellipsoid of :func:`~casadi_oed.identify` at the
    same level 1 − q/m, and records whether each contains θ0.

    Parameters
    ----------
    plant : Plant
        An ARX or FIR true system.
    r : array_like, shape (N,)
        The input (open loop).
    settings : SPSSettings, optional
    runs : RunSettings, optional
        Runs (default 300), seed, processes, interval level.

    Returns
    -------
    CoverageResult
    """
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant must be a Plant, got {type(plant).__name__}")
    _structure_orders(plant.structure)
    r = as_float_array(r, "r")
    if r.size <= plant.structure.n_params:
        raise DimensionError(
            f"r must have more than {plant.structure.n_params} samples, got {r.size}"
        )
    settings = SPSSettings() if settings is None else settings
    runs = RunSettings() if runs is None else runs
    if not isinstance(settings, SPSSettings):
        raise InputTypeError(f"settings must be an SPSSettings, got {type(settings).__name__}")
    if not isinstance(runs, RunSettings):
        raise InputTypeError(f"runs must be a RunSettings, got {type(runs).__name__}")
    result = run_monte_carlo(
        _CoverageTrial(plant, r, settings),
        runs.n_runs,
        seed=runs.seed,
        n_jobs=runs.n_jobs,
        progress=runs.progress,
        raise_on_failure=True,
    )
    bounding, bounded = result.stack("bounding"), result.stack("bounded")
    fir = bool(np.all(bounding >= 0))
    return CoverageResult(
        runs.n_runs,
        settings.confidence,
        int(np.count_nonzero(result.stack("sps"))),
        int(np.count_nonzero(result.stack("ellipsoid"))),
        int(np.count_nonzero(bounding)) if fir else -1,
        int(np.count_nonzero(bounded)) if fir else -1,
        runs.confidence,
    )
