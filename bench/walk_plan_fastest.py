"""The walk of the timing model through one cold ``plan_fastest`` call, counted.

Traces one ``plan_fastest`` call in a fresh process (no planner cache warm; numba, when the
compiled search is used, imported beforehand so its own import is not traced) with
``sys.setprofile`` and counts, over the Python calls inside ``planner/``:

* ``timing_entries``: calls into ``planner/timing/`` from a module outside it (the planner
  asking the timing model something), and which timing functions they were;
* ``timing_calls``: every call executed inside ``planner/timing/`` (its own inner calls too);
* ``fastest_exits``: calls from the fastest planner's modules (``planner/route/fastest*.py``
  and ``planner/route/kernel.py``) into another planner module, by module: each one is
  control leaving the planner and coming back to it;
* ``fastest_sites``: the distinct (caller function, callee function) pairs of those exits.

Not a timed test: run it by hand, e.g.

    PYTHONPATH=$PWD .venv/bin/python bench/walk_plan_fastest.py --maze mazes/headline.txt \
        --timing kerikun-halfsize --profile diagonal [--planner scipy] [--json]

``--planner scipy`` sets ``MICROMOUSE_PLANNER=scipy`` (the numpy graph searched by scipy)
before the planner is imported; the default is the compiled search where numba is installed.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import Counter
from pathlib import Path


def _module(filename: str, planner_dir: str) -> str | None:
    """``planner/...`` relative path of a code object's file, None outside the package."""
    if not filename.startswith(planner_dir):
        return None
    return "planner/" + filename[len(planner_dir):].lstrip(os.sep).replace(os.sep, "/")


def _is_fastest(module: str | None) -> bool:
    return module is not None and (module.startswith("planner/route/fastest")
                                   or module == "planner/route/kernel.py")


def walk(maze_path: str, timing: str, profile: str) -> dict:
    """Trace one cold plan_fastest call (see the module doc); the counts."""
    import planner
    from planner.maze.formats import load_maze
    from planner.route import fastest
    from planner.timing import load_timing

    planner_dir = str(Path(planner.__file__).resolve().parent)
    maze = load_maze(maze_path)
    model = load_timing(timing)
    compiled = fastest._use_kernel()  # imports numba (when used) outside the trace
    timing_entries: Counter[str] = Counter()
    timing_calls = 0
    exits: Counter[str] = Counter()
    sites: set[tuple[str, str]] = set()
    calls = 0
    names: dict[str, str | None] = {}

    def name_of(filename: str) -> str | None:
        if filename not in names:
            names[filename] = _module(str(Path(filename).resolve()) if os.path.exists(filename)
                                      else filename, planner_dir)
        return names[filename]

    def profile_hook(frame, event, arg):  # type: ignore[no-untyped-def]
        nonlocal timing_calls, calls
        if event != "call":
            return
        callee = name_of(frame.f_code.co_filename)
        if callee is None:
            return
        calls += 1
        back = frame.f_back
        caller = name_of(back.f_code.co_filename) if back is not None else None
        if callee.startswith("planner/timing/"):
            timing_calls += 1
            if caller is None or not caller.startswith("planner/timing/"):
                timing_entries[f"{callee}:{frame.f_code.co_name}"] += 1
        if _is_fastest(caller) and not _is_fastest(callee):
            exits[callee] += 1
            sites.add((f"{caller}:{back.f_code.co_name}", f"{callee}:{frame.f_code.co_name}"))

    sys.setprofile(profile_hook)
    try:
        plan = fastest.plan_fastest(maze, model, profile)
    finally:
        sys.setprofile(None)
    return {
        "maze": maze_path, "timing": model.name, "profile": profile,
        "search": "compiled" if compiled else "scipy",
        "time_s": plan.time_s, "commands": len(plan.program),
        "planner_calls": calls,
        "timing_entries": sum(timing_entries.values()),
        "timing_entries_by_function": dict(timing_entries.most_common()),
        "timing_calls": timing_calls,
        "fastest_exits": sum(exits.values()),
        "fastest_exits_by_module": dict(exits.most_common()),
        "fastest_sites": len(sites),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maze", default="mazes/headline.txt")
    parser.add_argument("--timing", default="kerikun-halfsize")
    parser.add_argument("--profile", default="diagonal")
    parser.add_argument("--planner", choices=("default", "scipy"), default="default")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.planner == "scipy":
        os.environ["MICROMOUSE_PLANNER"] = "scipy"
    result = walk(args.maze, args.timing, args.profile)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"{result['maze']} {result['timing']} {result['profile']} ({result['search']} search): "
          f"{result['time_s']:.6f} s, {result['commands']} commands")
    print(f"  python calls inside planner/: {result['planner_calls']}")
    print(f"  calls into planner/timing/ from outside it: {result['timing_entries']}")
    for key, count in result["timing_entries_by_function"].items():
        print(f"    {count:7d}  {key}")
    print(f"  calls executed inside planner/timing/: {result['timing_calls']}")
    print(f"  fastest planner -> other planner modules and back: {result['fastest_exits']} "
          f"({result['fastest_sites']} distinct call sites)")
    for key, count in result["fastest_exits_by_module"].items():
        print(f"    {count:7d}  {key}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
