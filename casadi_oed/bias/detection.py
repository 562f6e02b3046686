"""Undermodelling detection: when can the bias of an identified model not be neglected?

The covariance (6.7) and every design built on it assume that the structure
contains the true system, so that θ̂_N − θ0 is variance only. Three data-based
checks tell the user when this fails (Ljung (1999) §16.6, the standard model
validation; Bombois (2013) §6.1, footnote 3: the full-order structure "can be
determined iteratively using model structure validation based on residual tests"):

* input–residual independence (:func:`casadi_oed.residuals.residual_tests`): a
  correlation of ε(t + τ) with u(t) beyond its band means part of the output that
  u explains is left in ε — G(θ̂) is biased, whatever the noise model;
* residual whiteness: for structures with a noise model (ARX, ARMAX, BJ) coloured
  residuals mean H(θ̂) is wrong, and for ARX/ARMAX (G and H share A) G is then biased
  too; for OE and FIR (H = 1) a coloured ε only says the noise is coloured and does
  not bias G in open loop, so it is reported as a measurement there;
* the order check: the same family with ``extra`` more coefficients per polynomial
  is fitted to the same data. Under the hypothesis that the smaller structure
  contains the true system, the likelihood ratio N ln(σ̂²_small / σ̂²_large) is
  asymptotically χ²(d), d the number of added parameters; beyond its α-quantile the
  larger structure explains more than noise. Its frequency response is also
  compared with the smaller model's: the largest |Ĝ_large − Ĝ_small| relative to the
  radius √χ²_α(2) · sd(Ĝ_large(ω)) of the frequency-wise ellipse, sd² = Λ_Gᴴ P Λ_G
  (under the hypothesis the variance of the difference of the nested estimates is
  var Ĝ_large − var Ĝ_small, below var Ĝ_large). Above 1, the estimated bias is
  outside the uncertainty, i.e. the bias term cannot be neglected. The larger
  structure starts from the smaller estimate embedded in it (the added
  coefficients zero).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from ..checks import as_count, as_number
from ..criteria import Criterion, all_passed, format_summary
from ..errors import InputTypeError, NotInformativeError, SolverError
from ..experiment import Dataset
from ..identification import Estimate, identify
from ..residuals import ResidualAnalysis, residual_tests
from ..structures import PolynomialStructure, structure_from_dict
from ..uncertainty import chi2_quantile

__all__ = ["UndermodellingCheck", "undermodelling_check"]


@dataclass(frozen=True, eq=False)
class UndermodellingCheck:
    """The verdicts of :func:`undermodelling_check`.

    Attributes
    ----------
    criteria : list of Criterion
        One per check (a measurement, ``passed=None``, where a check does not
        bear on the bias of G).
    residuals : ResidualAnalysis
        The residual tests of the estimate.
    larger : Estimate or None
        The estimate of the larger structure of the order check (None when it
        could not be fitted: over-parametrised).
    likelihood_ratio : float
        N ln(σ̂²_small / σ̂²_large) (NaN without ``larger``).
    bias_ratio : float
        max_ω |Ĝ_large − Ĝ_small| / (√χ²_α(2) sd(Ĝ_large)).
    """

    criteria: list[Criterion]
    residuals: ResidualAnalysis
    larger: Estimate | None
    likelihood_ratio: float
    bias_ratio: float

    @property
    def bias_negligible(self) -> bool:
        """Every check with a target passed: the variance-only analysis may be used."""
        return all_passed(self.criteria)

    def summary(self) -> str:
        """One line: each criterion's verdict and numbers."""
        return format_summary(self.criteria)


def larger_structure(structure: PolynomialStructure, extra: int) -> PolynomialStructure:
    """The same family with ``extra`` more coefficients in each polynomial it has."""
    description = structure.to_dict()
    for key in ("na", "nb", "nc", "nd", "nf"):
        if description.get(key):
            description[key] = description[key] + extra
    return structure_from_dict(description)


