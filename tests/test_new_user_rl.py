"""train, evaluate, export and plan --planner rl as a new user tries them (issue 17): bad input
is one line and exit 2 before any heavy work, a file that exists but is wrong is named with
what is wrong with it, a policy of another size is refused before torch is loaded, an
interrupted run keeps its folder, mazes with no route stay out of the rates, every JSON key is
documented, and numbers for a person are rounded. Tiny: 6x6 mazes, a few hundred steps."""

from __future__ import annotations

import json
import logging
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from requirements import need_module

torch = need_module("torch")
torch.set_num_threads(1)

from cli_run import cli, one_line  # noqa: E402
from export_policies import saved, seeded_policy  # noqa: E402
from micromouse.cli import main  # noqa: E402
from planner.maze.formats import save_maze  # noqa: E402
from planner.maze.generate import generate  # noqa: E402
from planner.maze import Heading, WallState  # noqa: E402
from test_json_vocabulary import documented_names, keys  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--num-envs", "4", "--num-steps", "16", "--iterations", "8", "--eval-every", "1", "--no-tensorboard"]




def walled_in(maze):
    """``maze`` with every goal cell closed on all sides: no route from the start."""
    return maze.with_walls([(g, h, WallState.WALL) for g in maze.goals for h in Heading])


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("new_user_rl")
    six = generate("braid", 6, 6, seed=3, contest=True)
    made = {"six": six, "closed6": walled_in(six), "ok16": generate("braid", 16, 16, seed=100, contest=True),
            "big32": generate("braid", 32, 32, seed=1, contest=True)}
    paths = {}
    for name, maze in made.items():
        paths[name] = folder / f"{name}.txt"
        save_maze(maze, paths[name])
    policy, meta = seeded_policy(6, iterations=12, seed=6)
    paths["policy"] = saved(policy, meta, folder, "small6")
    paths["folder"] = folder
    return paths




# --------------------------------------------------------------------------- train: bad input

TRAIN_CASES = {
    "out folder that cannot be made": (["{six}", "--out", "/proc/nope/run"], "/proc/nope"),
    "maze set that does not parse": (["--maze-set", "bogus"], "--maze-set 'bogus'"),
    "eval set that does not parse": (["--eval-set", "bogus"], "--eval-set 'bogus'"),
    "empty part": (["--maze-set", "braid@6x6*0"], "at least 1"),
    "parts of two sizes": (["--maze-set", "braid@6x6*2+braid@8x8*2"], "same size"),
    "odd contest size": (["--maze-set", "braid@5x5*2"], "even width"),
    "eval set of another size": (["--maze-set", "braid@8x8*3"], "--eval-set"),
    "resume folder missing": (["{six}", "--resume", "{folder}/no-such-run"], "--resume"),
    "resume folder without a run": (["{six}", "--resume", "{folder}"], "no last.pt"),
    "maze file missing": (["{folder}/missing.txt"], "missing.txt: no such file"),
    "eval maze of another size": (["{six}", "--eval-maze", "{ok16}"], "16x16"),
    "maze with no route": (["{closed6}"], "closed6.txt: no route from the start to the goal"),
}


@pytest.mark.parametrize("case", sorted(TRAIN_CASES))
def test_train_refuses_bad_input_in_one_line_before_any_work(case, files, tmp_path, monkeypatch) -> None:
    import planner.rl.ppo

    def no_training(*args, **kwargs):
        raise AssertionError("training started on bad input")

    monkeypatch.setattr(planner.rl.ppo, "train", no_training)
    argv, expected = TRAIN_CASES[case]
    argv = [a.format(**files) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "run")]
    result = cli("train", *argv)
    assert result.code == 2
    assert expected in one_line(result.err)
    as_json = cli("train", *argv, "--json")
    assert as_json.code == 2 and set(as_json.json()) == {"error", "file"}
    assert expected in as_json.json()["error"]
    if case in ("maze file missing", "eval maze of another size", "maze with no route"):
        assert as_json.json()["file"] and as_json.json()["file"] in as_json.json()["error"]


# --------------------------------------------------------------------------- train: Ctrl-C

def interrupt_on_call(monkeypatch, n: int) -> None:
    """Ctrl-C at the n-th GAE computation (the (n - 1) updates before it are done)."""
    import planner.rl.ppo as ppo
    real, calls = ppo.gae, []

    def gae(*args, **kwargs):
        calls.append(1)
        if len(calls) == n:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(ppo, "gae", gae)


