"""Per-step time of the crystalliser's informed NMPC against its plain NMPC, interleaved.

The problem of ``tests/crystallization/test_informed.py``: the true plant
(:class:`crystallization.plant.TruePlant`), the MPC's model at the plant's θ0,
S_ref from the recipe optimised at θ0, and the growth requirement R
(:func:`crystallization.informed.growth_requirement`, variances of log kg and
log g ÷ 2) of the plain NMPC batch (seed 0). Then, in one loop, the plain NMPC
(:func:`crystallization.closed_loop.tracking_settings`) and the informed NMPC
(the same with :data:`crystallization.informed.INFORMED_SETTINGS`; with
``--exact`` also its variant with the sensitivities propagated exactly inside
the NLP) each run their own closed-loop batch of 30 steps, stepped in turn —
plain at step k, informed at step k, plain at k + 1, ... — so that all see the
same machine load; ``--rounds`` repeats the batches. Timed is each
``MPC.step`` in CPU time (``time.process_time``: the NLP solves and the
evaluations of the sensitivities around them). Printed: per-step median and p95
and their ratios informed / plain (goal ≤ 3), the IPOPT iterations per step,
the whole batch's CPU time, and for every informed batch the check of its
constraint by an independent computation: the information of the applied
temperatures recomputed by CVODES (:func:`crystallization.informed.window_information`,
not the MPC's Runge–Kutta model), t with I ⪰ t R (≥ 1: met), beside the MPC's
own margin and the tracking error.

    PYTHONPATH=. python benchmarks/bench_informed_nmpc.py             # 1 round, ~15 s CPU
    PYTHONPATH=. python benchmarks/bench_informed_nmpc.py --rounds 3
    PYTHONPATH=. python benchmarks/bench_informed_nmpc.py --exact     # + exact (~80 s CPU)
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from typing import Any

import numpy as np

from casadi_oed import Experiment
from crystallization.closed_loop import SAMPLING_INTERVAL, sampled_model, tracking_settings
from crystallization.informed import (
    INFORMED_SETTINGS,
    growth_requirement,
    reachable_multiple,
    window_information,
)
from crystallization.model import C6_TEMPERATURES
from crystallization.plant import TruePlant, learning_model
from crystallization.recipe import RecipeOptimizer
from mpc import MPC, InformationConstraint, InformationTracker, Sensitivities, Simulator

TIMES = np.arange(60.0, 1800.1, 60.0)
NOISE = 1e-3


class Loop:
    """Closed-loop batches of an MPC on the plant, stepped from outside (as run_closed_loop)."""

    def __init__(self, label: str, controller: MPC, plant: TruePlant, seed: int) -> None:
        self.label, self.controller, self.plant, self.seed = label, controller, plant, seed
        self.times: list[float] = []
        self.iterations: list[int] = []
        self.batches: list[dict[str, Any]] = []

    def reset(self, theta: np.ndarray) -> None:
        """Start a batch: the MPC at θ, the plant at rest, the noise from the seed."""
        self.controller.update_parameters(theta)
        self.controller.reset(previous_input=max(C6_TEMPERATURES))
        self.simulator = Simulator(
            self.plant.model,
            sampling_time=SAMPLING_INTERVAL,
            initial_input=max(C6_TEMPERATURES),
            output="S",
        )
        self.measured = self.simulator.reset()
        self.state = self.controller.model.initial_state()
        self.rng = np.random.default_rng(self.seed)
        self.temperatures: list[float] = []
        self.supersaturation: list[float] = []
        self.failures, self.start = 0, time.process_time()
        self.cpu = 0.0

    def step(self, reference: np.ndarray, index: int) -> None:
        """One MPC step (timed) and one plant step."""
        controller = self.controller
        controller.set_state(self.state)
        measured = self.measured + NOISE * self.rng.standard_normal()
        clock = time.process_time()
        u = controller.step(measured, reference[index:])
        elapsed = time.process_time() - clock
        self.cpu += elapsed
        self.times.append(elapsed)
        self.iterations.append(controller.last_solution.iterations)
        self.failures += int(not controller.last_solution.success)
        self.temperatures.append(u)
        self.measured = self.simulator.step(u)
        self.supersaturation.append(self.measured)
        scale = self.plant.model.state_scale
        self.state = np.concatenate([self.simulator.state / scale, [u]])

    def finish(self, reference: np.ndarray) -> None:
        """Record the batch's numbers."""
        information = self.controller.information
        error = np.sqrt(np.mean((np.array(self.supersaturation) - reference[: TIMES.size]) ** 2))
        self.batches.append(
            {
                "temperatures": np.array(self.temperatures),
                "tracking": float(error),
                "failures": self.failures,
                "cpu": self.cpu,
                "margin": None if information is None else information.margin(),
            }
        )


