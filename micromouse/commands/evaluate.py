"""micromouse evaluate POLICY MAZE...: a policy against BFS and the fastest planner.

POLICY is a shipped policy name (general), a policy file (.pt with its .json
beside it), or a reference agent: random (a random valid action), bfs-greedy
(follows BFS distances greedily: the floor) or oracle (exact value iteration: the
planner's answer, an upper reference). Every policy runs on the same timing model as the
planners: the policy's own unless --timing/--profile say otherwise.

Per maze: success, the policy's time, the fastest route's, the BFS route's (run as fast as
the profile allows), moves and turns; then the success rate, the median time ratio to the
fastest and to the BFS route, gap_closed = sum(t_bfs - t_policy) / sum(t_bfs - t_fastest)
over the mazes where BFS is slower (a failure counts as t_bfs), and the share within 1% of
the fastest time. A maze with no route from the start to the goal is reported as outcome
no_route (the policy is not run there) and left out of every rate (summary no_route_count).
--json prints {"mazes": [...], "summary": {...}, "errors": [...]}. --png FILE draws the
first maze with the policy's, the fastest and the BFS routes.

A maze that cannot be read, or is not the policy's size, is left out and named (on stderr
and in "errors"); the others are still evaluated, and the exit status is then 2 (with
none left, nothing runs). Otherwise the exit status is 1 when the policy fails on a maze
that has a route, else 0.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING

from micromouse.exit_codes import EXIT_OK, EXIT_PROBLEMS, EXIT_USER_ERROR
from planner.words import plural
from micromouse.options import (add_json_argument, add_number_argument, add_profile_argument,
                                add_timing_argument, integer, plain)

if TYPE_CHECKING:
    from planner.maze import Maze
    from planner.timing import TimingModel

REFERENCE_AGENTS = ("random", "bfs-greedy", "oracle")


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("evaluate", help="a trained policy against BFS and the fastest planner",
                            description=plain(__doc__))
    parser.add_argument("policy", metavar="POLICY",
                        help="general, a policy .pt file, or random / bfs-greedy / oracle")
    parser.add_argument("mazes", metavar="MAZE", nargs="+", help="maze files")
    add_timing_argument(parser, purpose="default: the policy's own (classic for reference agents)")
    add_profile_argument(parser, purpose="only pivot is supported by the sim")
    add_number_argument(parser, "--max-steps", kind=integer(1, 1_000_000), default=1024, metavar="N",
                        help="commands before an episode is cut off")
    add_number_argument(parser, "--iterations", kind=integer(1, 10_000), metavar="N",
                        help="value-iteration backups of a network policy (default: its own)")
    parser.add_argument("--png", metavar="FILE", help="draw the first maze's routes to this .png")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from micromouse.inputs import load_maze
    from micromouse.output import print_json, progress
    from planner.errors import PlannerError
    from planner.rl.checkpoint import PolicyError, read_meta
    from planner.rl.evaluate import Agent, BfsGreedyAgent, OracleAgent, RandomAgent, reference_times
    from planner.timing import load_timing

    if args.policy in REFERENCE_AGENTS:
        if args.iterations is not None:  # was silently ignored
            raise PolicyError(f"--iterations sets a network policy's backups; the reference agent "
                              f"{args.policy} has none")
        timing, profile, size = args.timing or "classic", args.profile or "pivot", None
    else:
        _, meta = read_meta(args.policy)  # the JSON only: torch is loaded once the mazes fit
        timing, profile = args.timing or meta.timing, args.profile or meta.profile
        size = (meta.width, meta.height)
    if profile != "pivot":
        raise PolicyError(f"the RL sim runs the pivot profile only, not {profile!r}")
    if args.png:  # a path that cannot be written is named now, not after every maze has run
        from micromouse.output import output_path
        output_path(args.png, suffixes=(".png",))
    model = load_timing(timing)

    mazes, names, errors = [], [], []
    for path in args.mazes:
        try:
            maze = load_maze(path).known()
        except PlannerError as error:
            errors.append({"maze": path, "error": str(error)})
            print(f"micromouse: {error}", file=sys.stderr)
            continue
        if size is not None and maze.size != size:
            error_text = (f"{path}: the policy is for {size[0]}x{size[1]} mazes, "
                          f"this one is {maze.width}x{maze.height}")
            errors.append({"maze": path, "error": error_text})
            print(f"micromouse: {error_text}", file=sys.stderr)
            continue
        mazes.append(maze)
        names.append(path)
    if not mazes:
        # nothing to run: refuse before the policy (and torch) is loaded
        message = (errors[0]["error"] if len(errors) == 1
                   else f"none of the {len(errors)} mazes could be evaluated (each is named above)")
        if len(errors) > 1:
            print(f"micromouse: {message}", file=sys.stderr)
        if args.json:
            print_json({"error": message, "file": errors[0]["maze"], "errors": errors})
        return EXIT_USER_ERROR

    agent: Agent
    if args.policy == "random":
        agent = RandomAgent(0)
    elif args.policy == "bfs-greedy":
        agent = BfsGreedyAgent()
    elif args.policy == "oracle":
        agent = OracleAgent(model)
    else:
        from planner.rl.plan import load_agent
        agent, _ = load_agent(args.policy, args.iterations)
    from planner.rl.evaluate import evaluate_agent, summarise

    refs = [reference_times(m, model, profile) for m in progress(mazes, label="plan")]
    by_size: dict[tuple[int, int], list[int]] = {}
    for i, m in enumerate(mazes):
        by_size.setdefault(m.size, []).append(i)
    rows: list[dict] = [{}] * len(mazes)
    for indices in by_size.values():
        result = evaluate_agent(agent, [mazes[i] for i in indices], [names[i] for i in indices], model,
                                profile=profile, max_steps=args.max_steps, references=[refs[i] for i in indices])
        for i, row in zip(indices, result["mazes"]):
            rows[i] = row
    summary = summarise(rows)
    if args.png:
        first = next((i for i, r in enumerate(rows) if r["route"] is not None), None)
        if first is None:
            print("micromouse: --png: no maze has a route to draw", file=sys.stderr)
        else:
            _picture(args.png, mazes[first], rows[first], model, profile, policy=args.policy,
                     timing=timing)
    if args.json:
        report: dict = {"policy": args.policy, "timing": timing, "profile": profile, "mazes": rows,
                        "summary": summary, "errors": errors}
        if args.png:  # the picture written, as demo and calibrate report theirs (null: none drawn)
            report["png"] = args.png if any(r["route"] is not None for r in rows) else None
        if errors:  # exit status 2: the report is also an error, in the error vocabulary
            report.update(error=f"{plural(len(errors), 'maze')} of {len(args.mazes)} left out "
                                "(see errors)", file=errors[0]["maze"])
        print_json(report)
    else:
        _table(args.policy, timing, profile, rows, summary)
        if errors:
            print(f"left out: {plural(len(errors), 'maze')} that could not be evaluated (named above)")
        if args.png and any(r["route"] is not None for r in rows):
            print(f"wrote {args.png}")
    if errors:
        return EXIT_USER_ERROR
    tried = [r for r in rows if r["outcome"] != "no_route"]
    return EXIT_OK if all(r["success"] for r in tried) else EXIT_PROBLEMS


def _fmt(value: float | int | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def _table(policy: str, timing: str, profile: str, rows: list[dict], s: dict) -> None:
    print(f"policy {policy}, timing {timing}, profile {profile}")
    print(f"{'maze':40s} {'ok':>3s} {'time s':>8s} {'fastest':>8s} {'bfs':>8s} {'ratio':>6s} {'moves':>5s} {'turns':>5s}")
    for r in rows:
        name = f"{os.path.basename(r['maze'])[-40:]:40s}"
        if r["outcome"] == "no_route":
            print(f"{name} {'-':>3s} no route from the start to the goal: not run")
            continue
        ratio = r["time_s"] / r["fastest_time_s"] if r["success"] and r["fastest_time_s"] else None
        print(f"{name} {'yes' if r['success'] else 'no':>3s} "
              f"{_fmt(r['time_s'], '.3f'):>8s} {_fmt(r['fastest_time_s'], '.3f'):>8s} "
              f"{_fmt(r['bfs_time_s'], '.3f'):>8s} {_fmt(ratio, '.3f'):>6s} "
              f"{_fmt(r['moves'], 'd'):>5s} {_fmt(r['turns'], 'd'):>5s}")
    pct = lambda v: "-" if v is None else f"{100 * v:.1f}%"  # noqa: E731
    tried = s["maze_count"] - s["no_route_count"]
    print(f"success {pct(s['success_rate'])} of {plural(tried, 'maze')}, median ratio to fastest "
          f"{_fmt(s['median_ratio_fastest'], '.4f')}, to BFS {_fmt(s['median_ratio_bfs'], '.4f')}, "
          f"gap closed {pct(s['gap_closed'])}, within 1% {pct(s['within_1pct'])}")
    if s["no_route_count"]:
        print(f"left out of the success rate: {plural(s['no_route_count'], 'maze')} with no route "
              "from the start to the goal")


def _picture(path: str, maze: "Maze", row: dict, model: "TimingModel", profile: str, *,
             policy: str, timing: str) -> None:
    """The first maze with the policy's, the fastest and the BFS routes, each as its program
    runs, its time in the legend; titled with the maze and the policy."""
    from micromouse.render import write_png
    from micromouse.render_route import RouteLine, route_line
    from planner.commands import parse_program
    from planner.errors import NoRouteError
    from planner.route.fastest import fastest_on_route, plan_fastest
    from planner.route import Route
    from planner.route.search import bfs

    def seconds(value: float | None) -> str:
        return "no route" if value is None else f"{value:.2f} s"

    routes: list[RouteLine] = []
    if row.get("route"):
        ran = Route(tuple(tuple(c) for c in row["route"]), maze.start_heading)
        result = seconds(row.get("time_s")) if row.get("success") else "failed"
        routes.append(route_line(f"policy {policy}: {result}", "policy", ran,
                                 parse_program(row.get("program") or "")))
    try:
        best = plan_fastest(maze, model, profile)
        routes.append(route_line(f"fastest: {seconds(best.time_s)}", "fastest", best.route, best.program))
        shortest = fastest_on_route(maze, bfs(maze), model, profile)
        routes.append(route_line(f"bfs: {seconds(shortest.time_s)}", "bfs", shortest.route, shortest.program))
    except NoRouteError:
        pass
    title = f"{os.path.basename(row['maze'])}: policy {policy} ({timing}, {profile})"
    write_png(maze, path, routes, title=title)
