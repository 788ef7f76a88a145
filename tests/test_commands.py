"""The shared Command vocabulary: text form both ways, merging, validation."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from planner.commands import (MAX_COUNT, Command, Op, ProgramSyntaxError, format_program,
                              merge_straights, parse_program)
from planner.maze import Heading
from planner.route import Route

commands = st.one_of(
    st.builds(Command, st.sampled_from([Op.FORWARD, Op.DIAGONAL]), st.integers(1, MAX_COUNT),
              st.one_of(st.none(), st.sampled_from([0.5, 1.0, 1.5, 2.25]))),
    st.builds(Command, st.sampled_from([op for op in Op if not op.is_straight])),
)


@given(st.lists(commands, max_size=20))
def test_text_round_trips(program):
    assert parse_program(format_program(program)) == tuple(program)


def test_seed_robot_text_form():
    assert format_program(parse_program("F 7, R, F 7, R".replace("F 7", "F7"))) == "F7 R F7 R"
    assert parse_program("f3 fs90l d2@1.2 stop") == (
        Command(Op.FORWARD, 3), Command(Op.SEARCH90_LEFT), Command(Op.DIAGONAL, 2, 1.2), Command(Op.STOP))


@pytest.mark.parametrize("text", ["F0", "X", "L2", "F", "R@1", "F256", "F3@0"])
def test_bad_programs_are_typed_errors(text):
    with pytest.raises(ProgramSyntaxError):
        parse_program(text)


def test_merge_joins_only_like_straights():
    program = parse_program("F1 F2 R F1 F1@1.5 D1 D1")
    assert format_program(merge_straights(program)) == "F3 R F1 F1@1.5 D2"


def test_turn_geometry():
    assert Op.PIVOT_RIGHT.eighths == 2 and Op.TURN135_LEFT.eighths == -3
    assert Op.TURN180_RIGHT.mirrored == Op.TURN180_LEFT and Op.FORWARD.mirrored == Op.FORWARD
    assert all(op.mirrored.eighths % 8 == -op.eighths % 8 for op in Op)


def test_route_program_counts_turns_the_way_scripts_expect():
    # North 2, east 1, then back west: a 90 (1) and a 180 (2).
    route = Route(((0, 0), (0, 1), (0, 2), (1, 2), (0, 2)), Heading.NORTH)
    assert route.turns == 3
    assert format_program(route.pivot_program()) == "F2 R F1 U F1"


def test_turns_count_turning_commands_and_turn_degrees_sum_heading_changes():
    from planner.commands import count_turns, turn_degrees

    assert count_turns(parse_program("F45R D59 F45R")) == 2
    assert turn_degrees(parse_program("F45R D59 F45R")) == 90
    assert count_turns(parse_program("F3 U F2 R F1 F180L FS90R F135L D2 FV90R F45R")) == 9
    assert turn_degrees(parse_program("F3 U F2 R F1 F180L FS90R F135L D2 FV90R F45R")) == 180 + 90 + 180 + 90 + 135 + 90 + 45
    assert count_turns(parse_program("F7 STOP")) == 0 == turn_degrees(())


@given(st.lists(st.integers(0, 3), min_size=1, max_size=20))
def test_a_pivot_program_turns_as_its_route(quarters):
    from planner.commands import count_turns

    cells, heading, at = [(0, 0)], Heading.NORTH, (0, 0)
    for q in quarters:
        heading = heading.turned(q)
        at = (at[0] + heading.dx, at[1] + heading.dy)
        cells.append(at)
    route = Route(tuple(cells), Heading.NORTH)
    assert count_turns(route.pivot_program()) == route.turns