def _problem() -> tuple[Any, TruePlant, np.ndarray, np.ndarray]:
    model, plant = learning_model(), TruePlant()
    truth = plant.theta(model)
    recipe = RecipeOptimizer(model).solve(truth)
    reference = model.simulate(recipe.profile, TIMES, truth).outputs[:, 2]
    return model, plant, truth, reference


def _requirement(model: Any, plain: Loop, truth: np.ndarray) -> np.ndarray:
    tracker = InformationTracker(Experiment(sampled_model(model), truth, NOISE**2))
    for u in plain.batches[-1]["temperatures"]:
        tracker.advance(0.0, float(u))
    return growth_requirement(tracker.information, model.parameter_names)


def _informed(model: Any, truth: np.ndarray, requirement: np.ndarray, settings: Any) -> MPC:
    sampled = sampled_model(model)
    constraint = InformationConstraint(
        requirement, Experiment(sampled, truth, NOISE**2, TIMES.size), settings=settings
    )
    return MPC(sampled, tracking_settings(), constraint)


def _batch_cpu(loop: Loop) -> float:
    return float(np.median([batch["cpu"] for batch in loop.batches]))


def _summary(loop: Loop, plain: Loop) -> str:
    median, p95 = np.median(loop.times), np.percentile(loop.times, 95)
    line = (
        f"{loop.label:32s} median {1e3 * median:7.1f} ms  p95 {1e3 * p95:7.1f} ms  "
        f"iterations median {np.median(loop.iterations):4.0f} max {max(loop.iterations):4d}  "
        f"batch {_batch_cpu(loop):6.1f} s"
    )
    if loop is not plain:
        line += (
            f"\n{'':32s} ratio to plain: median {median / np.median(plain.times):.2f}, "
            f"p95 {p95 / np.percentile(plain.times, 95):.2f}, batch "
            f"{_batch_cpu(loop) / _batch_cpu(plain):.2f}"
        )
    return line


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1, help="batches per controller")
    parser.add_argument("--exact", action="store_true", help="also the exact sensitivities")
    arguments = parser.parse_args()
    model, plant, truth, reference = _problem()
    plain = Loop("plain NMPC", MPC(sampled_model(model), tracking_settings()), plant, seed=0)
    plain.reset(truth)
    for index in range(TIMES.size):
        plain.step(reference, index)
    plain.finish(reference)
    requirement = _requirement(model, plain, truth)
    plain.times, plain.iterations, plain.batches = [], [], []
    loops = [plain]
    loops.append(
        Loop(
            f"informed ({INFORMED_SETTINGS.sensitivities.value})",
            _informed(model, truth, requirement, INFORMED_SETTINGS),
            plant,
            seed=1,
        )
    )
    if arguments.exact:
        exact = dataclasses.replace(INFORMED_SETTINGS, sensitivities=Sensitivities.EXACT)
        loops.append(
            Loop("informed (exact)", _informed(model, truth, requirement, exact), plant, 1)
        )
    for _ in range(max(1, arguments.rounds)):
        for loop in loops:
            loop.reset(truth)
        for index in range(TIMES.size):
            for loop in loops:
                loop.step(reference, index)
        for loop in loops:
            loop.finish(reference)
    print(
        f"C6 crystalliser, NMPC horizon 8, {TIMES.size} steps per batch, "
        f"{max(1, arguments.rounds)} round(s); CPU per MPC.step"
    )
    for loop in loops:
        print(_summary(loop, plain))
    for loop in loops[1:]:
        for batch in loop.batches:
            on_plant = window_information(model, batch["temperatures"], truth)
            print(
                f"{loop.label:32s} failures {batch['failures']}, MPC margin "
                f"{batch['margin']:+.3f}, I ⪰ t R with t = "
                f"{reachable_multiple(on_plant, requirement):.3f} (CVODES, θ0), RMS(S − S_ref) "
                f"{batch['tracking']:.2e} (plain {plain.batches[0]['tracking']:.2e})"
            )


if __name__ == "__main__":
    main()
