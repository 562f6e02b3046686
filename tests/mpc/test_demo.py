"""The ``mpc`` step of ``casadi-oed demo`` (mpc.demo), on its own."""

import json

import numpy as np

import casadi_oed as oed
from casadi_oed.cases import landau_controller, landau_plant
from casadi_oed.demo import DemoRun
from mpc.demo import MPC_LENGTH, mpc_step


def test_mpc_step_reidentifies_and_validates(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    rng = np.random.default_rng(0)
    plant = landau_plant()
    data = oed.simulate(plant, rng.standard_normal(2000), controller=landau_controller(), rng=rng)
    estimate = oed.identify(plant.structure, data)
    report = mpc_step(DemoRun(tmp_path, 0, 2000, rng, estimate=estimate))
    json.dumps({k: v for k, v in report.items()})  # JSON-ready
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
    assert 0.0 < stealth["leakage"]["input"] < 0.5  # G(θ̂) ≠ G0: some leakage
    assert stealth["excitation_power"] > 0.0
    assert report["window"] == MPC_LENGTH
