"""Train the learned search policy (issue 14): masked PPO on the partially observed search sim.

    nohup .venv/bin/python bench/train_search.py --out runs/search --max-minutes 20 > runs/search.log 2>&1 &

Writes ``<out>/search.pt`` (best by the held-apart generated evaluation set) with its JSON,
``<out>/last.pt``, ``<out>/log.csv``; copy ``search.pt`` and ``search.json`` to
``planner/explore/policies/`` to ship them. One torch thread (a shared 2-core machine).
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planner.explore.learned import SearchArgs, train_search  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    defaults = SearchArgs()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in dataclasses.fields(SearchArgs):
        if f.name in ("history", "reproduce"):
            continue
        parser.add_argument("--" + f.name.replace("_", "-"), type=type(getattr(defaults, f.name)),
                            default=getattr(defaults, f.name), help=f"(default: {getattr(defaults, f.name)})")
    ns = parser.parse_args(argv)
    args = SearchArgs(**vars(ns))
    args.reproduce = "python bench/train_search.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))

    def show(row: dict) -> None:
        print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()), flush=True)

    metrics = train_search(args, on_progress=show)
    print("done", metrics.get("best_checkpoint"), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
