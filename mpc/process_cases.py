"""do-mpc's CSTR and batch bioreactor examples as :class:`~mpc.process_model.ProcessModel` s.

The equations and numbers are those of do-mpc's ``examples/CSTR`` and
``examples/batch_reactor`` templates (model, controller, simulator), written out
here so that the problems can be solved with :class:`mpc.ProcessMPC` and with
do-mpc side by side.

CSTR (Klatt and Engell's Van de Vusse reactor): states C_a, C_b [mol/l], T_R,
T_K [°C]; inputs F [1/h] (feed per volume) and Q_dot [kW] (cooling); uncertain
parameters α (activation energy factor of A → D) and β (rate factor of A → B),
nominally 1. Goal: C_b at 0.6 mol/l with T_R ≤ 140 °C as a soft bound.

Batch bioreactor: states X_s (biomass), S_s (substrate), P_s (product) [mol/l]
and V_s (volume) [m³]; input inp, the feed flow [m³/h]; uncertain parameters
Y_x (yield) and S_in (feed concentration). Goal: as much product as possible.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .process_controller import ProcessMPC
from .process_model import ProcessModel
from .process_settings import (
    Bounds,
    PathConstraint,
    ProcessConstraints,
    ProcessMPCSettings,
    ProcessSolverSettings,
    ProcessWeights,
    References,
)
from .transcription import Collocation, CollocationSettings, Transcription

__all__ = [
    "BIOREACTOR",
    "CSTR",
    "ProcessCase",
    "bioreactor_controller",
    "bioreactor_model",
    "cstr_controller",
    "cstr_model",
]

#: Certain parameters of do-mpc's CSTR template (their units in the comments).
CSTR_CONSTANTS = {
    "K0_ab": 1.287e12,  # 1/h
    "K0_bc": 1.287e12,  # 1/h
    "K0_ad": 9.043e9,  # l/(mol h)
    "E_A_ab": 9758.3,  # K (E/R)
    "E_A_bc": 9758.3,  # K
    "E_A_ad": 8560.0,  # K
    "H_R_ab": 4.2,  # kJ/mol A
    "H_R_bc": -11.0,  # kJ/mol B
    "H_R_ad": -41.85,  # kJ/mol A
    "Rou": 0.9342,  # kg/l
    "Cp": 3.01,  # kJ/(kg K)
    "Cp_k": 2.0,  # kJ/(kg K)
    "A_R": 0.215,  # m²
    "V_R": 10.01,  # l
    "m_k": 5.0,  # kg
    "T_in": 130.0,  # °C
    "K_w": 4032.0,  # kJ/(h m² K)
    "C_A0": (5.7 + 4.5) / 2.0,  # mol/l
}

#: Certain parameters of do-mpc's batch bioreactor template.
BIOREACTOR_CONSTANTS = {"mu_m": 0.02, "K_m": 0.05, "K_i": 5.0, "v_par": 0.004, "Y_p": 1.2}


def cstr_model(kind: type = ca.SX) -> ProcessModel:
    """do-mpc's CSTR: 4 states, 2 inputs (F, Q_dot), parameters (α, β), y = x."""
    c = CSTR_CONSTANTS
    x = kind.sym("x", 4)
    u = kind.sym("u", 2)
    p = kind.sym("p", 2)
    c_a, c_b, t_r, t_k = x[0], x[1], x[2], x[3]
    flow, q_dot = u[0], u[1]
    alpha, beta = p[0], p[1]
    t_dif = t_r - t_k
    k_1 = beta * c["K0_ab"] * ca.exp(-c["E_A_ab"] / (t_r + 273.15))
    k_2 = c["K0_bc"] * ca.exp(-c["E_A_bc"] / (t_r + 273.15))
    k_3 = c["K0_ad"] * ca.exp(-alpha * c["E_A_ad"] / (t_r + 273.15))
    rhs = ca.vertcat(
        flow * (c["C_A0"] - c_a) - k_1 * c_a - k_3 * c_a**2,
        -flow * c_b + k_1 * c_a - k_2 * c_b,
        (k_1 * c_a * c["H_R_ab"] + k_2 * c_b * c["H_R_bc"] + k_3 * c_a**2 * c["H_R_ad"])
        / (-c["Rou"] * c["Cp"])
        + flow * (c["T_in"] - t_r)
        + (c["K_w"] * c["A_R"]) * (-t_dif) / (c["Rou"] * c["Cp"] * c["V_R"]),
        (q_dot + c["K_w"] * c["A_R"] * t_dif) / (c["m_k"] * c["Cp_k"]),
    )
    return ProcessModel(
        x,
        u,
        rhs,
        p=p,
        names={
            "x": ("C_a", "C_b", "T_R", "T_K"),
            "u": ("F", "Q_dot"),
            "p": ("alpha", "beta"),
            "y": ("C_a", "C_b", "T_R", "T_K"),
        },
        units={
            "x": ("mol/l", "mol/l", "°C", "°C"),
            "u": ("1/h", "kW"),
            "p": ("", ""),
            "y": ("mol/l", "mol/l", "°C", "°C"),
        },
        nominal=[1.0, 1.0],
    )


