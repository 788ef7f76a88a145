"""The generated C header: not stale, compiles under strict C99, and agrees with the Python codec
byte for byte (a C program built from the header encodes the spec's worked example)."""

import subprocess

from protocol import gen_header, messages
from protocol.definitions import DEFINITIONS, VERSION
from protocol.frames import Frame, encode_frame
from requirements import need_tool

C_PROGRAM = r"""
#include <stdio.h>
#include <string.h>
#include "micromouse_protocol.h"

/* COBS encode, as SPEC.md describes it. */
static size_t cobs_encode(const uint8_t *in, size_t n, uint8_t *out)
{
    size_t code_at = 0, o = 1, i;
    uint8_t code = 1;
    for (i = 0; i < n; i++) {
        if (in[i] == 0) { out[code_at] = code; code_at = o++; code = 1; }
        else { out[o++] = in[i]; if (++code == 0xFF) { out[code_at] = code; code_at = o++; code = 1; } }
    }
    out[code_at] = code;
    return o;
}

#define PRINT_ID(NAME, ID, SIZE, TAIL, SEQ, HOST) printf("%s %u %u %d %d %d\n", #NAME, ID, SIZE, TAIL, SEQ, HOST);

int main(void)
{
    uint8_t body[MM_MAX_BODY], wire[MM_MAX_WIRE];
    const uint8_t commands[] = { MM_OP_F_RUN | 5u, MM_OP_L, MM_OP_F_RUN | 3u };
    size_t n = MM_HEADER_SIZE, w, i;
    uint32_t crc;
    const uint8_t check[] = "123456789";

    if (mm_crc32_update(0, check, 9) != MM_CRC32_CHECK) { return 1; }
    body[MM_HDR_LEN] = (uint8_t)(MM_STREAM_SIZE + sizeof commands);
    body[MM_HDR_MSG] = MM_MSG_STREAM;
    body[MM_HDR_SEQ] = 3;
    body[MM_HDR_SESSION] = 1;
    mm_put_u32(body + MM_HEADER_SIZE + MM_STREAM_FIRST_INDEX_OFFSET, 0);
    memcpy(body + MM_HEADER_SIZE + MM_STREAM_COMMANDS_OFFSET, commands, sizeof commands);
    n += MM_STREAM_SIZE + sizeof commands;
    crc = mm_crc32_update(0, body, n);
    mm_put_u32(body + n, crc);
    n += MM_CRC_SIZE;
    wire[0] = MM_FRAME_DELIMITER;
    w = 1 + cobs_encode(body, n, wire + 1);
    wire[w++] = MM_FRAME_DELIMITER;
    for (i = 0; i < w; i++) { printf("%02x", wire[i]); }
    printf("\n%08lx %u\n", (unsigned long)MM_PROTOCOL_VERSION, (unsigned)mm_get_u16(body));
    MM_MESSAGES(PRINT_ID)
    return 0;
}
"""


def test_checked_in_header_is_fresh():
    assert gen_header.HEADER_PATH.read_text() == gen_header.generate(), \
        "protocol/c/micromouse_protocol.h is stale: run python -m protocol.gen_header"
    assert gen_header.main(["--check"]) == 0


def test_check_flags_a_stale_header(tmp_path):
    stale = tmp_path / "h.h"
    stale.write_text(gen_header.generate().replace("MM_MSG_ACK 0x82u", "MM_MSG_ACK 0x99u"))
    assert gen_header.main(["--check", "--output", str(stale)]) == 1


def test_header_compiles_strict_c99_and_agrees_with_python(tmp_path):
    gcc = need_tool("gcc")
    source = tmp_path / "check.c"
    source.write_text(C_PROGRAM)
    exe = tmp_path / "check"
    subprocess.run([gcc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    f"-I{gen_header.HEADER_PATH.parent}", str(source), "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    lines = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.splitlines()
    expected = encode_frame(messages.to_frame(messages.Stream(0, bytes([5, 0x80, 3])), seq=3, session=1))
    assert lines[0] == expected.hex()
    assert lines[1].split()[0] == f"{VERSION:08x}"
    rows = [line.split() for line in lines[2:]]
    assert rows == [[m.name.upper(), str(m.id), str(m.fixed_size), str(int(m.has_tail)),
                     str(int(m.sequenced)), str(int(m.direction == "host"))] for m in DEFINITIONS.messages]
