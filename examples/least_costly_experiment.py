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
# Case C3 is Bombois (2013)'s (7.5): the ellipsoid of radius √χ_α around θ_init.
requirement = oed.RobustPerformanceConstraint(
    oed.ComplementarySensitivity(), 1.0, bound, omega, radius_factor=oed.SEED_RADIUS_FACTOR
)

designs = {}
for lags in case.lags:
    designs[f"MA, {lags} lag(s)"] = oed.least_costly_design(
        oed.Experiment(structure, theta, case.noise_variance, case.n_samples, setting="open"),
        [requirement],
        spectrum=oed.MASpectrum(lags),
        cost=oed.ExcitationCost.input_power(),
    )
for label, design in designs.items():
    print(f"{label:>14}: input power {design.cost:.5f}, check ratios {design.ratios}")

best = designs[f"MA, {case.lags[-1]} lag(s)"]
best.save(output / "c3_design.json")
figure, axis = plt.subplots(figsize=(7, 4))
oed.plot_spectra(designs, ax=axis)
figure.tight_layout()
figure.savefig(output / "c3_spectra.png", dpi=110)

# Run an experiment and validate C = 1 on the ellipsoid actually identified. The C3
# designs above are Bombois (2013)'s (7.5): they guarantee the requirement on the ellipsoid
# centred at θ_init = θ0, and validate on the identified U(θ̂) only about a quarter
# of the time (θ̂ falls on either side of θ0). The experiment we run is designed for
# twice the radius (the default radius_factor=2): it validates whenever θ0 ∈ U(θ̂),
# i.e. with probability α (tests/casadi_oed/design/test_design.py, 200 Monte Carlo runs).
robust = oed.RobustPerformanceConstraint(oed.ComplementarySensitivity(), 1.0, bound, omega)
run = oed.least_costly_design(
    oed.Experiment(structure, theta, case.noise_variance, case.n_samples, setting="open"),
    [robust],
    spectrum=oed.MASpectrum(case.lags[-1]),
    cost=oed.ExcitationCost.input_power(),
)
print(
    f"designed for twice the radius: input power {run.cost:.5f} "
    f"(Bombois (2013)'s (7.5): {best.cost:.5f})"
)
rng = np.random.default_rng(3)
plant = oed.Plant(structure, theta, case.noise_variance)
data = oed.simulate(plant, run.realize(rng=rng), rng=rng)
estimate = oed.identify(structure, data)
report = oed.validate_controller(
    oed.UncertaintyRegion(estimate.ellipsoid(0.95), structure),
    1.0,
    omega,
    bound,
    measure=oed.ComplementarySensitivity(),
)
verdict = "PASSED" if report.passed else "FAILED"
print(
    f"validation on the identified model {verdict}: worst |T| / bound = "
    f"{report.worst_ratio:.3f} (must be < 1), robustly stable {report.stable}"
)

# Self-check against the reference values (case C3, 1e-4 relative) and the validation.
failures = [
    f"M={lags}: {designs[f'MA, {lags} lag(s)'].cost} != {expected}"
    for lags, expected in zip(case.lags, case.min_power, strict=True)
    if abs(designs[f"MA, {lags} lag(s)"].cost - expected) > 1e-4 * expected
]
if not report.passed:
    failures.append(f"validation FAILED (worst |T| / bound = {report.worst_ratio:.3f})")
if failures:
    raise SystemExit("self-check FAILED: " + "; ".join(failures))
print("self-check passed: all C3 minimum powers reproduced, the identified model validates")
