"""The C library against the shared vectors (protocol/vectors/vectors.jsonl), built with
-std=c99 -Wall -Wextra -Werror -pedantic and run under AddressSanitizer and UBSan."""

from csim_support import make, require


def test_the_c_library_sends_and_decodes_the_same_bytes_as_the_python_codec_and_mcu():
    require("gcc")
    out = make("vectors", build="build/tests-default")
    assert out.strip().endswith("0 failed") and int(out.split()[0]) >= 60, out
