"""The layering of DESIGN.md, enforced: imports point one way only."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("protocol", "planner", "export", "firmware_bridge", "micromouse")
ALLOWED = {
    "protocol": set(),
    "planner": set(),
    "export": {"planner", "protocol"},
    "firmware_bridge": {"protocol", "export", "planner"},
    "micromouse": {"protocol", "export", "planner", "firmware_bridge"},
}


def _is_dynamic_import(node: ast.AST) -> bool:
    """``importlib.import_module("x.y")`` or ``__import__("x")`` with a literal first part."""
    if not isinstance(node, ast.Call) or not node.args:
        return False
    func = node.func
    named = (isinstance(func, ast.Attribute) and func.attr == "import_module") or \
            (isinstance(func, ast.Name) and func.id in ("import_module", "__import__"))
    return named and _dynamic_target(node) != ""


def _dynamic_target(node: ast.Call) -> str:
    """The module a dynamic import names: a string literal, or an f-string's literal start."""
    first = node.args[0]
    if isinstance(first, ast.Constant) and isinstance(first.value, str):
        return first.value
    if isinstance(first, ast.JoinedStr) and first.values and isinstance(first.values[0], ast.Constant):
        return str(first.values[0].value)
    return ""


def project_imports(package: str) -> set[tuple[str, str]]:
    found = set()
    for path in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            elif _is_dynamic_import(node):
                names = [_dynamic_target(node)]
            for name in names:
                top = name.split(".")[0]
                if top in PACKAGES and top != package:
                    found.add((str(path.relative_to(ROOT)), top))
    return found


@pytest.mark.parametrize("package", PACKAGES)
def test_imports_follow_the_layers(package):
    bad = sorted((path, top) for path, top in project_imports(package) if top not in ALLOWED[package])
    assert not bad, f"{package} may import only {sorted(ALLOWED[package])}; found {bad}"


def test_the_layer_check_sees_dynamic_imports(tmp_path, monkeypatch):
    source = 'import importlib\nimportlib.import_module("micromouse.cli")\n__import__(f"export.{x}")\n'
    tree = ast.parse(source)
    targets = [_dynamic_target(n) for n in ast.walk(tree) if _is_dynamic_import(n)]
    assert targets == ["micromouse.cli", "export."]


def test_the_layer_check_sees_imports():
    assert any(top == "planner" for _, top in project_imports("micromouse"))


def test_nothing_loads_pickle():
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            tree = ast.parse(path.read_text())
            for node in ast.walk(tree):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                    assert "pickle" not in names, f"{path} imports pickle"
