"""protocol/ is layer 0: it imports nothing else of the project (parsed with ast)."""

import ast
from pathlib import Path

import protocol

OTHERS = {"planner", "export", "firmware_bridge", "micromouse"}


def test_protocol_imports_nothing_of_the_project():
    for path in Path(protocol.__file__).parent.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in OTHERS, f"{path.name} imports {name}"
