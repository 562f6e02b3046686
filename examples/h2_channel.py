"""Equalising an identified telecommunication channel: robust H2 filter and training sequence.

Run:  python examples/h2_channel.py [output-folder]

A 4-tap channel G0(z) = 0.3 + z⁻¹ + 0.9 z⁻² + 0.2 z⁻³ carries white symbols (variance
1) to a receiver with white noise (variance 0.01); an FIR equaliser of 10 taps
reconstructs u(t − 3). Bombois (2013) chapter 12 (J.13, J.22):

1. a short white training sequence (N = 30) gives θ̂ and the 95 % ellipsoid U (6.8);
2. the worst-case H2 performance (6.14) over D of the nominal (Wiener) filter of θ̂ and
   of the robust filter (minimum of the frequency-wise S-procedure bound): the bound,
   the exact FIR worst case and the maximum over 20 000 sampled channels of D;
3. the training sequence of least expected equalisation degradation for the next
   training (N = 100, power 1) against white noise of the same power, predicted and
   in 500 Monte Carlo runs each;
4. the least costly training sequence (7.4)–(7.5) that guarantees an extra error
   variance V(θ̂) ≤ γ = 2e-3 on the 95 % ellipsoid ((9.8)–(9.9)), against the power
   white noise needs for the same guarantee.

Writes h2_channel.png; ends with a self-check.
"""

import functools
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import casadi_oed as oed
from casadi_oed import channel as ch

output = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output")
output.mkdir(parents=True, exist_ok=True)

structure = oed.FIR(nb=4, nk=0)
theta0 = np.array([0.3, 1.0, 0.9, 0.2])
noise_variance, n_taps = 0.01, 10
plant = oed.Plant(structure, theta0, noise_variance)

# 1. A short white training sequence, the estimate and its region D.
training = np.random.default_rng(0).standard_normal(30)
estimate = oed.identify(structure, oed.simulate(plant, training, rng=1))
region = oed.UncertaintyRegion(estimate.ellipsoid(0.95), structure)
print(f"θ̂ = {np.round(estimate.theta, 4)}, θ0 in U: {region.ellipsoid.contains(theta0)}")

# 2. Nominal against robust filter; the bound against the exact worst case and sampling.
design_grid = ch.DeconvolutionSetting(delay=3, noise_variance=noise_variance, n_grid=64)
fine = ch.DeconvolutionSetting(delay=3, noise_variance=noise_variance, n_grid=512)
nominal = ch.nominal_equaliser(structure, estimate.theta, design_grid, n_taps)
robust = ch.robust_equaliser(region, design_grid, n_taps)
print(f"robust SDP ({robust.solver}): bound {robust.bound:.6f}, a-posteriori {robust.check:.6f}")
samples = np.vstack([region.sample(15_000, rng=2, surface=True), region.sample(5_000, rng=3)])
results, rows = {}, {}
for label, equaliser in (("nominal", nominal), ("robust", robust.equaliser)):
    results[label] = oed.h2_worst_case(region, equaliser, fine)
    exact = oed.fir_h2_worst_case(region, equaliser, fine)
    sampled = oed.h2_performance(structure, samples, equaliser, fine).max()
    true = oed.h2_performance(structure, theta0, equaliser, fine)
    rows[label] = (results[label].bound, exact.value, sampled, results[label].nominal, true)
    print(
        f"{label:8s} filter: bound {results[label].bound:.5f} ≥ exact J_WC {exact.value:.5f} "
        f"≥ sampled max {sampled:.5f} "
        f"(gap of the bound {results[label].bound / exact.value - 1:.2%}); "
        f"J on θ̂ {results[label].nominal:.5f}, on θ0 {true:.5f}"
    )

# 3. The next training sequence: designed for θ̂ against white noise of the same power.
design = ch.design_training_sequence(
    structure, estimate.theta, design_grid, n_taps, ch.TrainingSetting(n_samples=100)
)
truth = ch.TrainingDesign(**{**design.__dict__, "theta": theta0})  # runs on the true channel
n_runs = 500
degradation = {}
for label, coefficients in (("designed", None), ("white", design.white_coefficients)):
    trial = functools.partial(ch.degradation_trial, design=truth, coefficients=coefficients)
    result = oed.run_monte_carlo(trial, n_runs, seed=4, n_jobs=1, progress=False)
    degradation[label] = result.stack("degradation")
difference = degradation["white"].mean() - degradation["designed"].mean()
error = np.sqrt(sum(d.var(ddof=1) for d in degradation.values()) / n_runs)
print(
    f"training, N = 100, power 1: predicted degradation designed {design.expected_degradation:.3e}"
    f", white {design.white_expected_degradation:.3e} (gain {design.gain:.2f}); Monte Carlo "
    f"({n_runs} runs each) designed {degradation['designed'].mean():.3e}, white "
    f"{degradation['white'].mean():.3e}, difference {difference / error:.1f} s.e."
)

# 4. The cheapest training sequence with a guaranteed equalisation.
requirement = ch.DegradationRequirement(gamma=2e-3, alpha=0.95)
cheapest = ch.least_costly_training(
    structure, estimate.theta, design_grid, n_taps, requirement, ch.TrainingSetting(n_samples=100)
)
print(
    f"least costly training for V(θ̂) ≤ {requirement.gamma:g} on U: power {cheapest.power:.3f} "
    f"(checked: {cheapest.design.passed}), white noise needs {cheapest.white_power:.3f} "
    f"({cheapest.saving:.2f}×)"
)

figure, axes = plt.subplots(2, 1, figsize=(8, 8), layout="constrained")
ch.plot_equalisation(results, ax=axes[0])
axes[0].set_title(
    "Reconstruction-error spectrum over D: worst case per ω (solid), nominal (dashed)"
)
ch.plot_training_spectrum(design, ax=axes[1])
axes[1].set_title("Training spectrum of least expected equalisation degradation (N = 100)")
print("figure:", oed.save_figure(figure, output / "h2_channel.png"))

failures = []
for label, (bound, exact, sampled, _, _) in rows.items():
    if not sampled <= exact <= bound:
        failures.append(f"{label}: sampled {sampled} ≤ exact {exact} ≤ bound {bound} fails")
if not rows["robust"][0] < rows["nominal"][0] or not rows["robust"][1] < rows["nominal"][1]:
    failures.append("the robust filter's worst case is not below the nominal filter's")
if robust.check_gap > 1e-4:
    failures.append(f"the robust SDP's bound is off its a-posteriori check by {robust.check_gap}")
if not cheapest.design.passed or not cheapest.saving > 1.0:
    failures.append(
        f"least costly training: passed {cheapest.design.passed}, saving {cheapest.saving}"
    )
if not difference > 3 * error:
    failures.append(
        f"the designed training is not better than white by 3 s.e. ({difference / error})"
    )
if failures:
    raise SystemExit("self-check FAILED: " + "; ".join(failures))
print("self-check passed: bounds hold over D, the robust filter and the training sequence win")
