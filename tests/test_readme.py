"""README.md stays true: its sample output is what ``micromouse demo`` and ``micromouse loop``
print, and every ``micromouse ...`` example line runs as written, in order, in a fresh folder.

The folder holds what a fresh clone has beside the code: copies of ``mazes/`` and
``timing_data/``, and ``../shared`` (the corpus). Each example runs in-process through
``micromouse.cli.main`` (for speed), its globs expanded and its ``# comment`` dropped as a
shell would. These substitutions, and no others, are made:

* a serial device (``/dev/ttyACM0``, ``/dev/pts/3``) is the pty of a ``micromouse emulate
  mazes/headline.txt --pty --link TTY --truth fast`` process the test starts (the fast truth
  so a route takes a fraction of a second of real time);
* ``micromouse emulate ... --pty``, which runs until Ctrl-C, gets ``--seconds 1``;
* the bundled maze of ``demo`` and ``loop`` (and loop's open area) is the folder's copy, as in
  a clone, where it lies inside the current folder;
* :data:`SKIPPED` lists the examples not run, each with its reason; :data:`EXIT` the examples
  whose documented exit status is not 0.
"""

from __future__ import annotations

import glob
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from micromouse.cli import main
from shared_corpus import corpus_path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DEVICES = ("/dev/ttyACM0", "/dev/pts/3")
SKIPPED = {
    "micromouse mms": "runs inside mackorone's mms simulator, which drives it over stdin/stdout "
                      "(tests/test_mms.py runs it against a fake simulator)",
}
EXIT = {
    "micromouse maze check ": (1, "the README says so: classic/001.txt has no route"),
    "micromouse compare ": (1, "the README says so: 32_unknown.maze has no known route"),
}


def examples(text: str) -> list[str]:
    """Every ``micromouse ...`` line of the README's indented code blocks, in order."""
    return re.findall(r"^ {4}(micromouse .+?)\s*$", text, flags=re.MULTILINE)


def code_blocks(text: str) -> list[list[str]]:
    """The indented code blocks, each as its lines without the 4-space indent."""
    blocks: list[list[str]] = []
    current: list[str] = []
    for line in text.splitlines() + [""]:
        if line.startswith("    "):
            current.append(line[4:])
        elif current:
            blocks.append(current)
            current = []
    return blocks


def sample_blocks() -> tuple[list[str], list[str]]:
    """The README's sample output of ``micromouse demo`` and ``micromouse loop``."""
    section = README.read_text(encoding="utf-8").split("## What `make demo` prints", 1)[1]
    section = section.split("\n## ", 1)[0]
    demo, loop = code_blocks(section)[:2]
    return demo, loop


def argv_of(line: str, tty: str) -> list[str]:
    words = []
    for word in shlex.split(line, comments=True)[1:]:
        word = tty if word in DEVICES else word
        found = sorted(glob.glob(word)) if any(c in word for c in "*?[") else []
        words += found or [word]
    if words[0] == "emulate" and "--pty" in words and "--seconds" not in words:
        words += ["--seconds", "1"]
    return words


@pytest.fixture
def fresh(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh clone's data files in ``tmp/work``, with ``tmp/shared`` the corpus."""
    corpus = corpus_path()
    work = tmp_path / "work"
    work.mkdir()
    for name in ("mazes", "timing_data"):
        shutil.copytree(ROOT / name, work / name)
    (tmp_path / "shared").mkdir()
    (tmp_path / "shared" / "mazes").symlink_to(corpus)
    monkeypatch.chdir(work)
    from micromouse.commands import demo, loop

    monkeypatch.setattr(demo, "BUNDLED_MAZE", work / "mazes" / "headline.txt")
    monkeypatch.setattr(loop, "BUNDLED_MAZE", work / "mazes" / "headline.txt")
    monkeypatch.setattr(loop, "OPEN_AREA", work / "mazes" / "open16.txt")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    return work


@pytest.fixture
def emulator(fresh: Path):
    """The pty of an emulator process on mazes/headline.txt (ended by its pid after the test)."""
    tty = fresh.parent / "tty"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    process = subprocess.Popen([sys.executable, "-m", "micromouse", "emulate", "mazes/headline.txt", "--pty",
                                "--link", str(tty), "--truth", "fast", "--seconds", "300"],
                               cwd=fresh, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not tty.exists():
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            pytest.fail(f"the emulator did not start: {process.communicate()}")
        time.sleep(0.05)
    yield str(tty)
    process.terminate()
    try:
        process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def test_readme_examples_are_found() -> None:
    found = examples(README.read_text(encoding="utf-8"))
    commands = {line.split()[1] for line in found}
    assert {"maze", "plan", "compare", "stream", "flash", "run", "monitor", "calibrate", "loop",
            "train", "evaluate", "export", "explore", "emulate", "mms"} <= commands
    assert any(" maze convert " in line for line in found)
    assert any(re.search(r" plan .* -o \S+\.h\b", line) for line in found)
    # a program file is written before any example reads it
    first_use = min(i for i, line in enumerate(found) if "out/run.prog --port" in line)
    assert any("-o out/run.prog" in line for line in found[:first_use])


def test_every_readme_example_runs_in_order_on_a_fresh_folder(fresh, emulator, capsys) -> None:
    demo_block, loop_block = sample_blocks()
    assert main(["demo"]) == 0
    assert capsys.readouterr().out.splitlines() == demo_block
    ran = []
    for line in examples(README.read_text(encoding="utf-8")):
        skip = next((reason for prefix, reason in SKIPPED.items() if line.startswith(prefix)), None)
        if skip:
            continue
        expected = next((code for prefix, (code, _) in EXIT.items() if line.startswith(prefix)), 0)
        argv = argv_of(line, emulator)
        started = time.monotonic()
        code = main(argv)
        out, err = capsys.readouterr()
        assert code == expected, f"{line}\nexit {code}\n{out[-2000:]}\n{err[-2000:]}"
        assert "Traceback" not in err, line
        ran.append((line, round(time.monotonic() - started, 1)))
        if argv == ["loop"]:
            lines = out.splitlines()
            assert loop_block[0] in lines, out
            start = lines.index(loop_block[0])
            assert lines[start:start + len(loop_block)] == loop_block
    assert len(ran) >= 20, ran
    for written in ("out/run.prog", "out/route.h", "out/m16.maz", "out/32.prog", "out/loop/timing.toml"):
        assert (fresh / written).is_file(), written
