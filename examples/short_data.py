"""Short data: the exact sign-perturbed-sums region against the asymptotic ellipsoid.

Run:  python examples/short_data.py [output-folder]

Two 2-parameter models identified from very short records with Gaussian noise:
FIR y = θ1 u(t−1) + θ2 u(t−2) + e from N = 12 samples, and ARX
y = −a1 y(t−1) + b1 u(t−1) + e from N = 25. For each, the 95 % sign-perturbed-sums
region of Csáji, Campi and Weyer (exact at every N; for FIR with its cheap bounding
ellipsoid) is drawn with the asymptotic 95 % ellipsoid (6.8) of Bombois (2013), whose
level is only right as N → ∞. Then 500 records per model measure how often each
region contains θ0. Writes sps_region.png; ends with a self-check.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import casadi_oed as oed
from casadi_oed import finite_sample as fs

output = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output")
output.mkdir(parents=True, exist_ok=True)

models = {
    "FIR": (oed.FIR(nb=2), np.array([1.0, 0.5]), 12),
    "ARX": (oed.ARX(na=1, nb=1), np.array([-0.7, 0.5]), 25),
}
figure, axes = plt.subplots(1, 2, figsize=(11, 5))
failures = []
for axis, (label, (structure, theta, n)) in zip(axes, models.items(), strict=True):
    plant = oed.Plant(structure, theta, 1.0)
    r = np.random.default_rng(0).standard_normal(n)
    data = oed.simulate(plant, r, rng=7)
    region = fs.sps_region(structure, data, rng=1)
    ellipsoid = oed.identify(structure, data).ellipsoid(region.confidence)
    limits = None
    if structure.na:  # an ARX region has no cheap outer bound: size the plot on U
        half = 2.2 * np.sqrt(ellipsoid.chi2 * np.diag(ellipsoid.covariance))
        limits = np.stack([ellipsoid.center - half, ellipsoid.center + half], axis=1)
    fs.plot_sps_region(region, ellipsoid=ellipsoid, true_theta=theta, limits=limits, ax=axis)
    coverage = fs.sps_coverage(plant, r, runs=fs.RunSettings(n_runs=500, seed=2, n_jobs=1))
    print(
        f"{label}, N = {n}: θ0 in SPS {region.contains(theta)}, in U {ellipsoid.contains(theta)}; "
        f"coverage over 500 records: SPS {coverage.sps / 500:.3f}, asymptotic ellipsoid "
        f"{coverage.ellipsoid / 500:.3f} (both at level {region.confidence})"
    )
    if not region.contains(region.theta_ls):
        failures.append(f"{label}: the least-squares estimate is outside its SPS region")
    if abs(coverage.sps / 500 - 0.95) > 3 * np.sqrt(0.95 * 0.05 / 500):
        failures.append(f"{label}: SPS coverage {coverage.sps / 500} is not 0.95 within 3 s.e.")
figure.suptitle("95 % regions from short records: exact SPS against the asymptotic ellipsoid")
print("figure:", oed.save_figure(figure, output / "sps_region.png"))
if failures:
    raise SystemExit("self-check FAILED: " + "; ".join(failures))
print("self-check passed: the SPS regions hold their estimates and cover θ0 at 0.95")
