"""Transfer-function weights evaluated exactly: the Landau least costly design with the weight
W = C_id/(1 + G0 C_id) given as a transfer function, its cost and exact margin on a 40-point
grid against an exact 400-point grid.

    python benchmarks/bench_weight_grid.py [GAMMA]      (default GAMMA = 0.1)
"""

import sys
import warnings

import control
import numpy as np

import casadi_oed as oed
from casadi_oed.cases import landau, landau_controller
from casadi_oed.measures import weight_response

warnings.simplefilter("ignore")  # solver chatter, not results

s = oed.ARX(na=4, nb=2, nk=3)
th = landau().theta0
C = landau_controller()
# W = T0/G0 = C/(1 + G0 C) as a transfer function
G0 = s.transfer_functions(th)[0]
W = control.minreal(C / (1 + G0 * C), verbose=False)
gamma = float(sys.argv[1]) if len(sys.argv) > 1 else 0.1
fine = np.linspace(1e-3, np.pi, 20000)


def exact_margin(design):
    grad, _ = s.gradients(th, fine)
    P = np.linalg.inv(design.information)
    var = np.einsum("wi,ij,wj->w", grad.conj(), P, grad).real
    w = np.abs(weight_response(W, fine))
    return float(np.sqrt(np.max(w**2 * var) / gamma**2))


for n in (40, 400):
    omega = np.linspace(1e-3, np.pi, n)
    for M in (1, 10):
        c = oed.WeightedVarianceConstraint(W, gamma, omega)
        d = oed.least_costly_design(
            oed.Experiment(s, th, 0.1, 500, controller_id=C), [c], spectrum=oed.MASpectrum(M)
        )
        print(
            f"grid {n:4d} M={M:2d}: cost {d.cost:.4g}  reported margin "
            f"{d.ratios['weighted variance']:.4f}  exact margin {exact_margin(d):.4f}  "
            f"refinements {len(d.solver.get('refinements', []))}"
        )
