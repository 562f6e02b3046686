"""do-mpc's CSTR, batch bioreactor and a 2 × 2 linear plant set up in do-mpc itself.

The templates of do-mpc's ``examples/CSTR`` and ``examples/batch_reactor``
(nominal parameters: one scenario), built here in the test process so that
closed loops of :class:`mpc.ProcessMPC` can be compared with do-mpc's run on
the same problem. Used by the tests and by ``benchmarks/bench_process_mpc.py``.
"""

from __future__ import annotations

import warnings
from typing import Any

import casadi as ca
import numpy as np

from mpc.process_cases import BIOREACTOR_CONSTANTS, CSTR_CONSTANTS


def _do_mpc() -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import do_mpc
    return do_mpc


def _setup(item: Any) -> None:
    """``setup()`` with CasADi's legacy numpy mode (do-mpc calls np.any on a DM)."""
    legacy = getattr(ca.GlobalOptions, "getNumpyMode", lambda: None)()
    if legacy is not None:
        ca.GlobalOptions.setNumpyMode(-1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            item.setup()
    finally:
        if legacy is not None:
            ca.GlobalOptions.setNumpyMode(legacy)


def _quiet(nlpsol_opts: dict[str, Any] | None) -> dict[str, Any]:
    options = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0}
    options.update(nlpsol_opts or {})
    return options


def cstr_model() -> Any:
    """do-mpc's CSTR ``template_model``."""
    do_mpc, c = _do_mpc(), CSTR_CONSTANTS
    model = do_mpc.model.Model("continuous", "SX")
    c_a = model.set_variable("_x", "C_a")
    c_b = model.set_variable("_x", "C_b")
    t_r = model.set_variable("_x", "T_R")
    t_k = model.set_variable("_x", "T_K")
    flow = model.set_variable("_u", "F")
    q_dot = model.set_variable("_u", "Q_dot")
    alpha = model.set_variable("_p", "alpha")
    beta = model.set_variable("_p", "beta")
    t_dif = model.set_expression("T_dif", t_r - t_k)
    k_1 = beta * c["K0_ab"] * ca.exp(-c["E_A_ab"] / (t_r + 273.15))
    k_2 = c["K0_bc"] * ca.exp(-c["E_A_bc"] / (t_r + 273.15))
    k_3 = c["K0_ad"] * ca.exp(-alpha * c["E_A_ad"] / (t_r + 273.15))
    model.set_rhs("C_a", flow * (c["C_A0"] - c_a) - k_1 * c_a - k_3 * c_a**2)
    model.set_rhs("C_b", -flow * c_b + k_1 * c_a - k_2 * c_b)
    model.set_rhs(
        "T_R",
        (k_1 * c_a * c["H_R_ab"] + k_2 * c_b * c["H_R_bc"] + k_3 * c_a**2 * c["H_R_ad"])
        / (-c["Rou"] * c["Cp"])
        + flow * (c["T_in"] - t_r)
        + (c["K_w"] * c["A_R"]) * (-t_dif) / (c["Rou"] * c["Cp"] * c["V_R"]),
    )
    model.set_rhs("T_K", (q_dot + c["K_w"] * c["A_R"] * t_dif) / (c["m_k"] * c["Cp_k"]))
    model.setup()
    return model


def cstr_mpc(model: Any, nlpsol_opts: dict[str, Any] | None = None, *, robust: bool = False) -> Any:
    """do-mpc's CSTR ``template_mpc``: the nominal scenario only (α = β = 1), or with
    ``robust`` their robust template (α ∈ {1, 1.05, 0.95}, β ∈ {1, 1.1, 0.9}, n_robust = 1)."""
    controller = _do_mpc().controller.MPC(model)
    s = controller.settings
    s.n_horizon, s.n_robust, s.open_loop, s.t_step = 20, int(robust), 0, 0.005
    s.state_discretization, s.collocation_type = "collocation", "radau"
    s.collocation_deg, s.collocation_ni, s.store_full_solution = 2, 1, True
    s.nlpsol_opts = _quiet(nlpsol_opts)
    controller.scaling["_x", "T_R"] = 100
    controller.scaling["_x", "T_K"] = 100
    controller.scaling["_u", "Q_dot"] = 2000
    controller.scaling["_u", "F"] = 100
    term = (model.x["C_b"] - 0.6) ** 2
    controller.set_objective(mterm=term, lterm=term)
    controller.set_rterm(F=0.1, Q_dot=1e-3)
    for name, value in (("C_a", 0.1), ("C_b", 0.1), ("T_R", 50), ("T_K", 50)):
        controller.bounds["lower", "_x", name] = value
    for name, value in (("C_a", 2), ("C_b", 2), ("T_K", 140)):
        controller.bounds["upper", "_x", name] = value
    controller.bounds["lower", "_u", "F"] = 5
    controller.bounds["lower", "_u", "Q_dot"] = -8500
    controller.bounds["upper", "_u", "F"] = 100
    controller.bounds["upper", "_u", "Q_dot"] = 0.0
    controller.set_nl_cons(
        "T_R", model.x["T_R"], ub=140, soft_constraint=True, penalty_term_cons=1e2
    )
    if robust:
        controller.set_uncertainty_values(
            alpha=np.array([1.0, 1.05, 0.95]), beta=np.array([1.0, 1.1, 0.9])
        )
    else:
        controller.set_uncertainty_values(alpha=np.array([1.0]), beta=np.array([1.0]))
    _setup(controller)
    return controller


