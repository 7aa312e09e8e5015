"""CAN codec of the rig bridge: DBC round trips (hypothesis), malformed frames, bus load."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rig_bridge.link import codec as C

disp = st.floats(-0.5, 0.5)
vel = st.floats(-5.0, 5.0)
force = st.floats(-4.0e6, 4.0e6)
load = st.floats(0.0, 6.0e7)


@settings(max_examples=200, deadline=None)
@given(seq=st.integers(0, 10**6), ux=disp, uy=disp, W=load, fd=st.booleans())
def test_setpoint_round_trip(seq, ux, uy, W, fd):
    codec = C.get_codec(fd)
    frames = C.encode_setpoint(seq, ux, uy, W, fd=fd)
    assert len(frames) == 1
    f = frames[0]
    assert f.is_fd == fd and len(f.data) == (16 if fd else 8)
    name, v = C.decode(f.arbitration_id, f.data, fd=fd)
    assert name == ("SETPOINT_FD" if fd else "SETPOINT")
    assert v["seq"] == seq % codec.seq_modulo
    fid = f.arbitration_id
    for k, x in (("ux", ux), ("uy", uy), ("W", W)):
        assert abs(v[k] - x) <= codec.resolution(fid, k) / 2 * 1.0001 + 1e-12


@settings(max_examples=200, deadline=None)
@given(seq=st.integers(0, 10**6), ux=disp, uy=disp, vx=vel, vy=vel, W=load, Fx=force, Fy=force,
       temp=st.floats(-40.0, 300.0), status=st.integers(0, 15), fd=st.booleans())
def test_measurement_round_trip(seq, ux, uy, vx, vy, W, Fx, Fy, temp, status, fd):
    codec = C.get_codec(fd)
    m = {"ux": ux, "uy": uy, "vx": vx, "vy": vy, "W": W, "Fx": Fx, "Fy": Fy,
         "temperature": temp, "status": status}
    frames = C.encode_measurement(seq, m, fd=fd)
    assert len(frames) == (1 if fd else 3)
    got: dict[str, float] = {}
    res: dict[str, float] = {}
    for f in frames:
        _, v = C.decode(f.arbitration_id, f.data, fd=fd)
        assert v["seq"] == seq % codec.seq_modulo  # a sequence counter in every frame
        for k in v:
            if k != "seq":
                got[k] = v[k]
                res[k] = codec.resolution(f.arbitration_id, k)
    for k, x in m.items():
        assert abs(got[k] - x) <= res[k] / 2 * 1.0001 + 1e-9, k


def test_out_of_range_saturates_not_raises():
    f = C.encode_setpoint(1, 10.0, -10.0, 1e12)[0]
    _, v = C.decode(f.arbitration_id, f.data)
    assert v["ux"] == pytest.approx(0.524287) and v["uy"] == pytest.approx(-0.524288)
    f = C.encode_setpoint(1, math.nan, 0.0, 1e6)[0]
    assert C.decode(f.arbitration_id, f.data)[1]["ux"] == 0.0


def test_malformed_frames():
    with pytest.raises(C.MalformedFrame, match="unknown arbitration id"):
        C.decode(0x555, bytes(8))
    with pytest.raises(C.MalformedFrame, match="length 3"):
        C.decode(C.MEAS_FORCE_ID, bytes(3))
    with pytest.raises(C.MalformedFrame):
        C.decode(C.MEAS_FD_ID, bytes(8), fd=True)


def test_dbc_files_load_with_cantools():
    import cantools

    for path, fd in ((C.DBC_CLASSIC, False), (C.DBC_FD, True)):
        db = cantools.database.load_file(str(path))
        for m in db.messages:
            assert any(s.name == "seq" for s in m.signals), m.name
            if m.name.endswith("_FD"):
                assert m.is_fd and fd


def test_classic_bus_load_within_60_percent_at_1kHz():
    worst = C.bus_load(1000.0, fd=False, bitrate=1e6, stuffing="worst")
    nominal = C.bus_load(1000.0, fd=False, bitrate=1e6, stuffing="none")
    # 4 frames of 8 bytes per tick: 135 bits each with worst-case stuffing, 111 without
    assert C.classic_frame_bits(8, stuffing="worst") == 135
    assert C.classic_frame_bits(8, stuffing="none") == 111
    # the per-tick frames + 4-byte heartbeats, without the rig's stream status
    bare = C.bus_load(1000.0, fd=False, bitrate=1e6, stuffing="worst", status_Hz=0.0)
    assert bare["load"] == pytest.approx(4 * 135e-3 + 2 * 10 * 95e-6)
    # + RIG_STATUS (8 bytes) every 5 ms: the flow control of the setpoint stream
    assert worst["status_load"] == pytest.approx(200 * 135e-6)
    assert worst["load"] == pytest.approx(4 * 135e-3 + 200 * 135e-6 + 2 * 10 * 95e-6)
    assert worst["load"] < 0.60
    assert nominal["load"] < worst["load"]
    assert C.bus_load(2000.0)["load"] > 1.0  # classic CAN cannot carry 2 kHz: use CAN FD
    fd = C.bus_load(1000.0, fd=True, bitrate=1e6, data_bitrate=5e6)
    assert fd["load"] < 0.25
    assert C.bus_load(5000.0, fd=True, data_bitrate=5e6)["load"] < 1.0


@settings(max_examples=150, deadline=None)
@given(seq=st.integers(0, 10**6), ux=disp, uy=disp, vx=vel, Fx=force, W=load, fd=st.booleans())
def test_fast_codec_matches_cantools(seq, ux, uy, vx, Fx, W, fd):
    """The fast int-packing path gives the same bytes and values as cantools' own codec."""
    codec = C.get_codec(fd)
    m = {"ux": ux, "uy": uy, "vx": vx, "vy": -vx, "W": W, "Fx": Fx, "Fy": -Fx,
         "temperature": 25.0, "status": 5}
    for f in codec.encode_measurement(seq, m) + codec.encode_setpoint(seq, ux, uy, W):
        msg = codec.by_id[f.arbitration_id]
        ref_vals = msg.decode(f.data, decode_choices=False)
        assert codec._enc_cantools(f.arbitration_id, ref_vals).data == f.data
        ours = codec.decode(f.arbitration_id, f.data)[1]
        assert ours.keys() == ref_vals.keys()
        for k, v in ref_vals.items():
            assert math.isclose(ours[k], v, rel_tol=1e-12, abs_tol=1e-12), k


