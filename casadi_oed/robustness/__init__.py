"""Controller validation over the uncertainty region D (Bombois (2013) §6.2–6.3).

- :mod:`~casadi_oed.robustness.worst_case` — the exact worst-case performance
  J_WC(ω) of (6.13)–(6.17) per frequency (fast trust-region path by default,
  the cvxpy LMI of :mod:`~casadi_oed.robustness.lmi` as the reference) and
  :func:`validate_controller`;
- :mod:`~casadi_oed.robustness.mimo` — the multivariable bracket [lower, upper] of
  the worst-case σ_max over D (multiplier LMI, Bombois (2013) J.09) and the μ bound;
- :mod:`~casadi_oed.robustness.stability` — robust stability over U;
- :mod:`~casadi_oed.robustness.h2` — the worst-case H2 performance (6.14) of a
  deconvolution filter over D: the frequency-wise S-procedure bound (J.13) and,
  for an FIR channel, the exact worst case;
- :mod:`~casadi_oed.robustness.taylor` — the Taylor (first-order) measure (6.18);
- :mod:`~casadi_oed.robustness.trust_region` — the ball-constrained quadratic and
  ratio maximisations they share.

All of them work in the whitened coordinates of :meth:`Ellipsoid.whitening`.
"""

from .h2 import (
    DeconvolutionSetting,
    Equaliser,
    FIRWorstCaseH2,
    H2WorstCase,
    error_spectrum_ratio,
    fir_h2_worst_case,
    h2_performance,
    h2_worst_case,
)
from .mimo import (
    MIMOBracketSettings,
    MIMORobustStability,
    MIMOWorstCase,
    mimo_robust_stability,
    mimo_worst_case,
)
from .mimo_report import MIMOValidationReport, validate_mimo_controller
from .stability import (
    RobustStability,
    ellipsoid_form,
    is_robustly_stable,
    parametric_closed_loop_poles,
    parametric_closed_loop_polynomial,
)
from .taylor import TaylorWorstCase, taylor_worst_case
from .worst_case import (
    ValidationReport,
    WorstCaseFunction,
    WorstCasePerformance,
    measure_ratio,
    validate_controller,
    worst_case_performance,
)

__all__ = [
    "DeconvolutionSetting",
    "Equaliser",
    "FIRWorstCaseH2",
    "H2WorstCase",
    "MIMOBracketSettings",
    "MIMORobustStability",
    "MIMOValidationReport",
    "MIMOWorstCase",
    "RobustStability",
    "TaylorWorstCase",
    "ValidationReport",
    "WorstCaseFunction",
    "WorstCasePerformance",
    "ellipsoid_form",
    "error_spectrum_ratio",
    "fir_h2_worst_case",
    "h2_performance",
    "h2_worst_case",
    "is_robustly_stable",
    "measure_ratio",
    "mimo_robust_stability",
    "mimo_worst_case",
    "parametric_closed_loop_poles",
    "parametric_closed_loop_polynomial",
    "taylor_worst_case",
    "validate_controller",
    "validate_mimo_controller",
    "worst_case_performance",
]