def bioreactor_model(kind: type = ca.SX) -> ProcessModel:
    """do-mpc's batch bioreactor: 4 states, 1 input (inp), parameters (Y_x, S_in), y = x."""
    c = BIOREACTOR_CONSTANTS
    x = kind.sym("x", 4)
    u = kind.sym("u", 1)
    p = kind.sym("p", 2)
    x_s, s_s, p_s, v_s = x[0], x[1], x[2], x[3]
    inp = u[0]
    y_x, s_in = p[0], p[1]
    mu_s = c["mu_m"] * s_s / (c["K_m"] + s_s + s_s**2 / c["K_i"])
    rhs = ca.vertcat(
        mu_s * x_s - inp / v_s * x_s,
        -mu_s * x_s / y_x - c["v_par"] * x_s / c["Y_p"] + inp / v_s * (s_in - s_s),
        c["v_par"] * x_s - inp / v_s * p_s,
        inp,
    )
    return ProcessModel(
        x,
        u,
        rhs,
        p=p,
        names={
            "x": ("X_s", "S_s", "P_s", "V_s"),
            "u": ("inp",),
            "p": ("Y_x", "S_in"),
            "y": ("X_s", "S_s", "P_s", "V_s"),
        },
        units={
            "x": ("mol/l", "mol/l", "mol/l", "m³"),
            "u": ("m³/h",),
            "p": ("", "mol/l"),
            "y": ("mol/l", "mol/l", "mol/l", "m³"),
        },
        nominal=[0.5, 200.0],
    )


@dataclass(frozen=True)
class ProcessCase:
    """One of do-mpc's examples: its model, initial state, sampling time and parameters.

    Attributes
    ----------
    name : str
    x0 : numpy.ndarray
        The initial state of do-mpc's ``main.py``.
    t_step : float
        Sampling time (h).
    parameters : numpy.ndarray
        The plant's parameter values (do-mpc's simulator ``p_fun``).
    scenarios : tuple of numpy.ndarray
        The uncertainty values of do-mpc's controller template per parameter (the
        first is the nominal one).
    """

    name: str
    x0: Any
    t_step: float
    parameters: Any
    scenarios: tuple[Any, ...]

    def model(self) -> ProcessModel:
        """The case's process model (SX)."""
        return cstr_model() if self.name == "cstr" else bioreactor_model()


#: do-mpc's CSTR example (x0 of its main.py, t_step 0.005 h, α = β = 1).
CSTR = ProcessCase(
    name="cstr",
    x0=np.array([0.8, 0.5, 134.14, 130.0]),
    t_step=0.005,
    parameters=np.array([1.0, 1.0]),
    scenarios=(np.array([1.0, 1.05, 0.95]), np.array([1.0, 1.1, 0.9])),
)

#: do-mpc's batch bioreactor example (x0 of its main.py, t_step 1 h, Y_x = 0.5, S_in = 200).
BIOREACTOR = ProcessCase(
    name="bioreactor",
    x0=np.array([1.0, 0.5, 0.0, 120.0]),
    t_step=1.0,
    parameters=np.array([0.5, 200.0]),
    scenarios=(np.array([0.5, 0.4, 0.3]), np.array([200.0, 220.0, 180.0])),
)


