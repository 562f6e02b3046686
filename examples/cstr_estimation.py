"""Estimate the states and the uncertain β of do-mpc's CSTR from C_b and T_R alone.

Run:  python examples/cstr_estimation.py [output-folder]

do-mpc's CSTR (4 states, inputs F and Q_dot, parameters α and β) is run open
loop for 0.5 h under piecewise-constant inputs, the plant integrated by CVODES
at 1e-10 with the true α = β = 1. Only C_b (σ = 0.01 mol/l) and T_R (σ = 0.2 °C)
are measured. The extended Kalman filter and the moving-horizon estimator
(N = 10, IPOPT) start from a wrong state (C_a 30 % high, T_K 2.6 °C low) and a
wrong β = 1.1 (prior s.e. 0.1), estimate β as an augmented state, and are compared
with the model's open-loop prediction from the same prior. The identified β and
its covariance then give the parameter scenarios of a robust MPC (axes of the
95 % ellipsoid). Ends with self-checks: RMS errors below the noise level or three
filter standard errors, β̂ within 3 s.e. of the truth.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np

import mpc
from casadi_oed.plotting import save_figure
from mpc.process_cases import CSTR

SIGMA = np.array([0.01, 0.2])  # noise on C_b (mol/l) and T_R (°C)
MEASURED = ("C_b", "T_R")
N_STEPS, SKIP = 100, 20


def models():
    """The estimators' model (RK4) and the plant (CVODES), both measuring C_b and T_R."""
    process = CSTR.model()
    model = mpc.estimation_model(process, CSTR.t_step, measured=MEASURED)
    plant = mpc.estimation_model(
        process, CSTR.t_step, measured=MEASURED, method=mpc.Discretisation.CVODES
    )
    return model, plant


def prior_and_noise():
    """A wrong initial state and β, and the noise the estimators assume."""
    prior = mpc.EstimatorPrior(
        CSTR.x0 * np.array([1.3, 1.0, 1.0, 0.98]),
        np.diag([0.3, 0.05, 1.0, 4.0]) ** 2,
        parameters=[1.0, 1.1],
        estimated=["beta"],
        parameter_covariance=[[0.1**2]],
    )
    noise = mpc.NoiseCovariances(np.diag([1e-3, 1e-3, 0.05, 0.05]) ** 2, np.diag(SIGMA**2))
    return prior, noise


def inputs(seed=0):
    """Piecewise-constant F ∈ [5, 40] 1/h and Q_dot ∈ [−6000, −500] kW, 10 samples each."""
    rng = np.random.default_rng(seed)
    levels = np.column_stack(
        [rng.uniform(5, 40, N_STEPS // 10), rng.uniform(-6000, -500, N_STEPS // 10)]
    )
    return np.repeat(levels, 10, axis=0)


def estimate(model, plant, prior, noise, u):
    """Both estimators over the same run (same noise seed)."""
    estimators = {
        "EKF": mpc.ExtendedKalmanFilter(model, prior, noise),
        "MHE (N = 10)": mpc.MovingHorizonEstimator(
            model,
            prior,
            noise,
            settings=mpc.MHESettings(horizon=10),
            state_bounds=([0.0, 0.0, 50.0, 50.0], [5.0, 5.0, 200.0, 200.0]),
            parameter_bounds=([0.5], [1.5]),
        ),
    }
    runs = {
        label: mpc.run_with_estimator(
            plant,
            estimator,
            u,
            N_STEPS,
            x0=CSTR.x0,
            parameters=CSTR.parameters,
            noise_std=SIGMA,
            rng=5,
        )
        for label, estimator in estimators.items()
    }
    return estimators, runs


def report(runs, open_loop):
    """Print RMS errors and β̂ ± s.e.; return the failed self-checks."""
    failures = []
    first = next(iter(runs.values()))
    open_rms = np.sqrt(np.mean((open_loop - first.states)[SKIP:] ** 2, axis=0))
    print(
        "RMS state error (t >= 0.1 h):",
        dict(zip(first.state_names, open_rms.round(4).tolist(), strict=True)),
        "open-loop prediction",
    )
    for label, run in runs.items():
        rms = run.rms_error(SKIP)
        se = np.sqrt(np.mean(run.state_standard_errors()[SKIP:] ** 2, axis=0))
        beta, beta_se = run.parameters[-1, 1], np.sqrt(run.covariances[-1][-1, -1])
        print(
            f"{label:14s}",
            dict(zip(run.state_names, rms.round(4).tolist(), strict=True)),
            f"beta = {beta:.4f} ± {beta_se:.4f} (true 1)",
        )
        if rms[1] > SIGMA[0] or rms[2] > SIGMA[1]:
            failures.append(f"{label}: measured-state RMS above the noise σ")
        if rms[0] > 3 * se[0] or rms[3] > 3 * se[3]:
            failures.append(f"{label}: unmeasured-state RMS above 3 filter s.e.")
        if abs(beta - 1.0) > 3 * beta_se:
            failures.append(f"{label}: beta more than 3 s.e. from the truth")
        if any(not record.success for record in run.records):
            failures.append(f"{label}: failed estimator steps")
    return failures


def scenarios(estimator):
    """The robust-MPC scenarios of the identified β (axes of its 95 % ellipsoid)."""
    found = mpc.scenarios_from_ellipsoid(estimator, 0.95)
    full = found.full_parameters(estimator.parameters, [1])
    print("beta scenarios (95 % axes):", found.points.ravel().round(4), "-> p rows", full.shape)


def plot(runs, open_loop, output):
    """Estimated against true states and β, and the errors; the figures saved as PNG."""
    names = []
    for errors, title, stem in (
        (False, "estimates", "cstr_estimation"),
        (True, "estimation errors", "cstr_estimation_errors"),
    ):
        axes = mpc.plot_estimation(
            runs,
            sampling_time=CSTR.t_step,
            open_loop=open_loop,
            parameter=1,
            measured=(1, 2),
            true_parameter=1.0,
            errors=errors,
        )
        axes[0].set_title(f"do-mpc's CSTR, C_b and T_R measured: {title} (band: MHE ±2 s.e.)")
        axes[-1].set_xlabel("time (h)")
        if errors:
            for axis, se in zip(axes, (0.03, 0.03, 0.6, 1.0, 0.05), strict=True):
                axis.set_ylim(-se, se)
        names.append(save_figure(axes[0].figure, output / f"{stem}.png"))
    return names


def main():
    output = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output")
    output.mkdir(parents=True, exist_ok=True)
    model, plant = models()
    prior, noise = prior_and_noise()
    u = inputs()
    open_loop = mpc.predict_open_loop(model, prior.state, prior.parameters, u)
    estimators, runs = estimate(model, plant, prior, noise, u)
    runs = {label: runs[label] for label in ("MHE (N = 10)", "EKF")}
    failures = report(runs, open_loop)
    scenarios(estimators["MHE (N = 10)"])
    print("figures:", ", ".join(plot(runs, open_loop, output)))
    if failures:
        raise SystemExit("self-check FAILED: " + "; ".join(failures))
    print("self-checks passed")


if __name__ == "__main__":
    main()
