"""Design the least costly open-loop experiment for a robust-performance goal (case C3).

Run:  python examples/least_costly_experiment.py [output-folder]

Plant G0 = 0.36 z⁻¹/(1 − 0.7 z⁻¹), σ_e² = 0.1, N = 500. Requirement: the
controller C = 1 keeps |T(θ)| ≤ 1.05 |T(θ0)| for every θ of the 95 % ellipsoid
the experiment will deliver. We minimise the input power over MA spectra of
increasing length, realise the best one, run the experiment and validate the
controller on the model we actually identify. Ends with a self-check against the
reference values of case C3.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import casadi_oed as oed
from casadi_oed.cases import case_c3

output = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output")
output.mkdir(parents=True, exist_ok=True)

case = case_c3()
structure, theta = oed.OE(nb=1, nf=1), np.asarray(case.theta0)
omega = np.asarray(case.omega)
g, _ = structure.freqresp(theta, omega)
bound = case.relative_bound * np.abs(g / (1 + g))
requirement = oed.RobustPerformanceConstraint(oed.ComplementarySensitivity(), 1.0, bound, omega)

designs = {}
for lags in case.lags:
    designs[f"MA, {lags} lag(s)"] = oed.least_costly_design(
        structure,
        theta,
        case.noise_variance,
        case.n_samples,
        [requirement],
        spectrum=oed.MASpectrum(lags),
        cost=oed.ExcitationCost.input_power(),
        setting="open",
    )
for label, design in designs.items():
    print(f"{label:>14}: input power {design.cost:.5f}, check margin {design.margins}")

best = designs[f"MA, {case.lags[-1]} lag(s)"]
best.save(output / "c3_design.json")
figure, axis = plt.subplots(figsize=(7, 4))
oed.plot_spectra(designs, ax=axis)
figure.tight_layout()
figure.savefig(output / "c3_spectra.png", dpi=110)

# Run the designed experiment and validate C = 1 on the identified ellipsoid.
rng = np.random.default_rng(3)
plant = oed.Plant(structure, theta, case.noise_variance)
data = oed.simulate(plant, best.realize(rng=rng), rng=rng)
estimate = oed.identify(structure, data)
report = oed.validate_controller(
    estimate.ellipsoid(0.95), structure, 1.0, omega, bound, measure=oed.ComplementarySensitivity()
)
print(f"validation on the identified model: worst |T| / bound = {report.worst_ratio:.3f}")

# Self-check against the reference values (case C3, 1e-4 relative).
for lags, expected in zip(case.lags, case.min_power, strict=True):
    found = designs[f"MA, {lags} lag(s)"].cost
    if abs(found - expected) > 1e-4 * expected:
        raise SystemExit(f"self-check failed for M={lags}: {found} != {expected}")
print("self-check passed: all C3 minimum powers reproduced")
