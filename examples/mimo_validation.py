"""Validate a multivariable controller over the identified uncertainty region D.

Bombois (2013) §6.2–6.3 for a 2 × 2 plant: the worst case over D of the MIMO
loop transfers is known within a bracket [lower, upper] per frequency (the
multiplier LMI of J.09 above, attained plants of D below), and a robust-stability
bound μ(ω) of the characteristic matrix A + BC.

1. simulate a 2 × 2 ARX plant (12 parameters) in open loop with white inputs;
2. identify a MIMOARX model with its covariance;
3. validate a decentralised PI controller: brackets of the four-block, the
   sensitivity and the complementary sensitivity against bounds, and μ;
4. draw the brackets (σ_max Bode panels with the band, and the relative gap).

``python examples/mimo_validation.py [OUTPUT]`` writes ``mimo_bracket.png`` to
OUTPUT (default ./example-output) and prints the criteria.
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np

import casadi_oed as oed
from casadi_oed.criteria import format_summary
from casadi_oed.multivariable import MIMOARX, identify_multivariable
from casadi_oed.plotting import plot_mimo_bracket, save_figure
from casadi_oed.robustness import MIMOBracketSettings, validate_mimo_controller

STRUCTURE = MIMOARX(1, 2, 1, n_outputs=2, n_inputs=2)
THETA0 = np.array([-0.8, 0.1, 0.5, 0.3, 0.1, 0.05, 0.05, -0.7, 0.1, 0.05, 0.6, 0.2])
GAINS = (0.3, 0.08)  # PI: kp + ki / (1 − q⁻¹) on each loop


def simulate_plant(n_samples=3000, noise=0.05, seed=3):
    """A(q) y = B(q) u + e with white Gaussian inputs, as a Dataset."""
    rng = np.random.default_rng(seed)
    a, b = STRUCTURE.matrix_polynomials(THETA0)
    u = rng.standard_normal((n_samples, 2))
    e = noise * rng.standard_normal((n_samples, 2))
    y = np.zeros((n_samples, 2))
    for t in range(n_samples):
        value = e[t].copy()
        for lag in range(1, a.shape[0]):
            if t >= lag:
                value -= a[lag] @ y[t - lag]
        for lag in range(b.shape[0]):
            if t >= lag:
                value += b[lag] @ u[t - lag]
        y[t] = value
    return oed.Dataset(u, y)


def controller_response(omega):
    """C(e^{jω}) (F, 2, 2) of the decentralised PI controller."""
    z = np.exp(-1j * omega)
    c = GAINS[0] + GAINS[1] / (1.0 - z)
    return c[:, None, None] * np.eye(2)[None]


def _add(first, second):
    """Sum of two polynomials in q⁻¹ (ascending powers)."""
    size = max(first.size, second.size)
    return np.pad(first, (0, size - first.size)) + np.pad(second, (0, size - second.size))


def nominally_stable(theta):
    """Roots of det((1 − z⁻¹)A + B(kp(1 − z⁻¹) + ki)) inside the unit circle."""
    a, b = STRUCTURE.matrix_polynomials(theta)
    integrator = np.array([1.0, -1.0])
    pi = np.array([GAINS[0] + GAINS[1], -GAINS[0]])
    entries = [
        [_add(np.convolve(integrator, a[:, i, j]), np.convolve(pi, b[:, i, j])) for j in range(2)]
        for i in range(2)
    ]
    det = _add(
        np.convolve(entries[0][0], entries[1][1]), -np.convolve(entries[0][1], entries[1][0])
    )
    return bool(np.all(np.abs(np.roots(det)) < 1.0))


def validate(estimate, omega):
    """Brackets and μ over the 95 % ellipsoid, with bounds on the three transfers."""
    bounds = {"four_block": 3.0, "sensitivity": 1.6, "complementary_sensitivity": 1.25}
    settings = MIMOBracketSettings(samples=300, ascent_steps=20, bisection_steps=10)
    return validate_mimo_controller(
        STRUCTURE,
        estimate.ellipsoid(0.95),
        controller_response(omega),
        omega,
        bounds,
        settings=settings,
    )


def main():
    output = Path(sys.argv[1] if len(sys.argv) > 1 else "example-output")
    output.mkdir(parents=True, exist_ok=True)
    data = simulate_plant()
    estimate = identify_multivariable(STRUCTURE, data)
    print(estimate.summary())
    if not nominally_stable(estimate.theta):
        raise SystemExit("the PI controller does not stabilise the identified model")
    omega = np.geomspace(0.01, np.pi, 30)
    report = validate(estimate, omega)
    print(format_summary(report.criteria))
    for name, bracket in report.brackets.items():
        print(
            f"{name}: peak upper {bracket.upper.max():.4g}, peak lower {bracket.lower.max():.4g}, "
            f"median relative gap {np.median(bracket.gap):.3g}"
        )
    axes = plot_mimo_bracket(report)
    axes[0, 0].figure.suptitle("Worst case over D of the loop transfers: bracket and bound")
    print("figure:", save_figure(axes[0, 0].figure, output / "mimo_bracket.png"))


if __name__ == "__main__":
    main()
