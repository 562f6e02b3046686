"""Training sequence against white noise; the H2 bound against dense sampling (Bombois (2013)).

What is measured
----------------
Channel G0 = 0.3 + z⁻¹ + 0.9 z⁻² + 0.2 z⁻³ (FIR, nk = 0), white symbols of variance
1, receiver noise of variance 0.003, a 10-tap Wiener equaliser of u(t − 3):

1. **Training.** The spectrum of least expected equalisation degradation
   ½ tr(V''P_θ) (:func:`casadi_oed.channel.design_training_sequence`, N = 100,
   power 1, designed at θ0) against white noise of the same power, in R Monte Carlo
   runs each, interleaved (designed, white, designed, ...), each run drawing its
   own generator from one ``SeedSequence(0)``: train, identify θ̂ (6.4), design the
   Wiener filter of θ̂ and score the exact degradation V(θ̂) =
   J(θ0, κ(θ̂))² − J(θ0, κ0)² (9.8). Printed: both means with their standard
   errors against the predictions, the ratio white/designed, the difference in
   standard errors sqrt(s_d²/R + s_w²/R) (the runs are independent), and the CPU
   time per run of each (``time.process_time``).
2. **Guarantee.** The least costly training with V(θ̂) ≤ γ = 1e-3 on the 95 %
   ellipsoid (:func:`casadi_oed.channel.least_costly_training`, (9.8)–(9.9)): its
   power against the power white noise needs, and the fraction of R runs with
   V(θ̂) ≤ γ for the design, for white noise of its power and for white noise of the
   power that meets the guarantee.
3. **Bound.** On three regions (FIR channels with white-noise ellipsoids of
   growing size, and an OE channel) the frequency-wise bound of
   :func:`casadi_oed.h2_worst_case` against the exact FIR worst case (where it
   exists) and the maximum over S sampled channels of D, and the worst case of
   the robust filter against the nominal one.

Run:  python benchmarks/bench_training_sequence.py [--runs R] [--samples S]
      (defaults R = 2000, S = 50 000; about a minute on a shared 2-core machine)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import casadi_oed as oed
from casadi_oed import channel as ch

THETA = np.array([0.3, 1.0, 0.9, 0.2])
STRUCTURE = oed.FIR(nb=4, nk=0)
N_TAPS = 10


def training(runs: int) -> None:
    setting = ch.DeconvolutionSetting(delay=3, noise_variance=0.003, n_grid=64)
    design = ch.design_training_sequence(
        STRUCTURE, THETA, setting, N_TAPS, ch.TrainingSetting(n_samples=100)
    )
    print(f"designed MA coefficients (autocorrelation): {np.round(design.coefficients, 4)}")
    children = np.random.SeedSequence(0).spawn(2 * runs)
    values = {"designed": [], "white": []}
    seconds = {"designed": 0.0, "white": 0.0}
    for run in range(runs):
        for offset, (label, coefficients) in enumerate(
            (("designed", None), ("white", design.white_coefficients))
        ):
            rng = np.random.default_rng(children[2 * run + offset])
            start = time.process_time()
            out = ch.degradation_trial(rng, run, design=design, coefficients=coefficients)
            seconds[label] += time.process_time() - start
            values[label].append(out["degradation"])
    d, w = (np.asarray(values[key]) for key in ("designed", "white"))
    error = np.sqrt(d.var(ddof=1) / runs + w.var(ddof=1) / runs)
    for label, sample, predicted in (
        ("designed", d, design.expected_degradation),
        ("white", w, design.white_expected_degradation),
    ):
        print(
            f"  {label:8s}: mean V(θ̂) {sample.mean():.4e} "
            f"± {sample.std(ddof=1) / np.sqrt(runs):.1e}"
            f" (predicted ½tr(V''P) {predicted:.4e}); {1e3 * seconds[label] / runs:.2f} ms CPU/run"
        )
    print(
        f"  white / designed: Monte Carlo {w.mean() / d.mean():.3f}, predicted {design.gain:.3f}; "
        f"difference {(w.mean() - d.mean()) / error:.1f} s.e. over {runs} runs each"
    )


def guarantee(runs: int) -> None:
    setting = ch.DeconvolutionSetting(delay=3, noise_variance=0.003, n_grid=64)
    requirement = ch.DegradationRequirement(gamma=1e-3, alpha=0.95)
    cheapest = ch.least_costly_training(
        STRUCTURE, THETA, setting, N_TAPS, requirement, ch.TrainingSetting(n_samples=100)
    )
    print(
        f"  power {cheapest.power:.4f} (a-posteriori check passed: {cheapest.design.passed}); "
        f"white noise needs {cheapest.white_power:.4f}: saving {cheapest.saving:.2f}"
    )
    white_enough = np.zeros(cheapest.spectrum.n_coefficients)
    white_enough[0] = cheapest.white_power
    for seed, (label, coefficients) in enumerate(
        (
            ("designed", None),
            ("white, same power", cheapest.white_coefficients),
            ("white, guaranteeing power", white_enough),
        )
    ):
        children = np.random.SeedSequence([10, seed]).spawn(runs)
        values = np.array(
            [
                ch.degradation_trial(
                    np.random.default_rng(child), i, design=cheapest, coefficients=coefficients
                )["degradation"]
                for i, child in enumerate(children)
            ]
        )
        share = np.mean(values <= requirement.gamma)
        print(
            f"  {label:26s}: P(V ≤ γ) = {share:.4f} ± {np.sqrt(share * (1 - share) / runs):.4f} "
            f"(guaranteed ≥ {requirement.alpha}), mean V {values.mean():.3e}"
        )


def bound_cases(samples: int) -> None:
    rng = np.random.default_rng(1)
    fine = ch.DeconvolutionSetting(delay=3, n_grid=256)
    design = ch.DeconvolutionSetting(delay=3, n_grid=64)
    cases = [
        (f"FIR, P = {scale:g}·I", STRUCTURE, THETA, scale * np.eye(4), 8)
        for scale in (1e-4, 5e-4, 2e-3)
    ]
    cases.append(("OE(2,1), P = 3e-4·I", oed.OE(nb=2, nf=1, nk=0), np.array([1.0, 0.5, -0.5]),
                  3e-4 * np.eye(3), 6))  # fmt: skip
    for label, structure, theta, covariance, n_taps in cases:
        region = oed.UncertaintyRegion(oed.Ellipsoid.from_covariance(theta, covariance), structure)
        draws = np.vstack(
            [region.sample(samples, rng, surface=True), region.sample(samples // 5, rng)]
        )
        nominal = ch.nominal_equaliser(structure, theta, design, n_taps)
        robust = ch.robust_equaliser(region, design, n_taps)
        for name, equaliser in (("nominal", nominal), ("robust", robust.equaliser)):
            start = time.process_time()
            bound = oed.h2_worst_case(region, equaliser, fine)
            elapsed = time.process_time() - start
            sampled = oed.h2_performance(structure, draws, equaliser, fine).max()
            exact = (
                oed.fir_h2_worst_case(region, equaliser, fine).value
                if not structure.nf
                else float("nan")
            )
            versus_exact = (
                f"exact {exact:.5f} (bound/exact − 1 = {bound.bound / exact - 1:.2%})"
                if np.isfinite(exact)
                else "no exact path (rational G)"
            )
            print(
                f"  {label:20s} {name:8s}: bound {bound.bound:.5f}, {versus_exact}, sampled max "
                f"{sampled:.5f} (bound/sampled − 1 = {bound.bound / sampled - 1:.2%}); "
                f"bound in {elapsed * 1e3:.0f} ms"
            )
            if sampled > bound.bound:
                raise SystemExit(f"FAILED: sampled {sampled} above the bound {bound.bound}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=2000)
    parser.add_argument("--samples", type=int, default=50_000)
    options = parser.parse_args()
    print(f"1. training sequence against white noise, {options.runs} runs each")
    training(options.runs)
    print(f"2. least costly training with a guaranteed equalisation, {options.runs} runs each")
    guarantee(options.runs)
    print(f"3. worst-case H2 bound against {options.samples} sampled channels of D")
    bound_cases(options.samples)


if __name__ == "__main__":
    main()
