"""The main job, ``casadi-oed demo``: the whole chain on the Landau benchmark (case C1).

Steps, each adding figures and a section of ``report.json`` (``--steps`` picks some):

1. ``experiment`` — closed-loop experiment on the Landau flexible transmission
   (ARX, poles |p| = 0.986 and 0.959) under the documented identification
   controller :func:`casadi_oed.cases.landau_controller`, excited by white noise.
2. ``identification`` — ARX(4, 2, 3) prediction-error estimate, covariance (6.7)
   compared with the asymptotic (6.6), ellipsoid U (6.8), residual tests, Bode
   and Nyquist plots with the uncertainty region D (6.9).
3. ``validation`` — a controller C(θ̂) designed from the identified model (the
   fixed design rule :func:`casadi_oed.control_design.pid_for_model`) validated
   for robust stability and worst-case performance over D (Bombois (2013) §6.3).
4. ``design`` — Bombois (2013)'s point of chapter 7 on the same closed loop: for
   N = 500, the least costly shaped spectrum and the least costly white noise
   that meet the same robust-performance requirement (|T| ≤ γ on the designed
   U), their output perturbations y_r (Figures 7.1 and 7.2), the N white noise
   needs to be as cheap as the shaped spectrum, and the cost versus N.

Packages built on ``casadi_oed`` add their steps through the entry-point group
``casadi_oed.demo_steps`` (:mod:`casadi_oed.demo.registry`): ``mpc`` adds
``mpc`` (the Landau benchmark under MPC, Bombois (2013) §7.4). No library module imports
this package.
"""

from .registry import ENTRY_POINT_GROUP, available_steps, run_demo
from .run import DemoRun, DemoStep

__all__ = ["ENTRY_POINT_GROUP", "DemoRun", "DemoStep", "available_steps", "run_demo"]