@settings(max_examples=150, deadline=None)
@given(v=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**12, 10**12)),
       fd=st.booleans())
def test_unrolled_fast_codec_is_the_loop(v, fd):
    """The fast path's generated encoder and decoder per frame give what the loop over the
    signals gives, for any value (NaN, inf, out of range, ints, numpy floats)."""
    codec = C.get_codec(fd)
    for fid, sig in codec._fast.items():
        for vals in ({s[0]: v for s in sig}, {s[0]: np.float64(v) for s in sig}
                     if isinstance(v, float) else {}):
            data = codec._enc(fid, vals).data
            assert data == codec._enc_loop(fid, vals), hex(fid)
            word = int.from_bytes(data, "little")
            out = {}
            for name, start, length, scale, offset, signed, _lo, _hi, mask in sig:
                raw = (word >> start) & mask
                if signed and raw >> (length - 1):
                    raw -= 1 << length
                out[name] = raw * scale + offset if (scale != 1.0 or offset != 0.0) else raw
            got = codec.decode(fid, data)[1]
            assert list(got.items()) == list(out.items())
            assert [type(x) for x in got.values()] == [type(x) for x in out.values()]


def test_udp_multicast_refused_in_default_namespace(monkeypatch):
    from rig_bridge.errors import BusError
    from rig_bridge.link.transport import in_default_netns, open_bus

    if not in_default_netns():
        pytest.skip("not running in the default network namespace")
    monkeypatch.delenv("VFS_ALLOW_MULTICAST", raising=False)
    with pytest.raises(BusError, match="private network namespace"):
        open_bus("udp_multicast", "239.74.0.9")
