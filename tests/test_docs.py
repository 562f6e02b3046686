"""The documentation builds without a warning, covers the public API and the cited
equations, and its tutorial runs (a newcomer copies it).

The Sphinx build runs in a subprocess (``sys.executable -m sphinx -W --keep-going``),
started once per module and left running while the tutorial executes, so the two
overlap on a two-core machine.
"""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import casadi_oed
import mpc

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
SEED_LABEL = re.compile(r"\((?:[6-9]|1[01])\.\d{1,2}\)")  # (6.6) … (11.x); ranges give both ends
PAPER_LABEL = re.compile(r"\b[JC]\.\d\d\b")  # J.12, C.58 (not the cases C1…C7)
FIGURE_LABEL = re.compile(r"\b(?:Figures?|Fig\.)\s+((?:[6-9]|1[01])\.\d{1,2})")


class _Build:
    """One ``sphinx-build`` in the background; :meth:`result` waits for it."""

    def __init__(self, output: Path) -> None:
        self.output = output
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "sphinx",
                "-W",
                "--keep-going",
                "-b",
                "html",
                "-q",
                DOCS,
                output,
            ],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env={**os.environ, "MPLBACKEND": "Agg"},
        )
        self._result: tuple[int, str] | None = None

    def result(self) -> tuple[int, str]:
        if self._result is None:
            log, _ = self.process.communicate(timeout=600)
            self._result = (self.process.returncode, log)
        return self._result


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    started = _Build(tmp_path_factory.mktemp("docs") / "html")
    yield started
    if started.process.poll() is None:
        started.process.kill()
        started.process.wait()


def _python_blocks(path: Path) -> list[str]:
    """The ``.. code-block:: python`` blocks of an .rst file, dedented, in order."""
    pattern = r"^\.\. code-block:: python\n((?:[ \t]*\n|   .*\n)+)"
    return [textwrap.dedent(block) for block in re.findall(pattern, path.read_text(), re.M)]


def _code_lines(text: str) -> list[str]:
    return [line.rstrip() for line in text.splitlines() if line.strip()]


def test_tutorial_runs_and_its_results_hold(build, capsys):
    """Every Python block of the tutorial, in order, as one script (build runs meanwhile)."""
    blocks = _python_blocks(DOCS / "tutorial.rst")
    assert len(blocks) >= 8
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(DOCS / "tutorial.rst"), "exec"), namespace)
    ns = namespace
    # 1–2: identification, covariance (6.7) close to the asymptotic (6.6), θ0 ∈ U.
    assert ns["residuals"].white and ns["residuals"].independent
    assert ns["relative"] < 0.25
    assert ns["U"].contains(ns["theta0"])
    assert np.all(ns["lower"] <= ns["upper"]) and ns["upper"].shape == ns["omega_plot"].shape
    # 3: C(θ̂) validated over D; both exact worst-case paths agree.
    assert ns["report"].stable and ns["report"].worst_ratio <= 1.0
    assert ns["report"].worst_frequency == ns["omega"][0]  # |T| → 1 at ω → 0 (integrator)
    assert ns["stability"].stable and ns["agreement"] < 1e-5
    # 4: shaped design passes and is cheaper than white noise; costless beyond N > 500.
    design, white = ns["design"], ns["white"]
    assert design.passed and white.passed and white.cost > 1.5 * design.cost
    assert ns["r"].shape == (500,)
    assert ns["N_costless"] is not None and ns["N_costless"] > 500
    # 5: under MPC both excitations give a validated model; MPC-produced respects |u| ≤ 1.5.
    assert ns["stealth_design"].passed
    assert ns["stealth_report"].passed and ns["produced_report"].passed
    assert ns["stealthy"].tracking_cost() > ns["plain"].tracking_cost()
    assert np.abs(ns["produced"].u).max() <= 1.5 + 1e-6
    out = capsys.readouterr().out
    assert "informative" in out and "minimum number of sinusoids: 0" in out


def test_tutorial_contains_the_readme_snippets():
    """The tutorial extends the README: its Python snippets appear in it, line by line, in order."""
    tutorial = _code_lines("\n".join(_python_blocks(DOCS / "tutorial.rst")))
    snippets = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert snippets
    position = 0
    for line in _code_lines("\n".join(snippets)):
        assert line in tutorial[position:], f"README line missing from the tutorial: {line!r}"
        position = tutorial.index(line, position) + 1


def test_docs_build_without_warnings(build):
    returncode, log = build.result()
    assert returncode == 0, f"sphinx-build -W failed:\n{log}"
    # -q prints nothing but problems: no Sphinx warning and no Python warning either.
    assert not re.search(r"WARNING|ERROR|Warning:", log), log
    pages = ("index", "installation", "tutorial", "conventions", "cases", "decisions", "theory")
    studies = ("studies/crystallization", "studies/inkjet", "studies/mpc")
    for page in (*pages, *studies, "api/index"):
        assert (build.output / f"{page}.html").is_file(), page
    theory = (build.output / "theory.html").read_text()
    assert "math" in theory and "J.12" in theory and "C.58" in theory


