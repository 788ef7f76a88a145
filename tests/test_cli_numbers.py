"""Every numeric option states its range and refuses what is outside it in one line (issue 17)."""

from __future__ import annotations

import argparse

import pytest

from micromouse.cli import build_parser, main
from micromouse.options import Number, integer, number


def _options(parser: argparse.ArgumentParser, name: str = "micromouse"):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _options(sub, f"{name} {sub_name}")
        elif action.option_strings:
            yield name, action


def test_every_numeric_option_has_a_range_type_and_says_it() -> None:
    numeric = 0
    for name, action in _options(build_parser()):
        assert action.type not in (int, float), f"{name} {action.option_strings[0]}: plain {action.type}"
        if isinstance(action.type, Number):
            numeric += 1
            assert action.type.range_text in (action.help or ""), f"{name} {action.option_strings[0]}"
    assert numeric >= 20


@pytest.mark.parametrize("kind, text, words", [
    (integer(1, 10), "0", "outside 1..10"),
    (integer(0), "-1", "outside >= 0"),
    (integer(0), "1.5", "not an integer"),
    (number(0), "nan", "not a finite number"),
    (number(0), "inf", "not a finite number"),
    (number(0, 1), "1.5", "outside 0..1"),
    (number(), "x", "not a number"),
])
def test_number_refuses_in_words(kind, text, words) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match=words):
        kind(text)


def test_number_accepts_its_range() -> None:
    assert integer(1, 10)("10") == 10
    assert number(0)("0") == 0.0


@pytest.mark.parametrize("argv", [
    ["monitor", "--port", "emu://", "--seconds", "nan"],
    ["monitor", "--port", "emu://", "--seconds", "-1"],
    ["emulate", "mazes/headline.txt", "--tcp", "99999"],
    ["emulate", "mazes/headline.txt", "--pty", "--baud", "-5"],
    ["emulate", "mazes/headline.txt", "--pty", "--seconds", "nan"],
    ["stream", "mazes/headline.txt", "--port", "emu://", "--baud", "0"],
    ["run", "--port", "emu://", "--timeout", "-1"],
    ["evaluate", "general", "mazes/headline.txt", "--max-steps", "-1"],
    ["explore", "mazes/headline.txt", "--max-steps", "-5"],
    ["train", "mazes/headline.txt", "--total-steps", "-5"],
    ["train", "mazes/headline.txt", "--learning-rate", "nan"],
    ["calibrate", "--port", "emu://", "--collect", "--repeats", "-1"],
    ["loop", "--repeats", "-1"],
    ["plan", "mazes/headline.txt", "--planner", "dijkstra", "--turn-cost", "1e308"],
])
def test_a_bad_number_is_one_line_and_exit_2(argv, capsys) -> None:
    with pytest.raises(SystemExit) as done:
        main(argv)
    assert done.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("micromouse ") and ": error: argument" in err[-1], err
