"""Every picture the CLI draws, inspected as matplotlib objects (no pixels): routes drawn as
their programs run on the planner's lattice, one colour per planner in every picture, and
what each picture says (evaluate's title, times and wrote line; explore's legend and search
order; train's learning curve with one evaluation)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from micromouse.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HEADLINE = str(ROOT / "mazes" / "headline.txt")

#: the planner (or explore phase) a legend label names, by its first words
KINDS = ("fast run", "return", "search path", "policy", "bfs", "dijkstra", "fastest", "rl")


@pytest.fixture
def figures(monkeypatch) -> list[Figure]:
    """Every Figure the commands save, kept for inspection (still written to disk)."""
    saved: list[Figure] = []
    original = Figure.savefig

    def savefig(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        saved.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    return saved


def _kind(label: str) -> str | None:
    for stage in ("nominal ", "calibrated "):  # loop's routes: the stage, then the planner
        label = label.removeprefix(stage)
    for kind in KINDS:
        if label == kind or label.startswith(kind + ":") or label.startswith(kind + " "):
            return kind
    return None


def _route_lines(figure: Figure) -> dict[str, Line2D]:
    """The drawn route lines of a maze picture, by legend label."""
    return {line.get_label(): line for line in figure.axes[0].get_lines()
            if not line.get_label().startswith("_") and len(line.get_xdata()) > 1}


def _legend_texts(figure: Figure) -> list[str]:
    legend = figure.axes[0].get_legend()
    return [text.get_text() for text in legend.get_texts()] if legend is not None else []


def _show(figures: list[Figure], tmp_path: Path, *options: str) -> Figure:
    png = tmp_path / "show.png"
    assert main(["maze", "show", HEADLINE, "--compare", "--png", str(png), *options]) == 0
    assert png.is_file()
    return figures[-1]


# ------------------------------------------------------------------ 1. the path the mouse runs

def test_a_diagonal_route_is_drawn_as_its_lattice_walk_not_the_cell_staircase(figures, tmp_path) -> None:
    from planner.maze.formats import load_maze
    from planner.maze.lattice import trace
    from planner.plan import plan

    figure = _show(figures, tmp_path, "--profile", "diagonal")
    maze = load_maze(HEADLINE)
    fastest = plan(maze, "fastest", timing="stuart", profile="diagonal")
    assert any(c.op.value == "D" for c in fastest.program)  # the route runs diagonally
    line = next(v for k, v in _route_lines(figure).items() if k.startswith("fastest"))
    drawn = [tuple(p) for p in line.get_xydata().tolist()]
    walked, _ = trace(fastest.program, maze)
    lattice = [(x / 2, y / 2) for x, y in walked]  # the picture's coordinates: cells
    # the drawn points are the walk's lattice points, in order ...
    it = iter(lattice)
    assert all(any(p == q for q in it) for p in drawn), "drawn points off the program's walk"
    assert drawn[0] == lattice[0] and drawn[-1] == lattice[-1]
    # ... through every wall midpoint (every gap between posts) the walk crosses, leaving out
    # only cell centres the walk turns a corner at (the mouse cuts those corners)
    midpoints = [p for p, (x, y) in zip(lattice, walked) if (x + y) % 2 == 1]
    assert [p for p in drawn if p in midpoints] == midpoints
    left_out = set(lattice) - set(drawn)
    assert left_out and all((2 * x) % 2 == 1 and (2 * y) % 2 == 1 for x, y in left_out)
    # every segment straight or at 45 degrees, and some at 45 degrees
    deltas = [(b[0] - a[0], b[1] - a[1]) for a, b in zip(drawn, drawn[1:])]
    assert all(dx == 0 or dy == 0 or abs(dx) == abs(dy) for dx, dy in deltas)
    assert sum(1 for dx, dy in deltas if dx and dy) >= 9
    staircase = [(x + 0.5, y + 0.5) for x, y in fastest.route.cells]
    assert drawn != staircase


def test_the_walk_of_a_small_diagonal_program() -> None:
    """``F1 F45R D2 F45L F1`` from cell (0, 0) facing north: half a cell up, the 45 degree
    line from the wall midpoint (0.5, 2) through the gaps to (2.5, 4), then north."""
    from micromouse.render_route import walk
    from planner.commands import parse_program

    drawn = walk(parse_program("F1 F45R D2 F45L F1"), (1, 1, 0)).drawn_points()
    assert drawn == ((0.5, 0.5), (0.5, 1.0), (0.5, 1.5), (0.5, 2.0), (1.0, 2.5), (1.5, 3.0),
                     (2.0, 3.5), (2.5, 4.0), (2.5, 4.5), (2.5, 5.0), (2.5, 5.5))


def test_a_pivot_route_stays_on_the_cell_centres_and_a_smooth_one_cuts_its_corners(figures, tmp_path) -> None:
    from planner.maze.formats import load_maze
    from planner.plan import plan

    maze = load_maze(HEADLINE)
    figure = _show(figures, tmp_path)  # pivot: the mouse turns in place at the centres
    bfs = plan(maze, "bfs", timing="stuart")
    line = next(v for k, v in _route_lines(figure).items() if k.startswith("bfs"))
    drawn = [tuple(p) for p in line.get_xydata().tolist()]
    centres = [(x + 0.5, y + 0.5) for x, y in bfs.route.cells]
    assert [p for p in drawn if p in centres] == centres and set(drawn) <= set(centres) | {
        ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2) for a, b in zip(centres, centres[1:])}
    smooth = _show(figures, tmp_path, "--profile", "smooth")
    line = next(v for k, v in _route_lines(smooth).items() if k.startswith("bfs"))
    drawn = [tuple(p) for p in line.get_xydata().tolist()]
    assert any(dx and dy for dx, dy in ((b[0] - a[0], b[1] - a[1]) for a, b in zip(drawn, drawn[1:])))


# ------------------------------------------------------------------ 2. one colour per planner

def test_every_picture_gives_each_planner_the_same_colour(figures, tmp_path, capsys) -> None:
    pictures = {}
    pictures["show"] = _show(figures, tmp_path)
    assert main(["demo", "--png", str(tmp_path / "demo.png")]) == 0
    pictures["demo"] = figures[-1]
    assert main(["evaluate", "bfs-greedy", HEADLINE, "--png", str(tmp_path / "eval.png")]) == 0
    pictures["evaluate"] = figures[-1]
    assert main(["explore", HEADLINE, "--png", str(tmp_path / "explore.png")]) == 0
    pictures["explore"] = figures[-1]
    assert main(["loop", "--out", str(tmp_path / "loop")]) == 0
    pictures["loop"] = next(f for f in figures[-3:] if "routes" in f.axes[0].get_title())
    capsys.readouterr()
    seen: dict[str, set[str]] = {}
    for name, figure in pictures.items():
        for label, line in _route_lines(figure).items():
            kind = _kind(label)
            assert kind is not None, f"{name}: route {label!r} names no planner"
            seen.setdefault(kind, set()).add(to_hex(line.get_color()))
    assert all(len(colours) == 1 for colours in seen.values()), seen
    assert {"bfs", "fastest", "policy", "return", "fast run"} <= set(seen)
    from micromouse.render_route import COLOURS

    assert {kind: colours.pop() for kind, colours in seen.items()} == {
        kind: to_hex(COLOURS[kind]) for kind in seen}
    planners = [COLOURS[k] for k in ("bfs", "dijkstra", "fastest", "rl")]
    assert len(set(planners)) == 4  # four planners, four colours
    assert COLOURS["fast run"] == COLOURS["fastest"] and COLOURS["policy"] == COLOURS["rl"]


# ------------------------------------------------------------------ 3. evaluate --png

def test_evaluate_png_is_titled_with_the_maze_and_policy_times_its_routes_and_says_wrote(
        figures, tmp_path, capsys) -> None:
    png = tmp_path / "eval.png"
    assert main(["evaluate", "bfs-greedy", HEADLINE, "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {png}" in out.splitlines()
    figure = figures[-1]
    title = figure.axes[0].get_title()
    assert "headline.txt" in title and "bfs-greedy" in title and "eval.png" not in title
    row = next(line for line in out.splitlines() if line.startswith("headline.txt"))
    policy_s, fastest_s, bfs_s = (float(v) for v in row.split()[2:5])
    legend = _legend_texts(figure)
    assert f"policy bfs-greedy: {policy_s:.2f} s" in legend
    assert f"fastest: {fastest_s:.2f} s" in legend and f"bfs: {bfs_s:.2f} s" in legend


# ------------------------------------------------------------------ 4. train's learning curve

def _row(step: int, success: float) -> dict:
    return {"step": step, "eval_success_rate": success, "eval_median_ratio_fastest": 1.2,
            "entropy": 0.5, "value_loss": 0.1}


def test_a_learning_curve_of_one_evaluation_draws_its_points(figures, tmp_path) -> None:
    from micromouse.commands.train import _curve

    assert _curve([_row(128, 0.5)], str(tmp_path)) == str(tmp_path / "curve.png")
    figure = figures[-1]
    panels = [ax for ax in figure.axes if ax.get_lines()]
    assert len(panels) == 4
    for ax in panels:
        (line,) = ax.get_lines()
        assert line.get_marker() not in (None, "None", "", " ") and len(line.get_xdata()) == 1
        lo, hi = ax.get_xlim()
        assert lo < 128 < hi
    texts = [t.get_text() for ax in figure.axes for t in [ax.title, *ax.texts]]
    assert any("1 evaluation" in t and "evaluations" not in t for t in texts)
    _curve([_row(128, 0.5), _row(256, 0.75)], str(tmp_path))
    assert any("2 evaluations" in t.get_text() for ax in figures[-1].axes for t in [ax.title])


# ------------------------------------------------------------------ 5. explore --png

def test_explore_png_names_its_walls_and_paths_and_shades_the_search_in_order(figures, tmp_path, capsys) -> None:
    assert main(["explore", HEADLINE, "--png", str(tmp_path / "explore.png")]) == 0
    capsys.readouterr()
    figure = figures[-1]
    legend = _legend_texts(figure)
    for words in ("known wall", "unknown wall (dashed)", "search path", "return", "fast run"):
        assert any(text.startswith(words) for text in legend), (words, legend)
    shade = next(c for c in figure.axes[0].collections
                 if isinstance(c, LineCollection) and c.get_label() == "search path")
    order = list(shade.get_array())
    assert len(order) > 10 and order == sorted(order) and order[0] < order[-1]
    from micromouse.render_route import COLOURS

    assert to_hex(shade.get_cmap()(0.0)) == to_hex(COLOURS["search"])
    assert to_hex(shade.get_cmap()(1.0)) == to_hex(COLOURS["explore"])
    assert len(figure.axes) == 2 and "order" in figure.axes[1].get_ylabel()  # the colour bar
