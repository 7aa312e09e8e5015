"""rig_bridge.clock: the real clock is wall time; the virtual clock moves only when every member
waits, at once to the earliest deadline, frames arrive when they are sent, timers fire at their
simulated time, loops attached to it run inline at their due times."""

from __future__ import annotations

import threading
import time
import uuid

import can
import pytest

from rig_bridge.clock import REAL_CLOCK, RealClock, VirtualClock, clock_of


def _buses(n: int = 2) -> list[can.BusABC]:
    chan = f"vfs-clock-{uuid.uuid4().hex[:8]}"
    return [can.Bus(interface="virtual", channel=chan) for _ in range(n)]


def test_the_real_clock_is_wall_time():
    assert clock_of(None) is REAL_CLOCK and isinstance(REAL_CLOCK, RealClock)
    c = RealClock()
    t0 = c.now()
    c.sleep_until(t0 + 0.02)
    assert c.now() - t0 >= 0.02 and c.real_time and c.name == "real"
    fired = threading.Event()
    c.call_later(0.01, fired.set)
    assert fired.wait(2.0)


def test_virtual_time_moves_to_the_earliest_deadline_of_all_members():
    clock = VirtualClock(start=100.0)
    seen: list[tuple[float, str]] = []

    def member(name: str, times: list[float]) -> None:
        try:
            for t in times:
                clock.sleep_until(100.0 + t)
                seen.append((clock.now() - 100.0, name))
        finally:
            clock.leave()

    threads = [threading.Thread(target=member, args=("a", [1.0, 5.0, 7.0])),
               threading.Thread(target=member, args=("b", [2.0, 3.0, 600.0]))]
    for _ in threads:
        clock.join()  # before the thread starts: the clock waits for it from now on
    t_real = time.perf_counter()
    for th in threads:
        th.start()
    for th in threads:
        th.join(10)
    assert time.perf_counter() - t_real < 5.0  # 600 simulated seconds, no real wait
    assert seen == [(1.0, "a"), (2.0, "b"), (3.0, "b"), (5.0, "a"), (7.0, "a"), (600.0, "b")]
    assert clock.elapsed == 600.0 and not clock.real_time and clock.name == "virtual"


def test_a_frame_arrives_when_it_is_sent_and_timers_fire_in_simulated_time():
    clock = VirtualClock(start=0.0)
    a, b = _buses()
    got: dict = {}
    fired: list[float] = []

    def receiver() -> None:
        try:
            msg = clock.recv(b, 10.0)
            got["t"], got["id"] = clock.now(), msg.arbitration_id if msg else None
            got["none"] = clock.recv(b, 0.5)  # nothing more: back after 0.5 s of its time
            got["t2"] = clock.now()
        finally:
            clock.leave()

    clock.join()  # the receiver
    clock.join()  # this thread
    th = threading.Thread(target=receiver)
    th.start()
    try:
        clock.call_later(0.25, lambda: fired.append(clock.now()))
        clock.sleep_until(1.5)
        a.send(can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=False))
        assert clock.receive_time(None, clock.now()) == clock.now()  # type: ignore[arg-type]
        clock.sleep_until(3.0)
    finally:
        clock.leave()
    th.join(10)
    a.shutdown()
    b.shutdown()
    assert got == {"t": 1.5, "id": 0x123, "none": None, "t2": 2.0}
    assert fired == [0.25]


def test_an_attached_loop_runs_inline_at_its_due_times():
    clock = VirtualClock(start=0.0)
    bus, other = _buses()

    class Loop:
        def __init__(self) -> None:
            self.bus = bus
            self.wake = 0.1
            self.polls: list[tuple[float, int]] = []
            self.done = False

        def poll(self, now: float) -> bool:
            n = 0
            while clock.recv(self.bus, 0.0) is not None:
                n += 1
            self.polls.append((round(now, 9), n))
            self.wake = now + 0.1
            return now < 0.5

        def wake_at(self) -> float:
            return self.wake

        def ended(self) -> None:
            self.done = True

    loop = Loop()
    clock.attach(loop)  # type: ignore[arg-type]
    clock.join()
    try:
        clock.sleep_until(0.15)
        other.send(can.Message(arbitration_id=1, data=b"", is_extended_id=False))
        clock.sleep_until(1.0)  # the frame first, at 0.15; then the loop's own times
    finally:
        clock.leave()
    bus.shutdown()
    other.shutdown()
    assert loop.polls == [(0.1, 0), (0.15, 1), (0.25, 0), (0.35, 0), (0.45, 0), (0.55, 0)]
    assert loop.done and clock.now() == 1.0


def test_a_thread_that_did_not_join_is_refused():
    clock = VirtualClock()
    with pytest.raises(RuntimeError, match="not joined"):
        clock.sleep_until(clock.now() + 1.0)
