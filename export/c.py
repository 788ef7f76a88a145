"""A policy as one C99 header: the lookup table of a known maze and the int8 network with
an integer-only inference routine for mazes known only at run time.

The header is single-file, stb style: it declares everything; the one C file that defines
``MM_POLICY_IMPLEMENTATION`` before including it gets the definitions. It compiles with
``gcc -std=c99 -Wall -Wextra -Werror`` and needs only ``<stdint.h>``; the routines use no
floating point and allocate nothing (the caller owns an ``mm_plan_t`` and an ``mm_maze_t``).

Always present: ``MM_WIDTH``, ``MM_HEIGHT``, ``MM_CELLS``, ``MM_ACTIONS`` (and ``MM_TURNS``,
``MM_KMAX``), ``mm_action_names``, ``mm_step`` (apply an action to x, y, heading; headings
0..3 = N, E, S, W) and ``mm_crc32`` (CRC-32/ISO-HDLC, bitwise, no table).

With a maze (``MM_HAS_TABLE``): ``mm_table[MM_TABLE_BYTES]`` (the entries of
:mod:`export.table`, index ``(heading * MM_HEIGHT + y) * MM_WIDTH + x``; ``MM_GOAL`` 254,
``MM_NONE`` 255), ``MM_TABLE_CRC32`` (of those bytes), ``MM_START_X/Y/HEADING``,
``MM_MAZE_DIGEST`` and ``mm_table_check()`` (1 when the array matches its CRC).

The int8 network (``MM_HAS_NETWORK``, see :mod:`export.quantise`): ``mm_weights`` (int8,
A costs then the heuristic), ``mm_channel``, ``mm_multiplier``, ``MM_SHIFT``,
``MM_ITERATIONS``, ``MM_NEG``, ``MM_NETWORK_CRC32`` (of the weights, the channels, then the
multipliers as 4 little-endian bytes each) and ``mm_network_check()``; ``mm_maze_t`` (one
byte per cell: open sides N=1 E=2 S=4 W=8, goal 16; the BFS distance per cell),
``mm_flood`` (fills the distances from the walls), ``mm_plan`` (the integer value iteration)
and ``mm_act`` (the action in a state after ``mm_plan``).
"""

from __future__ import annotations

import re
import struct
import zlib
from typing import Any

import numpy as np

from export.quantise import NEG, SHIFT, Int8Policy
from export.table import GOAL, NONE, LookupTable

_IMPLEMENTATION = r"""
#ifdef MM_POLICY_IMPLEMENTATION

static const int8_t mm_dx[4] = {0, 1, 0, -1};
static const int8_t mm_dy[4] = {1, 0, -1, 0};
static const uint8_t mm_turn_quarters[MM_TURNS] = {3, 1, 2};

const char *const mm_action_names[MM_ACTIONS] = {@NAMES@};

uint32_t mm_crc32_update(uint32_t crc, const uint8_t *data, uint32_t length)
{
    uint32_t i;
    int bit;
    crc = ~crc;
    for (i = 0; i < length; i++) {
        crc ^= data[i];
        for (bit = 0; bit < 8; bit++) {
            crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
        }
    }
    return ~crc;
}

uint32_t mm_crc32(const uint8_t *data, uint32_t length)
{
    return mm_crc32_update(0u, data, length);
}

void mm_step(int action, int *x, int *y, int *heading)
{
    if (action < MM_TURNS) {
        *heading = (*heading + mm_turn_quarters[action]) & 3;
    } else {
        int k = action - MM_TURNS + 1;
        *x += mm_dx[*heading] * k;
        *y += mm_dy[*heading] * k;
    }
}
@TABLE_IMPL@@NETWORK_IMPL@
#endif /* MM_POLICY_IMPLEMENTATION */
"""

_TABLE_IMPL = r"""
const uint8_t mm_table[MM_TABLE_BYTES] = {
@TABLE@
};

int mm_table_check(void)
{
    return mm_crc32(mm_table, MM_TABLE_BYTES) == MM_TABLE_CRC32;
}
"""

