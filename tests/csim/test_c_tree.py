"""The C tree (firmware_bridge/c) as folders with one Makefile: the Makefile finds every path
from its own folder, so a copy of the folder builds the stand-in and checks the vectors once
told where the protocol is (PROTOCOL=, VECTORS=), and says in one line when it is not; the
portable library in lib/ includes nothing but the protocol header, its own headers and a few
freestanding C headers, so a board compiles it in without the hosts or tools beside it."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

from csim_support import C_DIR, ROOT, make, require

PROTOCOL = ROOT / "protocol" / "c"
VECTORS = ROOT / "protocol" / "vectors" / "vectors.jsonl"
#: what lib/ may include with <...>: C99's freestanding headers a library without floating point
#: or varargs needs, and <string.h> for memcpy/memmove/memset (test_c_footprint checks those
#: are the only C library functions the objects call); today it includes stddef, stdint, string
LIB_SYSTEM = {"stddef.h", "stdint.h", "stdbool.h", "limits.h", "string.h"}
INCLUDE = re.compile(r'^\s*#\s*include\s*(?:<([^>]+)>|"([^"]+)")', re.M)


def copy_of_the_folder(tmp_path: Path) -> Path:
    """firmware_bridge/c copied (without its build outputs) where no protocol/c is two folders up."""
    copy = tmp_path / "elsewhere" / "firmware" / "c"
    shutil.copytree(C_DIR, copy, ignore=shutil.ignore_patterns("build"))
    assert not (copy / ".." / ".." / "protocol" / "c").exists()
    return copy


def run_make(folder: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``make -s ARGS`` in ``folder``, whatever its exit status."""
    require("make")
    return subprocess.run(["make", "-s", *args], cwd=folder, capture_output=True, text=True, timeout=240)


def test_a_copy_of_the_folder_builds_the_stand_in_given_the_protocol_folder(tmp_path):
    require("gcc")
    copy = copy_of_the_folder(tmp_path)
    make("standin", folder=copy, variables=(f"PROTOCOL={PROTOCOL}",))
    built = copy / "build" / "mm_standin"
    assert built.is_file()
    # it runs: a stand-in serving stdin, which ends cleanly when stdin closes
    done = subprocess.run([str(built)], input=b"", capture_output=True, timeout=30)
    assert done.returncode == 0, done.stderr


def test_without_the_protocol_header_the_makefile_stops_with_one_line_naming_protocol(tmp_path):
    copy = copy_of_the_folder(tmp_path)
    done = run_make(copy, "standin")
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "set PROTOCOL=" in lines[0] and "micromouse_protocol.h" in lines[0], done.stderr
    assert done.stdout == "" and not (copy / "build").exists()     # before any compiler ran


def test_make_vectors_in_a_copy_checks_the_vectors_file_it_is_given(tmp_path):
    require("gcc")
    copy = copy_of_the_folder(tmp_path)
    # a vectors file of its own: the framing and decoding vectors only, somewhere else
    lines = [line for line in VECTORS.read_text().splitlines() if json.loads(line)["type"] in ("frame", "decode")]
    subset = tmp_path / "mine" / "vectors.jsonl"
    subset.parent.mkdir()
    subset.write_text("\n".join(lines) + "\n")
    out = make("vectors", folder=copy, variables=(f"PROTOCOL={PROTOCOL}", f"VECTORS={subset}"))
    assert out.strip().splitlines()[-1] == f"{len(lines)} vectors checked, 0 failed", out
    # by default the vectors beside PROTOCOL, the whole file
    out = make("vectors", folder=copy, variables=(f"PROTOCOL={PROTOCOL}",))
    assert out.strip().endswith("0 failed") and int(out.split()[0]) > len(lines), out
    missing = run_make(copy, f"PROTOCOL={PROTOCOL}", f"VECTORS={tmp_path / 'none.jsonl'}", "vectors")
    assert missing.returncode != 0 and "set VECTORS=" in missing.stderr, missing.stderr


def test_the_makefile_finds_its_folder_from_any_directory(tmp_path):
    makefile = C_DIR / "Makefile"
    done = run_make(tmp_path, "-n", "-f", str(makefile), f"BUILD={tmp_path / 'out'}", "standin")
    assert done.returncode == 0, done.stderr
    assert str(C_DIR / "lib" / "mm_mcu.c") in done.stdout and str(C_DIR / "standin" / "standin.c") in done.stdout
    assert f"-I{C_DIR}/../../protocol/c" in done.stdout, done.stdout


def test_the_library_includes_only_the_protocol_header_its_own_headers_and_freestanding_ones():
    lib = C_DIR / "lib"
    sources = sorted(lib.glob("*.[ch]"))
    own = {p.name for p in sources if p.suffix == ".h"}
    assert {p.name for p in sources} >= {"mm_frame.c", "mm_frame.h", "mm_mcu.c", "mm_mcu.h"}
    # the headers beside the library, which it must not reach for
    elsewhere = {p.name for folder in ("standin", "tools", "boards") for p in (C_DIR / folder).rglob("*.h")}
    bad = []
    for path in sources:
        text = path.read_text()
        directives = re.findall(r"^\s*#\s*include\b.*$", text, re.M)
        found = INCLUDE.findall(text)
        assert len(found) == len(directives), f"{path.name}: an #include this test cannot read: {directives}"
        for system, local in found:
            if system and system not in LIB_SYSTEM:
                bad.append(f"{path.name}: <{system}>")
            if local and (local not in own | {"micromouse_protocol.h"} or local in elsewhere):
                bad.append(f'{path.name}: "{local}"')
    # the protocol header is compiled into the library: the same rule for its own includes
    protocol = [s for s, _ in INCLUDE.findall((PROTOCOL / "micromouse_protocol.h").read_text())]
    bad += [f"micromouse_protocol.h: <{s}>" for s in protocol if s and s not in LIB_SYSTEM]
    assert not bad, f"lib/ must stay freestanding (only {sorted(LIB_SYSTEM)}, its own headers and the protocol's): {bad}"
