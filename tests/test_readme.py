"""The README's Python snippets run, in order, as one script (a newcomer copies them)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def _snippets() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_snippets_run_and_their_results_hold(capsys):
    snippets = _snippets()
    assert len(snippets) >= 2
    namespace: dict = {}
    for snippet in snippets:
        exec(compile(snippet, str(README), "exec"), namespace)
    estimate, plant, design = namespace["estimate"], namespace["plant"], namespace["design"]
    # θ0 of case C1 inside the identified 95 % ellipsoid, the validation and the design hold.
    assert namespace["U"].contains(plant.theta)
    assert namespace["report"].stable and namespace["report"].worst_ratio <= 1.0
    assert design.passed and design.cost > 0
    assert namespace["r"].shape == (500,)
    np.testing.assert_allclose(
        namespace["Phi"],
        design.spectrum.parametrization.values(design.coefficients, namespace["omega"]),
    )
    assert estimate.theta.shape == (6,)
    # The workflow snippet: the Landau ARX orders are found and the model predicts well.
    best = namespace["search"].best
    assert (best.na, best.nb, best.nk) == (4, 2, 3)
    assert namespace["G_hat"].dt == 0.05
    compare, validation = namespace["oed"].compare, namespace["validation"]
    truth = compare((plant.structure, plant.theta), validation, 1).fit
    assert abs(compare(namespace["model"], validation, 1).fit - truth) < 1.0
    # The two-input snippet: θ̂ within 4 standard errors of the true MISO OE parameters.
    fit = namespace["fit"]
    error = (fit.theta - namespace["theta_miso"]) / np.sqrt(np.diag(fit.covariance))
    assert np.max(np.abs(error)) < 4.0
    assert namespace["bands"].magnitude_high.shape == (50, 1, 2)
    assert capsys.readouterr().out.count("\n") >= 3