_NETWORK_IMPL = r"""
const int8_t mm_weights[MM_ACTIONS + 1] = {@WEIGHTS@};
const uint8_t mm_channel[MM_ACTIONS + 1] = {@CHANNEL@};
const int32_t mm_multiplier[3] = {@MULTIPLIERS@};

int mm_network_check(void)
{
    uint8_t bytes[4];
    uint32_t crc = mm_crc32_update(0u, (const uint8_t *)mm_weights, MM_ACTIONS + 1);
    int i, b;
    crc = mm_crc32_update(crc, mm_channel, MM_ACTIONS + 1);
    for (i = 0; i < 3; i++) {
        for (b = 0; b < 4; b++) {
            bytes[b] = (uint8_t)(((uint32_t)mm_multiplier[i] >> (8 * b)) & 0xFFu);
        }
        crc = mm_crc32_update(crc, bytes, 4);
    }
    return crc == MM_NETWORK_CRC32;
}

/* The cell one step from c towards heading h, or -1 outside the maze. */
static int mm_neighbour(int c, int h)
{
    int x = c % MM_WIDTH + mm_dx[h];
    int y = c / MM_WIDTH + mm_dy[h];
    if (x < 0 || x >= MM_WIDTH || y < 0 || y >= MM_HEIGHT) {
        return -1;
    }
    return y * MM_WIDTH + x;
}

void mm_flood(mm_maze_t *maze)
{
    uint16_t queue[MM_CELLS];
    int head = 0, tail = 0, c, d;
    for (c = 0; c < MM_CELLS; c++) {
        maze->bfs[c] = MM_CELLS;
        if (maze->cell[c] & MM_GOAL_BIT) {
            maze->bfs[c] = 0;
            queue[tail++] = (uint16_t)c;
        }
    }
    while (head < tail) {
        c = queue[head++];
        for (d = 0; d < 4; d++) {
            /* a neighbour p that can move into c: p = c - d, with its side d open */
            int p = mm_neighbour(c, (d + 2) & 3);
            if (p >= 0 && (maze->cell[p] & (1u << d)) && maze->bfs[p] == MM_CELLS) {
                maze->bfs[p] = (uint16_t)(maze->bfs[c] + 1);
                queue[tail++] = (uint16_t)p;
            }
        }
    }
}

/* The best Q in (heading h, cell c) over the allowed actions, from values v; its action
   index in *best (-1 when none is allowed; the value is then MM_NEG); *allowed counts them. */
static int32_t mm_best(const mm_maze_t *maze, const int32_t *v, const int32_t *cost, int h, int c, int *best,
                       int *allowed)
{
    int32_t top = MM_NEG;
    int i, k, cur;
    *best = -1;
    *allowed = 0;
    for (i = 0; i < MM_TURNS; i++) {
        int nh = (h + mm_turn_quarters[i]) & 3;
        if (maze->cell[c] & (1u << nh)) {
            int32_t q = v[nh * MM_CELLS + c] - cost[i];
            ++*allowed;
            if (*best < 0 || q > top) {
                top = q;
                *best = i;
            }
        }
    }
    cur = c;
    for (k = 1; k <= MM_KMAX; k++) {
        int next;
        int32_t q;
        if (!(maze->cell[cur] & (1u << h)) || (k > 1 && (maze->cell[cur] & MM_GOAL_BIT))) {
            break;
        }
        next = mm_neighbour(cur, h);
        q = (next < 0 ? MM_NEG : v[h * MM_CELLS + next]) - cost[MM_TURNS + k - 1];
        ++*allowed;
        if (*best < 0 || q > top) {
            top = q;
            *best = MM_TURNS + k - 1;
        }
        if (next < 0) {
            break;
        }
        cur = next;
    }
    return top;
}

void mm_plan(const mm_maze_t *maze, mm_plan_t *plan)
{
    int a, h, c, it, best, allowed;
    for (a = 0; a <= MM_ACTIONS; a++) {
        int64_t units = ((int64_t)mm_weights[a] * mm_multiplier[mm_channel[a]] + (1 << (MM_SHIFT - 1))) >> MM_SHIFT;
        if (a < MM_ACTIONS) {
            plan->cost[a] = (int32_t)units;
        } else {
            plan->heuristic = (int32_t)units;
        }
    }
    for (h = 0; h < 4; h++) {
        for (c = 0; c < MM_CELLS; c++) {
            plan->v[h * MM_CELLS + c] = (maze->cell[c] & MM_GOAL_BIT) ? 0 : -plan->heuristic * (int32_t)maze->bfs[c];
        }
    }
    for (it = 0; it + 1 < MM_ITERATIONS; it++) {
        int changed = 0;
        for (h = 0; h < 4; h++) {
            for (c = 0; c < MM_CELLS; c++) {
                int32_t top = 0;
                if (!(maze->cell[c] & MM_GOAL_BIT)) {
                    /* the max over every action, a forbidden one counting MM_NEG */
                    top = mm_best(maze, plan->v, plan->cost, h, c, &best, &allowed);
                    if (allowed < MM_ACTIONS && top < MM_NEG) {
                        top = MM_NEG;
                    }
                }
                plan->next[h * MM_CELLS + c] = top;
            }
        }
        for (c = 0; c < 4 * MM_CELLS; c++) {
            changed |= plan->v[c] != plan->next[c];
            plan->v[c] = plan->next[c];
        }
        if (!changed) {
            break; /* every later backup would repeat this one */
        }
    }
}

int mm_act(const mm_maze_t *maze, const mm_plan_t *plan, int x, int y, int heading)
{
    int c = y * MM_WIDTH + x, best, allowed;
    if (maze->cell[c] & MM_GOAL_BIT) {
        return MM_GOAL;
    }
    (void)mm_best(maze, plan->v, plan->cost, heading, c, &best, &allowed);
    return best < 0 ? MM_NONE : best;
}
"""


def _c_array(values: Any, per_line: int = 16) -> str:
    items = [str(int(v)) for v in values]
    return "\n".join("    " + ", ".join(items[i:i + per_line]) + "," for i in range(0, len(items), per_line))


