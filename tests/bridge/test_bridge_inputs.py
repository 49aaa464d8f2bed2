"""The bridge's sensor inputs as guarded as the topics (docs/safety.md): the
sequence window on SampleSeq, replays, a DAQ restart, the plausibility rules, and the
watchdogs on the frames' arrival time. Logic only: every time is given, nothing waits."""

from __future__ import annotations

import time
from typing import Any

import can
import pytest
from bridge_samples import make_core, sensor_frames

from elhs_core.flags import FLAG_P1_INVALID, FLAG_POSITION_INVALID
from elhs_daq_bridge.bridge_core import ARMED, FAULT, BridgeCore, Frame
from elhs_daq_bridge.bridge_node import _arrival

DT = 1e-3


def feed(core: BridgeCore, frames: list[Frame], now: float) -> list[Any]:
    out: list[Any] = []
    for f in frames:
        out += core.on_frame(f.frame_id, f.data, now)
    return out


def armed_core(**changes: Any) -> tuple[BridgeCore, int]:
    """A core armed and commanded on samples 0..9 (1 ms apart); the next sample's seq."""
    core = make_core(**changes)
    for k in range(10):
        t = k * DT
        for s in feed(core, sensor_frames(core, k), t):
            if core.state != ARMED:
                assert core.arm(t)[0], core.events
            core.on_command(0.5, s.seq, t, True)
    assert core.state == ARMED
    return core, 10


def test_one_frame_far_ahead_is_refused_and_stalls_nothing() -> None:
    """The fault campaign's frame: valid CRC and counter, SampleSeq = current + 3000.
    It is refused and counted; every real sample after it is published at once."""
    core, k = armed_core()
    published = []
    for i in range(50):
        t = (k + i) * DT
        frames = sensor_frames(core, k + i)
        if i == 5:  # the attack: a sample 3000 ahead, right after a real one
            frames += sensor_frames(core, k + i + 3000, x=0.020)
        for s in feed(core, frames, t):
            published.append(s)
            core.on_command(0.5, s.seq, t, True)
        assert not core.tick(t + DT / 2), core.faults
    assert [s.daq_seq for s in published] == list(range(k, k + 50))
    assert all(abs(s.position_m - 0.005) < 1e-4 for s in published)  # never the 20 mm
    assert all(s.flags == 0 for s in published)  # both frames of every sample used
    assert core.counters["seq_jump_frames"] == 2 and core.state == ARMED


@pytest.mark.parametrize("resigned", [False, True])
def test_replays_are_refused_by_the_window(resigned: bool) -> None:
    """Frames of 4 s ago, verbatim (their own counter and CRC) or re-signed (a new
    counter and CRC): never published, counted; the stream goes on."""
    core = make_core()
    old = {}
    for k in range(4100):
        frames = sensor_frames(core, k, x=0.015 if k < 100 else 0.005)
        if k < 100:
            old[k] = frames
        feed(core, frames, k * DT)
    for k in range(5):  # back to back, as fast as the attacker can
        replay = sensor_frames(core, k, x=0.015) if resigned else old[k]
        assert feed(core, replay, (4099 + k / 5) * DT) == []
    if resigned:
        assert core.counters["old_sample_frames"] == 10
    else:  # the alive counter may refuse a verbatim frame first
        refused = core.counters["old_sample_frames"] + core.checker.counters["counter_jump"]
        assert refused >= 10 - core.checker.counters["repeated_counter"]
    after = []
    for k in range(4100, 4104):
        after += feed(core, sensor_frames(core, k), (k + 1) * DT)
    assert all(abs(s.position_m - 0.015) > 1e-3 for s in after)
    # a verbatim replay moved the alive counter's reference: the next frame of each id
    # may be refused once, then the stream is whole
    assert [s.daq_seq for s in after][-2:] == [4102, 4103]
    assert after[-1].flags == 0 and abs(after[-1].position_m - 0.005) < 1e-4


def test_a_frame_behind_the_last_sample_is_refused() -> None:
    core = make_core()
    for k in range(20):
        feed(core, sensor_frames(core, k), k * DT)
    assert feed(core, sensor_frames(core, 15, x=0.012), 20 * DT) == []
    assert core.counters["old_sample_frames"] == 2  # both frames of sample 15
    assert [s.daq_seq for s in feed(core, sensor_frames(core, 20), 21 * DT)] == [20]


