"""Identify the Landau flexible transmission in closed loop, with its uncertainty.

Run:  python examples/identify_closed_loop.py [output-folder]

A controller engineer's first script: excite the loop u = r − C_id y with white
noise, identify an ARX(4, 2, 3) model, build the 95 % ellipsoid U (6.8) and the
region D (6.9), check the residuals, and plot the Bode diagram with its
uncertainty band. Ends with a self-check against the asymptotic theory (6.6).
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import casadi_oed as oed
from casadi_oed.cases import landau_controller, landau_plant

output = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output")
output.mkdir(parents=True, exist_ok=True)

plant = landau_plant()  # ARX, σ_e² = 0.1 (case C1)
controller = landau_controller()  # documented PID, modulus margin 0.71
rng = np.random.default_rng(2026)
data = oed.simulate(plant, rng.standard_normal(3000), controller=controller, rng=rng)
data.save(output / "landau_experiment.npz")

estimate = oed.identify(plant.structure, data)
ellipsoid = estimate.ellipsoid(alpha=0.95)
region = oed.UncertaintyRegion(ellipsoid, plant.structure)
residuals = oed.residual_tests(estimate, data)
print("θ̂ =", np.round(estimate.theta, 5))
print("σ(θ̂) =", np.round(np.sqrt(np.diag(estimate.covariance)), 5))
print("θ0 in U:", ellipsoid.contains(plant.theta), "| residuals white:", residuals.white)

figure, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
oed.plot_bode_uncertainty(
    region, np.geomspace(1e-3, np.pi, 600), true_theta=plant.theta, sampling_time=0.05, ax=axes
)
figure.tight_layout()
figure.savefig(output / "landau_bode_uncertainty.png", dpi=110)

# Self-check: the estimated covariance (6.7) is close to the asymptotic one (6.6).
asymptotic = np.linalg.inv(
    oed.information_matrix(
        oed.Experiment.from_plant(plant, data.n_samples, controller_id=controller), 1.0
    )
)
error = np.linalg.norm(estimate.covariance - asymptotic) / np.linalg.norm(asymptotic)
print(f"relative difference between (6.7) and (6.6): {error:.3f}")
if error > 0.3:
    raise SystemExit(f"self-check failed: (6.7) and (6.6) differ by {error:.2f}")
