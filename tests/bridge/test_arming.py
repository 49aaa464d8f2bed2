"""The bridge's pre-arm checks: each failed check refuses the arm with its typed reason
and its value (docs/bridge.md). Logic only: every time is given."""

from __future__ import annotations

from typing import Any

import pytest
from bridge_samples import make_core, sensor_frames

from elhs_daq_bridge.arming import ArmRefusal, Refusal
from elhs_daq_bridge.bridge_core import ARMED, BridgeCore, BusState

DT = 1e-3


def fed(core: BridgeCore, samples: int = 5, **frame: Any) -> float:
    """Feed ``samples`` complete samples 1 ms apart; the time of the last."""
    t = 0.0
    for k in range(samples):
        t = k * DT
        for f in sensor_frames(core, k, **frame):
            core.on_frame(f.frame_id, f.data, t)
    return t


def refused(core: BridgeCore, now: float) -> Refusal:
    ok, why, frames = core.arm(now)
    assert not ok and not frames and core.state != ARMED
    assert core.last_refusal is not None and Refusal.parse(why) == core.last_refusal
    return core.last_refusal


def test_every_check_passing_arms() -> None:
    core = make_core()
    t = fed(core)
    ok, why, _ = core.arm(t)
    assert ok and core.state == ARMED and core.last_refusal is None, why


def test_a_stale_sensor_is_refused_with_its_age() -> None:
    core = make_core(sensor_timeout_s=0.005)
    t = fed(core)
    r = refused(core, t + 0.012)
    assert r.reason is ArmRefusal.SENSOR_STALE and r.reason.transient
    assert "12.0 ms old" in r.detail


def test_no_frame_at_all_is_a_stale_sensor_never_received() -> None:
    r = refused(make_core(), 1.0)
    assert r.reason is ArmRefusal.SENSOR_STALE and "never received" in r.detail


@pytest.mark.parametrize(("x_m", "shown"), [(0.0230, "23.00 mm"), (-0.0030, "-3.00 mm")])
def test_the_position_outside_the_soft_stroke_is_refused(x_m: float, shown: str) -> None:
    core = make_core(soft_stroke_min_m=-0.0015, soft_stroke_max_m=0.0215)
    t = fed(core, x=x_m)
    r = refused(core, t)
    assert r.reason is ArmRefusal.POSITION and not r.reason.transient
    assert shown in r.detail and "[-1.5, 21.5] mm" in r.detail, r.detail


def test_over_pressure_is_refused_with_the_pressure() -> None:
    core = make_core(over_pressure_pa=15e6)
    t = fed(core, p=16.5e6)  # plausible (below the 16 MPa supply + 1.5 MPa), above the trip
    r = refused(core, t)
    assert r.reason is ArmRefusal.PRESSURE and "P1 = 16.50 MPa" in r.detail, r.detail


def test_an_implausible_pressure_is_refused_as_an_invalid_sample() -> None:
    core = make_core()
    t = fed(core, p=18e6)  # above the supply + margin: a sensor fault, not a pressure
    r = refused(core, t)
    assert r.reason is ArmRefusal.SAMPLE_INVALID and "flags 0x6" in r.detail, r.detail


def test_a_latched_estop_is_refused_until_released() -> None:
    core = make_core()
    t = fed(core)
    core.estop(True)
    assert refused(core, t).reason is ArmRefusal.ESTOP
    core.estop(False)
    assert core.arm(t)[0]


def test_a_bus_off_is_refused() -> None:
    core = make_core()
    t = fed(core)
    core.bus_error(BusState.BUS_OFF)
    assert refused(core, t).reason is ArmRefusal.BUS


def test_the_answer_round_trips_and_foreign_text_is_no_refusal() -> None:
    r = Refusal(ArmRefusal.POSITION, "position 23.00 mm outside")
    assert Refusal.parse(r.message()) == r
    assert Refusal.parse("armed") is None
    assert Refusal.parse("something: else") is None
    assert {a for a in ArmRefusal if a.transient} == {
        ArmRefusal.SENSOR_STALE,
        ArmRefusal.NO_SAMPLE,
    }
