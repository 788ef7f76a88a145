"""``micromouse export POLICY --format FORMAT -o OUT``: a trained policy in a form a mouse runs.

POLICY is a shipped policy name (general) or a policy file (.pt with its .json beside it).
Formats:

onnx: one ONNX graph (opset 18), observation in, chosen action and logits out, for any maze of
the policy's size (--maze only checks the size). table: the greedy action of every (cell,
heading) of the --maze maze, 4 x W x H bytes with a checked header (.mmlt). c-header: a C99
header with the int8 network and an integer-only inference routine, plus the --maze maze's
table when a maze is given (.h). program: the policy's rollout on the --maze maze as a program
file for micromouse flash / stream.

--json prints what was written: format, output, file_bytes, crc32 (of the file; of a table, the
CRC it ends in), policy, maze, size, actions, timing, profile, and per format the graph's opset and iterations, the table's
table_bytes and maze_digest, the header's int8 agreement, or the program and its predicted
time_s.
"""

from __future__ import annotations

import argparse
import zlib
from typing import Any

from micromouse.options import add_json_argument, add_timing_argument, plain

FORMATS = ("onnx", "table", "c-header", "program")
SUFFIXES: dict[str, tuple[str, ...]] = {"onnx": (".onnx",), "table": (".mmlt",), "c-header": (".h",),
                                        "program": ()}


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("export", help="export a trained policy (ONNX, lookup table, C header, program)",
                            description=plain(__doc__))
    parser.add_argument("policy", metavar="POLICY", help="general, or a policy .pt file (its .json beside it)")
    parser.add_argument("--format", choices=FORMATS, required=True,
                        help="onnx, table (needs --maze), c-header or program (needs --maze)")
    parser.add_argument("--maze", metavar="FILE",
                        help="the known maze: needed by table and program, adds the table to c-header")
    parser.add_argument("-o", "--output", metavar="FILE", required=True,
                        help="the file to write (.onnx, .mmlt, .h; a program file takes any name)")
    add_timing_argument(parser, purpose="program: the model its predicted time uses (default: the policy's)")
    parser.add_argument("--no-logits", action="store_true", help="onnx: output the action only, not the logits")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from micromouse.inputs import about_maze, load_maze
    from micromouse.output import output_path, print_json, write_failed
    from planner.rl.checkpoint import PolicyError, check_fits, read_meta
    from planner.rl.plan import load_agent

    if args.format in ("table", "program") and not args.maze:
        raise PolicyError(f"--format {args.format} needs --maze (the maze the policy will run)")
    if args.timing is not None and args.format != "program":
        article = "an" if args.format == "onnx" else "a"
        raise PolicyError(f"--timing is for --format program only ({article} {args.format} export "
                          "has no predicted time)")
    if args.no_logits and args.format != "onnx":
        raise PolicyError("--no-logits is for --format onnx only")
    _, meta_ = read_meta(args.policy)  # the JSON only: refuse a misfit before torch is loaded
    if meta_.architecture.get("kind") == "mlp" and args.format != "program":
        raise PolicyError(f"policy {args.policy!r} is an mlp (the seed's design): --format {args.format} "
                          "exports the value-iteration network only; --format program works for both")
    maze = load_maze(args.maze) if args.maze else None
    if maze is not None:
        check_fits(args.policy, meta_, maze.size, args.maze)
    target = output_path(args.output, suffixes=SUFFIXES[args.format])
    agent, meta_ = load_agent(args.policy)
    policy: Any = agent.policy
    result: dict[str, Any] = {"format": args.format, "output": args.output, "policy": args.policy,
                              "maze": args.maze, "size": [meta_.width, meta_.height],
                              "actions": list(meta_.actions), "timing": meta_.timing, "profile": meta_.profile}
    try:
        with about_maze(args.maze or ""):  # a no-route from the rollout names the maze file
            result.update(_write(args, policy, meta_, maze, target))
    except OSError as error:
        raise write_failed(args.output, error) from None
    data = target.read_bytes()
    result["file_bytes"] = len(data)
    # A table file ends in the CRC of every byte before it, and the CRC of such a file with its
    # own CRC appended is one constant (0x2144df1c) for every table: name the stored one.
    checked = data[:-4] if args.format == "table" else data
    result["crc32"] = f"0x{zlib.crc32(checked) & 0xFFFFFFFF:08x}"
    if args.json:
        print_json(result)
    else:
        print(f"wrote {args.output}")
        print(f"{args.format}: {_human(result, len(data))}")
    return 0


def _human(result: dict[str, Any], size: int) -> str:
    """What was written, for a person: sizes with units, the share as a percentage, times in s."""
    parts = [f"{size} {'byte' if size == 1 else 'bytes'}", f"crc32 {result['crc32']}"]
    if result.get("opset") is not None:
        parts.append(f"opset {result['opset']}")
    if result.get("table_bytes") is not None:
        parts.append(f"table {result['table_bytes']} bytes")
    if result.get("agreement") is not None:
        parts.append(f"int8 agrees with the float policy on {100 * result['agreement']:.1f}% of states")
    if result.get("commands") is not None:
        parts.append(f"{result['commands']} {'command' if result['commands'] == 1 else 'commands'}")
    if result.get("time_s") is not None:
        parts.append(f"predicted {result['time_s']:.3f} s ({result['timing']})")
    return ", ".join(parts)


def _write(args: argparse.Namespace, policy: Any, meta: Any, maze: Any, target: Any) -> dict[str, Any]:
    if args.format == "onnx":
        from export.onnx import OPSET, export_onnx
        info = export_onnx(policy, meta, target, logits=not args.no_logits, source=args.policy)
        return {"opset": OPSET, "iterations": info.iterations, "logits": not args.no_logits,
                "observation": [{"name": n, "offset": o, "length": k} for n, o, k in info.observation]}
    if args.format == "table":
        from export.table import save_table, table_from_policy
        lookup = table_from_policy(policy, meta, maze)
        save_table(lookup, target)
        return {"table_bytes": lookup.table_bytes, "maze_digest": lookup.maze_digest}
    if args.format == "c-header":
        from export.c import header
        from export.quantise import agreement, quantise
        from export.table import LookupTable, table_from_policy
        int8 = quantise(policy, tuple(meta.actions))
        table: LookupTable | None = table_from_policy(policy, meta, maze) if maze is not None else None
        text = header(actions=tuple(meta.actions), width=meta.width, height=meta.height, table=table,
                      maze=maze, int8=int8, comment=f"policy {args.policy}"
                      + (f", maze {args.maze} (digest {table.maze_digest})" if table is not None else ""))
        target.write_text(text, encoding="ascii")
        out: dict[str, Any] = {"iterations": int8.iterations}
        if table is not None:
            out.update(table_bytes=table.table_bytes, maze_digest=table.maze_digest,
                       agreement=agreement(int8, policy, [maze])["rate"])
        return out
    from export.program import save_program_file
    from export.rollout import rollout_program_file
    file = rollout_program_file(maze, args.maze, args.policy, timing=args.timing)
    save_program_file(target, file)
    return {"planner": "rl", "program": file.program.text, "commands": len(file.program), "bytes": file.program.size,
            "time_s": file.predicted_s, "timing": file.timing}
