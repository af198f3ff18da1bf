"""The code's shape (issue 18, items 17-18): every admlib module is at most 500 lines and
every function at most 80; no module imports another module's private (``_name``)
functions; the physics (``admlib/simulate``) imports neither the chapters' figures nor the
command line, so ``figures → simulate`` has no way back."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODULES = sorted((ROOT / "admlib").rglob("*.py"))


def _tree(path):
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _module(path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(path, node) -> str:
    """The absolute module name of an ``from … import`` node in ``path``."""
    if not node.level:
        return node.module or ""
    pkg = _module(path).split(".")
    if path.name != "__init__.py":
        pkg = pkg[:-1]
    base = pkg[:len(pkg) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def test_the_scan_sees_the_package():
    assert len(MODULES) > 40 and ROOT / "admlib" / "simulate" / "stepper.py" in MODULES


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT / "admlib")))
def test_module_and_function_sizes(path):
    n = len(path.read_text(encoding="utf-8").splitlines())
    assert n <= 500, f"{path.name} has {n} lines"
    for node in ast.walk(_tree(path)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            k = node.end_lineno - node.lineno + 1
            assert k <= 80, f"{path.name}:{node.lineno} {node.name} is {k} lines"


def test_no_private_name_is_imported_from_another_module():
    bad = []
    for path in MODULES:
        for node in ast.walk(_tree(path)):
            if isinstance(node, ast.ImportFrom) and _imported(path, node).startswith("admlib"):
                bad += [f"{path.relative_to(ROOT)}:{node.lineno} {_imported(path, node)}.{a.name}"
                        for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
    assert not bad, bad


def test_the_physics_imports_no_figures_and_no_command_line():
    bad = []
    for path in (ROOT / "admlib" / "simulate").rglob("*.py"):
        for node in ast.walk(_tree(path)):
            names = ([_imported(path, node)] if isinstance(node, ast.ImportFrom)
                     else [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            bad += [f"{path.name}:{node.lineno} {m}" for m in names
                    if m.startswith(("admlib.figures", "admlib.book")) or m == "admlib.cli"]
    assert not bad, bad
