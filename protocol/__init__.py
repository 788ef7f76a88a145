"""Layer 0: bytes on the wire. Frames, CRC, messages defined as data, the opcode table and
the reliability state machines (injected clock, no I/O). Imports nothing of the project."""
