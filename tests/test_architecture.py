"""The structure rules of DESIGN.md §2: import-linter contracts, no import cycles,
modules readable in one sitting, one place per shared helper.

The contracts live in ``pyproject.toml`` ([tool.importlinter]); grimp, which
import-linter builds on, reads every import statement of a module — the ones
inside functions too — and the test below proves it on a copy of the tree.
"""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import grimp
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = tuple(
    name for name in ("casadi_oed", "mpc", "crystallization", "inkjet") if (ROOT / name).is_dir()
)
MAX_LINES = 600


def _lint_imports(cwd: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` on the packages found first on the path of ``cwd``."""
    return subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from importlinter.cli import lint_imports_command; "
            "sys.exit(lint_imports_command())",
            "--no-cache",
        ],
        cwd=cwd,
        env={"PYTHONPATH": str(cwd), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        check=False,
    )


def test_import_contracts_hold():
    result = _lint_imports(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


def test_function_level_import_breaks_the_contract(tmp_path):
    """A deliberately wrong import inside a function of casadi_oed fails the check."""
    for name in PACKAGES:
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    target = tmp_path / "casadi_oed" / "structures.py"
    target.write_text(
        target.read_text() + "\n\ndef _broken():\n    import mpc.controller\n\n"
        "    return mpc.controller\n"
    )
    result = _lint_imports(tmp_path)
    assert result.returncode != 0
    assert "casadi_oed never imports the packages built on it BROKEN" in result.stdout
    assert "casadi_oed.structures -> mpc.controller" in result.stdout


def _cycles(graph: grimp.ImportGraph) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = [0]

    def visit(module: str) -> None:
        index[module] = low[module] = counter[0]
        counter[0] += 1
        stack.append(module)
        on_stack.add(module)
        for imported in graph.find_modules_directly_imported_by(module):
            if imported not in index:
                visit(imported)
                low[module] = min(low[module], low[imported])
            elif imported in on_stack:
                low[module] = min(low[module], index[imported])
        if low[module] == index[module]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == module:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for module in sorted(graph.modules):
        if module not in index:
            visit(module)
    return components


def test_no_import_cycles():
    graph = grimp.build_graph(*PACKAGES, include_external_packages=False, cache_dir=None)
    assert _cycles(graph) == []


def test_cycle_detection_finds_a_cycle():
    graph = grimp.ImportGraph()
    for module in ("a", "a.x", "a.y", "a.z"):
        graph.add_module(module)
    graph.add_import(importer="a.x", imported="a.y")
    graph.add_import(importer="a.y", imported="a.z")
    graph.add_import(importer="a.z", imported="a.x")
    assert _cycles(graph) == [["a.x", "a.y", "a.z"]]


@pytest.mark.parametrize("package", PACKAGES)
def test_modules_are_readable_in_one_sitting(package):
    long = {
        str(path.relative_to(ROOT)): count
        for path in sorted((ROOT / package).rglob("*.py"))
        if (count := len(path.read_text().splitlines())) > MAX_LINES
    }
    assert long == {}, f"modules over {MAX_LINES} lines: {long}"


def project_names_imported(path: Path) -> list[tuple[str, str]]:
    """(module, name) of every ``from <project module> import name`` in a script."""
    import ast

    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] in PACKAGES:
                found.extend((node.module, alias.name) for alias in node.names)
    return found


@pytest.mark.parametrize("folder", ["benchmarks", "examples"])
def test_scripts_import_names_that_exist(folder):
    """Benchmarks and examples are not run by the suite; their imports must still resolve."""
    import importlib

    missing = []
    for path in sorted((ROOT / folder).glob("*.py")):
        for module_name, name in project_names_imported(path):
            module = importlib.import_module(module_name)
            if not hasattr(module, name):
                try:
                    importlib.import_module(f"{module_name}.{name}")
                except ImportError:
                    missing.append(f"{path.name}: from {module_name} import {name}")
    assert not missing, missing


MAX_FUNCTION_LINES = 100
MAX_POSITIONAL, MAX_PARAMETERS = 8, 12


def _code_lines(function: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines from the first statement after the docstring to the end of the function."""
    body = function.body
    first = body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
        if isinstance(first.value.value, str):
            if len(body) == 1:
                return 0
            first = body[1]
    return function.end_lineno - first.lineno + 1


def _parameter_counts(function: ast.FunctionDef | ast.AsyncFunctionDef) -> tuple[int, int]:
    """(parameters that can be passed by position, all parameters), self/cls not counted."""
    arguments = function.args
    positional = [*arguments.posonlyargs, *arguments.args]
    if positional and positional[0].arg in ("self", "cls"):
        positional = positional[1:]
    return len(positional), len(positional) + len(arguments.kwonlyargs)


def oversized_functions(source: str, name: str) -> list[str]:
    """Every function of ``source`` over the length or parameter limits, described."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            lines = _code_lines(node)
            positional, total = _parameter_counts(node)
            if lines > MAX_FUNCTION_LINES or positional > MAX_POSITIONAL or total > MAX_PARAMETERS:
                found.append(
                    f"{name}:{node.lineno} {node.name}: {lines} lines, {positional} positional, "
                    f"{total} parameters"
                )
    return found


@pytest.mark.parametrize("package", PACKAGES)
def test_functions_are_short_with_few_parameters(package):
    """≤ 100 lines of code (docstring aside), ≤ 8 positional and ≤ 12 parameters in all."""
    found = []
    for path in sorted((ROOT / package).rglob("*.py")):
        found += oversized_functions(path.read_text(encoding="utf-8"), str(path.relative_to(ROOT)))
    assert found == []


def test_function_limits_catch_a_long_function_and_a_long_signature():
    long_body = "\n".join(f"    x{i} = {i}" for i in range(101))
    source = (
        f'def long():\n    """Doc."""\n{long_body}\n\n'
        "def wide(a, b, c, d, e, f, g, h, i):\n    return a\n\n"
        "def many(a, *, b, c, d, e, f, g, h, i, j, k, l, m):\n    return a\n\n"
        "class K:\n    def fine(self, a, b, c, d, e, f, g, h):\n        return a\n"
    )
    found = oversized_functions(source, "m.py")
    assert [line.split()[1] for line in found] == ["long:", "wide:", "many:"]
    assert "101 lines" in found[0]


STANDALONE_FOLDERS = (
    "casadi_oed",
    "mpc",
    "crystallization",
    "inkjet",
    "docs",
    "examples",
    "benchmarks",
)
OUTSIDE_PATH = re.compile(r"DESIGN\.md|\.\./shared|\bshared/|cases/README|seed/000_")
HISTORY = re.compile(r"\b(?:issue|item)s? ?#?\d+|\bbench_issue", re.IGNORECASE)


def standalone_violations(text: str, name: str) -> list[str]:
    """Lines of ``text`` that cite a path outside the repository or an issue/item number."""
    return [
        f"{name}:{number}: {line.strip()}"
        for number, line in enumerate(text.splitlines(), start=1)
        if OUTSIDE_PATH.search(line) or HISTORY.search(line)
    ]


def test_repository_stands_alone():
    """No path outside the repository, no issue or item numbers, in the shipped folders."""
    found = standalone_violations((ROOT / "README.md").read_text(encoding="utf-8"), "README.md")
    for folder in STANDALONE_FOLDERS:
        for path in sorted((ROOT / folder).rglob("*")):
            if path.suffix in {".py", ".rst", ".md", ".txt", ".toml", ".cfg"} and (
                "_build" not in path.parts
            ):
                text = path.read_text(encoding="utf-8")
                found += standalone_violations(text, str(path.relative_to(ROOT)))
    assert found == []


def test_standalone_check_finds_outside_paths_and_issue_numbers():
    text = "see ../shared/DESIGN.md\nfixed in issue 9, item 11\nrng seed 0 is fine\nbench_issue9_x"
    assert [line.split(":")[1] for line in standalone_violations(text, "f")] == ["1", "2", "4"]
