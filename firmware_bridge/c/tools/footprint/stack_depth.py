"""Worst-case stack depth of the C library's entry points, from GCC's call graph
(-fcallgraph-info=su: one .ci file per object, each function's static frame and its calls).
Indirect calls (the port's callbacks) are listed, not followed: add the deepest callback.
Usage: python3 tools/footprint/stack_depth.py BUILD_DIR [ROOT ...]  (default roots: mm_poll mm_rx_isr
mm_init); `make arm` runs it on build/arm."""

import re
import sys
from pathlib import Path

NODE = re.compile(r'node: \{ title: "([^"]+)" label: "[^"]*?\\n(\d+) bytes \((static|dynamic[^)]*)\)')
EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


def load(folder: Path) -> tuple[dict[str, int], dict[str, set[str]], set[str]]:
    frames: dict[str, int] = {}
    calls: dict[str, set[str]] = {}
    dynamic: set[str] = set()
    for ci in sorted(folder.glob("*.ci")):
        text = ci.read_text()
        text = re.sub(r'"[^"]*:([A-Za-z_][A-Za-z0-9_.]*)"', r'"\1"', text)   # static: "file.c:name"
        for name, size, kind in NODE.findall(text):
            frames[name] = max(frames.get(name, 0), int(size))
            if kind != "static":
                dynamic.add(name)
        for source, target in EDGE.findall(text):
            calls.setdefault(source, set()).add(target)
    return frames, calls, dynamic


def deepest(root: str, frames: dict[str, int], calls: dict[str, set[str]],
            path: tuple[str, ...] = ()) -> tuple[int, tuple[str, ...]]:
    if root in path:
        raise SystemExit(f"recursion through {root}: no static bound")
    best: int = 0
    best_path: tuple[str, ...] = ()
    for callee in calls.get(root, ()):
        depth, sub = deepest(callee, frames, calls, path + (root,))
        if depth > best:
            best, best_path = depth, sub
    return frames.get(root, 0) + best, (root,) + best_path


def deepest_callback(root: str, frames: dict[str, int], calls: dict[str, set[str]]) -> int:
    """Stack in use where ``root`` calls a port callback at the deepest (-1: it never does)."""
    if root.startswith("__indirect"):
        return 0
    below = [deepest_callback(c, frames, calls) for c in calls.get(root, ())]
    below = [b for b in below if b >= 0]
    return frames.get(root, 0) + max(below) if below else -1


def main(argv: list[str]) -> int:
    folder = Path(argv[0])
    roots = argv[1:] or ["mm_poll", "mm_rx_isr", "mm_init"]
    frames, calls, dynamic = load(folder)
    if dynamic:
        print(f"dynamic frames (not bounded): {', '.join(sorted(dynamic))}")
        return 1
    for root in roots:
        depth, path = deepest(root, frames, calls)
        chain = " > ".join(f"{f} {frames.get(f, 0)}" for f in path)
        at_callback = deepest_callback(root, frames, calls)
        note = f"; {at_callback} bytes + the callback's own where it calls the port" if at_callback >= 0 else ""
        print(f"{root}: {depth} bytes worst case ({chain}){note}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
