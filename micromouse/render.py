"""Drawing a maze with routes over it: text for the terminal, PNG through matplotlib."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from planner.maze import Heading, Maze, WallState
from planner.route import Route

_ARROWS = {Heading.NORTH: "^", Heading.EAST: ">", Heading.SOUTH: "v", Heading.WEST: "<"}
_H_WALL = {WallState.OPEN: "   ", WallState.WALL: "---", WallState.UNKNOWN: " . "}
_V_WALL = {WallState.OPEN: " ", WallState.WALL: "|", WallState.UNKNOWN: "."}


def render_text(maze: Maze, route: Route | None = None) -> str:
    """The maze as a text grid, north up; a route shows as arrows along the cells it leaves."""
    marks: dict[tuple[int, int], str] = {}
    if route is not None:
        for cell, heading in zip(route.cells, route.headings()):
            marks[cell] = _ARROWS[heading]
        marks.setdefault(route.end, "*")
    horizontal = maze.horizontal_array()
    vertical = maze.vertical_array()
    lines = []
    for y in range(maze.height, -1, -1):
        lines.append("+" + "+".join(_H_WALL[WallState(v)] for v in horizontal[y]) + "+")
        if y == 0:
            break
        row = y - 1
        parts = []
        for x in range(maze.width + 1):
            parts.append(_V_WALL[WallState(vertical[row, x])])
            if x < maze.width:
                cell = (x, row)
                mark = marks.get(cell, "S" if cell == maze.start else "G" if cell in maze.goals else " ")
                parts.append(f" {mark} ")
        lines.append("".join(parts))
    return "\n".join(lines)


def _route_points(route: Route) -> tuple[list[float], list[float]]:
    return [x + 0.5 for x, _ in route.cells], [y + 0.5 for _, y in route.cells]


def write_png(maze: Maze, path: str | Path, routes: Sequence[tuple[str, Route]] = (),
              title: str | None = None) -> None:
    """A picture of the maze: walls black, unknown walls dashed, start green, goals gold,
    each labelled route in its own colour. Written to exactly ``path`` (a ``.png``)."""
    from micromouse.output import output_path, write_failed

    path = output_path(path, suffixes=(".png",))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    horizontal = maze.horizontal_array()
    vertical = maze.vertical_array()
    segments: dict[WallState, list[list[tuple[int, int]]]] = {WallState.WALL: [], WallState.UNKNOWN: []}
    for y in range(maze.height + 1):
        for x in range(maze.width):
            state = WallState(horizontal[y, x])
            if state != WallState.OPEN:
                segments[state].append([(x, y), (x + 1, y)])
    for y in range(maze.height):
        for x in range(maze.width + 1):
            state = WallState(vertical[y, x])
            if state != WallState.OPEN:
                segments[state].append([(x, y), (x, y + 1)])

    side = max(5.0, min(12.0, 0.45 * max(maze.width, maze.height)))
    figure, axes = plt.subplots(figsize=(side, side * maze.height / maze.width))
    for x, y in maze.goals:
        axes.add_patch(plt.Rectangle((x, y), 1, 1, color="#f5d76e", zorder=0))
    sx, sy = maze.start
    axes.add_patch(plt.Rectangle((sx, sy), 1, 1, color="#9be39b", zorder=0))
    wall_width = max(1.0, 4.0 - max(maze.width, maze.height) / 12)
    axes.add_collection(LineCollection(segments[WallState.WALL], colors="black",
                                       linewidths=wall_width, capstyle="round"))
    axes.add_collection(LineCollection(segments[WallState.UNKNOWN], colors="grey",
                                       linewidths=1, linestyles="dashed"))
    colours = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")
    for index, (label, route) in enumerate(routes):
        xs, ys = _route_points(route)
        offset = 0.12 * (index - (len(routes) - 1) / 2)
        axes.plot([x + offset for x in xs], [y + offset for y in ys], color=colours[index % 4],
                  linewidth=2.5, label=label, solid_joinstyle="round", solid_capstyle="round")
    if routes:
        axes.legend(loc="upper left", bbox_to_anchor=(0.0, 0.0), ncol=1, frameon=False,
                    fontsize=10)
    axes.set_xlim(-0.1, maze.width + 0.1)
    axes.set_ylim(-0.1, maze.height + 0.1)
    axes.set_aspect("equal")
    axes.axis("off")
    if title:
        axes.set_title(title, fontsize=11)
    try:
        figure.savefig(path, dpi=100, bbox_inches="tight", format="png")
    except OSError as error:
        raise write_failed(path, error) from None
    finally:
        plt.close(figure)
