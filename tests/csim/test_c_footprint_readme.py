"""The README's C footprint table and stack sentence (section "Tests") say what
`make -C firmware_bridge/c arm` prints: every size and both stack bounds, taken from the build,
so a change to the library that moves them fails here until the README is updated."""

import re

from csim_support import ROOT, make, require

#: README table row (its label's distinctive words) -> the build's size line (its filename)
ROWS = {"library objects": "(TOTALS)", "minimal board": "footprint.elf", "host stand-in": "mm_standin"}
STACK = re.compile(r"(\d+) bytes in the UART interrupt \(`mm_rx_isr`\), (\d+) in the\s+main loop's `mm_poll`")


def readme_numbers(text: str) -> dict[str, tuple[int, ...]]:
    """The footprint table's (text, data, bss) per row and the (mm_rx_isr, mm_poll) stack bytes."""
    found: dict[str, tuple[int, ...]] = {}
    for label in ROWS:
        row = re.search(rf"^\|[^|\n]*{label}[^|\n]*\|\s*(\d+)\s*\|\s*(\d+)\s*\|\s*(\d+)\s*\|\s*$", text, re.M)
        assert row, f"README.md has no footprint row for {label!r}"
        found[label] = tuple(int(n) for n in row.groups())
    stack = STACK.search(text)
    assert stack, "README.md has no stack sentence for mm_rx_isr and mm_poll"
    found["stack"] = tuple(int(n) for n in stack.groups())
    return found


def build_numbers(out: str) -> dict[str, tuple[int, ...]]:
    """The same numbers from the output of ``make arm`` (arm-none-eabi-size, size, stack_depth.py)."""
    found: dict[str, tuple[int, ...]] = {}
    for label, name in ROWS.items():
        line = re.search(rf"^\s*(\d+)\s+(\d+)\s+(\d+)\s+\d+\s+[0-9a-f]+\s+\S*{re.escape(name)}\s*$", out, re.M)
        assert line, f"make arm printed no size line for {name}:\n{out}"
        found[label] = tuple(int(n) for n in line.groups())
    depth = {m[0]: int(m[1]) for m in re.findall(r"^(\w+): (\d+) bytes worst case", out, re.M)}
    found["stack"] = (depth["mm_rx_isr"], depth["mm_poll"])
    return found


def test_readme_footprint_is_what_the_build_prints():
    require("arm-none-eabi-gcc")
    require("gcc")
    out = make("arm", build="build/tests-default")
    assert readme_numbers((ROOT / "README.md").read_text()) == build_numbers(out)
