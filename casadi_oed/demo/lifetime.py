"""Step ``lifetime`` of ``casadi-oed demo``: keeping the Landau loop good over its lifetime
(Bombois (2013) chapters 8–9) on the project's case D1 (:mod:`casadi_oed.cases.lifetime`).

1. **Monitoring** (§8.1): routine data under C_com after a disturbance change and after a
   plant change, output variance against the commissioning requirement
   (1.25 × the commissioning variance, estimated from routine data).
2. **Diagnosis** (8.2)–(8.5): a white r_det in the loop, identification, decision by (8.3):
   the plant change must be diagnosed H1, the disturbance change H0.
3. **Repair** (§8.2.3): the fixed rule C(·) on the diagnosis model of the plant change; the
   new loop must be admissible on the true changed plant, J(G0, C_new) < 1.
4. **Iterative improvement** (9.12) from the diagnosis model M_1 over n = 3 intervals
   of N = 60 000: the scheme with and without the receding-horizon redesign against
   "identify once, then control" on the same horizon and T_max = 1.3 γ_1*, designed and
   true Σ T_i; C(M_i) validated over D_i before every interval; and the error for an
   infeasible T_max (0.5 γ_1*).

Why intervals of N = 60 000 samples. An update C(M_i), i ≥ 2, is applied once it is
validated over D_i (Bombois (2013) §9.2), so D_i must lie inside D_adm's margin: the
rule's controller has J ≈ 0.95 on the changed plant, a 5 % margin, and the 95 %
ellipsoid of the 7-parameter model from the diagnosis data (white r_det of variance
0.1, N = 2000) gives max_ω J_WC ≈ 1.03–1.05. At these costs (9.12) does not excite, and
its optimum would not help the validation anyway: it shapes the excitation for V''
(9.8), not for J_WC (at β_y = 0.001 it excites with power 50 and the predicted J_WC of
D_2 stays at 1.036). D_i therefore shrinks through the routine closed-loop data alone,
which inform G weakly: predicted from (6.6), J_WC over D_2 is still 1.02 after 10⁴
samples and 0.97–0.99 after 6·10⁴. The controller is therefore updated after every
60 000 samples of routine operation; the requirement (D_adm, J < 1) is unchanged.
A separate white re-identification experiment before the scheme (variance 1, 4000
samples) validates the updates as well (J_WC ≈ 0.97), but it leaves the routine
re-identification nothing to improve: the modelling error then sits near 10⁻⁶ and
one realisation's comparison of Σ T_i is decided by its noise (the scheme was above
"identify once" in 4 of seeds 0–4).

The excitation cost weighs the output perturbation by β_y = 0.1 (equivalently, σ_e² ten
times larger): with β_y = 1 and σ_e² = 0.1 the optimal design does not excite at all
(the routine closed-loop noise informs the model more cheaply). Every draw comes from
``demo_run.step_rng("lifetime")``, so the Landau chain's numbers do not change.

What each criterion promises over realisations: the diagnosis decisions are tests whose
probability (6.6) predicts (the plant change is decided H1 with probability 0.99, the
disturbance change H0 with 0.96; ``benchmarks/bench_lifetime.py`` measures them); the
alarm for a variance 3.5 times the requirement, the robust stability, the designed Σ T
of (9.12) below the baseline's (its feasible set contains the baseline's, and the
routine data of interval 2 lower γ_3) and the infeasible-T_max error hold in every
realisation; the validation of the updates
holds whenever D_i is as small as (6.6) predicts; the true and measured Σ T are lower
in the mean (``benchmarks/bench_iterative.py``), not in every realisation, so the step
reports them as measurements rather than checks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..cases.landau import LANDAU_CONTROLLER_NUMERATOR
from ..cases.lifetime import DiagnosisCase, lifetime_case_d1
from ..control_design import pid_for_model
from ..criteria import Criterion, format_summary
from ..design import ExcitationCost
from ..diagnosis import AdmissibleSet, Diagnosis, diagnose, monitor_variances
from ..errors import InfeasibleDesignError
from ..experiment import simulate
from ..identification import Estimate
from ..iterative import (
    IterativeRun,
    IterativeSettings,
    ModellingErrorCost,
    PIDRule,
    iterative_design,
    run_iterative,
    smallest_gamma,
)
from ..plotting import save_figure
from ..polynomials import transfer_function
from .run import DemoRun, DemoStep

__all__ = ["LIFETIME", "lifetime_step"]

ROUTINE_SAMPLES = 4000
DIAGNOSIS_SAMPLES = 2000
DIAGNOSIS_VARIANCE = 0.1
#: n and N of the iterative scheme (why N is this long: module docstring).
INTERVALS, INTERVAL_SAMPLES = 3, 60_000
T_MAX_FACTOR = 1.3
EXCITATION_COST = ExcitationCost(beta_y=0.1)
RECEDING, FIXED, ONCE = "iterative, receding horizon", "iterative, no redesign", "identify once"


@dataclass(frozen=True)
class _Chapter8:
    """Steps 1–3: the requirement, the monitoring and diagnosis results, repair, M_1."""

    requirement: float
    monitoring: dict[str, Any]
    diagnoses: dict[str, Diagnosis]
    repaired_performance: float
    initial: Estimate


@dataclass(frozen=True)
class _Chapter9:
    """Step 4: the three runs, their settings, γ_1* and the infeasible-T_max error."""

    runs: dict[str, IterativeRun]
    settings: IterativeSettings
    gamma_1: float
    infeasible: InfeasibleDesignError | None


def _chapter_8(case: DiagnosisCase, rng: np.random.Generator) -> _Chapter8:
    """Monitoring, diagnosis and repair (module docstring, 1–3); M_1 is the diagnosis model."""
    structure = case.structure
    admissible = AdmissibleSet(structure, case.controller, case.measure)
    zeros = np.zeros(ROUTINE_SAMPLES)
    routine = simulate(case.commissioning, zeros, controller=case.controller, rng=rng)
    requirement = 1.25 * float(np.var(routine.y))
    scenarios = {"disturbance change": case.disturbance_change, "plant change": case.plant_change}
    monitoring, diagnoses = {}, {}
    for name, plant in scenarios.items():
        data = simulate(plant, zeros, controller=case.controller, rng=rng)
        monitoring[name] = monitor_variances(data.u, data.y, {"y": requirement})["y"]
        r_det = np.sqrt(DIAGNOSIS_VARIANCE) * rng.standard_normal(DIAGNOSIS_SAMPLES)
        det = simulate(plant, r_det, controller=case.controller, rng=rng)
        diagnoses[name] = diagnose(det, admissible, theta_init=case.theta_com)
    h1 = diagnoses["plant change"]
    repaired = pid_for_model(structure, h1.estimate.theta, start=LANDAU_CONTROLLER_NUMERATOR)
    repaired_performance = AdmissibleSet(structure, repaired, case.measure).performance(
        case.plant_change.theta
    )
    return _Chapter8(
        requirement=requirement,
        monitoring=monitoring,
        diagnoses=diagnoses,
        repaired_performance=float(repaired_performance),
        initial=h1.estimate,
    )


def _chapter_9(case: DiagnosisCase, initial: Estimate, rng: np.random.Generator) -> _Chapter9:
    """The (9.12) scheme against "identify once" from M_1 (module docstring, 4)."""
    structure = case.structure
    rule = PIDRule(start=tuple(LANDAU_CONTROLLER_NUMERATOR))
    cost = ModellingErrorCost(structure, initial.theta, initial.noise_variance, rule)
    gamma_1 = smallest_gamma(initial.information, cost.hessian, 0.95)
    settings = IterativeSettings(
        INTERVALS, INTERVAL_SAMPLES, T_MAX_FACTOR * gamma_1, cost=EXCITATION_COST
    )
    seed = int(rng.integers(2**31))
    common = {"rng": seed, "initial_cost": cost, "measure": case.measure}
    plant = case.plant_change
    runs = {
        RECEDING: run_iterative(plant, initial, rule, settings, **common),
        FIXED: run_iterative(plant, initial, rule, settings, redesign=False, **common),
        ONCE: run_iterative(plant, initial, rule, settings, updates="once", **common),
    }
    infeasible = None
    try:
        iterative_design(
            structure,
            initial.theta,
            initial.information,
            initial.noise_variance,
            transfer_function(cost.gains, rule.denominator),
            cost.hessian,
            IterativeSettings(INTERVALS, INTERVAL_SAMPLES, 0.5 * gamma_1, cost=EXCITATION_COST),
        )
    except InfeasibleDesignError as error:
        infeasible = error
    return _Chapter9(runs, settings, gamma_1, infeasible)


#: Why the realised Σ T comparisons are measurements, not checks: the scheme is lower
#: in the mean, and one realisation is lower only with a probability near 0.6.
_IN_THE_MEAN = (
    "lower in the mean, not in every realisation (Monte Carlo, N = 1000 per interval: "
    "-9.3 % over 204 paired runs, lower in about 60 % of them; benchmarks/bench_iterative.py)"
)


def _criteria(first: _Chapter8, second: _Chapter9) -> list[Criterion]:
    """The step's criteria (eight checks), then what it only measures."""
    monitoring, diagnoses = first.monitoring, first.diagnoses
    ratio = {name: check.variance / first.requirement for name, check in monitoring.items()}
    disturbance, h1 = diagnoses["disturbance change"], diagnoses["plant change"]
    runs = second.runs
    best, fixed, once = runs[RECEDING], runs[FIXED], runs[ONCE]
    designed = 1 - best.predicted_cost / once.predicted_cost
    true = 1 - best.total_cost / once.total_cost
    no_redesign = 1 - fixed.total_cost / once.total_cost
    measured = 1 - best.measured_cost / once.measured_cost
    validations = [record.validation for record in best.intervals]
    worst = ", ".join(f"{v['worst_ratio']:.3f}" for v in validations)
    infeasible = second.infeasible
    smallest = np.nan
    if infeasible is not None:
        smallest = (infeasible.best_gamma or np.nan) / second.gamma_1
    iterative = f"(9.12) n={INTERVALS}, T_max={T_MAX_FACTOR} gamma_1*"
    return [
        Criterion(
            "monitoring alarm (disturbance)",
            monitoring["disturbance change"].alarm,
            f"var(y)/requirement {ratio['disturbance change']:.2f} after the disturbance "
            f"change, {ratio['plant change']:.2f} after the plant change",
        ),
        Criterion(
            "diagnosis H0 (disturbance)",
            disturbance.hypothesis == "H0",
            f"J={disturbance.performance:.3f} -> {disturbance.hypothesis}; probability 0.96 "
            f"by (6.6)",
        ),
        Criterion(
            "diagnosis H1 (plant)",
            h1.hypothesis == "H1",
            f"J={h1.performance:.3f} -> {h1.hypothesis}; probability 0.99 by (6.6)",
        ),
        Criterion(
            "repair J<1",
            first.repaired_performance < 1.0,
            f"J(G0, C_new)={first.repaired_performance:.3f}",
        ),
        Criterion(
            "designed ΣT iterative < once",
            designed > 0,
            f"{iterative}: {best.predicted_cost:.4g} vs {once.predicted_cost:.4g}, "
            f"{100 * designed:.1f} % lower; in every realisation",
        ),
        Criterion(
            "true ΣT iterative vs once",
            None,
            f"{best.total_cost:.4g} vs {once.total_cost:.4g}, {100 * true:.1f} % lower; "
            f"{_IN_THE_MEAN}",
        ),
        Criterion(
            "true ΣT no redesign vs once",
            None,
            f"{fixed.total_cost:.4g}, {100 * no_redesign:.1f} % lower",
        ),
        Criterion(
            "measured ΣT iterative vs once",
            None,
            f"on the simulated plant {best.measured_cost:.4g} vs {once.measured_cost:.4g}, "
            f"{100 * measured:.1f} % lower",
        ),
        Criterion(
            "C(M_i) robustly stable over D_i",
            all(v["stable"] for v in validations),
            f"intervals 1-{INTERVALS}",
        ),
        Criterion(
            "updated C(M_i) J_WC<1 over D_i (i>=2)",
            all(v["passed"] for v in validations[1:]),
            f"max J_WC per interval {worst}; interval 1 is C(M_1) of the diagnosis model, "
            f"not required; J_WC 0.97-0.99 over D_2 predicted by (6.6)",
        ),
        Criterion(
            "infeasible T_max error",
            infeasible is not None,
            f"T_max=0.5 gamma_1* raises InfeasibleDesignError, smallest feasible "
            f"{smallest:.3f} gamma_1*",
        ),
        Criterion(
            "realisations", None, "one here; the Monte Carlo is benchmarks/bench_iterative.py"
        ),
    ]


