"""Robust multi-stage MPC of do-mpc's CSTR with scenarios from the identified ellipsoid.

Run:  python examples/cstr_multistage.py [output-folder] [plants]

1. Identify: a short open-loop experiment on the CSTR (6 samples, 0.03 h, two
   input levels; C_b and T_R measured with σ = 0.01 mol/l and 0.5 °C) and an
   extended Kalman filter estimating α and β as augmented states give θ̂ and its
   covariance P, hence the 95 % ellipsoid U (Bombois (2013) (6.8)).
2. Scenarios: U's centre and its four axis vertices (``scenarios_from_ellipsoid``).
3. Controllers: do-mpc's CSTR template with the soft bound tightened to T_R ≤ 134.4 °C
   (so that 6 steps from do-mpc's x0 reach it): the nominal MPC predicting with θ̂,
   and the multi-stage MPC over the five scenarios (robust horizon 1).
4. Plants: draws of N(θ̂, P) inside U (12 unless given); both closed loops on each (6 steps).
5. Report and figure: T_R of every plant under each controller with the bound
   (violating plants in red); violations, largest excess, CPU time per step.
Self-check: the multi-stage MPC violates the bound on no more plants than the
nominal one, and by less.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np

import mpc
from casadi_oed.plotting import save_figure
from mpc.process_cases import CSTR, cstr_controller

SIGMA = np.array([0.01, 0.5])  # noise on C_b (mol/l) and T_R (°C)
BOUND, STEPS, SAMPLES = 134.4, 6, 6
IDENTIFIED_PLANT = np.array([0.99, 1.03])  # the (α, β) of the experiment's plant


def identify():
    """θ̂ = (α̂, β̂) and P from a 6-sample experiment and the EKF."""
    process = CSTR.model()
    measured = ("C_b", "T_R")
    model = mpc.estimation_model(process, CSTR.t_step, measured=measured)
    plant = mpc.estimation_model(
        process, CSTR.t_step, measured=measured, method=mpc.Discretisation.CVODES
    )
    prior = mpc.EstimatorPrior(
        CSTR.x0,
        np.diag([0.05, 0.02, 0.5, 0.5]) ** 2,
        parameters=[1.0, 1.0],
        estimated=["alpha", "beta"],
        parameter_covariance=np.diag([0.03, 0.1]) ** 2,
    )
    noise = mpc.NoiseCovariances(np.diag([1e-3, 1e-3, 0.05, 0.05]) ** 2, np.diag(SIGMA**2))
    rng = np.random.default_rng(0)
    levels = np.column_stack([rng.uniform(5, 40, 2), rng.uniform(-6000, -500, 2)])
    ekf = mpc.ExtendedKalmanFilter(model, prior, noise)
    mpc.run_with_estimator(
        plant,
        ekf,
        np.repeat(levels, SAMPLES // 2, axis=0),
        SAMPLES,
        x0=CSTR.x0,
        parameters=IDENTIFIED_PLANT,
        noise_std=SIGMA,
        rng=5,
    )
    theta, covariance = ekf.parameters.copy(), ekf.covariance[4:, 4:].copy()
    se = np.sqrt(np.diag(covariance))
    correlation = covariance[0, 1] / (se[0] * se[1])
    print(
        f"identified: alpha = {theta[0]:.4f} ± {se[0]:.4f}, beta = {theta[1]:.4f} ± {se[1]:.4f}"
        f" (correlation {correlation:.2f})"
    )
    return ekf, theta, covariance


def scenarios(ekf):
    """U's centre and axis vertices as full (α, β) vectors."""
    found = mpc.scenarios_from_ellipsoid(ekf, 0.95)
    print("scenarios (95 % axes):", found.points.round(4).tolist())
    return mpc.ScenarioSet.from_ellipsoid(found, CSTR.model())


def controllers(theta, scenario_set):
    """The nominal MPC at θ̂ and the multi-stage MPC over the scenarios."""
    return {
        "nominal MPC at θ̂": cstr_controller(soft_bound=BOUND, scenarios=[theta]),
        "multi-stage MPC (5 scenarios of U)": cstr_controller(
            soft_bound=BOUND, scenarios=scenario_set
        ),
    }


def plants(theta, covariance, count):
    """``count`` draws of N(θ̂, P) inside U (seed 1)."""
    return mpc.scenarios_from_ellipsoid(
        (theta, covariance), 0.95, method=mpc.ScenarioMethod.SAMPLED, n_samples=count, rng=1
    ).points


def report(studies):
    """Print the violations and times; return the failed self-checks."""
    for study in studies.values():
        print(
            f"{study.label:36s} violations {study.violations:3d} / {len(study.excess)}, "
            f"max excess {study.excess.max():.3f} °C, failed solves {study.failed}, "
            f"CPU per step {np.median(study.cpu_time) * 1e3:.0f} ms (median)"
        )
    nominal, robust = studies.values()
    ratio = np.median(robust.cpu_time) / np.median(nominal.cpu_time)
    print(f"CPU ratio multi-stage / nominal: {ratio:.2f}")
    failures = []
    if robust.violations > nominal.violations or robust.excess.max() > nominal.excess.max():
        failures.append("the multi-stage MPC violates the bound more than the nominal MPC")
    if robust.failed:
        failures.append("failed multi-stage solves")
    return failures


def main():
    output = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output")
    count = int(sys.argv[2]) if len(sys.argv) > 2 else 12
    output.mkdir(parents=True, exist_ok=True)
    ekf, theta, covariance = identify()
    scenario_set = scenarios(ekf)
    studies = mpc.compare_over_plants(
        controllers(theta, scenario_set),
        CSTR.model(),
        plants(theta, covariance, count),
        STEPS,
        x0=CSTR.x0,
        t_step=CSTR.t_step,
        state=2,
        upper=BOUND,
    )
    failures = report(studies)
    figure = mpc.plot_bound_traces(studies, t_step=CSTR.t_step, name="T_R [°C]", unit=" °C")
    figure.suptitle(f"do-mpc's CSTR, {count} plants drawn from the identified 95 % ellipsoid")
    figure.tight_layout()
    print("figure:", save_figure(figure, output / "cstr_multistage.png"))
    if failures:
        raise SystemExit("self-check FAILED: " + "; ".join(failures))
    print("self-checks passed")


if __name__ == "__main__":
    main()