def test_an_interrupted_train_keeps_its_checkpoint_and_metrics_and_resumes(files, tmp_path, monkeypatch) -> None:
    run = tmp_path / "run"
    interrupt_on_call(monkeypatch, 3)
    result = cli("train", files["six"], "--out", run, "--total-steps", "320", *TINY)
    assert result.code == 130
    assert result.err.splitlines()[-1] == "micromouse: interrupted after 128 of 320 steps"
    assert f"wrote {run / 'last.pt'}" in result.out and f"--resume {run}" in result.out
    assert f"wrote {run / 'metrics.json'}" in result.out
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["step"] == 128 and metrics["update"] == 2
    assert metrics["last_checkpoint"] == str(run / "last.pt") and (run / "train_state.pt").is_file()
    assert Path(metrics["best_checkpoint"]).is_file()
    monkeypatch.undo()
    resumed = cli("train", files["six"], "--out", tmp_path / "on", "--resume", run, "--total-steps", "320",
                  "--max-updates", "3", *TINY, "--json")
    assert resumed.code == 0, resumed.err
    assert resumed.json()["metrics"]["step"] == 192 and resumed.json()["metrics"]["interrupted"] is False
    done = cli("train", files["six"], "--out", tmp_path / "again", "--resume", tmp_path / "on",
               "--total-steps", "128", *TINY)
    assert done.code == 2 and "already did 3 updates" in one_line(done.err)
    assert not (tmp_path / "again" / "policy.pt").exists()


def test_train_interrupted_before_any_evaluation_prints_its_partial_json(files, tmp_path, monkeypatch) -> None:
    run = tmp_path / "run"
    interrupt_on_call(monkeypatch, 1)
    result = cli("train", files["six"], "--out", run, "--total-steps", "320", *TINY, "--json")
    assert result.code == 130
    printed = result.json()
    assert printed["policy"] is None and printed["metrics"]["interrupted"] is True
    assert printed["metrics"]["best_checkpoint"] == "" and Path(printed["metrics"]["last_checkpoint"]).is_file()
    assert printed["metrics"] == json.loads((run / "metrics.json").read_text())


# --------------------------------------------------------------------------- the file that is wrong

def bad_policies(files: dict[str, Path], folder: Path) -> dict[str, tuple[Path, str, str]]:
    """name -> (POLICY argument, the file the error names, what the error says)."""
    good = files["policy"]
    junk = folder / "junk.bin"
    junk.write_bytes(bytes(range(256)) * 4)
    lone = folder / "lone.pt"
    lone.write_bytes(good.read_bytes())
    broken = folder / "broken.pt"
    broken.write_bytes(good.read_bytes())
    broken.with_suffix(".json").write_text("{", encoding="utf-8")
    other = folder / "other.pt"
    other.write_bytes(good.read_bytes())
    other.with_suffix(".json").write_text('{"format": "something else"}', encoding="utf-8")
    damaged = folder / "damaged.pt"
    with zipfile.ZipFile(damaged, "w") as archive:
        archive.writestr("a", "b")
    damaged.with_suffix(".json").write_text(good.with_suffix(".json").read_text())
    misfit = folder / "misfit.pt"
    misfit.write_bytes(good.read_bytes())
    longer = json.loads(good.with_suffix(".json").read_text())  # a 6x6 policy with more straights
    longer["actions"] = [*longer["actions"], "F6", "F7"]
    misfit.with_suffix(".json").write_text(json.dumps(longer))
    box = folder / "box.pt"
    box.mkdir(exist_ok=True)
    return {
        "junk file": (junk, str(junk), "not a policy checkpoint"),
        "weights without metadata": (lone, str(lone), "lone.json is missing beside it"),
        "metadata not json": (broken, str(broken.with_suffix(".json")), "not valid JSON"),
        "metadata of something else": (other, str(other.with_suffix(".json")), "not a policy's metadata"),
        "damaged archive": (damaged, str(damaged), "cannot be read as a policy checkpoint"),
        "weights of another network": (misfit, str(misfit), "do not fit its metadata"),
        "a folder": (box, str(box), "is a folder"),
    }