def lifetime_step(run: DemoRun) -> dict[str, Any]:
    """Run the step (module docstring) and return its report."""
    rng = run.step_rng("lifetime")
    case = lifetime_case_d1()
    first = _chapter_8(case, rng)
    second = _chapter_9(case, first.initial, rng)
    criteria = _criteria(first, second)
    checks = {c.name: bool(c.passed) for c in criteria if c.passed is not None}
    return {
        "summary": format_summary(criteria),
        "checks": checks,
        "requirement_y": first.requirement,
        "monitoring": {
            name: {k: v.item() if isinstance(v, np.generic) else v for k, v in c.to_dict().items()}
            for name, c in first.monitoring.items()
        },
        "diagnosis": {
            name: {"hypothesis": d.hypothesis, "performance": d.performance}
            for name, d in first.diagnoses.items()
        },
        "repaired_performance": first.repaired_performance,
        "gamma_1_star": second.gamma_1,
        "iterative": {name: result.to_dict() for name, result in second.runs.items()},
        "files": [_plot(run, second.runs, second.settings)],
    }


def _plot(run: DemoRun, runs: dict[str, Any], settings: IterativeSettings) -> str:
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    index = np.arange(1, settings.n_intervals + 1)
    for name, result in runs.items():
        axes[0].plot(index, [r.cost for r in result.intervals], "o-", label=name)
        axes[1].plot(index, result.plans[0].interval_cost, "s--", label=name)
    axes[1].axhline(settings.t_max_values[0], color="k", lw=0.8, ls=":", label="T_max")
    axes[0].set_title("true T_i = V_i + J_ri (9.6)")
    axes[1].set_title("designed T_i = γ_i + J_ri (9.12), first plan")
    for axis in axes:
        axis.set_xlabel("interval i")
        axis.set_xticks(index)
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=8)
    return save_figure(figure, run.output / "lifetime_iterative.png")


LIFETIME = DemoStep(
    "lifetime",
    lifetime_step,
    "Landau loop over its lifetime: monitoring, diagnosis, repair, (9.12) vs identify once",
    order=45,
)
