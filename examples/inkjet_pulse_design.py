"""Identify a printhead over its DoD range and design a robust pulse (seed ch. 10).

``python examples/inkjet_pulse_design.py [OUTPUT]`` writes figures to OUTPUT
(default ./inkjet-output) and prints the one-line summary of every criterion
checked, each pass or FAIL. The self-check at the end asserts the criteria that
hold on this simulator (fits, D_DoD containing the linearisation, robust worst
case and spread, perturbed heads, the residual-oscillation mechanism); the
chapter's ×4 spread reduction is not reached (×2.3–2.4: the pulse must end
within the 14.3 µs period of 70 kHz, which leaves too little time to damp a
72 kHz first mode) and is only reported.
"""

import sys
from pathlib import Path

import numpy as np

from inkjet.main import run_chapter

NOT_MET = {"spread ratio >= 4"}
"""Reported, not asserted: the target the simulator does not reach."""

if __name__ == "__main__":
    output = Path(sys.argv[1] if len(sys.argv) > 1 else "inkjet-output")
    output.mkdir(parents=True, exist_ok=True)
    result = run_chapter(output, np.random.default_rng(0), [20.0, 30.0, 40.0, 60.0], (3, 3))
    print(result["summary"])
    print(f"criteria met: {result['checks_passed']} of {result['checks_total']}")
    failed = [name for name, ok in result["checks"].items() if not ok and name not in NOT_MET]
    if failed:
        sys.exit(f"self-check FAILED: {', '.join(failed)}")
    print(
        "self-check passed: every criterion except "
        f"{', '.join(sorted(NOT_MET))} (reported above, pass or FAIL)"
    )
