"""Choose an ARX order and delay from data, identify, and validate on fresh data.

The workflow of MATLAB's ``idinput`` → ``delayest`` → ``arxstruc``/``selstruc`` →
``arx`` → ``compare`` → ``spa`` on the Landau plant (case C1) in open loop:

1. excite with a PRBS and record with the sampling time (Ts = 0.05 s);
2. split into estimation and validation halves, estimate the delay, search the
   orders by MDL;
3. identify the chosen structure with its covariance (6.7) and print the summary;
4. compare its simulation and its one-step prediction with the validation data,
   and overlay a non-parametric estimate on the Bode plot with the region D.

``python examples/select_order_and_validate.py [OUTPUT]`` writes its figures to
OUTPUT (default ./example-output). Self-check at the end: the true orders and
delay are found, θ0 lies in the 99 % ellipsoid, and the model predicts the
validation data as well as the true system does (within 1 % of fit).
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

import casadi_oed as oed
from casadi_oed.cases import LANDAU_SAMPLING_TIME, landau_plant

output = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output")
output.mkdir(parents=True, exist_ok=True)

plant = landau_plant()
rng = np.random.default_rng(7)
u = oed.prbs(6000, band=0.6)
data = oed.simulate(plant, u, rng=rng, sampling_time=LANDAU_SAMPLING_TIME)
estimation, validation = data.detrend().split(0.5)

delay = oed.estimate_delay(estimation, na=4, nb=2, max_delay=8)
search = oed.arx_order_search(estimation, na=range(1, 8), nb=range(1, 5), nk=[delay])
best = search.best
print(f"delay nk = {delay}; MDL chooses na = {best.na}, nb = {best.nb}")
model = oed.identify(best.structure, estimation)
print(model.summary())

simulation = oed.compare(model, validation)
prediction = oed.compare(model, validation, horizon=1)
truth = oed.compare((plant.structure, plant.theta), validation, horizon=1)
print(f"validation fit: simulation {simulation.fit:.1f} %, 1-step {prediction.fit:.1f} % "
      f"(true system, 1-step: {truth.fit:.1f} %)")  # fmt: skip

figure, axis = plt.subplots(figsize=(6, 4), layout="constrained")
search.plot(ax=axis)
axis.set_title("ARX order search (MDL) on the estimation half")
oed.save_figure(figure, output / "order_search.png")

figure, axes = plt.subplots(2, 1, figsize=(9, 5.5), layout="constrained")
window = oed.Dataset(validation.u[:400], validation.y[:400], sampling_time=validation.sampling_time)
oed.compare(model, window).plot(ax=axes[0], label="identified ARX")
oed.compare(model, window, horizon=1).plot(ax=axes[1], label="identified ARX")
oed.save_figure(figure, output / "compare.png")

region = oed.UncertaintyRegion(model.ellipsoid(0.95), model.structure)
figure, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 6), layout="constrained")
omega = np.geomspace(0.03, np.pi, 600)
oed.plot_bode_uncertainty(
    region, omega, true_theta=plant.theta, sampling_time=LANDAU_SAMPLING_TIME, ax=axes
)
oed.spectral_analysis(validation, np.geomspace(0.03, np.pi, 80), lag_window=80).plot(ax=axes)
oed.save_figure(figure, output / "bode_with_spectral_analysis.png")

found = (best.na, best.nb, delay) == (4, 2, 3)
inside = bool(model.ellipsoid(0.99).contains(plant.theta))
close = abs(prediction.fit - truth.fit) < 1.0
if not (found and inside and close):
    sys.exit(f"self-check FAILED: orders found {found}, θ0 in U {inside}, fit close {close}")
print("self-check passed: true orders and delay found, θ0 in the 99 % ellipsoid, "
      "validation fit within 1 % of the true system's")  # fmt: skip
