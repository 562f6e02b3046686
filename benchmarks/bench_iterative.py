"""Iterative model/controller improvement (Bombois (2013), chapter 9) against "identify once, then
control": Monte Carlo of the true Σ T_i, on the project's cases D1 and D2.

Subcommands (one line of numbers each; ``--out FILE`` also writes every run as JSON):

``d1``  Landau loop, case D1 (:mod:`casadi_oed.cases.lifetime`): M_1 is the diagnosis
        model of the plant change (2000 samples, white r_det of variance 0.1 under
        C_com), rule ``PIDRule`` (the rule of ``pid_for_model``), n = 4 intervals of
        N = 1000, T_max = 1.3 γ_1*, β_y = 0.1 (the demo step ``lifetime`` runs n = 3
        intervals of N = 60 000, long enough for the updated controllers to be
        validated over D_i; here N = 1000 keeps the Monte Carlo short).
        ``--groups G`` initial models M_1 (one diagnosis experiment each) × ``--seeds S``
        noise realisations: G·S paired runs of "identify once" and the scheme without
        redesign; the receding-horizon runs on the first ``--rh-seeds`` of each group
        (each redesign rebuilds V'' by 15 Nelder–Mead PID designs, ~7 s). Every
        interval validates C(M_i) over D_i (four-block measure of D1, J < 1).
``d2``  first-order plant of case D2 (the plant of the iterative tests), rule
        ``PolePlacementPI(0.6)``, M_1 from 200 closed-loop samples (seed 3), n = 4,
        N = 500, T_max = 1.2 γ_1*, ``--beta`` β_y, objective "bound" (Bombois (2013)'s (9.12))
        and "expected" (Σ ½ tr(V'' P_i) + J_ri), ``--seeds`` paired runs each.

``mpc``  the same first-order plant with :class:`mpc.MPC` in the loop
        (:func:`mpc.run_iterative_mpc`: ``simulate_closed_loop`` with the
        ``Reidentification`` hook and ``MPC.update_parameters``), rule
        ``MPCRule(MPCSettings(prediction_horizon=10, control_horizon=3, input_weight=0.1),
        length=30)``, n = 3, N = 300, T_max = 1.2 γ_1*, β_y = 1, objective "bound".
        ``--groups G`` initial models M_1 (group g: 200 closed-loop samples under the
        MPC rule's linear equivalent on G0, white r of s.d. 0.3, seed 3 + g; g = 0 is
        the M_1 of the tests) × ``--seeds S`` noise seeds (g, s): paired runs of once
        and no redesign, the first ``--rh-seeds`` of each group also with the receding
        horizon (``--first-seed F --variants once "receding horizon"``: seeds F.. of
        each group, once and the receding horizon only, to add receding-horizon runs).
        Measured costs from MPC runs (two per interval when r = 0).
        The case is D2's plant, not the Landau loop: the MPC scheme's run time is its
        MPC steps (IPOPT, ~4 ms each here), n·N·2 per run; D1's n = 4, N = 1000 and the
        7-parameter model make that ≥ 16000 steps per paired run, against 3600 here.

The numbers: the true Σ T_i (V_i from (9.6) on G0, J_ri on the true loop) and the same
cost measured on the simulated plant (``IterativeRun.measured_cost``), the paired
difference once − scheme (mean ± s.e.; in d1 and mpc also over the G group means, as
M_1 is random too), and the relative saving 1 − Σ T(scheme)/Σ T(once).

Run (n_jobs = 1 by construction; disjoint group ranges may run as separate processes
with ``--start-group`` and be merged with ``--report``):

    python benchmarks/bench_iterative.py d1 --groups 10 --seeds 20 --rh-seeds 4
    python benchmarks/bench_iterative.py d2 --seeds 40 --beta 1.0
    python benchmarks/bench_iterative.py mpc --groups 8 --seeds 3 --rh-seeds 1 --out m.json
    python benchmarks/bench_iterative.py mpc --report m.json m2.json
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import casadi_oed as oed
from casadi_oed.cases.landau import LANDAU_CONTROLLER_NUMERATOR
from casadi_oed.cases.lifetime import lifetime_case_d1
from casadi_oed.design import ExcitationCost
from casadi_oed.diagnosis import AdmissibleSet, diagnose
from casadi_oed.errors import SolverError
from casadi_oed.iterative import (
    IterativeSettings,
    ModellingErrorCost,
    PIDRule,
    PolePlacementPI,
    run_iterative,
    smallest_gamma,
)


def _stats(once: np.ndarray, scheme: np.ndarray) -> str:
    d = once - scheme
    return (
        f"once − scheme {d.mean():.4g} ± {d.std(ddof=1) / np.sqrt(d.size):.2g} "
        f"({d.size} runs, {100 * d.mean() / once.mean():.1f} % of once; scheme lower in "
        f"{np.mean(d > 0):.2f} of the runs)"
    )


def _summary(run: oed.iterative.IterativeRun) -> dict:
    return {
        "true": run.total_cost,
        "measured": run.measured_cost,
        "designed": run.predicted_cost,
        "expected_error": run.plans[0].expected_error.tolist(),
        "excitation": sum(r.excitation_cost for r in run.intervals),
        "validation": [r.validation for r in run.intervals],
        "intervals": [r.to_dict() for r in run.intervals],
    }


def d1(groups: int, seeds: int, rh_seeds: int, out: str | None = None, start: int = 0) -> dict:
    case = lifetime_case_d1()
    admissible = AdmissibleSet(case.structure, case.controller, case.measure)
    rule = PIDRule(start=tuple(LANDAU_CONTROLLER_NUMERATOR))
    runs: dict[str, list] = {
        "once": [],
        "no redesign": [],
        "receding horizon": [],
        "group": [],
        "failed": [],
    }
    paired_rh = []
    for g in range(start, groups):
        rng = np.random.default_rng(1000 + g)
        r_det = np.sqrt(0.1) * rng.standard_normal(2000)
        det = oed.simulate(case.plant_change, r_det, controller=case.controller, rng=rng)
        initial = diagnose(det, admissible, theta_init=case.theta_com).estimate
        cost = ModellingErrorCost(case.structure, initial.theta, initial.noise_variance, rule)
        gamma_1 = smallest_gamma(initial.information, cost.hessian, 0.95)
        settings = IterativeSettings(4, 1000, 1.3 * gamma_1, cost=ExcitationCost(beta_y=0.1))
        common = {"initial_cost": cost, "measure": case.measure}
        first: dict = {}
        for s in range(seeds):
            seed = (g, s)
            done = {}
            try:  # a seed counts when all its runs finish (paired)
                for name, kwargs in (
                    ("once", {"updates": "once"}),
                    ("no redesign", {"redesign": False}),
                    ("receding horizon", {}),
                ):
                    if name == "receding horizon" and s >= rh_seeds:
                        continue
                    plan = first.get(kwargs.get("updates", "every"))
                    run = run_iterative(
                        case.plant_change,
                        initial,
                        rule,
                        settings,
                        rng=seed,
                        initial_plan=plan,
                        **kwargs,
                        **common,
                    )
                    first.setdefault(kwargs.get("updates", "every"), run.plans[0])
                    done[name] = _summary(run)
            except SolverError as error:  # e.g. Gauss–Newton of a re-identification
                runs["failed"].append([g, s, str(error)])
                continue
            for name, summary in done.items():
                runs[name].append(summary)
            if "receding horizon" in done:
                paired_rh.append(len(runs["once"]) - 1)
            runs["group"].append(g)
        print(f"group {g + 1}/{groups} done at {time.strftime('%H:%M:%S')}", flush=True)
        runs["paired_rh"] = paired_rh
        if out:
            with open(out, "w") as handle:
                json.dump(runs, handle, default=float)
    _report_d1(runs, paired_rh)
    return runs


def _report_d1(runs: dict, paired_rh: list) -> None:
    group = np.array(runs["group"])
    groups = sorted(set(runs["group"]))
    print(f"D1: {len(runs.get('failed', []))} runs failed {runs.get('failed', [])}")
    for key in ("true", "measured"):
        once = np.array([r[key] for r in runs["once"]])
        fixed = np.array([r[key] for r in runs["no redesign"]])
        means = [np.mean(once[group == g] - fixed[group == g]) for g in groups]
        print(f"D1 {key} Σ T: once {once.mean():.4g}, no redesign {fixed.mean():.4g}; ", end="")
        print(_stats(once, fixed), f"; s.e. of the {len(groups)} group means", end=" ")
        print(f"{np.std(means, ddof=1) / np.sqrt(len(groups)):.2g}")
        if paired_rh:
            rh = np.array([r[key] for r in runs["receding horizon"]])
            print(f"D1 {key} Σ T receding horizon {rh.mean():.4g}: {_stats(once[paired_rh], rh)}")
    for name in ("once", "no redesign", "receding horizon"):
        if runs[name]:
            ratio = np.array([[v["worst_ratio"] for v in r["validation"]] for r in runs[name]])
            passed = np.array([[v["passed"] for v in r["validation"]] for r in runs[name]])
            print(
                f"D1 validation of C(M_i) over D_i, {name}: mean max_ω J_WC per interval "
                f"{np.round(ratio.mean(0), 3).tolist()}, passed (J_WC < 1, robustly stable) "
                f"{np.round(passed.mean(0), 3).tolist()}"
            )
    excitation = np.array([r["excitation"] for r in runs["no redesign"]])
    print(f"D1 excitation cost paid by the scheme: mean {excitation.mean():.3g}")


def d2(seeds: int, beta: float, objectives: tuple[str, ...] = ("bound", "expected")) -> dict:
    structure = oed.BJ(nb=1, nc=0, nd=1, nf=1, nk=1)
    plant = oed.Plant(structure, np.array([0.36, -0.5, -0.7]), 0.1)
    rule = PolePlacementPI(0.6)
    rng = np.random.default_rng(3)
    data = oed.simulate(
        plant,
        0.3 * rng.standard_normal(200),
        controller=rule.controller(structure, plant.theta),
        rng=rng,
    )
    initial = oed.identify(structure, data)
    cost = ModellingErrorCost(structure, initial.theta, initial.noise_variance, rule)
    gamma_1 = smallest_gamma(initial.information, cost.hessian, 0.95)
    mean_1 = 0.5 * np.trace(np.linalg.solve(initial.information, cost.hessian))
    print(f"D2: γ_1* = {gamma_1:.4g}, ½ tr(P_1 V'') = {mean_1:.4g} (ratio {gamma_1 / mean_1:.2f})")
    out: dict = {}
    for objective in objectives:
        settings = IterativeSettings(
            4, 500, 1.2 * gamma_1, cost=ExcitationCost(beta_y=beta), objective=objective
        )
        runs: dict[str, list] = {"once": [], "no redesign": [], "receding horizon": []}
        failed = []
        for seed in range(seeds):
            try:  # a seed counts when all three runs finish (paired)
                done = {
                    name: _summary(
                        run_iterative(
                            plant, initial, rule, settings, rng=seed, initial_cost=cost, **kwargs
                        )
                    )
                    for name, kwargs in (
                        ("once", {"updates": "once"}),
                        ("no redesign", {"redesign": False}),
                        ("receding horizon", {}),
                    )
                }
            except SolverError as error:  # e.g. Gauss–Newton of a re-identification
                failed.append((seed, str(error)))
                continue
            for name, summary in done.items():
                runs[name].append(summary)
        print(f"D2 objective={objective}: {len(failed)} seeds failed {failed}")
        for key in ("true", "measured"):
            once = np.array([r[key] for r in runs["once"]])
            for name in ("no redesign", "receding horizon"):
                scheme = np.array([r[key] for r in runs[name]])
                excitation = np.mean([r["excitation"] for r in runs[name]])
                print(
                    f"D2 β_y={beta} objective={objective} {key} Σ T: once {once.mean():.4g}, "
                    f"{name} {scheme.mean():.4g} (excitation {excitation:.3g}): "
                    f"{_stats(once, scheme)}"
                )
        out[objective] = runs
    return out


def _mpc_initial(group: int) -> tuple:
    """M_1 of group g: 200 closed-loop samples (white r of s.d. 0.3, seed 3 + g)."""
    structure = oed.BJ(nb=1, nc=0, nd=1, nf=1, nk=1)
    plant = oed.Plant(structure, np.array([0.36, -0.5, -0.7]), 0.1)
    rng = np.random.default_rng(3 + group)
    data = oed.simulate(
        plant,
        0.3 * rng.standard_normal(200),
        controller=_mpc_rule().controller(structure, plant.theta),
        rng=rng,
    )
    return structure, plant, oed.identify(structure, data)


def _mpc_rule():  # imported here: the d1 and d2 cases run without the mpc package
    from mpc import MPCRule, MPCSettings

    return MPCRule(MPCSettings(prediction_horizon=10, control_horizon=3, input_weight=0.1), 30)


def mpc_case(
    groups: int,
    seeds: int,
    rh_seeds: int,
    out: str | None = None,
    start: int = 0,
    first_seed: int = 0,
    variants: tuple[str, ...] = ("once", "no redesign", "receding horizon"),
) -> dict:
    from mpc import run_iterative_mpc

    rule = _mpc_rule()
    measure = oed.FourBlock(left=(0.3, 0.3), right=(1.0, 1.0))
    runs: dict[str, list] = {
        "once": [],
        "no redesign": [],
        "receding horizon": [],
        "group": [],
        "seed": [],
        "paired_rh": [],
        "paired_no": [],
        "failed": [],
        "gamma_1": {},
    }
    for g in range(start, groups):
        try:  # M_1's own identification may fail (Gauss–Newton): the group is recorded
            structure, plant, initial = _mpc_initial(g)
        except SolverError as error:
            runs["failed"].append([g, None, f"M_1: {error}"])
            continue
        cost = ModellingErrorCost(
            structure, initial.theta, initial.noise_variance, rule, n_grid=512
        )
        gamma_1 = smallest_gamma(initial.information, cost.hessian, 0.95)
        runs["gamma_1"][g] = gamma_1
        settings = IterativeSettings(3, 300, 1.2 * gamma_1)
        for s in range(first_seed, seeds):
            done = {}
            try:  # a seed counts when all its runs finish (paired)
                for name, kwargs in (
                    ("once", {"updates": "once"}),
                    ("no redesign", {"redesign": False}),
                    ("receding horizon", {}),
                ):
                    if name not in variants or (name == "receding horizon" and s >= rh_seeds):
                        continue
                    run = run_iterative_mpc(
                        plant,
                        initial,
                        rule,
                        settings,
                        rng=(g, s),
                        initial_cost=cost,
                        measure=measure,
                        **kwargs,
                    )
                    done[name] = _summary(run)
            except SolverError as error:  # e.g. Gauss–Newton of a re-identification
                runs["failed"].append([g, s, str(error)])
                continue
            for name, summary in done.items():
                runs[name].append(summary)
            if "receding horizon" in done:
                runs["paired_rh"].append(len(runs["once"]) - 1)
            if "no redesign" in done:
                runs["paired_no"].append(len(runs["once"]) - 1)
            runs["group"].append(g)
            runs["seed"].append(s)
        print(f"group {g + 1}/{groups} done at {time.strftime('%H:%M:%S')}", flush=True)
        if out:
            with open(out, "w") as handle:
                json.dump(runs, handle, default=float)
    _report_mpc(runs)
    return runs


def _report_mpc(runs: dict) -> None:
    group = np.array(runs["group"])
    groups = sorted(set(runs["group"]))
    paired = runs["paired_rh"]
    paired_no = runs.get("paired_no", list(range(len(runs["once"]))))
    gammas = list(runs["gamma_1"].values())
    print(
        f"MPC on D2's plant: {len(groups)} initial models M_1, γ_1* from {min(gammas):.3g} "
        f"to {max(gammas):.3g}; failed {sorted({tuple(f) for f in runs['failed']})}"
    )
    for key in ("true", "measured"):
        once = np.array([r[key] for r in runs["once"]])
        for name, rows in (("no redesign", paired_no), ("receding horizon", paired)):
            scheme = np.array([r[key] for r in runs[name]])
            if scheme.size < 2:
                continue
            base, labels = once[rows], group[rows]
            excitation = np.mean([r["excitation"] for r in runs[name]])
            # M_1 is random too: the mean over M_1 weighs every group once
            means = np.array([np.mean((base - scheme)[labels == g]) for g in set(labels)])
            print(
                f"MPC {key} Σ T: once {base.mean():.4g}, {name} {scheme.mean():.4g} "
                f"(excitation {excitation:.3g}): {_stats(base, scheme)}; mean of the "
                f"{means.size} group means {means.mean():.3g} ± "
                f"{means.std(ddof=1) / np.sqrt(means.size):.2g}"
            )
    for name in ("once", "no redesign", "receding horizon"):
        if not runs[name]:
            continue
        per = np.array([[i["cost"] for i in r["intervals"]] for r in runs[name]])
        power = np.array([[i["power"] for i in r["intervals"]] for r in runs[name]])
        ratio = np.array([[v["worst_ratio"] for v in r["validation"]] for r in runs[name]])
        stable = np.array([[v["stable"] for v in r["validation"]] for r in runs[name]])
        print(
            f"MPC {name} ({per.shape[0]} runs): mean true T_i per interval "
            f"{[float(f'{v:.3g}') for v in per.mean(0)]}, excited intervals "
            f"{np.mean(power > 0, axis=0).round(3).tolist()}; C(M_i) over D_i: mean max_ω "
            f"J_WC {np.round(ratio.mean(0), 3).tolist()}, robustly stable "
            f"{stable.mean(0).round(3).tolist()}"
        )
    if all("expected_error" in r for r in runs["once"] + runs["no redesign"]):
        # (9.12)'s own prediction around M_1, E V_i = ½ tr(P_i V''): one value per group
        for name, rows in (("once", range(len(group))), ("no redesign", paired_no)):
            per = {group[i]: r["expected_error"] for i, r in zip(rows, runs[name], strict=True)}
            if not per:
                continue
            mean = np.mean(list(per.values()), axis=0)
            print(f"MPC {name}: plan 1's E V_i = ½ tr(P_i V'') {[float(f'{v:.3g}') for v in mean]}")
    fixed = {i: r["true"] for i, r in zip(paired_no, runs["no redesign"], strict=True)}
    rh = zip(paired, runs["receding horizon"], strict=True)
    both = [(r["true"], fixed[i]) for i, r in rh if i in fixed]
    if both:
        same = np.mean([a == b for a, b in both])
        print(f"MPC receding horizon = no redesign (same Σ T) in {same:.2f} of {len(both)} runs")


def _merge(paths: list[str]) -> dict:
    """The runs of several ``mpc --out`` files (disjoint groups) as one."""
    merged: dict = {"gamma_1": {}}
    for path in paths:
        with open(path) as handle:
            part = json.load(handle)
        offset = len(merged.get("once", []))
        part.setdefault("paired_no", list(range(len(part["once"]))))  # files before --variants
        for key, value in part.items():
            if key == "gamma_1":
                merged[key].update(value)
            elif key in ("paired_rh", "paired_no"):
                merged.setdefault(key, []).extend(i + offset for i in value)
            else:
                merged.setdefault(key, []).extend(value)
    return merged


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("case", choices=("d1", "d2", "mpc"))
    parser.add_argument("--groups", type=int, default=10)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--rh-seeds", type=int, default=4)
    parser.add_argument("--start-group", type=int, default=0, help="d1, mpc: first group")
    parser.add_argument("--first-seed", type=int, default=0, help="mpc: first seed of a group")
    parser.add_argument(
        "--variants",
        nargs="+",
        default=["once", "no redesign", "receding horizon"],
        help="mpc: the variants run (once is always paired)",
    )
    parser.add_argument("--beta", type=float, default=1.0)
    parser.add_argument("--objectives", nargs="+", default=["bound", "expected"])
    parser.add_argument("--out", default=None)
    parser.add_argument(
        "--report", nargs="+", default=None, help="d1: the numbers of a saved --out; mpc: merged"
    )
    args = parser.parse_args()
    start = time.perf_counter()
    if args.report and args.case == "mpc":
        _report_mpc(_merge(args.report))
        return
    if args.report:
        with open(args.report[0]) as handle:
            runs = json.load(handle)
        group = runs["group"]
        paired = [i for i, g in enumerate(group) if i - group.index(g) < args.rh_seeds]
        _report_d1(runs, runs.get("paired_rh", paired))
        return
    if args.case == "d1":
        result = d1(args.groups, args.seeds, args.rh_seeds, args.out, args.start_group)
    elif args.case == "mpc":
        result = mpc_case(
            args.groups,
            args.seeds,
            args.rh_seeds,
            args.out,
            args.start_group,
            args.first_seed,
            tuple(set(args.variants) | {"once"}),
        )
    else:
        result = d2(args.seeds, args.beta, tuple(args.objectives))
    print(f"({time.perf_counter() - start:.0f} s)")
    if args.out:
        with open(args.out, "w") as handle:
            json.dump(result, handle, default=float)


if __name__ == "__main__":
    main()
