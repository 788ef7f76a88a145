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


def project_imports(package: str) -> set[tuple[str, str]]:
    found = set()
    for path in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                top = name.split(".")[0]
                if top in PACKAGES and top != package:
                    found.add((str(path.relative_to(ROOT)), top))
    return found


@pytest.mark.parametrize("package", PACKAGES)
def test_imports_follow_the_layers(package):
    bad = sorted((path, top) for path, top in project_imports(package) if top not in ALLOWED[package])
    assert not bad, f"{package} may import only {sorted(ALLOWED[package])}; found {bad}"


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