def cstr_controller(
    transcription: Transcription | None = None,
    solver: ProcessSolverSettings | None = None,
    *,
    scenarios: Any = None,
    robust_horizon: int = 1,
    soft_bound: float = 140.0,
) -> ProcessMPC:
    """do-mpc's CSTR controller template, written out (nominal α = β = 1).

    With ``scenarios`` (a :class:`~mpc.multistage.ScenarioSet` of (α, β), e.g.
    ``ScenarioSet.grid(model, {"alpha": CSTR.scenarios[0], "beta": CSTR.scenarios[1]})``
    for do-mpc's robust template) it is the multi-stage MPC of robust horizon
    ``robust_horizon``; ``soft_bound`` is the soft upper bound on T_R (do-mpc: 140 °C).

    N = 20, Δt = 0.005 h, Radau collocation of degree 2 with one element per step;
    scaling T_R, T_K by 100, F by 100 and Q_dot by 2000; cost (C_b − 0.6)² at every
    stage and at x_N; do-mpc's ``rterm`` F = 0.1, Q_dot = 1e-3 acts on the *scaled*
    inputs, i.e. 0.1/100² and 1e-3/2000² on the physical rates; bounds
    0.1 ≤ C_a, C_b ≤ 2, T_R ≥ 50, 50 ≤ T_K ≤ 140, 5 ≤ F ≤ 100, −8500 ≤ Q_dot ≤ 0;
    T_R ≤ 140 soft (``set_nl_cons``: one slack per stage k = 0..N−1, L1 penalty 100).
    """
    model = cstr_model()
    settings = ProcessMPCSettings(
        horizon=20,
        t_step=CSTR.t_step,
        state_scale=[1.0, 1.0, 100.0, 100.0],
        input_scale=[100.0, 2000.0],
        solver=ProcessSolverSettings() if solver is None else solver,
        robust_horizon=robust_horizon,
    )
    tracking = [0.0, 1.0, 0.0, 0.0]
    constraints = ProcessConstraints(
        states=Bounds(lower=[0.1, 0.1, 50.0, 50.0], upper=[2.0, 2.0, np.inf, 140.0]),
        inputs=Bounds(lower=[5.0, -8500.0], upper=[100.0, 0.0]),
        path=(
            PathConstraint(
                model.symbols["x"][2], upper=soft_bound, soft=True, penalty=100.0, name="T_R"
            ),
        ),
    )
    return ProcessMPC(
        model,
        settings,
        transcription=transcription or Collocation(CollocationSettings(2, 1, "radau")),
        weights=ProcessWeights(
            outputs=tracking, terminal=tracking, rates=[0.1 / 100.0**2, 1e-3 / 2000.0**2]
        ),
        references=References(outputs=[0.0, 0.6, 0.0, 0.0], states=[0.0, 0.6, 0.0, 0.0]),
        constraints=constraints,
        scenarios=scenarios,
    )


def bioreactor_controller(
    transcription: Transcription | None = None,
    solver: ProcessSolverSettings | None = None,
) -> ProcessMPC:
    """do-mpc's batch bioreactor controller template, written out (nominal Y_x, S_in).

    N = 20, Δt = 1 h, Radau collocation of degree 2 with two elements per step; cost
    −P_s at every stage and at x_N, rate weight 1 on inp (no scaling); bounds
    X_s ∈ [0, 3.7], S_s ≥ −0.01, P_s ∈ [0, 3], V_s ≥ 0, 0 ≤ inp ≤ 0.2.
    """
    model = bioreactor_model()
    settings = ProcessMPCSettings(
        horizon=20,
        t_step=BIOREACTOR.t_step,
        solver=ProcessSolverSettings() if solver is None else solver,
    )
    constraints = ProcessConstraints(
        states=Bounds(lower=[0.0, -0.01, 0.0, 0.0], upper=[3.7, np.inf, 3.0, np.inf]),
        inputs=Bounds(lower=[0.0], upper=[0.2]),
    )
    product = -model.symbols["x"][2]
    return ProcessMPC(
        model,
        settings,
        transcription=transcription or Collocation(CollocationSettings(2, 2, "radau")),
        weights=ProcessWeights(rates=[1.0]),
        constraints=constraints,
        stage_cost=product,
        terminal_cost=product,
    )