def test_evaluate_and_export_name_the_file_that_is_wrong(files, tmp_path) -> None:
    for name, (policy, named, says) in bad_policies(files, tmp_path).items():
        for argv in (["evaluate", policy, files["six"]], ["export", policy, "--format", "onnx", "-o", tmp_path / "x.onnx"]):
            result = cli(*argv)
            line = one_line(result.err)
            assert result.code == 2 and says in line and named in line, (name, line)
            assert "no such shipped policy" not in line, name
            printed = cli(*argv, "--json").json()
            assert printed == {"error": line.removeprefix("micromouse: "), "file": named}, name
    assert not (tmp_path / "x.onnx").exists()


def test_a_name_that_is_neither_a_policy_nor_a_file_lists_the_shipped_ones(files) -> None:
    from planner.rl.checkpoint import shipped_names
    line = one_line(cli("evaluate", "genral", files["ok16"]).err)
    assert "'genral': no such shipped policy or file" in line
    assert f"shipped policies: {', '.join(shipped_names()) or 'none'}" in line


# --------------------------------------------------------------------------- size before torch

def test_a_policy_of_another_size_is_refused_before_torch_is_loaded(files, tmp_path) -> None:
    policy, big = str(files["policy"]), str(files["big32"])
    for argv in (["plan", big, "--planner", "rl", "--policy", policy],
                 ["evaluate", policy, big],
                 ["export", policy, "--format", "table", "--maze", big, "-o", str(tmp_path / "t.mmlt")]):
        code = ("import sys; from micromouse.cli import main; rc = main(sys.argv[1:]); "
                "print(rc, 'torch' in sys.modules)")
        done = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, cwd=ROOT,
                              timeout=120)
        assert done.stdout.split()[-2:] == ["2", "False"], (argv, done.stdout, done.stderr)
        assert "6x6" in one_line(done.stderr) and "32x32" in done.stderr


def test_plan_rl_on_a_maze_with_no_route_says_so_without_running_the_policy(files, monkeypatch) -> None:
    import planner.rl.evaluate

    def no_rollout(*args, **kwargs):
        raise AssertionError("the policy was run on a maze with no route")

    monkeypatch.setattr(planner.rl.evaluate, "rollout", no_rollout)
    result = cli("plan", files["closed6"], "--planner", "rl", "--policy", files["policy"])
    assert result.code == 2 and "no route from start (0,0)" in one_line(result.err)


def test_export_program_on_a_maze_with_no_route_names_the_maze(files, tmp_path) -> None:
    closed = str(files["closed6"])
    result = cli("export", files["policy"], "--format", "program", "--maze", closed, "-o", tmp_path / "p.prog",
                 "--json")
    assert result.code == 2 and result.json()["file"] == closed
    assert result.json()["error"].startswith(f"{closed}: no route from start")


def test_evaluate_leaves_out_mazes_of_another_size_and_names_them(files) -> None:
    policy, six, ok16 = files["policy"], str(files["six"]), str(files["ok16"])
    result = cli("evaluate", policy, six, ok16, "--json")
    assert result.code == 2
    printed = result.json()
    assert [r["maze"] for r in printed["mazes"]] == [six]
    assert [e["maze"] for e in printed["errors"]] == [ok16] and "16x16" in printed["errors"][0]["error"]
    assert printed["file"] == ok16 and "1 maze of 2 left out" in printed["error"]
    human = cli("evaluate", policy, six, ok16)
    assert f"micromouse: {ok16}: the policy is for 6x6 mazes, this one is 16x16" in human.err
    assert "left out: 1 maze that could not be evaluated" in human.out
    none_left = cli("evaluate", policy, ok16, "--json")
    assert none_left.code == 2 and set(none_left.json()) == {"error", "file", "errors"}
    assert none_left.json()["file"] == ok16


# --------------------------------------------------------------------------- no route

def test_a_maze_with_no_route_is_reported_apart_and_left_out_of_the_rates(files) -> None:
    six, closed = str(files["six"]), str(files["closed6"])
    result = cli("evaluate", "bfs-greedy", six, closed, "--json")
    printed = result.json()
    row = printed["mazes"][1]
    assert row["outcome"] == "no_route" and row["program"] is None and row["time_s"] is None
    assert row["route"] is None and row["success"] is False
    summary = printed["summary"]
    assert summary["maze_count"] == 2 and summary["no_route_count"] == 1
    assert summary["success_rate"] == (1.0 if printed["mazes"][0]["success"] else 0.0)
    assert result.code == (0 if printed["mazes"][0]["success"] else 1)
    human = cli("evaluate", "bfs-greedy", six, closed).out
    assert "left out of the success rate: 1 maze with no route" in human
    assert "of 1 maze," in human and "no route from the start to the goal: not run" in human


