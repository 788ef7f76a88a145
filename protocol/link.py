"""The two link state machines and their events under one name, for callers that want both.

The code lives in ``protocol.host`` (HostLink), ``protocol.mcu`` (McuLink), ``protocol.config``
(LinkConfig, McuConfig) and ``protocol.events`` (what the host reports).
"""

from protocol.config import RESUME, RUN_UNATTENDED, LinkConfig, McuConfig, McuState, MotionOutcome
from protocol.events import (Connected, Crashed, Event, Executed, LinkLost, LinkRestored, McuError, McuReset,
                             ProgramStored, RunFailed, RunFinished, RunLost, RunStarted, SessionLost,
                             Stopped, TelemetryReceived, UploadFailed, UploadRestarted)
from protocol.host import HostLink, HostState
from protocol.mcu import ActuatorRecord, McuLink

__all__ = ["RESUME", "RUN_UNATTENDED", "LinkConfig", "McuConfig", "MotionOutcome", "Connected", "Crashed",
           "Event", "Executed", "LinkLost", "LinkRestored", "McuError", "McuReset", "ProgramStored",
           "RunFailed", "RunFinished", "RunLost", "RunStarted", "SessionLost", "Stopped",
           "TelemetryReceived", "UploadFailed", "UploadRestarted",
           "HostLink", "HostState", "McuLink", "McuState", "ActuatorRecord"]
