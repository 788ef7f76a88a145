"""Drawing a maze with routes over it: text for the terminal, PNG through matplotlib."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence, Union

from micromouse.render_route import COLOURS, RouteLine, cell_centres, colour, walk
from planner.maze import Heading, Maze, WallState
from planner.route import Route
from planner.words import plural

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from planner.explore.explorer import ExploreResult

RouteArg = Union[RouteLine, tuple[str, Route]]
"""A route to draw: a :class:`RouteLine` (the path its program runs, in its planner's
colour), or ``(label, route)``: its cell centres, coloured by the label's first word when
that names a planner."""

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


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _as_line(route: RouteArg) -> RouteLine:
    if isinstance(route, RouteLine):
        return route
    label, cells = route
    kind = label.split(":")[0].split(" ")[0]
    return RouteLine(label, kind, cell_centres(cells))


def _walls(maze: Maze) -> dict[WallState, list[list[tuple[int, int]]]]:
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
    return segments


def route_width(index: int, count: int) -> float:
    """Line width of route ``index`` of ``count``: where routes overlap each shows, the
    earlier ones wider, beneath the later ones (index -1: beneath them all)."""
    step = min(2.2, 6.6 / max(1, count - 1))
    return 2.2 + step * (count - 1 - index)


def draw_maze(maze: Maze, routes: Sequence[RouteArg] = (), title: str | None = None, *,
              wall_legend: bool | None = None, legend_extra: Sequence[Any] = ()) -> "Figure":
    """The picture of the maze as a matplotlib Figure: walls black, unknown walls dashed,
    start green, goals gold, each route the path its program runs in its planner's colour
    (:data:`micromouse.render_route.COLOURS`), labelled in the legend below. ``wall_legend``
    (default: when the maze has unknown walls) also names the known and unknown walls;
    ``legend_extra`` (matplotlib handles) go between the walls and the routes."""
    plt = _pyplot()
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    segments = _walls(maze)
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
    handles: list[Any] = []
    if wall_legend if wall_legend is not None else bool(segments[WallState.UNKNOWN]):
        handles += [Line2D([], [], color="black", linewidth=wall_width, label="known wall"),
                    Line2D([], [], color="grey", linewidth=1, linestyle="dashed",
                           label="unknown wall (dashed)")]
    handles += list(legend_extra)
    lines = [_as_line(route) for route in routes]
    for index, line in enumerate(lines):
        xs = [x for x, _ in line.points]
        ys = [y for _, y in line.points]
        (drawn,) = axes.plot(xs, ys, color=colour(line.kind, index),
                             linewidth=route_width(index, len(lines)), zorder=2 + 0.01 * index,
                             label=line.label, solid_joinstyle="round", solid_capstyle="round")
        handles.append(drawn)
    if handles:
        axes.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.0, 0.0), ncol=1,
                    frameon=False, fontsize=10)
    axes.set_xlim(-0.1, maze.width + 0.1)
    axes.set_ylim(-0.1, maze.height + 0.1)
    axes.set_aspect("equal")
    axes.axis("off")
    if title:
        axes.set_title(title, fontsize=11)
    return figure


def save_figure(figure: "Figure", path: str | Path, *, dpi: int = 100) -> None:
    """Write ``figure`` to exactly ``path`` (a ``.png``, its folders created) and close it."""
    from micromouse.output import output_path, write_failed

    plt = _pyplot()
    try:
        path = output_path(path, suffixes=(".png",))
    except BaseException:
        plt.close(figure)
        raise
    try:
        figure.savefig(path, dpi=dpi, bbox_inches="tight", format="png")
    except OSError as error:
        raise write_failed(path, error) from None
    finally:
        plt.close(figure)


def write_png(maze: Maze, path: str | Path, routes: Sequence[RouteArg] = (),
              title: str | None = None) -> None:
    """:func:`draw_maze` written to exactly ``path`` (a ``.png``)."""
    save_figure(draw_maze(maze, routes, title), path)


def draw_explore(result: "ExploreResult", title: str | None = None) -> "Figure":
    """The picture of a search: the known map (known walls solid, unknown dashed), the
    search path shaded by the cells run along it (colour bar: its first step in the
    ``search`` colour to its last in the ``explore`` colour, the step that first reached the
    goal marked), the return to the start and the fast run on the known map."""
    _pyplot()   # the Agg backend, before matplotlib's other modules load
    from matplotlib.collections import LineCollection
    from matplotlib.colors import LinearSegmentedColormap, Normalize
    from matplotlib.lines import Line2D
    from planner.maze.lattice import start_pose

    state = result.state
    maze = state.known
    search, explored, returned = state.commands
    pose = start_pose(maze)
    whole = walk(search + explored + returned, pose)
    searched = walk(search, pose)
    until_proven = walk(search + explored, pose)
    routes: list[RouteArg] = []
    if whole is None or searched is None or until_proven is None:  # not a lattice walk: cells
        points = cell_centres(Route(state.path, maze.start_heading))
        goal_at, end_search = None, len(points) - 1
        values: list[float] = [float(i) for i in range(len(points))]
        return_points: tuple[tuple[float, float], ...] = ()
    else:
        goal_at, end_search = len(searched.points) - 1, len(until_proven.points) - 1
        drawn = whole.drawn_points(0, end_search)
        indices = [i for i in whole.drawn if i <= end_search]
        points, values = drawn, [i / 2 for i in indices]  # half steps: cells run
        return_points = whole.drawn_points(end_search) if returned else ()
    if return_points:
        text = f"return: {result.return_time_s:.2f} s" if result.return_time_s is not None else "return"
        routes.append(RouteLine(text, "return", return_points))
    if result.fast_run is not None:
        from micromouse.render_route import program_points

        routes.append(RouteLine(f"fast run: {result.fast_run.time_s:.2f} s", "fast run",
                                program_points(result.fast_run.program, result.fast_run.route)))
    proxy = Line2D([], [], color=COLOURS["search"], linewidth=route_width(-1, len(routes)),
                   label=f"search path: {state.steps} steps, {result.cells_visited} cells "
                         "(shaded in order, bar at right)")
    star = None
    if whole is not None and goal_at is not None and result.search_time_s is not None:
        gx, gy = whole.points[goal_at]
        star = Line2D([gx / 2], [gy / 2], marker="*", markersize=13, color="black", zorder=3,
                      linestyle="none", label=f"goal first reached ({goal_at / 2:g} cells run)")
    figure = draw_maze(maze, routes, title, wall_legend=True,
                       legend_extra=[proxy] + ([star] if star is not None else []))
    axes = figure.axes[0]
    cmap = LinearSegmentedColormap.from_list("search path", [COLOURS["search"], COLOURS["explore"]])
    top = max(values[-1] if values else 0, 1)
    segments = [[a, b] for a, b in zip(points, points[1:])]
    shade = LineCollection(segments, cmap=cmap, norm=Normalize(0, top),
                           linewidths=route_width(-1, len(routes)),
                           capstyle="round", joinstyle="round", zorder=1.5,
                           label="search path")
    shade.set_array([(a + b) / 2 for a, b in zip(values, values[1:])])
    axes.add_collection(shade)
    bar = figure.colorbar(shade, ax=axes, fraction=0.04, pad=0.02)
    bar.set_label("search path: cells run, in order")
    if star is not None and goal_at is not None:
        bar.ax.axhline(goal_at / 2, color="black", linewidth=1.5)
        bar.ax.text(-0.2, goal_at / 2 / top, "goal", transform=bar.ax.transAxes, fontsize=8,
                    va="center", ha="right")
        axes.add_line(star)
    return figure


def write_explore_png(result: "ExploreResult", path: str | Path, title: str | None = None) -> None:
    """:func:`draw_explore` written to exactly ``path`` (a ``.png``)."""
    save_figure(draw_explore(result, title), path)


CURVE_PANELS = (("eval_success_rate", "eval success"),
                ("eval_median_ratio_fastest", "median time / fastest"),
                ("entropy", "entropy"), ("value_loss", "value loss"))


def draw_curve(history: Sequence[dict[str, Any]]) -> "Figure":
    """The learning curve: success, time ratio, entropy and value loss against steps, one
    marker per evaluation (joined by a line where there are two or more); a panel with no
    value says so."""
    import math

    plt = _pyplot()
    steps = [r["step"] for r in history]
    figure, axes = plt.subplots(len(CURVE_PANELS), 1, figsize=(7, 9), sharex=True)
    for ax, (key, label) in zip(axes, CURVE_PANELS):
        values = [float("nan") if r.get(key) is None or not math.isfinite(r[key]) else float(r[key])
                  for r in history]
        ax.plot(steps, values, marker="o", markersize=5 if len(history) < 30 else 2, linewidth=1.5)
        if all(math.isnan(v) for v in values):
            ax.text(0.5, 0.5, "no value yet", transform=ax.transAxes, ha="center", va="center",
                    color="grey")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if len(set(steps)) == 1:  # one evaluation: a range around it, not a zero-width axis
        axes[-1].set_xlim(steps[0] * 0.5 - 1, steps[0] * 1.5 + 1)
    axes[-1].set_xlabel("steps")
    count = len(history)
    axes[0].set_title(f"learning curve: {plural(count, 'evaluation')}"
                      + (f", steps {steps[0]} to {steps[-1]}" if count > 1 else f" at step {steps[0]}"),
                      fontsize=10)
    figure.tight_layout()
    return figure


def write_curve_png(history: Sequence[dict[str, Any]], path: str | Path) -> None:
    """:func:`draw_curve` written to exactly ``path``."""
    save_figure(draw_curve(history), path, dpi=80)
