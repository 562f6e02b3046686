"""Design an experiment for a model that is too simple: bias and variance together.

Run:  python examples/bias_aware_design.py [output-folder]

The true plant is fourth order (a slow pole pair and a resonance at 1.6 rad/sample);
the model is OE(2, 2). The requirement: relative model error |3 (G − G0)/G| ≤ 1 on
0.2..1.0 rad/sample with probability 0.95 from N = 1000 samples. The full-order
(variance-only) least costly design believes the model structure is right; the
bias-aware design knows the model converges to θ*(Φ_r) and bounds bias + spread.
Both designs are then run 400 times on the true plant and validated.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import casadi_oed as oed
from casadi_oed import bias

output = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output")
output.mkdir(parents=True, exist_ok=True)

scenario = bias.undermodelled_oe_scenario()
plant, structure = scenario.plant, scenario.structure
requirement, n = scenario.requirement, scenario.n_samples
spectrum = oed.MASpectrum(8)

# The full-order designer's model: the asymptotic OE(2, 2) of a white-noise pilot.
pilot = bias.asymptotic_model(structure, plant, 1.0)
variance_only = bias.variance_only_design(
    structure, pilot.theta, plant, requirement, n, spectrum=spectrum
).on_plant(plant)
aware = bias.bias_aware_design(structure, plant, requirement, n, spectrum=spectrum)

designs = {"variance-only (full order)": variance_only, "bias-aware": aware}
rates = {}
for label, design in designs.items():
    rate = bias.validation_rate(structure, plant, design.spectrum, requirement, n, seed=11)
    rates[label] = rate
    print(
        f"{label:>27}: input power {design.cost:.5f}, predicted max (bias + spread)/γ "
        f"{design.margin:.3f}, validated {rate.passed_runs}/{rate.n_runs} = {rate.rate:.3f} "
        f"± {rate.standard_error:.3f}"
    )
print(f"cost ratio bias-aware / variance-only = {aware.cost / variance_only.cost:.2f}")

figure = bias.plot_bias_design(designs)
name = oed.save_figure(figure, output / "bias_aware_design.png")
print(f"figure written: {output / name}")

# Self-check: the bias-aware design validates at the level asked, the full-order one does not.
failures = []
aware_rate, full_rate = rates["bias-aware"], rates["variance-only (full order)"]
if aware_rate.rate + 3 * aware_rate.standard_error < requirement.alpha:
    failures.append(f"bias-aware validation rate {aware_rate.rate:.3f} < alpha")
if full_rate.rate + 3 * full_rate.standard_error >= requirement.alpha:
    failures.append(f"variance-only validation rate {full_rate.rate:.3f} reaches alpha")
if failures:
    raise SystemExit("self-check FAILED: " + "; ".join(failures))
print("self-check passed: bias-aware validates at alpha, variance-only falls short")
