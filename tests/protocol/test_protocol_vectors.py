"""protocol/vectors/vectors.jsonl, the byte-level vectors the C library checks too
(tests/csim/test_c_vectors.py), agrees with the Python codec and is not stale."""

import json

from protocol import gen_vectors, messages as M
from protocol.frames import Frame, FrameDecoder, encode_frame, frame_body

VECTORS = [json.loads(line) for line in gen_vectors.VECTORS_PATH.read_text().splitlines()]


def test_the_vectors_file_is_generated_from_the_current_codec_and_mcu():
    assert gen_vectors.main(["--check"]) == 0, "run python -m protocol.gen_vectors"


def test_every_message_has_a_frame_vector_and_each_encodes_and_decodes_as_written():
    frames = [v for v in VECTORS if v["type"] == "frame"]
    assert {v["message"] for v in frames} == set(M.BY_NAME)
    for v in frames:
        message = gen_vectors.message_from(v["message"], v["fields"])
        frame = M.to_frame(message, seq=v["seq"], session=v["session"])
        assert frame_body(frame).hex() == v["body"], v["name"]
        assert encode_frame(frame).hex() == v["wire"], v["name"]
        [decoded] = FrameDecoder().feed(bytes.fromhex(v["wire"]))
        assert isinstance(decoded, Frame) and M.from_frame(decoded) == message, v["name"]


def test_decode_vectors_find_the_frames_and_bad_frames_written():
    decodes = [v for v in VECTORS if v["type"] == "decode"]
    assert len(decodes) >= 8 and any(v["bad"] for v in decodes) and any(v["frames"] for v in decodes)
    for v in decodes:
        found = FrameDecoder().feed(bytes.fromhex(v["wire"]))
        assert [frame_body(f).hex() for f in found if isinstance(f, Frame)] == v["frames"], v["name"]
        assert sum(1 for f in found if not isinstance(f, Frame)) == v["bad"], v["name"]


def test_scenarios_cover_handshake_stream_selective_repeat_upload_and_refusals():
    steps = " ".join(" ".join(v["frames"]) for v in VECTORS if v["type"] == "step")
    for name in ("Identify", "Ack", "Nak", "Status", "Telemetry", "ResetNotice", "Error", "ProgramStored"):
        assert name + "(" in steps, name
    held = [v for v in VECTORS if v["type"] == "step" and "Ack(1, 3, 1, 3)" in " ".join(v["frames"])]
    assert held, "a held mask of two frames"


def test_retained_vectors_are_the_blocks_protocol_mcu_writes_and_reads():
    from protocol.mcu import read_retained, retained_image
    blocks = [v for v in VECTORS if v["type"] == "retained"]
    assert any(v["image"] == "31524d4d07000000d204000003" "5ee97cf2" for v in blocks)   # SPEC.md section 3
    for v in blocks:
        image = bytes.fromhex(v["image"])
        assert retained_image(v["boot_count"], v["executed"], v["session"]) == image
        assert read_retained(image) == (v["boot_count"], v["executed"], v["session"])
        assert read_retained(image[:5] + bytes([image[5] ^ 1]) + image[6:]) is None
