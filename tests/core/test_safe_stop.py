"""The valve side's safe stop (docs/safety.md, IEC 60204-1 stop categories): a
category 2 stop holds the rod where it was on the trusted position; without a trusted
position it is category 0, the valve at null. Offline, on the bench preset's plant."""

from __future__ import annotations

import math

import pytest

from elhs_core.assembly import make_plant
from elhs_core.errors import ParameterError
from elhs_core.flags import (
    FLAG_COMMAND_REFUSED,
    FLAG_COMMAND_TIMEOUT,
    FLAG_SAFE_COMMAND_ACTIVE,
    FLAG_SAFE_HOLD,
)
from elhs_core.params import preset
from elhs_core.valve_side import SAFE_COMMAND_V, ValveSide

P = preset("bench")
STOP = P.safe_stop


def valve(gain: float = STOP.hold_gain_v_m) -> ValveSide:
    return ValveSide(P.plant.rated_voltage_v, 0.005, 50, gain, STOP.hold_max_v)


def intruder_for(seconds: float, gain: float) -> tuple[float, list[float]]:
    """1 s of a P loop on a 10 mm/s ramp, then an intruder on ``command`` for
    ``seconds``: every step is the valve side's safe stop. (position when the stop
    began, the positions during it), m."""
    plant = make_plant(P)
    for k in range(1000):
        ref = 0.005 + 0.01 * k / 1000
        plant.step(max(-10.0, min(10.0, 400.0 * (ref - plant.measure().position_m))))
    x0 = plant.measure().position_m
    v = valve(gain)
    xs = []
    for _ in range(round(seconds * 1000)):
        y = plant.measure()
        v.published(y.seq, y.position_m)
        applied = v.safe_step(FLAG_COMMAND_REFUSED)
        assert applied.flags & FLAG_SAFE_COMMAND_ACTIVE
        assert bool(applied.flags & FLAG_SAFE_HOLD) == (gain > 0)
        plant.step(applied.voltage_v)
        xs.append(y.position_m)
    return x0, xs


def test_an_intruder_for_20_s_leaves_the_rod_within_half_a_millimetre() -> None:
    x0, xs = intruder_for(20.0, STOP.hold_gain_v_m)
    worst = max(abs(x - x0) for x in xs)
    print(f"category 2: the rod within {worst * 1e3:.3f} mm of {x0 * 1e3:.3f} mm for 20 s")
    assert worst < 0.5e-3
    # the valve at null instead (category 0): the null bias drives it into an end stop
    x0, xs = intruder_for(20.0, 0.0)
    print(f"category 0: the rod drifted from {x0 * 1e3:.3f} to {xs[-1] * 1e3:.3f} mm")
    assert xs[-1] < P.plant.stroke_min_m + 0.5e-3


def test_hold_command_clamped_and_held_from_where_the_stop_began() -> None:
    v = valve()
    v.published(0, 0.010)
    first = v.safe_step(FLAG_COMMAND_TIMEOUT)
    assert first.voltage_v == 0.0 and first.flags & FLAG_SAFE_HOLD  # at the hold point
    v.published(1, 0.011)  # 1 mm past it: pushed back, gain x error
    assert math.isclose(v.safe_step(0).voltage_v, -STOP.hold_gain_v_m * 0.001)
    v.published(2, 0.030)  # far past: the clamp
    assert v.safe_step(0).voltage_v == -STOP.hold_max_v
    # a command applied ends the stop; the next one holds where the rod is then
    v.published(3, 0.020)
    assert v.offer(1.0, 3, 0.0) and v.step(0.0).voltage_v == 1.0
    v.published(4, 0.021)
    assert v.safe_step(0).voltage_v == 0.0


def test_without_a_trusted_position_the_stop_is_category_0() -> None:
    v = valve()
    v.published(0, 0.010)
    v.safe_step(0)
    v.published(1, math.nan)  # the position is not trusted
    applied = v.safe_step(FLAG_COMMAND_REFUSED)
    assert applied.voltage_v == SAFE_COMMAND_V and not applied.flags & FLAG_SAFE_HOLD
    v.published(2, 0.012)  # trusted again: a new hold, where the rod is now
    assert v.safe_step(0).voltage_v == 0.0
    assert v.counters["hold_steps"] == 2


def test_hold_parameters_are_checked() -> None:
    with pytest.raises(ParameterError, match=r"safe_stop\.hold_gain_v_m"):
        ValveSide(10.0, 0.005, 50, -1.0, 2.0)
    with pytest.raises(ParameterError, match=r"safe_stop\.hold_max_v"):
        ValveSide(10.0, 0.005, 50, 400.0, 11.0)