def bioreactor_model() -> Any:
    """do-mpc's batch bioreactor ``template_model``."""
    do_mpc, c = _do_mpc(), BIOREACTOR_CONSTANTS
    model = do_mpc.model.Model("continuous", "SX")
    x_s = model.set_variable("_x", "X_s")
    s_s = model.set_variable("_x", "S_s")
    p_s = model.set_variable("_x", "P_s")
    v_s = model.set_variable("_x", "V_s")
    inp = model.set_variable("_u", "inp")
    y_x = model.set_variable("_p", "Y_x")
    s_in = model.set_variable("_p", "S_in")
    mu_s = c["mu_m"] * s_s / (c["K_m"] + s_s + (s_s**2 / c["K_i"]))
    model.set_rhs("X_s", mu_s * x_s - inp / v_s * x_s)
    model.set_rhs("S_s", -mu_s * x_s / y_x - c["v_par"] * x_s / c["Y_p"] + inp / v_s * (s_in - s_s))
    model.set_rhs("P_s", c["v_par"] * x_s - inp / v_s * p_s)
    model.set_rhs("V_s", inp)
    model.setup()
    return model


def bioreactor_mpc(model: Any, nlpsol_opts: dict[str, Any] | None = None) -> Any:
    """do-mpc's bioreactor ``template_mpc`` with the nominal scenario (Y_x = 0.5, S_in = 200)."""
    controller = _do_mpc().controller.MPC(model)
    s = controller.settings
    s.n_horizon, s.n_robust, s.open_loop, s.t_step = 20, 0, 0, 1.0
    s.state_discretization, s.collocation_type = "collocation", "radau"
    s.collocation_deg, s.collocation_ni, s.store_full_solution = 2, 2, True
    s.nlpsol_opts = _quiet(nlpsol_opts)
    controller.set_objective(mterm=-model.x["P_s"], lterm=-model.x["P_s"])
    controller.set_rterm(inp=1.0)
    for name, value in (("X_s", 0.0), ("S_s", -0.01), ("P_s", 0.0), ("V_s", 0.0)):
        controller.bounds["lower", "_x", name] = value
    controller.bounds["upper", "_x", "X_s"] = 3.7
    controller.bounds["upper", "_x", "P_s"] = 3.0
    controller.bounds["lower", "_u", "inp"] = 0.0
    controller.bounds["upper", "_u", "inp"] = 0.2
    controller.set_uncertainty_values(Y_x=np.array([0.5]), S_in=np.array([200.0]))
    _setup(controller)
    return controller


def simulator(model: Any, t_step: float, parameters: dict[str, float]) -> Any:
    """do-mpc's ``template_simulator``: CVODES, tolerances 1e-10, fixed parameters."""
    sim = _do_mpc().simulator.Simulator(model)
    sim.set_param(integration_tool="cvodes", abstol=1e-10, reltol=1e-10, t_step=t_step)
    template = sim.get_p_template()
    for name, value in parameters.items():
        template[name] = value
    sim.set_p_fun(lambda t_now: template)
    _setup(sim)
    return sim


def closed_loop(controller: Any, plant: Any, x0: np.ndarray, steps: int) -> dict[str, np.ndarray]:
    """do-mpc's ``main.py`` loop (state feedback): x (steps, n), u (steps, m), iterations."""
    x0 = np.asarray(x0, dtype=float).reshape(-1, 1)
    controller.x0 = x0
    plant.x0 = x0
    controller.set_initial_guess()
    states, inputs, iterations = [], [], []
    state = x0
    for _ in range(steps):
        states.append(np.ravel(state).copy())
        u0 = controller.make_step(state)
        iterations.append(int(controller.solver_stats["iter_count"]))
        inputs.append(np.ravel(u0).copy())
        state = plant.make_step(u0)
    return {
        "x": np.array(states),
        "u": np.array(inputs),
        "iterations": np.array(iterations),
    }


def linear_mpc(a: np.ndarray, b: np.ndarray, horizon: int, weights: dict[str, Any]) -> Any:
    """A discrete-time linear do-mpc MPC: Σ x'Qx + u'Ru over N, x_N'Px_N, input bounds."""
    do_mpc = _do_mpc()
    model = do_mpc.model.Model("discrete", "SX")
    x = model.set_variable("_x", "x", (a.shape[0], 1))
    u = model.set_variable("_u", "u", (b.shape[1], 1))
    model.set_rhs("x", ca.DM(a) @ x + ca.DM(b) @ u)
    model.setup()
    controller = do_mpc.controller.MPC(model)
    s = controller.settings
    s.n_horizon, s.n_robust, s.t_step, s.store_full_solution = horizon, 0, 1.0, False
    s.nlpsol_opts = _quiet({"ipopt.tol": 1e-12})
    q, r, p = (ca.DM(weights[key]) for key in ("Q", "R", "P"))
    controller.set_objective(lterm=ca.bilin(q, x, x) + ca.bilin(r, u, u), mterm=ca.bilin(p, x, x))
    controller.set_rterm(u=np.zeros(b.shape[1]))
    controller.bounds["lower", "_u", "u"] = weights["u_lower"]
    controller.bounds["upper", "_u", "u"] = weights["u_upper"]
    _setup(controller)
    return controller
