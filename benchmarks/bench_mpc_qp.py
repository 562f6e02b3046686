"""The plain MPC as a QP against the same MPC through IPOPT and against do-mpc.

What is measured
----------------
One linear tracking problem, solved three ways in the same closed loop:
x(t+1) = A x(t) + B u(t), y = C x with A = [[1.5, −0.7], [1, 0]], B = (1, 0),
C = (0.5, 0.3) (poles 0.75 ± 0.37j), state feedback (the MPC is given x(t)),
no noise; cost Σ q (y − r)² + ρ_u u² + ρ_Δ Δu² with q = 1, ρ_u = 0.01,
ρ_Δ = 0.1, hard |u| ≤ 0.25 and the soft output bound y ≤ 0.8 with a linear
slack penalty σ₁ = 10 (σ₂ = 0: do-mpc's soft constraints are linear); the
reference is a square wave between 1 (above the output bound: the slack is
used) and −0.5, period 50 samples, so the input bound and the output bound are
both active in every period. N_p = N_c = N ∈ {10, 20, 40, 80}.

* **QP**: :class:`mpc.MPC` with its default :class:`mpc.SolverSettings`
  (``method=SolverMethod.AUTO``: qpOASES, hot-started, :mod:`mpc.qp`);
* **IPOPT**: the same MPC with ``method=SolverMethod.NLP`` (IPOPT, tolerance
  10⁻⁸, warm-started from the shifted plan, told the problem is a QP);
* **do-mpc**: ``do_mpc.controller.MPC`` on the same problem (its defaults:
  IPOPT with MUMPS, tolerance 10⁻⁸; output silenced), the slack through
  ``set_nl_cons(..., soft_constraint=True)`` on C(A x_k + B u_k) = ŷ(k+1).

Each controller runs its own copy of the loop; the three loops advance in
interleaved blocks of ``--block`` steps (QP, IPOPT, do-mpc, QP, ...) so that all
three see the same machine load. Timed: CPU time (``time.process_time``) of
each ``step`` / ``make_step`` call, the first ``--warmup`` steps dropped.
Printed per N: medians per step, the ratios do-mpc/QP and IPOPT/QP, the
largest differences of the applied inputs, |u_QP − u_IPOPT| and
|u_QP − u_do-mpc| over all steps (the loops are deterministic, so equal
controllers give equal trajectories), and the number of steps of the QP loop
with |u| at its bound and with y at its soft bound (the linear penalty is
exact: an active soft bound holds with equality). Aims: do-mpc/QP ≥ 10 at N = 20 and
|u_QP − u_IPOPT| ≤ 10⁻⁶ at every N.

How to run
----------
::

    python benchmarks/bench_mpc_qp.py                # 200 steps per loop, ~2 min
    python benchmarks/bench_mpc_qp.py --steps 60     # quick look
"""

from __future__ import annotations

import argparse
import time
import warnings
from typing import Any

import casadi as ca
import numpy as np

import mpc

A = np.array([[1.5, -0.7], [1.0, 0.0]])
B = np.array([1.0, 0.0])
C = np.array([0.5, 0.3])
HORIZONS = (10, 20, 40, 80)
OUTPUT_WEIGHT, INPUT_WEIGHT, RATE_WEIGHT = 1.0, 0.01, 0.1
INPUT_BOUND, OUTPUT_UPPER, SLACK_WEIGHT = 0.25, 0.8, 10.0


def reference(t: int) -> float:
    """Square wave: 1 (above the soft output bound) for 25 samples, then −0.5."""
    return 1.0 if t % 50 < 25 else -0.5


def ours(horizon: int, method: mpc.SolverMethod) -> mpc.MPC:
    """The MPC of this package, QP (AUTO) or IPOPT (NLP)."""
    settings = mpc.MPCSettings(
        prediction_horizon=horizon,
        output_weight=OUTPUT_WEIGHT,
        input_weight=INPUT_WEIGHT,
        rate_weight=RATE_WEIGHT,
        input_bounds=(-INPUT_BOUND, INPUT_BOUND),
        output_bounds=(-np.inf, OUTPUT_UPPER),
        slack_weight=SLACK_WEIGHT,
        slack_quadratic_weight=0.0,
        solver=mpc.SolverSettings(method=method),
    )
    return mpc.MPC(mpc.LinearModel(A, B, C), settings)


