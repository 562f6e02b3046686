"""Identify a printhead over its DoD range and design a robust pulse (seed ch. 10).

``python examples/inkjet_pulse_design.py`` writes figures to ./inkjet-output and
prints the one-line summary of every criterion checked.
"""

from pathlib import Path

import numpy as np

from inkjet.main import run_chapter

if __name__ == "__main__":
    output = Path("inkjet-output")
    output.mkdir(exist_ok=True)
    result = run_chapter(output, np.random.default_rng(0), [20.0, 30.0, 40.0, 60.0], (3, 3))
    print(result["summary"])
