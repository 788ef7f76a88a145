"""planner.files.write_atomically: the one atomic write every writer uses."""

from __future__ import annotations

import pytest

import planner.files as files
from planner.files import write_atomically


def test_writes_the_bytes_and_creates_the_folder(tmp_path) -> None:
    target = tmp_path / "a" / "b" / "x.bin"
    write_atomically(target, b"new", durable=True)
    assert target.read_bytes() == b"new"
    assert [p.name for p in target.parent.iterdir()] == ["x.bin"]


def test_an_interrupted_write_leaves_the_old_file_and_no_partial_one(tmp_path, monkeypatch) -> None:
    target = tmp_path / "x.bin"
    target.write_bytes(b"old")

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(files.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_atomically(target, b"new")
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.bin"]