def do_mpc_controller(horizon: int) -> Any:
    """The same problem in do-mpc (stage cost on C x_k for k ≥ 1 plus a constant at k = 0)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import do_mpc

    model = do_mpc.model.Model("discrete")
    x = model.set_variable("_x", "x", (2, 1))
    u = model.set_variable("_u", "u")
    ref = model.set_variable("_tvp", "ref")
    model.set_rhs("x", ca.DM(A) @ x + ca.DM(B) * u)
    model.setup()
    controller = do_mpc.controller.MPC(model)
    controller.settings.n_horizon = horizon
    controller.settings.t_step = 1.0
    controller.settings.n_robust = 0
    controller.settings.store_full_solution = False
    controller.settings.nlpsol_opts = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.sb": "yes",
    }
    y = ca.dot(ca.DM(C), x)
    controller.set_objective(
        lterm=OUTPUT_WEIGHT * (y - ref) ** 2 + INPUT_WEIGHT * u**2,
        mterm=OUTPUT_WEIGHT * (y - ref) ** 2,
    )
    controller.set_rterm(u=RATE_WEIGHT)
    controller.bounds["lower", "_u", "u"] = -INPUT_BOUND
    controller.bounds["upper", "_u", "u"] = INPUT_BOUND
    predicted = ca.dot(ca.DM(C), ca.DM(A) @ x + ca.DM(B) * u)  # ŷ(k+1)
    controller.set_nl_cons(
        "y_upper", predicted, ub=OUTPUT_UPPER, soft_constraint=True, penalty_term_cons=SLACK_WEIGHT
    )
    template = controller.get_tvp_template()

    def tvp(t_now: Any) -> Any:
        now = round(float(np.ravel(t_now)[0]))
        for k in range(horizon + 1):
            template["_tvp", k, "ref"] = reference(now + k)
        return template

    controller.set_tvp_fun(tvp)
    # do-mpc's setup() calls np.any on a CasADi DM, which CasADi >= 3.7 answers
    # with a FutureWarning unless the legacy numpy behaviour is asked for.
    legacy = getattr(ca.GlobalOptions, "getNumpyMode", lambda: None)()
    if legacy is not None:
        ca.GlobalOptions.setNumpyMode(-1)
    try:
        controller.setup()
    finally:
        if legacy is not None:
            ca.GlobalOptions.setNumpyMode(legacy)
    controller.x0 = np.zeros((2, 1))
    controller.u0 = np.zeros((1, 1))
    controller.set_initial_guess()
    return controller


class Loop:
    """One closed loop x(t+1) = A x + B u driven by one controller, run in blocks."""

    def __init__(self, controller: Any, horizon: int, kind: str) -> None:
        self.controller, self.horizon, self.kind = controller, horizon, kind
        self.x, self.t = np.zeros(2), 0
        self.u: list[float] = []
        self.times: list[float] = []

    def _step(self) -> float:
        if self.kind == "do-mpc":
            return float(np.ravel(self.controller.make_step(self.x.reshape(2, 1)))[0])
        self.controller.set_state(self.x)
        preview = [reference(self.t + k) for k in range(1, self.horizon + 1)]
        u = self.controller.step(float(C @ self.x), preview)
        if not self.controller.last_solution.success:
            raise RuntimeError(f"{self.kind} failed: {self.controller.last_solution.status}")
        return u

    def run(self, steps: int) -> None:
        for _ in range(steps):
            clock = time.process_time()
            u = self._step()
            self.times.append(time.process_time() - clock)
            self.u.append(u)
            self.x = A @ self.x + B * u
            self.t += 1


def measure(horizon: int, steps: int, block: int, warmup: int) -> dict[str, Any]:
    """Median CPU time per step of the three controllers and their input differences."""
    loops = {
        "QP": Loop(ours(horizon, mpc.SolverMethod.AUTO), horizon, "QP"),
        "IPOPT": Loop(ours(horizon, mpc.SolverMethod.NLP), horizon, "IPOPT"),
        "do-mpc": Loop(do_mpc_controller(horizon), horizon, "do-mpc"),
    }
    done = 0
    while done < steps:
        size = min(block, steps - done)
        for loop in loops.values():
            loop.run(size)
        done += size
    u = {name: np.array(loop.u) for name, loop in loops.items()}
    result: dict[str, Any] = {
        name: float(np.median(loop.times[warmup:])) for name, loop in loops.items()
    }
    result["horizon"] = horizon
    result["qp_ipopt"] = float(np.max(np.abs(u["QP"] - u["IPOPT"])))
    result["qp_do_mpc"] = float(np.max(np.abs(u["QP"] - u["do-mpc"])))
    result["input_active"] = int(np.sum(np.abs(u["QP"]) >= INPUT_BOUND - 1e-9))
    # The linear penalty is exact here: the soft bound holds with equality when active.
    result["output_at_bound"] = int(np.sum(_outputs(u["QP"]) >= OUTPUT_UPPER - 1e-6))
    return result


def _outputs(u: np.ndarray) -> np.ndarray:
    x, y = np.zeros(2), []
    for value in u:
        x = A @ x + B * value
        y.append(float(C @ x))
    return np.array(y)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200, help="steps per loop")
    parser.add_argument("--block", type=int, default=10, help="steps per interleaved block")
    parser.add_argument("--warmup", type=int, default=5, help="first steps not timed")
    args = parser.parse_args(argv)
    rows = [measure(h, args.steps, args.block, args.warmup) for h in HORIZONS]
    print(
        f"CPU time per MPC step [ms], median over {args.steps - args.warmup} steps, "
        f"interleaved blocks of {args.block}"
    )
    header = (
        f"{'N':>3} | {'QP':>7} {'IPOPT':>7} {'do-mpc':>7} | {'do-mpc/QP':>9} {'IPOPT/QP':>8} | "
        f"{'max|u_QP-u_IPOPT|':>17} {'max|u_QP-u_do-mpc|':>18} | {'|u|=bound':>9} {'y=bound':>7}"
    )
    print(header)
    print("-" * len(header))
    for row in rows:
        print(
            f"{row['horizon']:>3} | {1e3 * row['QP']:>7.3f} {1e3 * row['IPOPT']:>7.3f} "
            f"{1e3 * row['do-mpc']:>7.3f} | {row['do-mpc'] / row['QP']:>9.1f} "
            f"{row['IPOPT'] / row['QP']:>8.1f} | {row['qp_ipopt']:>17.1e} "
            f"{row['qp_do_mpc']:>18.1e} | {row['input_active']:>9} {row['output_at_bound']:>7}"
        )
    at_20 = next(row for row in rows if row["horizon"] == 20)
    speedup = at_20["do-mpc"] / at_20["QP"]
    worst = max(row["qp_ipopt"] for row in rows)
    print(
        f"aims: do-mpc/QP >= 10 at N = 20: {'met' if speedup >= 10 else 'NOT met'} "
        f"({speedup:.1f}); max|u_QP - u_IPOPT| <= 1e-6 at every N: "
        f"{'met' if worst <= 1e-6 else 'NOT met'} ({worst:.1e})"
    )


if __name__ == "__main__":
    main()
