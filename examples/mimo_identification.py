"""Identify a two-input two-output plant with its uncertainty, channel by channel.

Run:  python examples/mimo_identification.py [output-folder]

A 2 × 2 ARX plant with cross-coupling (each input drives both outputs) is
excited by two shifted PRBS (uncorrelated up to a lag of a quarter period),
identified by the multivariable prediction-error method, and drawn as a Bode
magnitude matrix with the 95 % band of every channel G_ij around the true
system. Ends with a self-check: the true θ0 reproduces the noise exactly (the
θ layout is the one documented), the validation fit of each output is high and
the band holds the true |G_ij| at most frequencies.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.multivariable import MIMOARX

STRUCTURE = MIMOARX(1, 2, 1, n_outputs=2, n_inputs=2, diagonal=True)
# Row i: a(i,i)_1, b(i,1)_1, b(i,1)_2, b(i,2)_1, b(i,2)_2 (the documented layout).
THETA0 = np.array([-0.8, 1.0, 0.5, 0.3, -0.2, -0.6, -0.4, 0.1, 0.8, 0.3])
NOISE_SD = (0.3, 0.2)
N = 2000


def simulate(theta: np.ndarray, u: np.ndarray, e: np.ndarray) -> np.ndarray:
    """y_i = (B_i1 u_1 + B_i2 u_2 + e_i) / A_ii, written out independently of the structure."""
    y = np.zeros((u.shape[0], 2))
    for i, row in enumerate(theta.reshape(2, 5)):
        a = [1.0, row[0]]
        drive = sum(lfilter([0.0, *row[1 + 2 * j : 3 + 2 * j]], [1.0], u[:, j]) for j in range(2))
        y[:, i] = lfilter([1.0], a, drive + e[:, i])
    return y


def experiment(seed: int) -> oed.Dataset:
    """Two shifted PRBS through the plant, white noise on each output."""
    u = oed.prbs_channels(N, 2, band=0.5)
    e = np.random.default_rng(seed).standard_normal((N, 2)) * NOISE_SD
    return oed.Dataset(
        u, simulate(THETA0, u, e), noise=e,
        names=(("feed", "heat"), ("level", "temperature")), units=(("l/s", "kW"), ("m", "K")),
    )  # fmt: skip


def figure(estimate, data: oed.Dataset, folder: Path) -> float:
    """Bode magnitude matrix with the 95 % band; the fraction of the true |G_ij| inside it."""
    omega = np.logspace(-2.5, np.log10(np.pi), 200)
    band = estimate.frequency_uncertainty(omega, alpha=0.95)
    truth, _ = STRUCTURE.freqresp(THETA0, omega)
    axes = oed.plot_bode_matrix(
        omega, band.response, band=(band.magnitude_low, band.magnitude_high), reference=truth,
        input_names=data.input_names, output_names=data.output_names,
    )  # fmt: skip
    axes[0, 0].figure.suptitle("2 × 2 ARX identified from N = 2000 samples, 95 % bands")
    oed.save_figure(axes[0, 0].figure, folder / "mimo_bode_matrix.png")
    plt.close("all")
    inside = (band.magnitude_low <= np.abs(truth)) & (np.abs(truth) <= band.magnitude_high)
    return float(inside.mean())


def main(folder: Path) -> None:
    data = experiment(seed=1)
    layout_error = np.max(np.abs(STRUCTURE.prediction_error(THETA0, data.u, data.y) - data.noise))
    estimate = oed.identify(STRUCTURE, data)
    print(estimate.summary())
    fit = estimate.compare(experiment(seed=2))
    print(f"validation fit per output: {np.round(fit, 1)} %")
    inside = figure(estimate, data, folder)
    print(f"true |G_ij| inside the 95 % band at {100 * inside:.0f} % of the channel-frequencies")
    print("figure: mimo_bode_matrix.png")
    # The band is pointwise: its misses are correlated along frequency, so over one
    # record the fraction scatters well below 95 %; 70 % catches a wrong covariance.
    if layout_error < 1e-10 and np.all(fit > 80.0) and inside >= 0.7:
        print("self-check passed: θ layout, validation fit and uncertainty band")
    else:
        print(f"self-check FAILED: layout {layout_error:.2g}, fit {fit}, inside {inside:.2f}")
        raise SystemExit(1)


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "mimo_identification_output")
    out.mkdir(parents=True, exist_ok=True)
    main(out)
