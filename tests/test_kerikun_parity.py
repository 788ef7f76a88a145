"""Parity with kerikun11's StepMapSlalom on its own contest mazes.

Reference costs were measured with the library (ms, its integer 2 ms units). The preset
``kerikun-halfsize`` keeps the library's per-edge rounding, so on its move set
(``kerikun-fast``: the diagonal profile without the search turn) the planner must give the
library's cost exactly, or less where the library's search is not exact; with the full
``diagonal`` profile it must never be above it.
"""

from __future__ import annotations

import pytest

from planner.errors import NoRouteError
from planner.fastest import plan_fastest, time_program
from planner.timing import load_timing

REFERENCE_MS = {
    "16MM2012CX": 10136, "16MM2013CX": 13552, "16MM2015CX": 12486, "16MM2017CX": 16222,
    "16MM2018CX": 11216, "16MM2017HX_pre": 8666, "21MM2015HX_Taiwan": 12916,
    "32MM2008HX": 11856, "32MM2011HX": 9218, "32MM2012HX": 21478, "32MM2018HX": 27350,
    "32MM2023HX": 15596,
}
BETTER_THAN_LIBRARY = {"16MM2017HX_pre", "32MM2011HX"}  # the library's search is not exact here


@pytest.fixture(scope="module")
def kerikun_dir(corpus):
    folder = corpus / "kerikun11-micromouse-maze-data" / "data"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    return folder


@pytest.mark.parametrize("name", sorted(REFERENCE_MS))
def test_diagonal_profile_matches_or_beats_the_library(kerikun_dir, name):
    from planner.formats import load_maze

    maze = load_maze(kerikun_dir / f"{name}.maze")
    model = load_timing("kerikun-halfsize")
    reference = REFERENCE_MS[name]
    library_set = plan_fastest(maze, model, "kerikun-fast")
    ms = library_set.time_s * 1000
    if name in BETTER_THAN_LIBRARY:
        assert ms < reference - 2
    else:
        assert ms == pytest.approx(reference, abs=1e-6)
    full = plan_fastest(maze, model, "diagonal")
    assert full.time_s * 1000 <= reference + 1e-6
    assert full.time_s <= library_set.time_s + 1e-12
    assert time_program(full.program, model).time_s == full.time_s


def test_every_kerikun_maze_plans_or_says_no_route(kerikun_dir):
    from planner.formats import load_maze

    model = load_timing("kerikun-halfsize")
    planned = 0
    for path in sorted(kerikun_dir.glob("*.maze")):
        maze = load_maze(path)
        try:
            plan = plan_fastest(maze, model, "diagonal")
        except NoRouteError:
            continue
        planned += 1
        assert plan.route.end in maze.goals
    assert planned >= len(REFERENCE_MS)
