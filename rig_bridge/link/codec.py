"""CAN codec of the rig bridge: DBC files (cantools), pure encode/decode functions, bus load.

Two variants share the command, heartbeat and rig-status frames:

- ``classic`` (``rig.dbc``): 8-byte frames. Bridge -> rig: ``SETPOINT`` 0x100 (seq, ux, uy, W)
  streamed ahead of the rig's clock, ``CMD`` 0x080 on events (run, end of stream, stop, ...),
  ``HB_BRIDGE`` 0x700 at 10 Hz. Rig -> bridge: ``MEAS_POS`` 0x200 (seq, ux, uy, W),
  ``MEAS_VEL`` 0x201 (seq, vx, vy, temperature), ``MEAS_FORCE`` 0x202 (seq, Fx, Fy, status)
  every tick, ``RIG_STATUS`` 0x180 (24-bit tick, buffer level, lowest level, underruns) every
  ``status_interval_s`` (5 ms), ``HB_RIG`` 0x701 at 10 Hz. ``seq`` is 8 bits (tick mod 256).
- ``fd`` (``rig_fd.dbc``): ``SETPOINT_FD`` 0x110 (16 bytes) and ``MEAS_FD`` 0x210 (32 bytes) with
  16-bit seq and 1 nm / 10 nm/s / 0.01 N resolution; ``SETPOINT_FD4`` 0x111 (64 bytes) carries
  2 to 4 consecutive setpoints (the stream in blocks: a quarter of the frames at 5 kHz);
  ``RIG_STATUS`` as an 8-byte FD frame.

Values outside a signal's range are saturated to it (never an exception in the loop).
:func:`decode` raises :class:`MalformedFrame` for unknown ids and wrong lengths.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import cantools

from bearing_model.io.rig_codes import Command, RigState, Status

from ..errors import RigError, RigSettingError

DBC_CLASSIC = Path(__file__).with_name("rig.dbc")
DBC_FD = Path(__file__).with_name("rig_fd.dbc")

CMD_ID, SETPOINT_ID, SETPOINT_FD_ID, SETPOINT_FD4_ID = 0x080, 0x100, 0x110, 0x111
RIG_STATUS_ID = 0x180
MEAS_POS_ID, MEAS_VEL_ID, MEAS_FORCE_ID, MEAS_FD_ID = 0x200, 0x201, 0x202, 0x210
HB_BRIDGE_ID, HB_RIG_ID = 0x700, 0x701
#: Frames the bridge sends (it ignores them when a bus echoes them back).
BRIDGE_IDS = frozenset({CMD_ID, SETPOINT_ID, SETPOINT_FD_ID, SETPOINT_FD4_ID, HB_BRIDGE_ID})
#: Frames the rig sends.
RIG_IDS = frozenset({MEAS_POS_ID, MEAS_VEL_ID, MEAS_FORCE_ID, MEAS_FD_ID, RIG_STATUS_ID,
                     HB_RIG_ID})

# the members of the codes (bearing_model.io.rig_codes, the DBCs' value tables) by their
# short names: commands (CMD.command), status bits (MEAS_FORCE/MEAS_FD.status), rig heartbeat
# state bits (HB_RIG.state)
CMD_NONE, CMD_RUN, CMD_HOLD, CMD_STOP, CMD_ESTOP, CMD_RESET, CMD_END = Command
ST_HOLD, ST_ESTOP, ST_LIMIT, ST_SATURATED, ST_UNDERRUN = Status
HB_RUNNING, HB_HOLD, HB_ESTOP, HB_UNDERRUN_STOP = RigState
#: RIG_STATUS: the modulo of its tick, and the level that means "stream complete"
STATUS_SEQ_MODULO, LEVEL_COMPLETE = 1 << 24, 4095
#: Status reports per second the bus-load budget assumes (``status_interval_s`` 5 ms).
STATUS_HZ = 200.0
#: Setpoints per ``SETPOINT_FD4`` frame (CAN FD).
SETPOINTS_PER_FRAME = 4
#: The setpoint frames.
SETPOINT_NAMES = frozenset({"SETPOINT", "SETPOINT_FD", "SETPOINT_FD4"})


class MalformedFrame(RigError):
    """A received frame that cannot be decoded (unknown id, wrong length, bad content)."""

    def __init__(self, arbitration_id: int, reason: str) -> None:
        self.arbitration_id = arbitration_id
        self.reason = reason
        super().__init__(f"malformed frame 0x{arbitration_id:03X}: {reason}")


@dataclass(frozen=True)
class Frame:
    """A frame to send: ``arbitration_id``, ``data`` bytes, ``is_fd``."""

    arbitration_id: int
    data: bytes
    is_fd: bool = False


class Codec:
    """Encoder/decoder for one DBC variant (``fd=False`` classic, ``fd=True`` CAN FD)."""

    def __init__(self, fd: bool = False) -> None:
        self.fd = fd
        self.path = DBC_FD if fd else DBC_CLASSIC
        db = cantools.database.load_file(str(self.path))
        if not isinstance(db, cantools.database.can.Database):  # pragma: no cover - packaged DBC
            raise RigError(f"{self.path}: not a CAN database")
        self.db = db
        self.by_id = {m.frame_id: m for m in self.db.messages}
        self.seq_modulo = 65536 if fd else 256
        self._ranges = {
            m.frame_id: {s.name: (s.minimum, s.maximum, s.scale) for s in m.signals}
            for m in self.db.messages
        }
        # fast path: little-endian integer signals packed/unpacked with Python ints (cantools'
        # own encoder costs ~100 us per frame; the result is identical, see the tests)
        self._fast: dict[int, list[tuple]] = {}
        for m in self.db.messages:
            if all(s.byte_order == "little_endian" and not s.is_float and not s.is_multiplexer
                   and s.multiplexer_ids is None for s in m.signals):
                sig = []
                for s in m.signals:
                    if s.is_signed:
                        rlo, rhi = -(1 << (s.length - 1)), (1 << (s.length - 1)) - 1
                    else:
                        rlo, rhi = 0, (1 << s.length) - 1
                    sig.append((s.name, s.start, s.length, float(s.scale), float(s.offset),
                                s.is_signed, rlo, rhi, (1 << s.length) - 1))
                self._fast[m.frame_id] = sig
        # the fast path unrolled per frame (one generated function each way: the loop over the
        # signals and its tuple unpacking cost as much as the arithmetic)
        self._fast_enc = {fid: _fast_encoder(sig, self.by_id[fid].length)
                          for fid, sig in self._fast.items()}
        self._fast_dec = {fid: _fast_decoder(sig) for fid, sig in self._fast.items()}
        self._is_fd = {m.frame_id: bool(m.is_fd) for m in self.db.messages}

    @property
    def dbc_text(self) -> str:
        return self.path.read_text()

    def _enc(self, frame_id: int, values: dict[str, float]) -> Frame:
        fast = self._fast_enc.get(frame_id)
        if fast is not None:
            return Frame(frame_id, fast(values), self._is_fd[frame_id])
        return self._enc_cantools(frame_id, values)

    def _enc_loop(self, frame_id: int, values: dict[str, float]) -> bytes:
        """The fast path's bytes as a loop over the signals (what :func:`_fast_encoder`
        unrolls; the tests compare the two)."""
        word = 0
        for name, start, _length, scale, offset, _signed, rlo, rhi, mask in self._fast[frame_id]:
            v = values.get(name, 0.0)
            try:
                raw = round((float(v) - offset) / scale)
            except (ValueError, OverflowError):  # nan, inf
                raw = 0 if v != v else (rhi if v > 0 else rlo)
            raw = rlo if raw < rlo else rhi if raw > rhi else raw
            word |= (raw & mask) << start
        return word.to_bytes(self.by_id[frame_id].length, "little")

    def _enc_cantools(self, frame_id: int, values: dict[str, float]) -> Frame:
        msg = self.by_id[frame_id]
        rng = self._ranges[frame_id]
        clean: dict[str, float] = {}
        for name, (lo, hi, _scale) in rng.items():
            v = float(values.get(name, 0.0))
            if not math.isfinite(v):
                v = 0.0
            if lo is not None and v < lo:
                v = lo
            if hi is not None and v > hi:
                v = hi
            clean[name] = v
        data = msg.encode(clean, scaling=True, strict=False)
        return Frame(frame_id, bytes(data), bool(msg.is_fd))

    # -- bridge -> rig ----------------------------------------------------------------------
    def encode_setpoint(self, seq: int, ux: float, uy: float, W: float) -> list[Frame]:
        """Setpoint frame(s) for tick ``seq``: displacement [m], vertical load [N]."""
        fid = SETPOINT_FD_ID if self.fd else SETPOINT_ID
        return [self._enc(fid, {"seq": seq % self.seq_modulo, "ux": ux, "uy": uy, "W": W})]

    def encode_setpoints(self, seq: int, points: list[tuple[float, float, float]]
                         ) -> list[Frame]:
        """Frames for the consecutive setpoints ``seq, seq + 1, ...`` (``points`` of ux, uy [m],
        W [N]): on CAN FD up to :data:`SETPOINTS_PER_FRAME` per ``SETPOINT_FD4`` frame (a single
        one as ``SETPOINT_FD``); classic, one ``SETPOINT`` each."""
        n = SETPOINTS_PER_FRAME if self.fd else 1
        out: list[Frame] = []
        for i in range(0, len(points), n):
            block = points[i:i + n]
            if len(block) == 1:
                out += self.encode_setpoint(seq + i, *block[0])
                continue
            vals: dict[str, float] = {"seq": (seq + i) % self.seq_modulo, "count": len(block)}
            for j, (ux, uy, W) in enumerate(block):
                vals[f"ux{j}"], vals[f"uy{j}"], vals[f"W{j}"] = ux, uy, W
            out.append(self._enc(SETPOINT_FD4_ID, vals))
        return out

    def sent_setpoints(self, frames: list[Frame]) -> list[tuple[float, float, float]]:
        """``(ux, uy, W)`` of each setpoint the setpoint ``frames`` carry, as the rig decodes
        them (quantised and saturated as the DBC says): what the bridge logs as sent."""
        out: list[tuple[float, float, float]] = []
        for fr in frames:
            name, vals = self.decode(fr.arbitration_id, fr.data)
            out += [p[1:] for p in self.decode_setpoints(name, vals)]
        return out

    def decode_setpoints(self, name: str, vals: dict[str, Any]
                         ) -> list[tuple[int, float, float, float]]:
        """``(seq mod the bus's modulo, ux, uy, W)`` of each setpoint in a decoded setpoint
        frame (``SETPOINT``, ``SETPOINT_FD`` or ``SETPOINT_FD4``)."""
        if name != "SETPOINT_FD4":
            return [(int(vals["seq"]), float(vals["ux"]), float(vals["uy"]), float(vals["W"]))]
        s, mod = int(vals["seq"]), self.seq_modulo
        return [((s + j) % mod, float(vals[f"ux{j}"]), float(vals[f"uy{j}"]),
                 float(vals[f"W{j}"])) for j in range(min(int(vals["count"]),
                                                           SETPOINTS_PER_FRAME))]

    def encode_command(self, seq: int, command: int, arg: int = 0) -> Frame:
        return self._enc(CMD_ID, {"seq": seq % 256, "command": command, "arg": arg})

    def encode_heartbeat(self, sender: str, seq: int, state: int, errors: int) -> Frame:
        fid = HB_BRIDGE_ID if sender == "bridge" else HB_RIG_ID
        return self._enc(fid, {"seq": seq % 256, "state": state, "errors": min(errors, 65535)})

    def encode_status(self, tick: int, level: int, level_min: int, underruns: int) -> Frame:
        """``RIG_STATUS``: the rig's ``tick`` (mod 2^24), its buffer ``level`` and the lowest
        level since the last report (setpoints beyond the one being played; saturated at
        :data:`LEVEL_COMPLETE`), the cumulative ``underruns`` (mod 65536)."""
        return self._enc(RIG_STATUS_ID, {
            "seq": tick % STATUS_SEQ_MODULO, "level": min(max(level, 0), LEVEL_COMPLETE),
            "level_min": min(max(level_min, 0), LEVEL_COMPLETE), "underruns": underruns % 65536})

    # -- rig -> bridge ----------------------------------------------------------------------
    def encode_measurement(self, seq: int, m: dict[str, float]) -> list[Frame]:
        """Measurement frames for setpoint ``seq``: keys ux, uy, vx, vy, W, Fx, Fy, temperature,
        status (SI; temperature degC)."""
        s = seq % self.seq_modulo
        if self.fd:
            return [self._enc(MEAS_FD_ID, {**m, "seq": s})]
        return [
            self._enc(MEAS_POS_ID, {"seq": s, "ux": m["ux"], "uy": m["uy"], "W": m["W"]}),
            self._enc(MEAS_VEL_ID, {"seq": s, "vx": m["vx"], "vy": m["vy"],
                                    "temperature": m.get("temperature", 20.0)}),
            self._enc(MEAS_FORCE_ID, {"seq": s, "Fx": m["Fx"], "Fy": m["Fy"],
                                      "status": m.get("status", 0)}),
        ]

    # -- decoding -----------------------------------------------------------------------------
    def decode(self, arbitration_id: int, data: bytes | bytearray) -> tuple[str, dict[str, Any]]:
        """``(message name, {signal: physical value})``; :class:`MalformedFrame` if invalid."""
        msg = self.by_id.get(arbitration_id)
        if msg is None:
            raise MalformedFrame(arbitration_id, "unknown arbitration id")
        if len(data) != msg.length:
            raise MalformedFrame(arbitration_id, f"length {len(data)}, expected {msg.length}")
        fast = self._fast_dec.get(arbitration_id)
        if fast is not None:
            return msg.name, fast(int.from_bytes(data, "little"))
        try:
            vals = msg.decode(bytes(data), decode_choices=False, scaling=True)
        except Exception as exc:  # cantools raises several types
            raise MalformedFrame(arbitration_id, f"undecodable: {exc}") from None
        return msg.name, vals  # type: ignore[return-value]

    def resolution(self, frame_id: int, signal: str) -> float:
        return float(self._ranges[frame_id][signal][2])


def _fast_encoder(sig: list[tuple], length: int) -> Callable[[dict[str, Any]], bytes]:
    """``values -> bytes`` of one frame's little-endian integer signals ``sig`` (the fast
    path's tuples), unrolled: the same arithmetic as :meth:`Codec._enc_loop`, the constants
    as literals (``repr`` of a float reads back the same float)."""
    lines = ["def enc(values, _round=round, _float=float):", "    word = 0"]
    for name, start, _length, scale, offset, _signed, rlo, rhi, mask in sig:
        lines += [
            f"    v = values.get({name!r}, 0.0)",
            "    try:",
            f"        raw = _round((_float(v) - {offset!r}) / {scale!r})",
            "    except (ValueError, OverflowError):",
            f"        raw = 0 if v != v else ({rhi!r} if v > 0 else {rlo!r})",
            f"    raw = {rlo!r} if raw < {rlo!r} else {rhi!r} if raw > {rhi!r} else raw",
            f"    word |= (raw & {mask!r}) << {start!r}",
        ]
    lines.append(f"    return word.to_bytes({length!r}, 'little')")
    ns: dict[str, Any] = {}
    exec("\n".join(lines), ns)  # noqa: S102 - generated from the packaged DBC's numbers
    return ns["enc"]  # type: ignore[no-any-return]


def _fast_decoder(sig: list[tuple]) -> Callable[[int], dict[str, Any]]:
    """``word -> {signal: value}`` of one frame's little-endian integer signals ``sig``,
    unrolled as :func:`_fast_encoder` (the same arithmetic as the loop it replaced: an
    unscaled signal stays an int)."""
    lines = ["def dec(word):"]
    items = []
    for i, (name, start, length, scale, offset, signed, _rlo, _rhi, mask) in enumerate(sig):
        lines.append(f"    r{i} = (word >> {start!r}) & {mask!r}")
        if signed:
            lines.append(f"    if r{i} >> {length - 1!r}:")
            lines.append(f"        r{i} -= {1 << length!r}")
        value = f"r{i} * {scale!r} + {offset!r}" if (scale != 1.0 or offset != 0.0) else f"r{i}"
        items.append(f"{name!r}: {value}")
    lines.append("    return {" + ", ".join(items) + "}")
    ns: dict[str, Any] = {}
    exec("\n".join(lines), ns)  # noqa: S102 - generated from the packaged DBC's numbers
    return ns["dec"]  # type: ignore[no-any-return]


@lru_cache(maxsize=2)
def get_codec(fd: bool = False) -> Codec:
    return Codec(fd)


def encode_setpoint(seq: int, ux: float, uy: float, W: float, fd: bool = False) -> list[Frame]:
    """Pure function: setpoint -> frames (see :class:`Codec`)."""
    return get_codec(fd).encode_setpoint(seq, ux, uy, W)


def encode_measurement(seq: int, m: dict[str, float], fd: bool = False) -> list[Frame]:
    """Pure function: measurement dict -> frames."""
    return get_codec(fd).encode_measurement(seq, m)


def decode(arbitration_id: int, data: bytes, fd: bool = False) -> tuple[str, dict[str, Any]]:
    """Pure function: frame -> ``(name, values)``; raises :class:`MalformedFrame`."""
    return get_codec(fd).decode(arbitration_id, data)


# ---------------------------------------------------------------------------------------------
# bus load
def classic_frame_bits(n_bytes: int, extended: bool = False, stuffing: str = "worst") -> int:
    """Bits on the wire of a classic CAN data frame, interframe space included.

    ``stuffing``: ``none`` (8n + 47 standard / 8n + 67 extended), ``worst`` (plus
    floor((g + 8n - 1) / 4) stuff bits, g = 34 / 54: Davis et al. 2007, the usual worst case)."""
    g = 54 if extended else 34
    fixed = 8 * n_bytes + (67 if extended else 47)
    if stuffing == "none":
        return fixed
    if stuffing == "worst":
        return fixed + (g + 8 * n_bytes - 1) // 4
    raise RigSettingError("stuffing", f"must be 'none' or 'worst', got {stuffing!r}")


def fd_frame_time(n_bytes: int, bitrate: float, data_bitrate: float,
                  stuffing: str = "worst") -> float:
    """Time [s] of a CAN FD frame (11-bit id, bit rate switching) with interframe space.

    Arbitration phase at ``bitrate``: SOF, id, RRS, IDE, FDF, res, BRS (17 bits, worst-case
    dynamic stuffing 4) and CRC delimiter, ACK, ACK delimiter, EOF, IFS (13 bits). Data phase at
    ``data_bitrate``: ESI, DLC, data, stuff count (4 + 1 fixed stuff), CRC (17 bits up to 16 bytes,
    21 above) with a fixed stuff bit every 4 bits, worst-case dynamic stuffing of ESI..data."""
    arb = 17 + 13 + (4 if stuffing == "worst" else 0)
    crc = 17 if n_bytes <= 16 else 21
    data = 1 + 4 + 8 * n_bytes + 5 + crc + math.ceil(crc / 4)
    if stuffing == "worst":
        data += (5 + 8 * n_bytes - 1) // 4
    return arb / bitrate + data / data_bitrate


def bus_load(rate: float = 1000.0, fd: bool = False, bitrate: float = 1e6,
             data_bitrate: float = 5e6, heartbeat_Hz: float = 10.0,
             stuffing: str = "worst", status_Hz: float = STATUS_HZ, block: bool = True
             ) -> dict[str, float]:
    """Bus load of the rig protocol at control ``rate`` [Hz]: fraction of bus time used, with the
    per-tick frames (setpoint + measurement), the rig's ``RIG_STATUS`` at ``status_Hz`` (an
    8-byte classic frame; an FD frame with bit-rate switching on the FD variant) and both
    heartbeats. On CAN FD the setpoints go in blocks of four (``block``: the bridge's default
    poll interval sends them so), else one frame each. Commands are rare and ignored; so is the
    burst after a PC stall (the same setpoints, sent later)."""
    if fd:
        sp = (fd_frame_time(64, bitrate, data_bitrate, stuffing) / SETPOINTS_PER_FRAME
              if block else fd_frame_time(16, bitrate, data_bitrate, stuffing))
        tick = sp + fd_frame_time(32, bitrate, data_bitrate, stuffing)
        frames = 2
        status = status_Hz * fd_frame_time(8, bitrate, data_bitrate, stuffing)
    else:
        tick = 4 * classic_frame_bits(8, stuffing=stuffing) / bitrate
        frames = 4
        status = status_Hz * classic_frame_bits(8, stuffing=stuffing) / bitrate
    hb = 2 * heartbeat_Hz * classic_frame_bits(4, stuffing=stuffing) / bitrate
    load = rate * tick + status + hb
    return {"rate_Hz": rate, "frames_per_tick": frames, "tick_time_s": tick,
            "status_load": status, "heartbeat_load": hb, "load": load}
