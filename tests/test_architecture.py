"""The layering rules of docs/architecture.md, checked on the source (AST, no imports)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("core", "sim")
MAX_LINES = 500


def modules() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def imported(node: ast.AST) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
        return [node.module]
    return []


def own(name: str) -> bool:
    return name.split(".")[0] in PACKAGES


def rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def test_no_module_is_over_500_lines():
    long = {rel(p): n for p in modules() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long


def test_exactly_one_module_of_core_imports_sim():
    importers = set()
    for path in (ROOT / "core").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if any(n.split(".")[0] == "sim" for n in imported(node)):
                importers.add(rel(path))
    assert importers == {"core/experiments/probes.py"}


def test_sim_never_imports_the_experiment_runner():
    for path in (ROOT / "sim").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = imported(node)
            assert not any(n.startswith(("core.experiments", "core.commands")) for n in names), rel(
                path
            )


def _function_level_imports(path: Path) -> list[str]:
    found = []
    for fn in ast.walk(ast.parse(path.read_text())):
        if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            for node in ast.walk(fn):
                found += [f"{fn.name}: {n}" for n in imported(node) if own(n)]
    return found


@pytest.mark.parametrize("path", modules(), ids=rel)
def test_own_modules_are_imported_at_module_level(path):
    # allowed: core/__init__'s lazy exports and the CLI commands' main() (heavy, loaded on use)
    if rel(path) == "core/__init__.py" or (
        rel(path).startswith("core/commands/") and rel(path) != "core/commands/common.py"
    ):
        found = [f for f in _function_level_imports(path) if not f.startswith("main:")]
        if rel(path) == "core/__init__.py":
            found = [f for f in found if not f.startswith("__getattr__:")]
    else:
        found = _function_level_imports(path)
    assert not found


def test_each_strategy_name_is_spelled_in_one_module():
    from core.strategies import STRATEGIES

    for name in STRATEGIES:
        spelled = set()
        for path in modules():
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Constant) and node.value == name:
                    spelled.add(rel(path))
        assert len(spelled) == 1, (name, sorted(spelled))
