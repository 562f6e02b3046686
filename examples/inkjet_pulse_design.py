"""Identify a printhead over its DoD range and design a robust pulse (Bombois (2013), ch. 10).

``python examples/inkjet_pulse_design.py [OUTPUT]`` writes figures to OUTPUT
(default ./inkjet-output) and prints the one-line summary of every criterion
checked, each pass or FAIL. The self-check at the end asserts every criterion
with a target (fits, D_DoD containing the linearisation, the ×4 spread
reduction in m/s, robust worst case and spread, perturbed heads, t_a, the
residual-oscillation mechanism, every drop jetted). The owner's like-for-like
check, the spread divided by the lone-drop speed, is a measurement: the robust
pulse jets its lone drop ≈ 30 % slower than the standard pulse, and jetting it
as fast would need a V_Q beyond the pulse bounds.

The robust pulse alone, without figures or evaluation, is one call:
``inkjet.design_robust_pulse(...)``.
"""

import sys
from pathlib import Path

import numpy as np

from casadi_oed.criteria import all_passed
from inkjet.main import write_figures
from inkjet.study import run_steps

if __name__ == "__main__":
    output = Path(sys.argv[1] if len(sys.argv) > 1 else "inkjet-output")
    output.mkdir(parents=True, exist_ok=True)
    chapter = run_steps(np.random.default_rng(0), [20.0, 30.0, 40.0, 60.0], (3, 3))
    write_figures(chapter, output)
    print(chapter.summary())
    checked = [c for c in chapter.criteria if c.passed is not None]
    print(f"criteria met: {sum(c.passed for c in checked)} of {len(checked)}")
    if not all_passed(chapter.criteria):
        failed = [c.name for c in checked if not c.passed]
        sys.exit(f"self-check FAILED: {', '.join(failed)}")
    print("self-check passed: every criterion with a target (the measurements reported above)")
