"""The C stand-in through a bad line: streamed commands under 1% byte errors each way (bit
flips, drops, duplicates, garbage) and random warm resets, in real time on a pty. Every command
runs exactly once, in order (its log is the actuator's record, kept across resets).

The stand-in's own resets come at random times (mean 700 ms), so a fast run may see only a few;
a timer thread adds one every 400 ms while the stream runs, so the test always goes through
several whatever the machine's speed (CI once saw 2 random resets in a whole run)."""

from __future__ import annotations

import threading

from export.program import Program
from firmware_bridge.links import open_link
from firmware_bridge.session import Session

from csim_support import StandIn

COMMANDS = 3000


def test_streamed_commands_through_faults_and_resets_run_exactly_once_in_order(tmp_path):
    pattern = ["L", "R", "U", "R", "L", "U"]
    program = Program.from_text(" ".join(pattern[i % len(pattern)] for i in range(COMMANDS)))
    board = StandIn(tmp_path, pty=True, args=("--ms-per-turn", "1", "--faults", "0.01",
                                              "--resets", "700", "--seed", "11"))
    link = open_link(board.path)
    done = threading.Event()

    def reset_every_400_ms() -> None:
        while not done.wait(0.4):
            board.reset()

    timer = threading.Thread(target=reset_every_400_ms, daemon=True)
    timer.start()
    try:
        stats = Session(link).stream(program)
    finally:
        done.set()
        timer.join()
        link.close()
        board.stop()
    ran = [(r.index, r.raw) for r in board.view.executed_log if r.source == "stream"]
    assert ran == list(enumerate(program.opcode_chunks()))      # none lost, doubled or reordered
    assert stats.commands_executed == COMMANDS
    assert board.view.boots >= 4 and stats.resets_seen >= 3      # the resets really happened
    assert stats.crc_errors > 0 and stats.retransmits > 0         # and so did the byte errors
