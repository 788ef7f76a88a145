"""Layer 2: links to the mouse (serial ports, pty, TCP, in-process emulator), the mock MCU,
flash and stream sessions, telemetry logs."""
