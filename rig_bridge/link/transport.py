"""Opening the CAN bus through python-can only.

Interface, channel and bit rate come from the CLI (``--interface``, ``--channel``,
``--bitrate``), else from the environment (``VFS_CAN_INTERFACE``, ``VFS_CAN_CHANNEL``,
``VFS_CAN_BITRATE``, and python-can's own ``CAN_INTERFACE``/``CAN_CHANNEL``/``CAN_BITRATE``), else
from python-can's configuration file (``~/.canrc``, ``can.ini``). Anything python-can supports
(socketcan, pcan, vector, kvaser, ...) works unchanged; ``virtual`` and ``udp_multicast`` are used
here. udp_multicast must only run inside a private network namespace (see docs/rig.md).
"""

from __future__ import annotations

import os
import time
from collections import deque
from typing import Any

import can

from ..errors import BusError


def bus_config(interface: str | None = None, channel: str | None = None,
               bitrate: int | None = None, fd: bool = False, data_bitrate: int | None = None,
               **extra: Any) -> dict[str, Any]:
    """Keyword arguments for :class:`can.Bus` (only the keys that were given or found)."""
    cfg: dict[str, Any] = {}
    interface = interface or os.environ.get("VFS_CAN_INTERFACE")
    channel = channel or os.environ.get("VFS_CAN_CHANNEL")
    if bitrate is None and os.environ.get("VFS_CAN_BITRATE"):
        bitrate = int(os.environ["VFS_CAN_BITRATE"])
    if interface:
        cfg["interface"] = interface
    if channel:
        cfg["channel"] = channel
    if bitrate and interface not in ("virtual", "udp_multicast"):
        cfg["bitrate"] = int(bitrate)
    if fd:
        cfg["fd"] = True
        if data_bitrate and interface not in ("virtual", "udp_multicast"):
            cfg["data_bitrate"] = int(data_bitrate)
    elif interface == "udp_multicast":
        cfg["fd"] = False
    cfg.update({k: v for k, v in extra.items() if v is not None})
    return cfg


def in_default_netns() -> bool:
    """True unless this process is in a private network namespace (Linux): the same namespace as
    PID 1, or, when that cannot be read, any interface besides ``lo`` (a fresh ``unshare -n``
    namespace has only ``lo``). False when unknown (not Linux)."""
    try:
        return os.readlink("/proc/self/ns/net") == os.readlink("/proc/1/ns/net")
    except OSError:
        pass
    try:
        with open("/proc/self/net/dev") as fh:
            names = [ln.split(":")[0].strip() for ln in fh.readlines()[2:] if ":" in ln]
    except OSError:
        return False
    return any(n != "lo" for n in names)


#: The interfaces named when none is configured (python-can knows more: ``can.interfaces``).
COMMON_INTERFACES = ("socketcan", "pcan", "vector", "kvaser", "ixxat", "slcan", "gs_usb")


def configured_interface(cfg: dict[str, Any]) -> str | None:
    """The interface python-can would open for ``cfg`` (:func:`bus_config`): the given one, else
    python-can's own ``CAN_INTERFACE`` or configuration file; ``None`` when there is none."""
    if cfg.get("interface"):
        return str(cfg["interface"])
    try:
        found = can.util.load_config(config={"channel": cfg.get("channel")})
    except (can.CanInterfaceNotImplementedError, ValueError, OSError):
        return None
    return found.get("interface") or None


def no_interface_message(alternative: str) -> str:
    """One line for a command run without a CAN interface, naming the choices."""
    return ("no CAN interface: give --interface NAME (a python-can interface: "
            + ", ".join(COMMON_INTERFACES) + ", ...; 'virtual' works only inside one process,"
            " 'udp_multicast' across processes, only in a private network namespace) or set"
            f" VFS_CAN_INTERFACE; {alternative}")


def open_bus(interface: str | None = None, channel: str | None = None,
             bitrate: int | None = None, fd: bool = False, data_bitrate: int | None = None,
             **extra: Any) -> can.BusABC:
    """Open a python-can bus; :class:`BusError` with a one-line reason on failure."""
    cfg = bus_config(interface, channel, bitrate, fd, data_bitrate, **extra)
    if cfg.get("interface") == "udp_multicast" and in_default_netns() and not os.environ.get(
            "VFS_ALLOW_MULTICAST"):
        raise BusError("udp_multicast is only allowed inside a private network namespace"
                       " (unshare -n; ip link set lo up; ip route add 224.0.0.0/4 dev lo);"
                       " set VFS_ALLOW_MULTICAST=1 to override")
    try:
        bus = can.Bus(**cfg)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
        raise BusError(f"cannot open CAN bus {cfg}: {exc}") from None
    if cfg.get("interface") == "udp_multicast":
        _enlarge_udp_buffer(bus)
    return bus


class LocalBus(can.BusABC):
    """One end of an in-process CAN channel for the threads of one :class:`~rig_bridge.clock.
    VirtualClock` run (:func:`local_pair`; ``run_simulated`` on the virtual clock): a frame sent
    on one end waits in the other's :attr:`frames` until it is read, the very object (no copy:
    the senders here make a new frame each time and never change it), without locks and
    without blocking (the virtual clock moves the time while its members wait, and reads
    :attr:`frames` itself). python-can's ``virtual`` bus copies every frame for every receiver
    and locks a queue per frame; its frames carry the same arbitration ids, data and flags."""

    def __init__(self, channel: str, fd: bool = False) -> None:
        super().__init__(channel=channel)
        self.channel_info = f"local channel {channel}"
        self._can_protocol = can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20
        self.frames: deque[can.Message] = deque()
        self.peer: LocalBus | None = None

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._is_shutdown:
            raise can.CanOperationError("local bus closed")
        if self.peer is None:  # the other end has gone: nobody receives it (as on ``virtual``)
            return
        msg.timestamp = time.time()
        msg.is_rx = True
        self.peer.frames.append(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._is_shutdown:
            raise can.CanOperationError("local bus closed")
        return (self.frames.popleft() if self.frames else None), True

    def shutdown(self) -> None:
        super().shutdown()
        if self.peer is not None:
            self.peer.peer = None
        self.peer = None


def local_pair(channel: str, fd: bool = False) -> tuple[LocalBus, LocalBus]:
    """The two ends of an in-process channel (:class:`LocalBus`)."""
    a, b = LocalBus(channel, fd), LocalBus(channel, fd)
    a.peer, b.peer = b, a
    return a, b


def _enlarge_udp_buffer(bus: can.BusABC, size: int = 4 << 20) -> None:
    """A larger socket receive buffer rides through scheduling stalls of a loaded machine
    (the default buffer holds only some tens of ms of traffic at 1 kHz)."""
    import socket

    sock = getattr(getattr(bus, "_multicast", None), "_socket", None)
    if sock is None:
        return
    for opt in (getattr(socket, "SO_RCVBUFFORCE", None), socket.SO_RCVBUF):
        if opt is None:
            continue
        try:
            sock.setsockopt(socket.SOL_SOCKET, opt, size)
            return
        except OSError:
            continue
