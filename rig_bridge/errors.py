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


class BusError(RigError):
    """The CAN bus could not be opened or configured."""