def test_api_reference_documents_every_public_name(build):
    returncode, log = build.result()
    assert returncode == 0, log
    html = "\n".join(page.read_text() for page in (build.output / "api").glob("*.html"))
    documented = set(re.findall(r'id="([\w.]+)"', html))
    missing = [
        f"casadi_oed.{name}"
        for name in casadi_oed.__all__
        if f"casadi_oed.{name}" not in documented
    ]
    missing += [f"mpc.{name}" for name in mpc.__all__ if f"mpc.{name}" not in documented]
    for package in ("inkjet", "crystallization"):  # the case packages, module by module
        for path in sorted((ROOT / package).glob("*.py")):
            if path.stem != "__init__":
                module = importlib.import_module(f"{package}.{path.stem}")
                missing += [
                    f"{module.__name__}.{name}"
                    for name in module.__all__
                    if f"{module.__name__}.{name}" not in documented
                ]
    assert not missing, f"not in the API reference: {missing}"
    for module in (
        "casadi_oed",
        "casadi_oed.robustness",
        "casadi_oed.design",
        "casadi_oed.finite_sample",
        "casadi_oed.nonlinear",
        "casadi_oed.cases",
        "casadi_oed.demo",
        "casadi_oed.bias",
        "mpc",
        "inkjet",
        "crystallization",
    ):
        assert f'id="module-{module}"' in html, module
    for package in ("robustness", "design", "finite_sample", "nonlinear", "cases", "demo", "bias"):
        names = importlib.import_module(f"casadi_oed.{package}").__all__
        absent = [
            name
            for name in names
            if f"casadi_oed.{package}.{name}" not in documented
            and f"casadi_oed.{name}" not in documented
        ]
        assert not absent, f"casadi_oed.{package}: not documented: {absent}"


def _cited(pattern: re.Pattern, group: int = 0) -> set[str]:
    found: set[str] = set()
    for package in ("casadi_oed", "mpc", "inkjet", "crystallization"):
        for path in (ROOT / package).rglob("*.py"):
            found |= {match.group(group) for match in pattern.finditer(path.read_text())}
    return found


def test_theory_page_covers_every_cited_label():
    """Every equation, figure and paper label of Bombois (2013) cited in the code has its entry."""
    theory = (DOCS / "theory.rst").read_text()
    equations, papers = _cited(SEED_LABEL), _cited(PAPER_LABEL)
    figures = _cited(FIGURE_LABEL, group=1)
    assert {"(6.6)", "(7.6)", "(9.9)"} <= equations and "J.12" in papers and "7.3" in figures
    missing = sorted(label for label in equations | papers if label not in theory)
    missing += sorted(f"Figure {n}" for n in figures if n not in theory)
    assert not missing, f"cited in the code but not on docs/theory.rst: {missing}"
    # Each cited equation has an entry (a "~~~" heading naming it, ranges included)
    # whose body holds its formula in a math directive.
    with_formula = {
        label
        for heading, body in _entries(theory)
        if ".. math::" in body
        for label in _labels_of(heading)
    }
    # (6.72) is an equation of Ljung's book, not of Bombois (2013).
    without = sorted(equations - {"(6.72)"} - with_formula)
    assert not without, f"no entry with a formula on docs/theory.rst for: {without}"


def _entries(text: str) -> list[tuple[str, str]]:
    """(heading, body) of the ``~~~``-underlined entries of an .rst page."""
    parts = re.split(r"^(.+)\n~{3,}\n", text, flags=re.M)
    return list(zip(parts[1::2], parts[2::2], strict=True))


def _labels_of(heading: str) -> set[str]:
    """Equation labels a heading names, "(6.10)–(6.12)" standing for (6.10), (6.11), (6.12)."""
    labels = set(SEED_LABEL.findall(heading))
    for chapter, first, last in re.findall(r"\((\d+)\.(\d+)\)–\(\1\.(\d+)\)", heading):
        labels |= {f"({chapter}.{n})" for n in range(int(first), int(last) + 1)}
    return labels


def test_plaintext_math_adapter():
    """The docstring adapter of docs/_ext: moduli escaped, displays literal, headings kept."""
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from plaintext_math import adapt
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    lines = [
        "Worst case of |T(θ)| over U.",
        "",
        "    J_WC = max |T|      (6.13)",
        "           s.t. θ ∈ U",
        "",
        "Why this",
        "--------",
        "- keep ``a|b`` and :math:`|x|` as they are",
        "",
        "Returns",
        "-------",
        "float",
    ]
    out = adapt(lines)
    assert out[0] == r"Worst case of \|T(θ)\| over U."
    assert "::" in out and "    J_WC = max |T|      (6.13)" in out  # literal: not escaped
    assert ".. rubric:: Why this" in out and "--------" not in out
    assert "- keep ``a|b`` and :math:`|x|` as they are" in out
    assert out[-3:] == ["Returns", "-------", "float"]
