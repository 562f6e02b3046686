"""Identify a printhead over its DoD range and design a robust pulse (seed ch. 10).

``python examples/inkjet_pulse_design.py [OUTPUT]`` writes figures to OUTPUT
(default ./inkjet-output) and prints the one-line summary of every criterion
checked, each pass or FAIL. The chapter's targets are not all met yet (see the
summary); the self-check at the end asserts only what the design guarantees:
the robust pulse's worst case over the identified model set D_DoD is no worse
than the nominal pulse's.
"""

import sys
from pathlib import Path

import numpy as np

from inkjet.main import run_chapter

if __name__ == "__main__":
    output = Path(sys.argv[1] if len(sys.argv) > 1 else "inkjet-output")
    output.mkdir(parents=True, exist_ok=True)
    result = run_chapter(output, np.random.default_rng(0), [20.0, 30.0, 40.0, 60.0], (3, 3))
    print(result["summary"])
    print(f"criteria met: {result['checks_passed']} of {result['checks_total']}")
    worst = result["worst_case"]
    if not worst["robust"] <= worst["nominal"] * (1 + 1e-9):
        sys.exit(
            f"self-check FAILED: robust worst case {worst['robust']:.4g} > nominal "
            f"{worst['nominal']:.4g} over D_DoD"
        )
    print(
        f"self-check passed: robust worst case over D_DoD {worst['robust']:.4g} <= nominal "
        f"{worst['nominal']:.4g} (the other criteria are reported above, pass or FAIL)"
    )
