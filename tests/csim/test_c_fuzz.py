"""A bounded coverage-guided fuzz run (libFuzzer, clang) of the C decoder and message handler,
from the corpus kept in firmware_bridge/c/tools/fuzz/corpus: no crash, no sanitizer report, no broken
invariant (tools/fuzz/fuzz.c checks them after every operation, and that every byte sent decodes)."""

import re

from csim_support import make, require


def test_a_few_seconds_of_fuzzing_find_nothing():
    require("clang")
    out = make("fuzz-run", build="build/tests-default", variables=("FUZZ_SECONDS=4",))
    runs = int(re.search(r"stat::number_of_executed_units: (\d+)", out).group(1))
    assert runs > 200, out[-2000:]
    assert "ERROR" not in out and "crash-" not in out, out[-4000:]