def test_a_small_gap_is_in_the_window_and_a_repeat_is_not_a_refusal() -> None:
    core = make_core(sensor_seq_window=3)
    for k in range(10):
        feed(core, sensor_frames(core, k), k * DT)
    assert [s.daq_seq for s in feed(core, sensor_frames(core, 12), 10 * DT)] == [12]  # +3
    assert feed(core, sensor_frames(core, 12), 11 * DT) == []  # the DAQ sends it again
    assert core.counters["repeated_sample_frames"] == 2
    assert core.counters["old_sample_frames"] == core.counters["seq_jump_frames"] == 0
    # +4 right after: beyond the window (what more time would explain is lost samples,
    # test_samples_lost_in_a_queue_are_skipped_not_a_blackout)
    assert feed(core, sensor_frames(core, 16), 11 * DT) == []
    assert core.counters["seq_jump_frames"] == 2


def test_a_daq_restart_resynchronises_after_a_few_samples_and_is_logged() -> None:
    core = make_core(sensor_resync_samples=5)
    for k in range(5000, 5100):
        feed(core, sensor_frames(core, k), (k - 5000) * DT)
    out = []
    for k in range(12):  # the DAQ restarted: its samples count from 0 again
        out += feed(core, sensor_frames(core, k), (100 + k) * DT)
    # while the old stream is fresh (the 5 ms sensor timeout from its last frame at
    # 99 ms) nothing starts a resync; from 104 ms, 5 samples in sequence are adopted
    assert [s.daq_seq for s in out] == [8, 9, 10, 11]
    assert core.counters["seq_resyncs"] == 1
    assert any("resynchronised" in e and "SampleSeq 8" in e for e in core.notices), core.notices


def test_the_sequence_wraps_at_16_bits() -> None:
    core = make_core()
    out = []
    for i, k in enumerate(range(65530, 65546)):
        out += feed(core, sensor_frames(core, k % 65536), i * DT)
    assert [s.daq_seq for s in out] == [k % 65536 for k in range(65530, 65546)]
    assert core.counters["seq_jump_frames"] == core.counters["old_sample_frames"] == 0


def test_refused_frames_do_not_keep_the_sensor_watchdog_fed() -> None:
    """Armed, the real DAQ silent, only frames beyond the window on the bus: a silent
    sensor, faulted at its timeout, with the safe frame."""
    core, k = armed_core(sensor_timeout_s=0.005, command_timeout_s=0.1)
    last = (k - 1) * DT
    tripped = None
    for i in range(20):
        t = last + (i + 1) * DT
        if core.tick(t) and tripped is None:  # the node ticks before each frame
            tripped = t
        feed(core, sensor_frames(core, k + 1000 + 2 * i), t)  # never two in sequence
    assert core.state == FAULT and tripped is not None
    assert any("sensor watchdog" in f for f in core.faults), core.faults
    assert tripped - last <= 0.005 + DT + 1e-9


def test_the_sensor_watchdog_counts_from_the_arrival_not_the_processing() -> None:
    """Frames that arrived 1 ms apart but are processed 9 ms after the last one (a
    backlog): the watchdog at that time sees them as 9 ms old, not fresh."""
    core, k = armed_core(sensor_timeout_s=0.005, command_timeout_s=0.1)
    t_last_arrival = (k + 6) * DT
    for i in range(7):
        feed(core, sensor_frames(core, k + i), (k + i) * DT)  # arrival times
    assert core.tick(t_last_arrival + 0.009), "a 9 ms old sample passed as fresh"
    assert core.state == FAULT


def test_arrival_is_the_receive_timestamp_on_the_monotonic_clock() -> None:
    now = time.monotonic()
    wall = time.time()
    msg = can.Message(timestamp=wall - 0.040, arbitration_id=1, data=b"")
    assert _arrival(msg, now) == pytest.approx(now - 0.040, abs=0.002)
    assert _arrival(can.Message(timestamp=0.0), now) == now  # no timestamp
    future = can.Message(timestamp=wall + 1.0)
    assert _arrival(future, now) == now  # never later than now


