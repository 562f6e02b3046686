"""Timings of the inkjet case study, measured side by side in one run (CPU time).

``python benchmarks/bench_inkjet.py``: a 1000-drop simulation (one channel,
50 kHz), the identification sweep (4 DoD frequencies), and the robust design
for 1, 4, 9 and 16 grid models as ``inkjet.study`` does it (continuation over
the y_ref tapers 1 µs → 0), with the growth exponent of design time.

Then the fast paths against the plain ones they replace, interleaved, each
ratio plain / fast:

* the design NLP with its derivatives by structure
  (:mod:`inkjet.design_problem`) against the same NLP with CasADi's AD Hessian
  and constraint Jacobian, on the 9-model grid (both built before timing);
* the simulator's chunks through a ``FunctionBuffer`` against DM calls;
* one DoD frequency's identification with one OpenBLAS thread against the
  default threads (this ratio depends on the machine's load).
"""

import time
import warnings

import casadi as ca
import numpy as np

from casadi_oed.errors import SolverError
from inkjet import design_problem
from inkjet.design import CONTINUATION_TAPERS_US, PulseDesign, reference_output
from inkjet.evaluation import jetting_instant
from inkjet.identification import _identify_at, identify_at, identify_sweep
from inkjet.pulse import STANDARD_PULSE, PulseBounds, pulse_train
from inkjet.simulator import _CHUNK, HeadParameters, Printhead

ROUNDS = 3


def _automatic(n_models: int) -> ca.Function:
    """The NLP (10.4) of ``design_problem`` with CasADi's own derivatives."""
    _, nlp, _ = design_problem._nlp(n_models, PulseBounds())
    options = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-8}
    return ca.nlpsol("automatic", "ipopt", nlp, options)


def _dm_simulation(head: Printhead, u: np.ndarray) -> np.ndarray:
    """The chunk loop with DM arguments and results (the plain path)."""
    x, p, outputs = head.rest_state(), head.parameters.vector(), []
    padded = np.zeros((head.n_channels, -(-u.shape[1] // _CHUNK) * _CHUNK))
    padded[:, : u.shape[1]] = u
    for start in range(0, padded.shape[1], _CHUNK):
        states, out = head._chunk(x, padded[:, start : start + _CHUNK], p)
        outputs.append(np.asarray(out))
        x = np.asarray(states)[:, -1]
    return np.hstack(outputs)


def _cpu(call) -> float:
    begin = time.process_time()
    call()
    return time.process_time() - begin


def _fast_paths(grid: list, cross: tuple, reference: np.ndarray, head1: Printhead) -> None:
    design = PulseDesign(len(grid))
    automatic = _automatic(len(grid))
    p = design._parameters(grid, cross, reference, 1.0)
    x0 = np.concatenate([STANDARD_PULSE, [4.0, 1.0]])
    bounds = {"lbx": design._lbx, "ubx": design._ubx, "lbg": design._lbg, "ubg": design._ubg}
    head3 = Printhead(HeadParameters(), 3)
    u = pulse_train(STANDARD_PULSE, np.arange(100) * 20.0, 20400)
    ratios = {"design": [], "simulation": [], "identification": []}
    for _ in range(ROUNDS):
        fast = _cpu(lambda: design._solver(x0=x0, p=p, **bounds))
        plain = _cpu(lambda: automatic(x0=x0, p=p, **bounds))
        ratios["design"].append(plain / fast)
        fast = _cpu(lambda: head1.simulate(u))
        plain = _cpu(lambda: _dm_simulation(head1, u[None, :]))
        ratios["simulation"].append(plain / fast)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fast = _cpu(lambda: identify_at(head3, 40.0, np.random.default_rng(0)))
            plain = _cpu(lambda: _identify_at(head3, 40.0, np.random.default_rng(0), {}))
        ratios["identification"].append(plain / fast)
    for name, values in ratios.items():
        print(
            f"{name}: plain / fast CPU = {np.median(values):.1f} "
            f"(median of {ROUNDS}, {min(values):.1f}-{max(values):.1f})"
        )


def main() -> None:
    parameters = HeadParameters()
    head1, head3 = Printhead(parameters, 1), Printhead(parameters, 3)
    starts = np.arange(1000) * 20.0
    u = pulse_train(STANDARD_PULSE, starts, round((starts[-1] + 40) / 0.1))
    simulation = _cpu(lambda: head1.simulate(u))
    begin = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, model_set = identify_sweep(head3, [20.0, 30.0, 40.0, 60.0], np.random.default_rng(0))
    sweep = time.process_time() - begin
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
        begin = time.process_time()
        try:
            PulseDesign(len(grid)).solve_sequence(grid, (cross["b"], cross["f"]), references)
        except SolverError as error:
            print(f"{len(grid)} grid models: {error} (time still reported)")
        times.append(time.process_time() - begin)
    print(f"1000-drop simulation (200 000 samples): {simulation:.2f} s CPU")
    print(f"identification sweep (4 DoD frequencies): {sweep:.2f} s CPU")
    counts = np.array(sizes) ** 2
    for count, seconds in zip(counts, times, strict=True):
        print(
            f"robust design, {count:2d} grid models (build and solve): {seconds:.2f} s CPU "
            f"(x{seconds / times[0]:.1f} of one model)"
        )
    slope = np.polyfit(np.log(counts), np.log(times), 1)[0]
    print(f"growth: time ~ models^{slope:.2f}; sweep / simulation = {sweep / simulation:.1f}")
    grid = [model_set.model(*p) for p in model_set.grid(3, 3)]
    _fast_paths(grid, (cross["b"], cross["f"]), references[0], head1)


if __name__ == "__main__":
    main()
