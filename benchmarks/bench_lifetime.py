"""Diagnosis and monitoring on the project's cases D1/D2 (Bombois (2013), chapter 8): the numbers.

Prints, side by side in one run:

* the Monte Carlo detection and false-alarm rates of the diagnosis (8.3) with a
  white r_det (N = 2000, 200 runs, fixed seeds) against the asymptotic
  prediction θ̂ ~ N(θ0, I⁻¹) and α0 = α1 = 0.9, cases D1 and D2;
* the joint design (8.16) on D1 against the two experiments designed one after
  the other (with and without the diagnosis data as prior), the diagnosis cost
  against the re-identification cost;
* the Harris index against its closed form (AR(2) disturbance, d = 3).

Run: ``python benchmarks/bench_lifetime.py`` (about 2 minutes).
"""

import numpy as np
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.cases.lifetime import lifetime_case_d1, lifetime_case_d2
from casadi_oed.control_design import pid_for_model
from casadi_oed.diagnosis import (
    AdmissibleSet,
    JointOptions,
    diagnosis_rate,
    harris_index,
    joint_design,
    predicted_rate,
    separate_designs,
    two_scenario_initialisation,
)

N, RUNS = 2000, 200


def rates() -> None:
    for case, variance in ((lifetime_case_d1(), 0.1), (lifetime_case_d2(), 1.0)):
        admissible = AdmissibleSet(case.structure, case.controller, case.measure)
        for label, plant in (
            ("plant change", case.plant_change),
            ("disturbance", case.disturbance_change),
        ):
            mc = diagnosis_rate(
                plant,
                admissible,
                lambda rng, v=variance: np.sqrt(v) * rng.standard_normal(N),
                RUNS,
                seed=11,
            )
            info = oed.information_matrix(
                oed.Experiment.from_plant(plant, N, controller_id=case.controller), variance
            )
            pred = predicted_rate(admissible, plant.theta, info, 20000, rng=2)
            print(
                f"{case.name} {label:12s} J(G0)={admissible.performance(plant.theta):.3f} "
                f"P(decide H1): MC {mc.rate:.3f} ± {mc.standard_error:.3f}, "
                f"asymptotic {pred.rate:.3f} ± {pred.standard_error:.3f}"
            )


def joint() -> None:
    case = lifetime_case_d1()
    admissible = AdmissibleSet(case.structure, case.controller, case.measure)
    routine = oed.simulate(
        case.plant_change, np.zeros(4000), controller=case.controller, rng=np.random.default_rng(3)
    )
    sc = two_scenario_initialisation(case.structure, routine, case.theta_com)
    new = pid_for_model(case.structure, sc.theta_h1)
    h0, h1 = (
        oed.Experiment(
            case.structure, part.theta, part.noise_variance, N, controller_id=case.controller
        )
        for part in (sc.h0, sc.h1)
    )
    args, options = (admissible, h0, h1), JointOptions(n_candidates=5)
    j = joint_design(*args, 10.0, new, options=options)
    s = separate_designs(*args, 10.0, new, options=options)
    s0 = separate_designs(*args, 10.0, new, options=options, use_prior=False)
    for label, design in (("joint", j), ("separate", s), ("no prior", s0)):
        saving = 100 * (1 - j.total_cost / design.total_cost)
        print(
            f"{label:8s} total {design.total_cost:.4f} = det {design.cost_diagnosis:.4f} + id "
            f"{design.cost_reidentification:.4f}, omega* {design.omega_star:.4f}, H0 cost "
            f"{design.cost_diagnosis_h0:.4f}; joint saves {saving:.1f} %"
        )

    def excitation(rng):
        return j.diagnosis.realize(N, rng)

    det = diagnosis_rate(case.plant_change, admissible, excitation, RUNS, seed=21)
    fa = diagnosis_rate(case.disturbance_change, admissible, excitation, RUNS, seed=22)
    print(
        f"designed r_det: detection {det.rate:.3f} ± {det.standard_error:.3f}, "
        f"false alarm {fa.rate:.3f} ± {fa.standard_error:.3f}"
    )


def harris() -> None:
    a, b, d, sigma2 = np.array([1.0, -1.5, 0.7]), 0.8, 3, 0.1
    plant = oed.Plant(oed.ARX(na=2, nb=3, nk=d), np.concatenate([a[1:], b * a]), sigma2)
    for gain in (0.3, 0.8):
        char = np.zeros(d + 1)
        char[0], char[d] = 1.0, gain * b
        unit = np.zeros(20000)
        unit[0] = 1.0
        h = lfilter([1.0], np.convolve(a, char), unit)
        exact = h[:d] @ h[:d] / (h @ h)
        results = [
            harris_index(oed.simulate(plant, np.zeros(4000), controller=gain, rng=s).y, d, order=10)
            for s in range(200)
        ]
        index = np.array([r.index for r in results])
        covered = np.mean([r.lower <= exact <= r.upper for r in results])
        print(
            f"Harris index K={gain}: closed form {exact:.4f}, Monte Carlo mean {index.mean():.4f} "
            f"(sd {index.std():.4f}), 95 % interval coverage {covered:.3f}"
        )


if __name__ == "__main__":
    rates()
    harris()
    joint()
