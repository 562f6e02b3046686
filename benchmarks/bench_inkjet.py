"""Timings of the inkjet case study, measured side by side in one run.

``python benchmarks/bench_inkjet.py``: a 1000-drop simulation (one channel,
50 kHz), the identification sweep (4 DoD frequencies), and the robust design
for 1, 4, 9 and 16 grid models as ``inkjet.study`` does it (continuation over
the y_ref tapers 1 µs → 0), with the growth exponent of design time.
"""

import time
import warnings

import numpy as np

from casadi_oed.errors import SolverError
from inkjet.design import CONTINUATION_TAPERS_US, PulseDesign, reference_output
from inkjet.evaluation import jetting_instant
from inkjet.identification import identify_sweep
from inkjet.pulse import STANDARD_PULSE, pulse_train
from inkjet.simulator import HeadParameters, Printhead


def main() -> None:
    parameters = HeadParameters()
    head1, head3 = Printhead(parameters, 1), Printhead(parameters, 3)
    starts = np.arange(1000) * 20.0
    u = pulse_train(STANDARD_PULSE, starts, round((starts[-1] + 40) / 0.1))
    begin = time.perf_counter()
    head1.simulate(u)
    simulation = time.perf_counter() - begin
    begin = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, model_set = identify_sweep(head3, [20.0, 30.0, 40.0, 60.0], np.random.default_rng(0))
    sweep = time.perf_counter() - begin
    nominal = model_set.nominal.structure.polynomials(model_set.nominal.theta)
    cross = model_set.cross.structure.polynomials(model_set.cross.theta)
    jetting = jetting_instant(head1, STANDARD_PULSE)
    references = [
        reference_output(nominal["b"], nominal["f"], part_a_end=jetting, taper=taper)
        for taper in CONTINUATION_TAPERS_US
    ]
    sizes, times = [1, 2, 3, 4], []
    for size in sizes:
        grid = [model_set.model(*p) for p in model_set.grid(size, size)]
        begin = time.perf_counter()
        try:
            PulseDesign(len(grid)).solve_sequence(grid, (cross["b"], cross["f"]), references)
        except SolverError as error:
            print(f"{len(grid)} grid models: {error} (time still reported)")
        times.append(time.perf_counter() - begin)
    print(f"1000-drop simulation (200 000 samples): {simulation:.2f} s")
    print(f"identification sweep (4 DoD frequencies): {sweep:.2f} s")
    counts = np.array(sizes) ** 2
    for count, seconds in zip(counts, times, strict=True):
        print(
            f"robust design, {count:2d} grid models: {seconds:.2f} s "
            f"(x{seconds / times[0]:.1f} of one model)"
        )
    slope = np.polyfit(np.log(counts), np.log(times), 1)[0]
    print(f"growth: time ~ models^{slope:.2f}; sweep / simulation = {sweep / simulation:.1f}")


if __name__ == "__main__":
    main()
