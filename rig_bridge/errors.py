"""Error types of the rig bridge (all derive from :class:`bearing_model.errors.VFSError`)."""

from __future__ import annotations

from bearing_model.errors import VFSError


class RigError(VFSError):
    """A rig-bridge user error (bad protocol, rig description, bus configuration...)."""


class RigLimitError(RigError, ValueError):
    """A protocol exceeds a rig limit; ``limit`` is the limit's key (e.g. ``v_max_m_s``)."""

    def __init__(self, limit: str, message: str) -> None:
        self.limit = limit
        super().__init__(f"rig limit {limit}: {message}")


class RigSettingError(RigError, ValueError):
    """A setting of the bridge or the link out of range; ``field`` names it."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


class BusError(RigError, OSError):
    """The CAN bus could not be opened or configured (an ``OSError`` too, as python-can's
    ``CanInitializationError`` is a ``CanError``)."""


class RigTimeoutError(RigError, TimeoutError):
    """The rig did not answer in time (no heartbeat within ``wait_for_rig_s``): a
    ``TimeoutError`` too, as python-can's ``CanTimeoutError``; ``timeout`` is the wait [s]."""

    def __init__(self, timeout: float, message: str) -> None:
        self.timeout = timeout
        super().__init__(message)
