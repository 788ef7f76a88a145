"""Exactly-once delivery through a bad line: 10,000 streamed commands under 1% byte errors
(bit flips, drops, duplicates, garbage) and random MCU resets, in virtual time."""

from __future__ import annotations

from export.program import Program
from firmware_bridge.links import open_link
from firmware_bridge.session import Session

from .conftest import MAZE

COMMANDS = 10_000


def test_ten_thousand_commands_through_faults_and_resets_run_exactly_once_in_order():
    # pivots and U-turns only: the mouse turns on its start cell, so no program can crash
    pattern = ["L", "R", "U", "R", "L", "U"]
    program = Program.from_text(" ".join(pattern[i % len(pattern)] for i in range(COMMANDS)))
    link = open_link(f"emu://?maze={MAZE}&truth=fast&speed=0&faults=0.01&resets=3&seed=11")
    session = Session(link)
    stats = session.stream(program)
    emulator = link.emulator
    ran = [(r.index, r.raw) for r in emulator.executed_log if r.source == "stream"]
    assert ran == list(enumerate(program.opcode_chunks()))       # none lost, doubled or reordered
    assert stats.commands_executed == COMMANDS
    assert emulator.resets >= 5 and stats.resets_seen >= 5        # the resets really happened
    assert emulator.up.faults > 300 and emulator.down.faults > 1000   # 1% of every byte each way
    assert stats.crc_errors > 0 and stats.retransmits > 0
