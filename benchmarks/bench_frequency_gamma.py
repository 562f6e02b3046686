"""A bound γ per frequency on Landau: γ = 1.1|S| (60 points) and 1.1|T0| (100 points, MA(30)),
the design on the grid against the refined design, and the S case on an exact 700-frequency
grid.

    python benchmarks/bench_frequency_gamma.py
"""

import time
import warnings

import numpy as np

import casadi_oed as oed
from casadi_oed.cases import landau, landau_controller
from casadi_oed.design import SEED_RADIUS_FACTOR as SEED
from casadi_oed.design import LeastCostlyProblem
from casadi_oed.measures import weight_response

warnings.simplefilter("ignore")  # solver chatter, not results

s = oed.ARX(na=4, nb=2, nk=3)
th = landau().theta0
C = landau_controller()


def nominal(measure, w):
    G, _ = s.freqresp(th, w)
    c = weight_response(C, w)
    return np.abs(1 / (1 + G * c)) if measure == "S" else np.abs(G * c / (1 + G * c))


for label, measure, n, M, sigma2 in (
    ("S", oed.Sensitivity(), 60, 10, 0.1),
    ("T", oed.ComplementarySensitivity(), 100, 30, 0.05),
):
    omega = np.linspace(1e-3, np.pi, n)
    gamma = 1.1 * nominal(label, omega)
    c = oed.RobustPerformanceConstraint(measure, C, gamma, omega, radius_factor=SEED)
    t = time.time()
    experiment = oed.Experiment(s, th, sigma2, 500, controller_id=C)
    grid_only = LeastCostlyProblem(experiment, [c], oed.MASpectrum(M), oed.ExcitationCost()).solve()
    try:
        d = oed.least_costly_design(experiment, [c], spectrum=oed.MASpectrum(M))
        print(
            f"{label}: grid design cost {grid_only.cost:.4g} (check margin "
            f"{grid_only.ratios['robust performance']:.4f}); "
            f"refined cost {d.cost:.4g} passed {d.passed} after "
            f"{len(d.solver.get('refinements', []))} refinements; "
            f"ratio {d.cost / grid_only.cost:.3f}  [{time.time() - t:.0f}s]"
        )
    except Exception as e:
        print(
            f"{label}: grid design cost {grid_only.cost:.4g}; "
            f"refinement raised {type(e).__name__}: {str(e)[:300]}"
        )
omega = np.union1d(np.linspace(1e-3, np.pi, 600), np.geomspace(1e-3, 0.3, 100))
c = oed.RobustPerformanceConstraint(
    oed.Sensitivity(), C, lambda w: 1.1 * nominal("S", w), omega, radius_factor=SEED
)
fine = LeastCostlyProblem(
    oed.Experiment(s, th, 0.1, 500, controller_id=C), [c], oed.MASpectrum(10), oed.ExcitationCost()
).solve()
print("S on exact fine grid (700 freq):", fine.cost, fine.ratios)
