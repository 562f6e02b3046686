"""Monte Carlo of the CSTR's informed process MPC: is (7.7) met on every run, judged independently?

Each run is one closed loop of the informed MPC of
:func:`mpc.process_cases.cstr_information` (do-mpc's CSTR, θ = (α, β), R =
χ²₀.₉₅(2)/δ² · I for ±δ = ±1 %, a 40-sample window from do-mpc's x0) with its own
measurement noise (seed = run index; all four states measured with
:data:`mpc.process_cases.CSTR_NOISE` and fed back as measured, x̂ = y), next to the
plain MPC on the same noise. After each run the information of the applied inputs
is recomputed independently — central finite differences of CVODES simulations
(:func:`mpc.process_information.simulated_information`), not the MPC's transcription
nor its tracker — and the margin λ_min(T (P⁻¹ − R) Tᵀ) is recorded (≥ 0: met).

A second, statistical check: from each run's noisy outputs, (α, β) are estimated
by output-error least squares (Gauss–Newton from the nominal values, the
predictor simulated by CVODES from the known x0). If P⁻¹ is the information of the
data, the normalised errors (θ̂ − θ₀)ᵀ P⁻¹ (θ̂ − θ₀) are about χ²(2), so about 95 %
of the runs fall inside the 95 % ellipsoid (binomial spread over 50 runs:
±√(0.95 · 0.05/50) ≈ ±3 %), and — the point of (7.7) — inside the required
accuracy Σ ((θ̂_i − θ₀_i)/δ)² ≤ 1 at least as often.

    PYTHONPATH=. python benchmarks/bench_process_information_montecarlo.py            # 50 runs
    PYTHONPATH=. python benchmarks/bench_process_information_montecarlo.py --runs 10
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from casadi_oed.uncertainty import chi2_quantile, information_margin
from mpc.process_cases import CSTR, CSTR_NOISE, cstr_controller, cstr_information, cstr_model
from mpc.process_information import ProcessInformation, simulated_information
from mpc.process_simulation import ProcessSimulator, run_process_loop

WINDOW = 40
ACCURACY = 0.01


def _outputs(theta: np.ndarray, inputs: np.ndarray, step, output) -> np.ndarray:
    """ŷ(t) = h(x(t; θ)), t = 0..N−1, simulated from the known x0 with the applied inputs."""
    x, rows = CSTR.x0.copy(), []
    for t in range(WINDOW):
        rows.append(np.asarray(output(x, np.zeros(0), inputs[t], theta)).ravel())
        if t + 1 < WINDOW:
            x = np.asarray(step(x, inputs[t + 1], theta)).ravel()
    return np.array(rows)


def estimate(measured: np.ndarray, inputs: np.ndarray, iterations: int = 4) -> np.ndarray:
    """Output-error Gauss–Newton estimate of θ = (α, β) from N samples of the four outputs."""
    model = cstr_model()
    step, output = model.step_function(CSTR.t_step, tolerance=1e-10), model.functions["output"]
    weights = 1.0 / CSTR_NOISE**2
    theta = CSTR.parameters.copy()
    for _ in range(iterations):
        predicted = _outputs(theta, inputs, step, output)
        psi = np.zeros((WINDOW, 4, 2))
        for i in range(2):
            h = 1e-5
            up, down = theta.copy(), theta.copy()
            up[i] += h
            down[i] -= h
            psi[:, :, i] = (
                _outputs(up, inputs, step, output) - _outputs(down, inputs, step, output)
            ) / (2 * h)
        normal = np.einsum("tji,j,tjl->il", psi, weights, psi)
        gradient = np.einsum("tji,j,tj->i", psi, weights, measured - predicted)
        theta = theta + np.linalg.solve(normal, gradient)
    return theta


def _run(controller, information: ProcessInformation, seed: int) -> dict[str, float]:
    controller.reset()
    plant = ProcessSimulator(
        cstr_model(), CSTR.t_step, p=CSTR.parameters, noise=CSTR_NOISE, seed=seed
    )
    log = run_process_loop(controller, plant, WINDOW, x0=CSTR.x0, estimator=lambda y, u: y)
    inputs = np.vstack([np.zeros(2), log.u])
    matrix = simulated_information(
        cstr_model(), information, CSTR.t_step, x_initial=CSTR.x0, inputs=inputs
    )
    theta = estimate(log.y, inputs)
    error = theta - CSTR.parameters
    return {
        "margin": float(information_margin(matrix, information.requirement)),
        "logged": float(log.information_margin[-1]),
        "failed": int((~log.success).sum()),
        "normalised": float(error @ matrix @ error),
        "accuracy": float(np.sum((error / ACCURACY) ** 2)),
        "T_R max": float(log.x[:, 2].max()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    args = parser.parse_args()
    information = cstr_information(WINDOW, ACCURACY)
    controllers = {"informed": cstr_controller(information=information), "plain": cstr_controller()}
    results: dict[str, list[dict[str, float]]] = {label: [] for label in controllers}
    start = time.process_time()
    for seed in range(args.runs):
        for label, controller in controllers.items():
            results[label].append(_run(controller, information, seed))
        row = results["informed"][-1]
        print(
            f"run {seed:2d}: informed margin {row['margin']:+.4f}, plain "
            f"{results['plain'][-1]['margin']:+.4f}",
            flush=True,
        )
    print(f"{args.runs} runs of {WINDOW} steps each, {time.process_time() - start:.0f} s CPU")
    chi2 = chi2_quantile(0.95, 2)
    for label, rows in results.items():
        margin = np.array([row["margin"] for row in rows])
        normalised = np.array([row["normalised"] for row in rows])
        accuracy = np.array([row["accuracy"] for row in rows])
        print(
            f"{label:8s} independent λ_min(T (P⁻¹ − R) Tᵀ): min {margin.min():+.4f}, median "
            f"{np.median(margin):+.4f}, max {margin.max():+.4f}; met on "
            f"{np.sum(margin >= 0)}/{len(rows)} runs; failed steps "
            f"{sum(row['failed'] for row in rows)}; max T_R "
            f"{max(row['T_R max'] for row in rows):.2f} °C"
        )
        print(
            f"{'':8s} θ̂ inside the 95 % ellipsoid of its P: {np.mean(normalised <= chi2):.2f} "
            f"(mean normalised error {normalised.mean():.2f}, χ²(2) mean 2); "
            f"within ±{ACCURACY:.0%} (Σ((θ̂−θ₀)/δ)² ≤ 1): {np.mean(accuracy <= 1):.2f}"
        )
    logged = np.array([row["logged"] for row in results["informed"]])
    independent = np.array([row["margin"] for row in results["informed"]])
    print(
        f"informed: largest |logged margin − independent margin| "
        f"{np.abs(logged - independent).max():.2e}"
    )


if __name__ == "__main__":
    main()
