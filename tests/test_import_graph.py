"""The project's module import graph: no circles anywhere, and planner's rooms layered.

Every import counts: top-level and inside functions, under ``TYPE_CHECKING``, ``importlib``
calls with a literal (or an f-string's literal start) and module names written as
``"package.module:Name"`` strings (the link backends). A circle is a design fault even where
Python happens to cope with it at run time: it means two modules cannot be understood, tested
or moved apart.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("protocol", "planner", "export", "firmware_bridge", "micromouse")
_MODULE_STRING = re.compile(r"^(?:%s)(?:\.\w+)+(?::\w+)?$" % "|".join(PACKAGES))

# planner's rooms, lowest first: a module may import its own room and the rooms below it.
ROOMS = ("base", "maze", "timing", "route", "rl", "explore", "plan")
BASE = {"planner.commands", "planner.errors", "planner.files", "planner.words"}


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules(root: Path, packages: tuple[str, ...] = PACKAGES) -> dict[str, Path]:
    """Every module of the project's packages, by dotted name."""
    found = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            if "build" not in path.relative_to(root).parts:
                found[module_name(path, root)] = path
    return found


def _literal_start(node: ast.expr) -> str:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr) and node.values and isinstance(node.values[0], ast.Constant):
        return str(node.values[0].value)
    return ""


def _named(node: ast.AST, current: str, is_package: bool) -> list[str]:
    """The module names one AST node imports (before resolving to known modules)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if isinstance(node, ast.ImportFrom):
        base = node.module or ""
        if node.level:
            parts = current.split(".")
            keep = len(parts) - node.level + (1 if is_package else 0)
            base = ".".join(parts[:keep] + ([base] if base else []))
        return [base] + [f"{base}.{alias.name}" for alias in node.names]
    if isinstance(node, ast.Call) and node.args:
        func = node.func
        dynamic = (isinstance(func, ast.Attribute) and func.attr == "import_module") or \
                  (isinstance(func, ast.Name) and func.id in ("import_module", "__import__"))
        if dynamic and (target := _literal_start(node.args[0])):
            return [target.rstrip(".")]
    if isinstance(node, ast.Constant) and isinstance(node.value, str) and \
            _MODULE_STRING.match(node.value):
        return [node.value.split(":")[0]]
    return []


def import_graph(root: Path = ROOT, packages: tuple[str, ...] = PACKAGES) -> dict[str, set[str]]:
    """Module -> the project modules it imports. ``from a.b import c`` is an edge to ``a.b.c``
    where that is a module, else to ``a.b``; a submodule's implicit import of its own parent
    packages is not an edge (every package would otherwise import itself through them)."""
    known = modules(root, packages)
    graph: dict[str, set[str]] = {}
    for name, path in known.items():
        edges: set[str] = set()
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            targets = _named(node, name, path.name == "__init__.py")
            if isinstance(node, ast.ImportFrom) and targets:
                base, members = targets[0], targets[1:]
                found = [m for m in members if m in known]
                targets = found + ([base] if len(found) < len(members) else [])
            edges.update(t for t in targets if t in known and t != name and
                         not name.startswith(t + "."))
        graph[name] = edges
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(start: str) -> None:
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    group = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        group.append(member)
                        if member == node:
                            break
                    if len(group) > 1:
                        found.append(sorted(group))

    for name in sorted(graph):
        if name not in index:
            visit(name)
    return sorted(found)


def room(module: str) -> str:
    """The room of a planner module (``planner`` itself is the front door over maze)."""
    if module in BASE:
        return "base"
    if module == "planner":
        return "maze"
    second = module.split(".")[1]
    if second not in ROOMS:
        raise AssertionError(f"{module} is in no room of planner: add it to a room "
                             "(planner/maze, timing, route, rl, explore) or to BASE")
    return second


def test_no_import_circles_in_the_project():
    found = circles(import_graph())
    assert not found, "import circles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_planner_rooms_import_only_their_own_room_and_those_below():
    graph = import_graph(packages=("planner",))
    bad = []
    for module, imported in sorted(graph.items()):
        rank = ROOMS.index(room(module))
        for target in sorted(imported):
            if ROOMS.index(room(target)) > rank:
                bad.append(f"{module} ({room(module)}) imports {target} ({room(target)})")
    assert not bad, "planner's rooms are " + " < ".join(ROOMS) + ":\n" + "\n".join(bad)


def test_nothing_in_planner_imports_the_plan_facade_or_the_front_door():
    graph = import_graph(packages=("planner",))
    users = sorted(m for m, imported in graph.items() if imported & {"planner.plan", "planner"})
    assert users == [], f"the facade and planner/__init__ are the top: imported by {users}"


# ---- the checks themselves can fail ------------------------------------------------------


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path


def test_a_circle_through_a_lazy_import_is_found(tmp_path):
    root = _tree(tmp_path, {"planner/__init__.py": "", "planner/a.py": "from planner.b import x\n",
                            "planner/b.py": "def f():\n    from planner import a\n",
                            "planner/c.py": "import planner.a\n"})
    assert circles(import_graph(root, ("planner",))) == [["planner.a", "planner.b"]]


def test_a_circle_through_importlib_or_a_module_string_is_found(tmp_path):
    root = _tree(tmp_path, {
        "export/__init__.py": "",
        "export/a.py": "import importlib\nimportlib.import_module('export.b')\n",
        "export/b.py": "BACKENDS = {'x': 'export.c:Thing'}\n",
        "export/c.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from export.a import y\n",
        "export/d.py": "from . import a\n"})
    graph = import_graph(root, ("export",))
    assert graph["export.d"] == {"export.a"}
    assert circles(graph) == [["export.a", "export.b", "export.c"]]


def test_the_real_graph_has_the_edges_it_should():
    graph = import_graph()
    assert "planner.rl.plan" in graph["planner.plan"]                # the facade on top of RL
    assert "firmware_bridge.links.tcp" in graph["firmware_bridge.links.registry"]  # by string
    assert "planner.maze.model" in graph["planner.maze"]


@pytest.mark.parametrize("module, expected", [("planner.commands", "base"),
                                              ("planner.maze.formats.text", "maze"),
                                              ("planner.timing.calibrate", "timing"),
                                              ("planner.plan", "plan")])
def test_rooms_are_named_by_folder(module, expected):
    assert room(module) == expected