def test_summarise_counts_no_route_rows_apart() -> None:
    from planner.rl.evaluate import summarise
    rows = [{"maze": "a", "success": True, "outcome": "goal", "time_s": 9.0, "fastest_time_s": 9.0,
             "bfs_time_s": 10.0},
            {"maze": "b", "success": False, "outcome": "no_route", "time_s": None, "fastest_time_s": None,
             "bfs_time_s": None}]
    s = summarise(rows)
    assert (s["maze_count"], s["no_route_count"], s["success_rate"], s["timeout_rate"]) == (2, 1, 1.0, 0.0)
    assert s["within_1pct"] == 1.0


# --------------------------------------------------------------------------- JSON vocabulary

def test_every_key_train_and_evaluate_print_is_documented(files, tmp_path) -> None:
    names = documented_names()
    train = cli("train", files["six"], "--out", tmp_path / "run", "--total-steps", "128", *TINY, "--json")
    assert train.code == 0, train.err
    evaluated = cli("evaluate", files["policy"], files["six"], files["closed6"], files["ok16"],
                    files["folder"] / "missing.txt", "--json")
    failed = cli("evaluate", files["policy"], files["ok16"], "--json")
    reference = cli("evaluate", "oracle", files["six"], "--json")
    for printed in (train.json(), evaluated.json(), failed.json(), reference.json()):
        undocumented = set(keys(printed)) - names
        assert not undocumented, sorted(undocumented)
    assert {"maze_count", "no_route_count"} <= set(evaluated.json()["summary"])
    assert "mazes" not in evaluated.json()["summary"]  # `mazes` is a list, never a count
    for printed in (evaluated.json(), failed.json()):
        assert "error" in printed and "file" in printed


# --------------------------------------------------------------------------- human output

LONG_FLOAT = re.compile(r"\d\.\d{5,}")


def test_human_output_rounds_its_numbers(files, tmp_path) -> None:
    train = cli("train", files["six"], "--out", tmp_path / "run", "--total-steps", "128", *TINY)
    evaluated = cli("evaluate", files["policy"], files["six"])
    header = cli("export", files["policy"], "--format", "c-header", "--maze", files["six"], "-o", tmp_path / "p.h")
    program = cli("export", files["policy"], "--format", "program", "--maze", files["six"], "-o", tmp_path / "p.prog")
    for result in (train, evaluated, header, program):
        assert result.code in (0, 1), result.err
        assert not LONG_FLOAT.search(result.out), result.out
        assert "[(" not in result.out and " 1 mazes" not in result.out and " 1 files" not in result.out
    assert re.search(r"last eval: success \d+\.\d%, median ratio to fastest (\d\.\d{3}|-)", train.out)
    assert header.out.splitlines()[0] == f"wrote {tmp_path / 'p.h'}"
    assert re.search(r"int8 agrees with the float policy on \d+\.\d% of states", header.out)
    assert re.search(r"predicted \d+\.\d{3} s \(classic\)", program.out)


# --------------------------------------------------------------------------- ONNX notes

def test_onnx_export_prints_no_torchvision_note(files, tmp_path, capfd) -> None:
    need_module("onnxscript")
    source = logging.getLogger("torch.onnx._internal.exporter._registration")
    seen: list[str] = []

    class Record(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            seen.append(record.getMessage())

    handler, level = Record(), source.level
    source.addHandler(handler)
    source.setLevel(logging.WARNING)  # other tests quieten torch.onnx: let its warnings through here
    try:
        code = main(["export", str(files["policy"]), "--format", "onnx", "-o", str(tmp_path / "p.onnx")])
    finally:
        source.removeHandler(handler)
        source.setLevel(level)
    out, err = capfd.readouterr()
    assert code == 0 and out.splitlines()[0] == f"wrote {tmp_path / 'p.onnx'}"
    assert not [m for m in seen if "torchvision" in m]
    assert "torchvision" not in err
