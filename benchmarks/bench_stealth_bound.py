"""The stealth excitation within the MPC's input bound, over demo seeds.

For each seed the ``mpc`` demo step runs (identification, stealth design, a
routine record, the slack fit of :func:`mpc.fit_excitation_to_slack`, the
stealth run on the plant). Printed per seed: the scale κ, the rehearsed and the
achieved information margins, the steps above |u| ≤ 1.5, the clipped share of
the excitation energy, the leakage and the validation. The spread of
(achieved − rehearsed) is what ``STEALTH_TARGET_MARGIN`` must cover.

    python benchmarks/bench_stealth_bound.py --seeds 8
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np

from casadi_oed.demo import run_demo


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    args = parser.parse_args()
    gaps = []
    print("seed  scale  rehearsed  achieved  above-bound  clipped  leak_u  validated")
    for seed in range(args.seeds):
        with tempfile.TemporaryDirectory() as folder:
            report = run_demo(folder, seed=seed, steps=["mpc"])["steps"]["mpc"]
        stealth = report["stealth"]
        fit = stealth["slack_fit"]
        achieved = stealth["information_margin_at_theta_init"]
        gaps.append(achieved - fit["rehearsed_margin"])
        print(
            f"{seed:4d}  {fit['scale']:5.3f}  {fit['rehearsed_margin']:9.3f}  {achieved:8.3f}  "
            f"{stealth['steps_above_input_bound']:11d}  {fit['clipped_fraction']:7.3f}  "
            f"{stealth['leakage']['input']:6.3f}  {stealth['validated']}"
        )
    gaps = np.asarray(gaps)
    print(
        f"achieved − rehearsed margin: mean {gaps.mean():.3f}, sd {gaps.std(ddof=1):.3f}, "
        f"min {gaps.min():.3f} over {gaps.size} seeds"
    )


if __name__ == "__main__":
    main()
