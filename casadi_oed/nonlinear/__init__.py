"""CasADi models with parameters θ: one family for estimation, experiment design and MPC.

:mod:`casadi_oed.nonlinear.predictors` holds the discrete-time models in
one-step-predictor form (linear state space, polynomial structures, nonlinear
state update) with their CasADi sensitivities ψ = ∂ŷ/∂θ; :mod:`mpc` controls
them and re-exports them. Every model derives from
:class:`casadi_oed.models.ParametricModel`, so estimates and ellipsoids of these
models are the same :class:`~casadi_oed.Estimate` / :class:`~casadi_oed.Ellipsoid`
as for the linear core.
"""

from .predictors import LinearModel, NonlinearModel, PolynomialModel, PredictionModel, as_model

__all__ = ["LinearModel", "NonlinearModel", "PolynomialModel", "PredictionModel", "as_model"]