def network_crc32(int8: Int8Policy) -> int:
    data = (int8.weights.astype(np.int8).tobytes() + int8.channel.astype(np.uint8).tobytes()
            + b"".join(struct.pack("<I", int(m) & 0xFFFFFFFF) for m in int8.multipliers))
    return zlib.crc32(data) & 0xFFFFFFFF


def header(*, actions: tuple[str, ...], width: int, height: int, table: LookupTable | None = None,
           maze: Any = None, int8: Int8Policy | None = None, comment: str = "") -> str:
    """The C99 header text (see the module docstring); ``table`` needs ``maze``."""
    if table is None and int8 is None:
        raise ValueError("a header needs a table, an int8 network or both")
    from planner.rl.sim import N_TURNS
    n_actions = len(actions)
    lines = [f"/* {line} */" if line else "" for line in
             ["Generated by micromouse export; do not edit.", *comment.splitlines()]]
    lines += ["#ifndef MM_POLICY_H", "#define MM_POLICY_H", "", "#include <stdint.h>", "",
              f"#define MM_WIDTH {width}", f"#define MM_HEIGHT {height}", f"#define MM_CELLS {width * height}",
              f"#define MM_ACTIONS {n_actions}", f"#define MM_TURNS {N_TURNS}",
              f"#define MM_KMAX {n_actions - N_TURNS}", f"#define MM_GOAL {GOAL}", f"#define MM_NONE {NONE}",
              "", "extern const char *const mm_action_names[MM_ACTIONS];",
              "uint32_t mm_crc32_update(uint32_t crc, const uint8_t *data, uint32_t length);",
              "uint32_t mm_crc32(const uint8_t *data, uint32_t length);",
              "void mm_step(int action, int *x, int *y, int *heading);"]
    if table is not None:
        if maze is None:
            raise ValueError("a table header needs its maze (the start state)")
        entries = np.ascontiguousarray(table.entries, np.uint8).tobytes()
        lines += ["", "#define MM_HAS_TABLE 1", f"#define MM_TABLE_BYTES {len(entries)}",
                  f"#define MM_TABLE_CRC32 0x{zlib.crc32(entries) & 0xFFFFFFFF:08x}u",
                  f"#define MM_START_X {maze.start[0]}", f"#define MM_START_Y {maze.start[1]}",
                  f"#define MM_START_HEADING {int(maze.start_heading)}",
                  f'#define MM_MAZE_DIGEST "{table.maze_digest}"',
                  "extern const uint8_t mm_table[MM_TABLE_BYTES];", "int mm_table_check(void);"]
    if int8 is not None:
        lines += ["", "#define MM_HAS_NETWORK 1", f"#define MM_ITERATIONS {int8.iterations}",
                  f"#define MM_SHIFT {SHIFT}", f"#define MM_NEG ({NEG})", "#define MM_GOAL_BIT 16u",
                  f"#define MM_NETWORK_CRC32 0x{network_crc32(int8):08x}u",
                  "extern const int8_t mm_weights[MM_ACTIONS + 1];",
                  "extern const uint8_t mm_channel[MM_ACTIONS + 1];",
                  "extern const int32_t mm_multiplier[3];",
                  "typedef struct { uint8_t cell[MM_CELLS]; uint16_t bfs[MM_CELLS]; } mm_maze_t;",
                  "typedef struct { int32_t v[4 * MM_CELLS]; int32_t next[4 * MM_CELLS];"
                  " int32_t cost[MM_ACTIONS]; int32_t heuristic; } mm_plan_t;",
                  "int mm_network_check(void);", "void mm_flood(mm_maze_t *maze);",
                  "void mm_plan(const mm_maze_t *maze, mm_plan_t *plan);",
                  "int mm_act(const mm_maze_t *maze, const mm_plan_t *plan, int x, int y, int heading);"]
    names = ", ".join(f'"{a}"' for a in actions)
    body = _IMPLEMENTATION.replace("@NAMES@", names)
    body = body.replace("@TABLE_IMPL@", "" if table is None else
                        _TABLE_IMPL.replace("@TABLE@", _c_array(table.entries.reshape(-1))))
    body = body.replace("@NETWORK_IMPL@", "" if int8 is None else (
        _NETWORK_IMPL.replace("@WEIGHTS@", ", ".join(str(int(w)) for w in int8.weights))
        .replace("@CHANNEL@", ", ".join(str(int(c)) for c in int8.channel))
        .replace("@MULTIPLIERS@", ", ".join(f"{int(m)}" for m in int8.multipliers))))
    return "\n".join(lines) + "\n" + body + "\n#endif /* MM_POLICY_H */\n"


def header_crcs(text: str) -> dict[str, str]:
    """The CRC macros a header declares (for --json)."""
    return {m[1].lower(): m[2] for m in re.finditer(r"#define MM_(TABLE_CRC32|NETWORK_CRC32) (0x[0-9a-f]{8})u", text)}
