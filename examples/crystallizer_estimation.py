"""Estimate crystallisation kinetics batch by batch, with the prior of the earlier batches.

Run:  python examples/crystallizer_estimation.py [output-folder]

The C6b K₂SO₄ crystalliser of the reference cases (De Moraes et al. 2023):
mean length Ln, spread CV and concentration C measured every minute of a 30 min
batch. First the identifiability report before any data: the growth constant
kg and the growth-law coefficients a, b enter only as kg·a and kg·b, and the
report names the combination the data cannot separate. With kg fixed, the
growth kinetics (k2, a, b) of a "true" plant that differs from the nominal
model are estimated from a first batch, then re-estimated after a second batch
with a different cooling profile, the first estimate acting as the prior
(Bombois (2013), (9.1)); the covariance follows (9.2). Ends with a self-check: the true
kinetics lie in the final 99.9 % ellipsoid and the second batch shrank it.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from casadi_oed.errors import NotInformativeError
from casadi_oed.nonlinear import (
    BatchExperiment,
    estimate,
    fisher_information,
    identifiability,
    simulate_batch,
)
from casadi_oed.uncertainty import chi2_quantile
from crystallization import c6b_hold_profile, c6b_model

output = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output")
output.mkdir(parents=True, exist_ok=True)
rng = np.random.default_rng(2023)
minutes = np.arange(1.0, 30.01, 1.0)
noise = [0.05**2, 0.01**2, 1e-4**2]  # Ln (µm), CV, C (g/cm³)
MEASURED = ("Ln", "CV", "C")

# 1. Before any data: which kinetic combinations can these measurements identify?
full = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1"])
nominal_batch = BatchExperiment(c6b_hold_profile(), minutes, noise, MEASURED)
print("identifiability of", full.parameter_names, ":")
print("  ", identifiability(fisher_information(full, nominal_batch)))
try:
    estimate(full, simulate_batch(full, nominal_batch, rng=rng))
    raise SystemExit("self-check failed: the collinear kg·a, kg·b went undetected")
except NotInformativeError as error:
    print("   estimation refused:", str(error).split(";")[1].strip())

# 2. kg fixed: estimate (k2, a, b) of a plant whose growth differs from the model.
model = c6b_model(fixed=["ka", "kb", "kc", "kd", "k1", "kg"])
plant = {"k2": 1.95, "a": 0.53, "b": 6.9}
truth = model.theta_from(plant)
second_batch = BatchExperiment(c6b_hold_profile([32.0, 26.0, 30.0, 18.0]), minutes, noise, MEASURED)
first = simulate_batch(model, nominal_batch, truth, rng=rng)
second = simulate_batch(model, second_batch, truth, rng=rng)
after_one = estimate(model, first)
after_two = estimate(model, second, prior=after_one, theta_init=after_one.theta)
for label, result in (("after batch 1", after_one), ("after batch 2", after_two)):
    values = model.physical(result.theta)
    spread = np.sqrt(np.diag(result.covariance))
    text = ", ".join(
        f"{name} = {values[name]:.4g} (±{100 * s:.2f} %)"
        for name, s in zip(["k2", "a", "b"], spread, strict=True)
    )
    print(f"{label}: {text}; det P = {np.linalg.det(result.covariance):.3g}")
print("plant:", plant)

# 3. Figure: measured and fitted outputs of both batches.
figure, axes = plt.subplots(1, 3, figsize=(12, 3.5))
for batch, colour in ((first, "C0"), (second, "C1")):
    fitted = model.simulate(batch.experiment.profile, minutes, after_two.theta).outputs
    for column, (axis, label) in enumerate(zip(axes, ["Ln (µm)", "CV", "C (g/cm³)"], strict=True)):
        axis.plot(minutes, batch.measurements[:, column], ".", color=colour)
        axis.plot(minutes, fitted[:, column], "-", color=colour)
        axis.set_xlabel("time (min)")
        axis.set_title(label)
figure.tight_layout()
figure.savefig(output / "crystallizer_estimation.png", dpi=120)

# 4. Self-check.
error = after_two.theta - truth
distance = float(error @ after_two.information @ error)
limit = chi2_quantile(0.999, 3)
if distance > limit:
    raise SystemExit(
        f"self-check failed: the plant is outside the 99.9 % ellipsoid ({distance:.1f})"
    )
if not np.linalg.det(after_two.covariance) < np.linalg.det(after_one.covariance):
    raise SystemExit("self-check failed: the second batch did not shrink the covariance (9.2)")
print(f"self-check passed: (θ̂ − θ0)ᵀ P⁻¹ (θ̂ − θ0) = {distance:.2f} < χ²_0.999(3) = {limit:.2f}")
