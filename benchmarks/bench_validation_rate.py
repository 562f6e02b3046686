"""Monte Carlo validation rate on the identified ellipsoid (case C3, 300 runs) of the design of
Bombois (2013), (7.5) (radius_factor=SEED_RADIUS_FACTOR = 1) and of the default (2).

    python benchmarks/bench_validation_rate.py
"""

import time

import numpy as np

import casadi_oed as oed
from casadi_oed.cases import case_c3

case = case_c3()
structure, theta = oed.OE(nb=1, nf=1), np.asarray(case.theta0)
omega = np.asarray(case.omega)
g, _ = structure.freqresp(theta, omega)
bound = case.relative_bound * np.abs(g / (1 + g))
plant = oed.Plant(structure, theta, case.noise_variance)
for factor in (oed.SEED_RADIUS_FACTOR, None):
    options = {} if factor is None else {"radius_factor": factor}
    c = oed.RobustPerformanceConstraint(
        oed.ComplementarySensitivity(), 1.0, bound, omega, **options
    )
    factor = c.radius_factor
    d = oed.least_costly_design(
        oed.Experiment(structure, theta, case.noise_variance, case.n_samples, setting="open"),
        [c],
        spectrum=oed.MASpectrum(10),
        cost=oed.ExcitationCost.input_power(),
    )
    rng = np.random.default_rng(11)
    runs, ok = 300, 0
    t = time.time()
    for _ in range(runs):
        data = oed.simulate(plant, d.realize(rng=rng), rng=rng)
        U = oed.identify(structure, data).ellipsoid(0.95)
        ok += oed.validate_controller(
            oed.UncertaintyRegion(U, structure),
            1.0,
            omega,
            bound,
            measure=oed.ComplementarySensitivity(),
        ).passed
    p = ok / runs
    se = np.sqrt(p * (1 - p) / runs)
    print(
        f"radius_factor={factor}: cost {d.cost:.4f}, validated {ok}/{runs} = {p:.3f} ± "
        f"{se:.3f} (α − 3 s.e. = {0.95 - 3 * np.sqrt(0.95 * 0.05 / runs):.3f}) "
        f"[{time.time() - t:.0f}s]"
    )