def test_after_a_silence_the_next_sample_ahead_is_taken_at_once() -> None:
    """The DAQ counted on while 24 of its samples were lost: its next one is taken (the
    sensor watchdog has faulted meanwhile if armed), logged as a resume."""
    core = make_core(sensor_timeout_s=0.005)
    for k in range(10):
        feed(core, sensor_frames(core, k), k * DT)
    out = feed(core, sensor_frames(core, 34), 34 * DT)
    out += feed(core, sensor_frames(core, 35), 35 * DT)
    assert [s.daq_seq for s in out] == [34, 35] and out[0].flags == 0
    assert core.counters["seq_resyncs"] == 1 and core.counters["seq_jump_frames"] == 0
    assert any("resumed at SampleSeq 34" in e for e in core.notices), core.notices


def test_samples_lost_in_a_queue_are_skipped_not_a_blackout() -> None:
    """The receive queue overflowed while the bridge's process stalled: 150 samples
    never came, then the DAQ's frames go on. The jump is what their arrival time
    explains (150 ms after the last frame): taken at once, counted and logged. (Refused,
    it refused every frame after it too, until the sensor watchdog's silence let the
    stream resume: a whole sensor timeout of samples lost to one stall.) The same jump
    1 ms after a frame, a forged future SampleSeq, is still refused
    (test_one_frame_far_ahead_is_refused_and_stalls_nothing)."""
    core, k = armed_core(sensor_timeout_s=1.0)
    run_samples(core, k, lambda seq: sensor_frames(core, seq), 5)
    k += 5 + 150
    out = []
    for i in range(10):
        out += feed(core, sensor_frames(core, k + i), (k + i) * DT)
    assert [s.daq_seq for s in out] == list(range(k, k + 10))
    assert core.counters["lost_samples"] == 150 and core.counters["seq_jump_frames"] == 0
    assert any("sensor samples lost: 150" in e for e in core.notices), core.notices


def run_samples(core: BridgeCore, k: int, frames_of: Any, n: int) -> list[Any]:
    """Samples k..k+n-1 of ``frames_of(seq)``, each answered with 0.5 V; the published."""
    published = []
    for i in range(n):
        t = (k + i) * DT
        for s in feed(core, frames_of(k + i), t):
            published.append(s)
            core.on_command(0.5, s.seq, t, True)
        core.tick(t + DT / 2)
    return published


def test_a_3_mm_jump_and_an_over_supply_pressure_are_flagged_not_used() -> None:
    """The fault campaign's frames with a valid CRC, counter and SampleSeq: a position
    3 mm off for one sample (the rod at rest cannot move that far in 1 ms) and P1 at
    18 MPa (above the 16 MPa supply + 1.5 MPa). Each is published with its invalid bit
    (the controller answers it with the safe command), counted by rule, and alone
    latches nothing."""
    core, k = armed_core()

    def frames(seq: int) -> list[Frame]:
        if seq == k + 5:
            return sensor_frames(core, seq, x=0.008)
        if seq == k + 10:
            return sensor_frames(core, seq, p1=18e6)
        return sensor_frames(core, seq)

    published = run_samples(core, k, frames, 20)
    flags = {s.daq_seq: s.flags for s in published}
    assert flags[k + 5] == FLAG_POSITION_INVALID
    assert flags[k + 10] == FLAG_P1_INVALID
    assert all(f == 0 for q, f in flags.items() if q not in (k + 5, k + 10)), flags
    c = core.counters
    assert (c["implausible_samples"], c["implausible_rate"], c["implausible_range"]) == (2, 1, 1)
    assert core.state == ARMED and not core.faults


def test_implausible_samples_in_a_row_latch_a_fault() -> None:
    core, k = armed_core(implausible_samples_max=10)
    published = run_samples(core, k, lambda q: sensor_frames(core, q, p1=19e6), 9)
    assert all(s.flags & FLAG_P1_INVALID for s in published)
    assert core.state == ARMED  # nine in a row: not yet
    run_samples(core, k + 9, lambda q: sensor_frames(core, q, p1=19e6), 1)
    assert core.state == FAULT
    assert core.faults == ["implausible sensor samples: 10 in a row (flags 0x2)"], core.faults
    # a plausible sample in between starts the count again
    core, k = armed_core(implausible_samples_max=3)
    bad = {k, k + 1, k + 3, k + 4}
    run_samples(core, k, lambda q: sensor_frames(core, q, p1=19e6 if q in bad else 8e6), 6)
    assert core.state == ARMED and not core.faults