def _response_ratio(small: Estimate, large: Estimate, alpha: float) -> float:
    omega = np.linspace(1e-3, np.pi, 512)
    g_small = small.freqresp(omega)[0]
    g_large = large.freqresp(omega)[0]
    # Nested efficient estimates: var(Ĝ_large − Ĝ_small) = var Ĝ_large − var Ĝ_small
    # under the hypothesis, so the larger model's variance bounds it.
    gradient, _ = large.structure.gradients(large.theta, omega)
    variance = np.einsum("wi,ij,wj->w", gradient.conj(), large.covariance, gradient).real
    radius = np.sqrt(chi2_quantile(alpha, 2) * np.clip(variance, 1e-300, None))
    return float(np.max(np.abs(g_large - g_small) / radius))


def _residual_criteria(residuals: ResidualAnalysis, noise_model: bool) -> list[Criterion]:
    return [
        Criterion(
            "residuals independent of the input",
            residuals.independent,
            f"statistic {residuals.independence_statistic:.1f} vs "
            f"{residuals.independence_threshold:.1f}",
        ),
        Criterion(
            "residuals white" if noise_model else "residuals white (H = 1: not a bias of G)",
            residuals.white if noise_model else None,
            f"statistic {residuals.whiteness_statistic:.1f} vs {residuals.whiteness_threshold:.1f}",
        ),
    ]


def undermodelling_check(
    estimate: Estimate,
    data: Dataset,
    *,
    extra: int = 2,
    max_lag: int = 25,
    alpha: float = 0.99,
) -> UndermodellingCheck:
    """Residual tests and an order check that say whether the bias is negligible.

    Parameters
    ----------
    estimate : Estimate
        An estimate of a polynomial structure (from :func:`casadi_oed.identify`).
    data : Dataset
        The estimation data (the order check refits on them).
    extra : int
        Coefficients added to each polynomial for the order check (≥ 1).
    max_lag : int
        Lags of the residual tests.
    alpha : float
        Level of every test.

    Returns
    -------
    UndermodellingCheck
    """
    if not isinstance(estimate, Estimate) or not isinstance(
        estimate.structure, PolynomialStructure
    ):
        raise InputTypeError(
            "estimate must be an Estimate of a polynomial structure (from identify), "
            f"got {type(estimate).__name__}"
        )
    if not isinstance(data, Dataset):
        raise InputTypeError(f"data must be a Dataset, got {type(data).__name__}")
    extra = as_count(extra, "extra", 1)
    alpha = as_number(alpha, "alpha", lower=0.0, upper=1.0, lower_open=True, upper_open=True)
    residuals = residual_tests(estimate, data, max_lag=as_count(max_lag, "max_lag", 1), alpha=alpha)
    structure = estimate.structure
    bigger = larger_structure(structure, extra)
    criteria = _residual_criteria(residuals, bool(structure.na or structure.nc or structure.nd))
    try:
        larger = identify(bigger, data, theta_init=bigger.theta_from_polynomials(
            **structure.polynomials(estimate.theta)))  # fmt: skip
    except (SolverError, NotInformativeError) as error:
        # A larger structure that cannot be fitted is over-parametrised: its added
        # poles and zeros cancel, which says the smaller one is enough.
        criteria.append(Criterion(f"{bigger!r} fitted", None, f"not fitted: {error}"))
        return UndermodellingCheck(criteria, residuals, None, np.nan, np.nan)
    added = larger.structure.n_params - structure.n_params
    ratio = data.n_samples * float(np.log(estimate.noise_variance / larger.noise_variance))
    threshold = float(chi2.ppf(alpha, added))
    bias_ratio = _response_ratio(estimate, larger, alpha)
    criteria += [
        Criterion(
            f"{larger.structure!r} fits no better than noise explains",
            ratio <= threshold,
            f"N ln(σ̂²/σ̂²_larger) = {ratio:.1f} vs χ²_{alpha:g}({added}) = {threshold:.1f}",
        ),
        Criterion(
            "larger model inside the frequency-wise ellipses",
            bias_ratio <= 1.0,
            f"max |ΔG| / radius = {bias_ratio:.2f}",
        ),
    ]
    return UndermodellingCheck(criteria, residuals, larger, ratio, bias_ratio)
