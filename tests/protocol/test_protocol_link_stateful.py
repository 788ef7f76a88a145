"""Random search: a host and an MCU over a channel that flips bits, drops, duplicates, reorders
and truncates frames, injects garbage, stalls and resets the MCU. Whatever happens, the
commands the MCU executed are exactly the commands sent, in order, each once; and its stream
buffer never overflows. The MCU parses its RX ring at a finite rate: unless the channel itself
added bytes (garbage, duplicates) or reordered them (a UART cannot), the host's byte window
keeps the ring from overflowing. The seq width is a parameter: 3 and 4 bits reach the wrap quickly."""

from hypothesis import event, settings, strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

from protocol.channel import Wire, split_frames
from protocol.definitions import ERROR_CODES
from protocol.link import HostLink, LinkConfig, McuConfig, McuLink
from protocol.opcodes import Motion, encode_motion
from protocol_hyp import examples

MOTIONS = [Motion("F", 1), Motion("F", 5), Motion("L"), Motion("R"), Motion("FS90L"),
           Motion("D", 3), Motion("F", 70), Motion("F", 2, 1500), Motion("STOP")]
direction = st.sampled_from(["up", "down"])


def make_machine(seq_bits: int):
    class LinkMachine(RuleBasedStateMachine):
        def __init__(self) -> None:
            super().__init__()
            config = LinkConfig(seq_bits=seq_bits, handshake_attempts=None, stream_batch_max=5)
            mcu = McuConfig(stream_capacity=7, rx_capacity=200, rx_rate=4000.0,
                            duration=lambda raw: 0.003 * (1 + raw[0] % 3))
            self.wire = Wire(HostLink(config), McuLink(config, mcu))
            self.sent: list[bytes] = []        # command bytes by stream index (a stop frees
            # the indices it discarded, and later commands take them again)
            # the channel added bytes towards the MCU the host never sent, or reordered them
            self.flooded = False
            self.wire.host.connect()

        @rule(batch=st.lists(st.sampled_from(MOTIONS), min_size=1, max_size=12))
        def queue_commands(self, batch):
            indices = self.wire.host.stream(batch)
            del self.sent[indices.start:]
            self.sent += [encode_motion(m) for m in batch]

        @rule()
        def stop(self):
            # commands not yet executed are discarded; the stream index continues from executed
            self.wire.host.stop()

        @rule(dt=st.sampled_from([0.0, 0.001, 0.01, 0.05, 0.2, 0.6]))
        def tick(self, dt):
            self.wire.tick(dt)

        @rule(d=direction, count=st.integers(1, 6))
        def deliver(self, d, count):
            self.wire.deliver(d, count)

        @rule(d=direction)
        def drop(self, d):
            self.wire.drop(d)

        @precondition(lambda self: self.wire.up or self.wire.down)
        @rule(d=direction)
        def duplicate(self, d):
            q = self.wire.queue(d)
            if q:
                q.insert(1, [q[0][0], True])
                self.flooded |= d == "up"

        @rule(d=direction)
        def reorder(self, d):
            q = self.wire.queue(d)
            if len(q) >= 2 and not q[0][1] and not q[1][1]:   # each frame displaced at most once
                q[0], q[1] = [q[1][0], True], [q[0][0], True]
                self.flooded |= d == "up"    # a UART cannot reorder: the byte proof needs FIFO

        @rule(d=direction, bits=st.lists(st.integers(0, 10_000), min_size=1, max_size=3))
        def flip(self, d, bits):
            q = self.wire.queue(d)
            if q:
                data = bytearray(q[0][0])
                for bit in bits:
                    data[(bit // 8) % len(data)] ^= 1 << (bit % 8)
                q[0][0] = bytes(data)

        @rule(d=direction, keep=st.integers(1, 40))
        def truncate(self, d, keep):
            q = self.wire.queue(d)
            if q:
                q[0][0] = q[0][0][:keep]

        @rule(d=direction, garbage=st.binary(min_size=1, max_size=300))
        def garbage(self, d, garbage):
            self.wire.queue(d).insert(0, [garbage, True])
            self.flooded |= d == "up"

        @rule()
        def reset_mcu(self):
            self.wire.down.extend([f, False] for f in
                                  split_frames(self.wire.mcu.reset(self.wire.now)))

        @invariant()
        def executed_is_a_prefix_of_sent_each_once(self):
            log = self.wire.stream_log()
            assert [i for i, _ in log] == list(range(len(log)))
            assert [raw for _, raw in log] == self.sent[:len(log)]
            assert self.wire.host.executed <= len(log)
            assert ERROR_CODES["stream_overflow"] not in self.wire.mcu.errors
            assert len(self.wire.mcu.buffer) <= self.wire.mcu.mcu.stream_capacity

        @invariant()
        def rx_ring_within_the_hosts_byte_window(self):
            # a well-behaved host: what can be in the ring or on the way is bytes it sent and no
            # reply has accounted for, and that stays within the advertised rx_capacity
            if self.flooded:
                return
            mcu, host = self.wire.mcu, self.wire.host
            on_the_way = sum(len(f[0]) for f in self.wire.up)
            assert mcu.rx_overflows == 0
            assert len(mcu.rx) + on_the_way <= host.rx_outstanding
            assert ERROR_CODES["rx_overflow"] not in mcu.errors

        @invariant()
        def link_lost_only_after_the_configured_silence(self):
            host, cfg = self.wire.host, self.wire.host.config
            if not host.link_up:
                assert self.wire.now - host._last_rx >= cfg.link_lost_misses * cfg.heartbeat_interval

        def teardown(self):
            host = self.wire.host
            self.wire.settle(limit=120.0, until=lambda: not host.stop_pending)
            del self.sent[host.queued_index:]           # what the last stop discarded
            self.wire.settle(limit=120.0, until=lambda: host.executed == len(self.sent))
            log = self.wire.stream_log()
            event(f"sessions: {min(self.wire.host.session, 4)}+, commands: {min(len(self.sent) // 10 * 10, 50)}+")
            assert [raw for _, raw in log] == self.sent
            assert [i for i, _ in log] == list(range(len(self.sent)))

    LinkMachine.TestCase.settings = settings(max_examples=examples(150), stateful_step_count=50,
                                             deadline=None)
    return LinkMachine


TestLinkSeq3 = make_machine(3).TestCase
TestLinkSeq4 = make_machine(4).TestCase
TestLinkSeq8 = make_machine(8).TestCase
