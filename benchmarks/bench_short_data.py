"""Short data: the C3 validation rate before and after the short-data loop, and SPS coverage.

Part 1 (case C3, open loop, MA(10) spectra). At each N, on the same Monte Carlo engine
(:func:`casadi_oed.finite_sample.validation_probability`, the true system θ0 = θ_init):
the validation rate of Bombois (2013)'s radius (7.5) and of the radius-2 default, then
:func:`~casadi_oed.finite_sample.short_data_design` from the book's design (target
α = 0.95, power scaled), its sequence of (scale, cost, probability, interval), and a
fresh estimate of the returned design with another seed, against α − 3 s.e., with
its cost against the radius-2 design's. With ``--prior`` the three designs are also
measured with the true system drawn from the ellipsoid of a preliminary experiment
(N = 500, unit white noise) around θ0.

Part 2 (sign-perturbed sums). Coverage of θ0 by the SPS region (m = 100, q = 5) and by
the asymptotic ellipsoid at the same level, for FIR(2) at N = 10 and 20 and ARX(1, 1)
at N = 20, Gaussian noise, with the F-law coverage the ellipsoid has for FIR.

    python benchmarks/bench_short_data.py                       # N = 500 and 100, 1000 SPS runs
    python benchmarks/bench_short_data.py --lengths 100 --max-runs 4800 --skip-sps --prior
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy import stats

import casadi_oed as oed
from casadi_oed import finite_sample as fs
from casadi_oed.cases import case_c3


def c3_designs(n_samples: int):
    case = case_c3()
    structure, theta = oed.OE(nb=1, nf=1), np.asarray(case.theta0)
    omega = np.asarray(case.omega)
    g, _ = structure.freqresp(theta, omega)
    bound = case.relative_bound * np.abs(g / (1 + g))
    experiment = oed.Experiment(structure, theta, case.noise_variance, n_samples, setting="open")
    found = {}
    for label, factor in (("book radius 1", oed.SEED_RADIUS_FACTOR), ("radius 2", 2.0)):
        constraint = oed.RobustPerformanceConstraint(
            oed.ComplementarySensitivity(), 1.0, bound, omega, radius_factor=factor
        )
        found[label] = (
            oed.least_costly_design(
                experiment,
                [constraint],
                spectrum=oed.MASpectrum(10),
                cost=oed.ExcitationCost.input_power(),
            ),
            constraint,
        )
    return found, case


def line(label: str, design: oed.Design, p: fs.ValidationProbability) -> str:
    low, high = p.interval
    return (
        f"  {label:<22} cost {design.cost:8.4f}  validated {p.validated}/{p.n_runs} = "
        f"{p.probability:.3f} ± {p.standard_error:.3f}  95 % CI [{low:.3f}, {high:.3f}]"
    )


def part_one(n_samples: int, args: argparse.Namespace) -> None:
    print(f"\n== case C3 at N = {n_samples} ==")
    found, case = c3_designs(n_samples)
    book, constraint = found["book radius 1"]
    default, _ = found["radius 2"]
    runs = fs.RunSettings(n_runs=args.runs, seed=11, n_jobs=args.jobs)
    for label, (design, _) in found.items():
        t = time.time()
        p = fs.validation_probability(design, constraint, settings=runs)
        print(line(label, design, p) + f"  [{time.time() - t:.0f} s]")
    t = time.time()
    loop = fs.short_data_design(
        book,
        constraint,
        settings=fs.ScalingSettings(alpha=0.95, rtol=args.rtol, max_runs=args.max_runs),
        runs=fs.RunSettings(n_runs=args.runs, confidence=args.confidence, seed=1, n_jobs=args.jobs),
    )
    print(f"  short-data loop from the book's design [{time.time() - t:.0f} s]:")
    print("    " + loop.table().replace("\n", "\n    "))
    fresh_runs = 2 * args.runs
    fresh = fs.validation_probability(
        loop.design,
        constraint,
        settings=fs.RunSettings(n_runs=fresh_runs, seed=12345, n_jobs=args.jobs),
    )
    floor = 0.95 - 3 * np.sqrt(0.95 * 0.05 / fresh_runs)
    print(line(f"loop, scale {loop.scale:.3f}", loop.design, fresh) + " (fresh seed)")
    print(
        f"  fresh rate {fresh.probability:.3f} >= α − 3 s.e. = {floor:.3f}: "
        f"{fresh.probability >= floor}; cost {loop.design.cost:.4f} against radius 2's "
        f"{default.cost:.4f} ({loop.design.cost / default.cost - 1:+.1%})"
    )
    if args.prior:
        prior_part(case, book, default, loop.design, constraint, runs)


def prior_part(case, book, default, scaled, constraint, runs) -> None:
    structure, theta = oed.OE(nb=1, nf=1), np.asarray(case.theta0)
    preliminary = oed.information_matrix(
        oed.Experiment(structure, theta, case.noise_variance, 500, setting="open"), 1.0
    )
    prior = oed.Ellipsoid(theta, preliminary, stats.chi2.ppf(0.95, 2), 0.95)
    print("  true system drawn from a preliminary experiment's ellipsoid (N = 500, white):")
    for label, design in (("book radius 1", book), ("radius 2", default), ("loop", scaled)):
        p = fs.validation_probability(design, constraint, prior=prior, settings=runs)
        print(line(label, design, p))


def part_two(args: argparse.Namespace) -> None:
    print(f"\n== SPS coverage (m = 100, q = 5: exactly 0.95), {args.sps_runs} runs each ==")
    se = np.sqrt(0.95 * 0.05 / args.sps_runs)
    print(f"  3 s.e. at 0.95: ±{3 * se:.3f}")
    cases = (
        ("FIR(2)", oed.FIR(nb=2), [1.0, 0.5], 10),
        ("FIR(2)", oed.FIR(nb=2), [1.0, 0.5], 20),
        ("ARX(1,1)", oed.ARX(na=1, nb=1), [-0.7, 0.5], 20),
    )
    for label, structure, theta, n in cases:
        r = np.random.default_rng(0).standard_normal(n)
        t = time.time()
        result = fs.sps_coverage(
            oed.Plant(structure, theta, 1.0),
            r,
            runs=fs.RunSettings(n_runs=args.sps_runs, seed=3, n_jobs=args.jobs),
        )
        k = structure.n_params
        exact = (
            f", F law {stats.f.cdf(stats.chi2.ppf(0.95, k) * (n - k) / (k * n), k, n - k):.3f}"
            if structure.na == 0
            else ""
        )
        bounding = (
            f", SPS bounding ellipsoid {result.bounding / result.n_runs:.3f} "
            f"(finite in {result.bounded}/{result.n_runs})"
            if result.bounding >= 0
            else ""
        )
        print(
            f"  {label:<8} N = {n:<3d} SPS {result.sps / result.n_runs:.3f}  asymptotic "
            f"ellipsoid {result.ellipsoid / result.n_runs:.3f}{exact}{bounding} "
            f"[{time.time() - t:.0f} s]"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lengths", type=int, nargs="*", default=[500, 100])
    parser.add_argument("--runs", type=int, default=300, help="runs per validation estimate")
    parser.add_argument("--rtol", type=float, default=0.1)
    parser.add_argument("--sps-runs", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--max-runs", type=int, default=None, help="default 4 × --runs")
    parser.add_argument("--confidence", type=float, default=0.95, help="of the loop's intervals")
    parser.add_argument("--prior", action="store_true")
    parser.add_argument("--skip-sps", action="store_true")
    args = parser.parse_args()
    for n_samples in args.lengths:
        part_one(n_samples, args)
    if not args.skip_sps:
        part_two(args)


if __name__ == "__main__":
    main()
