"""The ``mpc`` step of ``casadi-oed demo`` (mpc.demo), in the session's main job.

The step is checked in the run of the ``main_job`` fixture (``tests/conftest.py``:
``--samples 1500 --seed 3 --quick``), at the quick window N = QUICK_MPC_LENGTH =
3000 instead of MPC_LENGTH = 4000. What the shorter window keeps: the design asks
the same information R of fewer samples, so 4/3 of the excitation power per
sample, and |u| ≤ 1.5 is what limits it. At N = 3000 that bound still binds for
both excitations — the stealth r must be scaled up (its unscaled rehearsal misses
R: margin −0.24, scale 1.54) and is clipped on 1171 steps, and the MPC-produced
excitation reaches |u| = 1.5 — so each criterion still depends on the feature it
checks: without the slack fit the stealth margin is the negative unscaled one,
without the clipping |u| exceeds 1.5, and without the information constraint the
margin is that of the unexcited loop, asserted negative (−0.97). The validation
criteria keep their margin (J_WC/γ = 0.944 and 0.943). At N = 2000 the slack is too
small for the stealth r at this seed (even 4× r misses R, the fit raises), so 3000
is the shorter window the step's criteria hold on.
"""

import numpy as np
import pytest

import casadi_oed as oed
import mpc
from casadi_oed.cases import landau_plant
from casadi_oed.demo import DemoRun
from mpc.demo import MPC_LENGTH, QUICK_MPC_LENGTH, STEALTH_TARGET_MARGIN, mpc_step


def test_mpc_step_reidentifies_and_validates(main_job):
    tmp_path = main_job.output
    plant = landau_plant()
    estimate = oed.Estimate.load(tmp_path / "estimate.json")
    report = main_job.report["steps"]["mpc"]  # read back from report.json: JSON-ready
    for name in report["files"]:
        assert (tmp_path / name).exists(), name
    for name in ("stealth", "mpc_excitation"):
        result = report[name]
        assert result["robustly_stable"]
        assert result["solver"]["failures"] == 0
    produced = report["mpc_excitation"]
    assert produced["information_margin_at_theta_init"] >= 0.0
    assert produced["max_abs_input"] <= report["mpc"]["input_bound"]
    stealth = report["stealth"]
    # G(θ̂) ≠ G0: some leakage (its exact value is checked by an independent path, the
    # unexcited loop under the leaked disturbance, in test_stealth.py).
    assert stealth["leakage"]["input"] > 0.0
    assert stealth["excitation_power"] > 0.0
    # The input bound holds at every step of the stealth run, and the
    # scaled, clipped excitation still meets the design's information target.
    bound = report["mpc"]["input_bound"]
    assert stealth["steps_above_input_bound"] == 0
    assert stealth["max_abs_input"] <= bound + 1e-12
    log = mpc.ClosedLoopLog.load(tmp_path / "mpc_stealth.npz")
    assert np.abs(log.u).max() <= bound + 1e-12
    assert log.metadata["stealth"]["clipped_steps"] == stealth["slack_fit"]["clipped_steps"] > 0
    assert stealth["slack_fit"]["rehearsed_margin"] == pytest.approx(
        STEALTH_TARGET_MARGIN, abs=1e-6
    )
    assert stealth["slack_fit"]["unscaled_rehearsed_margin"] < 0 < stealth["slack_fit"]["scale"] - 1
    assert stealth["information_margin_at_theta_init"] >= 0.0
    verdict = "pass" if stealth["information_margin_at_theta_init"] >= 0 else "FAIL"
    assert f"information ⪰ design's R: {verdict}" in report["summary"]
    assert f"|u| ≤ {bound:g}: pass (0 of {QUICK_MPC_LENGTH} steps above)" in report["summary"]
    assert report["window"] == QUICK_MPC_LENGTH
    # The bound binds for the MPC-produced excitation too, and without an excitation
    # the loop collects far less than R: the information criterion rests on the constraint.
    assert report["mpc_excitation"]["max_abs_input"] == pytest.approx(bound, abs=1e-6)
    plain = mpc.ClosedLoopLog.load(tmp_path / "mpc_plain.npz")
    assert plain.n_steps == QUICK_MPC_LENGTH and plain.information_margin()[-1] < 0
    # "validated" and "worst_case_over_gamma" are asserted, not just
    # reported. Recomputed from the saved re-identified models with the independent
    # S-lemma LMI path (the demo uses the exact trust-region path) at the demo's
    # requirement; Clarabel's ~1e-7 relative accuracy bounds the agreement.
    from casadi_oed.demo.validation_design import (
        designed_controller,
        landau_requirement,
        requirement_measure,
    )
    from casadi_oed.robustness import is_robustly_stable, worst_case_performance

    controller = designed_controller(estimate)
    omega, gamma = landau_requirement(estimate, controller)
    assert report["gamma"] == gamma
    for name in ("stealth", "mpc_excitation"):
        result = report[name]
        identified = oed.Estimate.load(tmp_path / f"mpc_estimate_{name}.json")
        np.testing.assert_array_equal(identified.theta, result["theta"])
        ellipsoid = identified.ellipsoid(0.95)
        stable = bool(
            is_robustly_stable(oed.UncertaintyRegion(ellipsoid, plant.structure), controller)
        )
        worst = worst_case_performance(
            oed.UncertaintyRegion(ellipsoid, plant.structure),
            controller,
            omega,
            method="lmi",
            measure=requirement_measure(),
        )
        ratio = float(np.max(worst.value)) / gamma
        assert result["worst_case_over_gamma"] == pytest.approx(ratio, rel=1e-5)
        assert result["robustly_stable"] == stable
        assert result["validated"] == (stable and ratio < 1.0)
        verdict = "pass" if result["validated"] else "FAIL"
        assert f"validated (|S| ≤ γ over U): {verdict}" in report["summary"]


class _Stop(Exception):
    """Raised by the stand-in design to stop the step once it knows its window."""


def test_the_step_runs_over_mpc_length_unless_quick(tmp_path, monkeypatch):
    windows = []

    def design(estimate, n_samples):
        windows.append(n_samples)
        raise _Stop

    monkeypatch.setattr(mpc.demo, "design_stealth", design)
    estimate = object()
    for quick in (False, True):
        with pytest.raises(_Stop):
            mpc_step(DemoRun(tmp_path, 0, 2000, None, estimate=estimate, quick=quick))
    assert windows == [MPC_LENGTH, QUICK_MPC_LENGTH] == [4000, 3000]
