"""train, evaluate, explore, mms and plan --planner rl, a second new-user sweep (issue 17):
each test is one thing a micromouse builder met trying the tool from outside. Tiny: 6x6
mazes, a few dozen steps, one torch thread."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from requirements import need_module

torch = need_module("torch")
torch.set_num_threads(1)

from cli_run import cli, one_line  # noqa: E402
from micromouse.cli import build_parser  # noqa: E402
from planner.maze.formats import save_maze  # noqa: E402
from planner.maze.generate import generate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SEARCH_POLICY = ROOT / "planner" / "explore" / "policies" / "search.pt"
TINY = ["--total-steps", "32", "--num-envs", "2", "--num-steps", "16", "--eval-every", "1",
        "--no-tensorboard"]






@pytest.fixture(scope="module")
def six(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("new_user_rl_2") / "six.txt"
    save_maze(generate("braid", 6, 6, seed=3, contest=True), path)
    return path


@pytest.fixture(scope="module")
def sixteen(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("new_user_rl_2_16") / "m16.txt"
    save_maze(generate("braid", 16, 16, seed=100, contest=True), path)
    return path


# ------------------------------------------------------------------------------ train

@pytest.mark.parametrize("word", ["maybe", "flase", "2"])
def test_train_refuses_a_yes_no_option_that_is_neither(word, six, tmp_path) -> None:
    # --curriculum maybe used to be read as false and trained without the curriculum
    result = cli("train", six, "--out", tmp_path / "run", "--curriculum", word, *TINY)
    assert result.code == 2 and f"'{word}' is not true or false" in result.err
    assert not (tmp_path / "run").exists()


def test_train_reads_the_yes_no_words_both_ways() -> None:
    parser = build_parser()
    for word, value in (("true", True), ("Yes", True), ("1", True), ("false", False), ("no", False), ("0", False)):
        assert parser.parse_args(["train", "--curriculum", word]).curriculum is value


@pytest.mark.parametrize("profile", ["smooth", "diagonal"])
def test_train_refuses_a_profile_the_sim_cannot_run_in_one_line(profile, six, tmp_path) -> None:
    # was a ValueError traceback from planner.rl.ppo after the set was made and torch loaded
    result = cli("train", six, "--out", tmp_path / "run", "--profile", profile, *TINY)
    assert result.code == 2 and "pivot profile only" in one_line(result.err)
    as_json = cli("train", six, "--out", tmp_path / "run", "--profile", profile, "--json", *TINY)
    assert as_json.code == 2 and set(json.loads(as_json.out)) == {"error", "file"}


def test_planner_rl_refuses_another_profile_with_a_typed_error() -> None:
    from planner.errors import PlannerError
    from planner.rl.ppo import Args, train

    with pytest.raises(PlannerError, match="pivot profile only"):
        train(Args(profile="smooth", total_steps=1, tensorboard=False, out="/nonexistent/never"))


def test_a_finished_train_says_wrote_for_what_it_wrote(six, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    result = cli("train", six, "--out", "runs/six", *TINY)
    assert result.code == 0, result.err
    lines = result.out.splitlines()
    for name in ("policy.pt", "metrics.json", "curve.png"):
        assert any(line.startswith(f"wrote runs/six/{name}") for line in lines), result.out
        assert (tmp_path / "runs" / "six" / name).is_file()


# ------------------------------------------------------------------------------ policies

def test_a_search_policy_given_as_a_route_policy_is_named_as_one(sixteen) -> None:
    # used to say "its weights do not fit its metadata": they do; it is another kind of policy
    for argv in (("evaluate", SEARCH_POLICY, sixteen), ("plan", sixteen, "--planner", "rl", "--policy", SEARCH_POLICY)):
        result = cli(*argv)
        line = one_line(result.err)
        assert result.code == 2 and "a search policy" in line and "do not fit" not in line, line


# ------------------------------------------------------------------------------ evaluate

def test_evaluate_names_a_png_it_cannot_write_before_running_any_maze(sixteen, monkeypatch) -> None:
    import planner.rl.evaluate as evaluate

    def never(*args, **kwargs):
        raise AssertionError("the mazes ran before the --png path was checked")

    monkeypatch.setattr(evaluate, "evaluate_agent", never)
    result = cli("evaluate", "bfs-greedy", sixteen, "--png", "/proc/nope/ev.png")
    assert result.code == 2 and "/proc/nope" in one_line(result.err)
    result = cli("evaluate", "bfs-greedy", sixteen, "--png", "ev.jpg")
    assert result.code == 2 and ".png" in one_line(result.err)


# ------------------------------------------------------------------------------ explore, mms

def test_explore_refuses_a_policy_without_the_rl_strategy(six) -> None:
    # --policy was silently ignored by floodfill and fastest (plan refuses it without rl)
    for strategy in ("floodfill", "fastest"):
        result = cli("explore", six, "--strategy", strategy, "--policy", "search")
        assert result.code == 2 and "--strategy rl" in one_line(result.err)


def test_mms_refuses_a_policy_without_the_rl_strategy(monkeypatch) -> None:
    monkeypatch.setattr("sys.stdin", io.StringIO(""))   # nothing may be read or sent
    result = cli("mms", "--policy", "search")
    assert result.code == 2 and "--strategy rl" in one_line(result.err) and result.out == ""


def test_explore_rl_still_takes_its_default_and_a_named_policy(six) -> None:
    for extra in ((), ("--policy", "search")):
        result = cli("explore", six, "--strategy", "rl", "--json", *extra)
        assert result.code in (0, 1) and json.loads(result.out)["strategy"] == "rl", result.err


def test_explore_over_the_link_names_a_telemetry_folder_it_cannot_make(six, tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    for root in ("/proc/nope", str(blocker)):
        result = cli("explore", "--port", f"emu://?maze={six}&speed=0", "--telemetry-dir", root)
        assert result.code == 2 and root in one_line(result.err), result.err


# ------------------------------------------------------------------------------ plan --planner rl

# ------------------------------------------------------------------------------ output folders

def test_a_file_where_the_out_folder_belongs_is_named_once(six, tmp_path) -> None:
    blocker = tmp_path / "taken"
    blocker.write_text("x")
    line = one_line(cli("train", six, "--out", blocker, *TINY).err)
    assert line.count(str(blocker)) == 1 and "is a file, not a folder" in line


# ------------------------------------------------------------------------------ --json names the picture

def test_explore_and_evaluate_json_name_the_png_they_wrote(six, sixteen, tmp_path) -> None:
    # demo and calibrate report "png" under --json; explore and evaluate wrote one and said nothing
    png = tmp_path / "e.png"
    result = cli("explore", six, "--json", "--png", png)
    assert result.code == 0 and json.loads(result.out)["png"] == str(png) and png.is_file()
    over_link = cli("explore", "--port", f"emu://?maze={six}&speed=0", "--no-log", "--json", "--png", tmp_path / "l.png")
    assert over_link.code == 0 and json.loads(over_link.out)["png"] == str(tmp_path / "l.png")
    report = cli("evaluate", "bfs-greedy", sixteen, "--json", "--png", tmp_path / "v.png")
    assert report.code == 0 and json.loads(report.out)["png"] == str(tmp_path / "v.png")
    assert "png" not in json.loads(cli("explore", six, "--json").out)


def test_evaluate_refuses_iterations_for_a_reference_agent(six) -> None:
    # --iterations 5 with bfs-greedy was silently ignored
    result = cli("evaluate", "bfs-greedy", six, "--iterations", "5")
    assert result.code == 2 and "--iterations" in one_line(result.err)
    assert cli("evaluate", "bfs-greedy", six).code == 0


def test_explore_over_the_link_documents_its_null_predicted_s(six) -> None:
    # json.md said predicted_s is null only without a timing model; explore --port has one
    result = cli("explore", "--port", f"emu://?maze={six}&speed=0", "--no-log", "--json")
    assert result.code == 0 and json.loads(result.out)["predicted_s"] is None
    row = next(line for line in (ROOT / "docs" / "json.md").read_text(encoding="utf-8").splitlines()
               if line.startswith("| `predicted_s` |"))
    assert "explore --port" in row


def test_mms_help_names_every_exit_status_it_gives() -> None:
    # said "1 when there is no route"; --max-steps running out is 1 too, bad options 2
    from fake_mms import FakeMms
    from planner.explore import ExploreConfig, FloodFill
    from planner.explore.mms import MmsClient
    from planner.timing import load_timing

    fake = FakeMms(generate("braid", 8, 8, seed=5, contest=True))
    replies: list[str] = []

    def send(line: str) -> None:
        reply = fake.handle(line)
        if reply is not None:
            replies.append(reply)

    client = MmsClient(send, lambda: replies.pop(0) + "\n", FloodFill(),
                       ExploreConfig(load_timing("classic"), max_steps=2), log=lambda text: None)
    assert client.run() == 1
    text = " ".join(build_parser()._subparsers._group_actions[0].choices["mms"].format_help().split())
    assert "--max-steps steps without finishing" in text and "2 on bad options" in text
