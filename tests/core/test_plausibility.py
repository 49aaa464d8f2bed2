"""Measurement plausibility (StateChecker), docs/safety.md: non-finite, range, rate."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

import pytest

from elhs_core.errors import ParameterError
from elhs_core.plausibility import (
    FLAG_P1_INVALID,
    FLAG_P2_INVALID,
    FLAG_POSITION_INVALID,
    FLAG_SENSOR_FAULT,
    FLAG_SUPPLY_INVALID,
    StateChecker,
)

DT_S = 1e-3


@dataclass(frozen=True)
class Limits:
    """Stand-in for elhs_core.params.LimitsParams (same field names)."""

    position_min_m: float = -0.01
    position_max_m: float = 0.03
    pressure_max_pa: float = 25e6
    velocity_max_m_s: float = 1.0  # 1 mm per sample at 1 kHz
    glitch_tolerance_m: float = 0.5e-3
    # the bounds of docs/safety.md off unless a test sets them (Limits(...) below)
    acceleration_max_m_s2: float = 1e12
    supply_margin_pa: float = 1.5e6
    pressure_rate_max_pa_s: float = 1e15


P = 5e6  # a plausible pressure, Pa


def make() -> StateChecker:
    return StateChecker(Limits(), DT_S)


def test_flag_values() -> None:
    assert (FLAG_POSITION_INVALID, FLAG_P1_INVALID, FLAG_P2_INVALID) == (1, 2, 4)
    assert (FLAG_SUPPLY_INVALID, FLAG_SENSOR_FAULT) == (8, 32)


def test_constructor_refuses_bad_dt() -> None:
    for dt in (0.0, -1e-3, math.nan, math.inf):
        with pytest.raises(ParameterError):
            StateChecker(Limits(), dt)


def test_plausible_sample() -> None:
    c = make()
    assert c.check(0, 0.0, P, P) == 0
    assert c.check(1, 0.001, 0.0, 25e6, supply_pa=21e6) == 0  # range ends included
    assert c.counters == {"range": 0, "rate": 0, "non_finite": 0}


@pytest.mark.parametrize(
    ("args", "flags"),
    [
        ((math.nan, P, P, math.nan), FLAG_POSITION_INVALID),
        ((0.0, math.inf, P, math.nan), FLAG_P1_INVALID),
        ((0.0, P, -math.inf, math.nan), FLAG_P2_INVALID),
        ((0.0, P, P, math.inf), FLAG_SUPPLY_INVALID),
        ((math.nan, math.nan, math.nan, -math.inf), 15),
    ],
)
def test_non_finite(args: tuple[float, float, float, float], flags: int) -> None:
    c = make()
    assert c.check(0, *args) == flags
    assert c.counters == {"range": 0, "rate": 0, "non_finite": bin(flags).count("1")}


def test_supply_nan_is_not_measured() -> None:
    c = make()
    assert c.check(0, 0.0, P, P, math.nan) == 0
    assert c.check(1, 0.0, P, P) == 0


@pytest.mark.parametrize(
    ("args", "flags"),
    [
        ((-0.0101, P, P, math.nan), FLAG_POSITION_INVALID),
        ((0.0301, P, P, math.nan), FLAG_POSITION_INVALID),
        ((0.0, -1.0, P, math.nan), FLAG_P1_INVALID),
        ((0.0, P, 25e6 + 1, math.nan), FLAG_P2_INVALID),
        ((0.0, P, P, -1.0), FLAG_SUPPLY_INVALID),
        ((0.0, P, P, 26e6), FLAG_SUPPLY_INVALID),
    ],
)
def test_range(args: tuple[float, float, float, float], flags: int) -> None:
    c = make()
    assert c.check(0, *args) == flags
    assert c.counters == {"range": 1, "rate": 0, "non_finite": 0}


def test_rate_glitch_and_recovery() -> None:
    c = make()
    assert c.check(0, 0.0, P, P) == 0
    # allowed per sample: 1 m/s * 1 ms + 0.5 mm = 1.5 mm
    assert c.check(1, 0.0014, P, P) == 0
    assert c.check(2, 0.0014 + 0.0016, P, P) == FLAG_POSITION_INVALID  # a glitch
    assert c.counters == {"range": 0, "rate": 1, "non_finite": 0}
    # The reference stayed at seq 1 (0.0014 m): seq 3 may be 2 ms * 1 m/s + 0.5 mm away.
    assert c.check(3, 0.0014 + 0.0024, P, P) == 0
    assert c.check(4, 0.0038 + 0.0016, P, P) == FLAG_POSITION_INVALID


def test_rate_stream_recovers_after_long_invalid_stretch() -> None:
    """A real fast move the checker first refuses is accepted again once the allowed
    step has grown with the elapsed samples."""
    c = make()
    assert c.check(0, 0.0, P, P) == 0
    assert c.check(1, 0.02, P, P) == FLAG_POSITION_INVALID  # 20 mm in 1 ms
    flagged = 1
    for k in range(2, 100):
        if c.check(k, 0.02, P, P) == 0:
            break
        flagged += 1
    # 20 mm - 0.5 mm at 1 mm per sample: plausible from seq 20 on.
    assert k == 20
    assert flagged == 19
    assert c.check(k + 1, 0.02, P, P) == 0


def test_rate_uses_last_plausible_position_not_pressure_faults() -> None:
    c = make()
    assert c.check(0, 0.0, P, P) == 0
    assert c.check(1, 0.001, math.nan, P) == FLAG_P1_INVALID  # position plausible: new ref
    assert c.check(2, 0.0024, P, P) == 0  # 1.4 mm from seq 1, 2.4 mm from seq 0


def test_out_of_range_position_does_not_become_reference() -> None:
    c = make()
    assert c.check(0, 0.0, P, P) == 0
    assert c.check(1, 0.5, P, P) == FLAG_POSITION_INVALID
    assert c.check(2, 0.0005, P, P) == 0
    assert c.counters == {"range": 1, "rate": 0, "non_finite": 0}


def test_non_increasing_seq_skips_rate_check() -> None:
    c = make()
    assert c.check(10, 0.0, P, P) == 0
    assert c.check(10, 0.02, P, P) == 0  # same seq: no rate check
    assert c.check(0, 0.0, P, P) == 0  # restarted stream: no rate check, new reference
    assert c.check(1, 0.0012, P, P) == 0
    assert c.check(2, 0.0030, P, P) == FLAG_POSITION_INVALID
    assert c.counters["rate"] == 1


def test_reset_and_bad_seq() -> None:
    c = make()
    c.check(0, 0.0, P, P)
    c.reset()
    assert c.check(1, 0.02, P, P) == 0  # no reference after reset
    assert c.check(math.nan, -0.005, P, P) == 0  # type: ignore[arg-type]
    assert c.check(2, 0.0, P, P) == FLAG_POSITION_INVALID  # ref is still seq 1 at 20 mm


def test_fuzz_never_raises() -> None:
    rng = random.Random(11)
    specials = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, 10**400]
    c = make()
    for _ in range(5000):
        vals = [
            rng.choice(specials) if rng.random() < 0.2 else rng.uniform(-0.02, 0.04)
            for _ in range(2)
        ] + [
            rng.choice(specials) if rng.random() < 0.2 else rng.uniform(-1e6, 30e6)
            for _ in range(2)
        ]
        seq = rng.choice([rng.randint(0, 1000), 2**70, -(2**70), 0])
        flags = c.check(seq, vals[0], vals[2], vals[3], vals[1])
        assert 0 <= flags <= 15
        if isinstance(vals[0], float) and not math.isfinite(vals[0]):
            assert flags & FLAG_POSITION_INVALID


def test_a_rod_at_rest_cannot_be_3_mm_away_one_sample_later() -> None:
    """The fault campaign's +3 mm jump: within the speed bound of this rod (5 m/s), not
    within its acceleration bound (2000 m/s^2: 1 mm in 1 ms from rest, + 0.5 mm)."""
    c = StateChecker(Limits(velocity_max_m_s=5.0, acceleration_max_m_s2=2000.0), DT_S)
    for k in range(5):
        assert c.check(k, 0.005, P, P) == 0
    assert c.check(5, 0.008, P, P) == FLAG_POSITION_INVALID
    assert c.counters["rate"] == 1
    assert c.check(6, 0.005, P, P) == 0  # the stream goes on from the last good sample
    assert c.check(7, 0.005 + 0.0014, P, P) == 0  # 1.4 mm < 1.5 mm: a real hard start


def test_acceleration_bound_follows_a_moving_rod_and_its_stop() -> None:
    c = StateChecker(Limits(velocity_max_m_s=5.0, acceleration_max_m_s2=2000.0), DT_S)
    x = 0.0
    for k in range(20):  # 1 m/s: 1 mm per sample, predicted from the last speed
        assert c.check(k, x, P, P) == 0, k
        x += 0.001
    # an end stop: the rod stops dead, whatever its speed (any deceleration is physical)
    assert c.check(20, x - 0.001, P, P) == 0
    assert c.check(21, x - 0.001, P, P) == 0
    # and a gap in the samples: the bound grows with the time since the reference
    assert c.check(24, x - 0.001 + 0.0045, P, P) == 0  # 0.5 * 2000 * (3 ms)^2 = 9 mm
    assert c.counters["rate"] == 0


def test_a_pressure_above_the_supply_plus_margin_is_refused() -> None:
    c = StateChecker(Limits(), DT_S, supply_pa=16e6)
    assert c.pressure_high_pa == 17.5e6
    assert c.check(0, 0.0, 17.4e6, P, supply_pa=16e6) == 0
    assert c.check(1, 0.0, 18e6, P, supply_pa=16e6) == FLAG_P1_INVALID
    assert c.check(2, 0.0, P, 18e6, supply_pa=18e6) == FLAG_P2_INVALID | FLAG_SUPPLY_INVALID
    assert c.counters == {"range": 3, "rate": 0, "non_finite": 0}
    # the range's own bound when it is lower
    assert StateChecker(Limits(pressure_max_pa=10e6), DT_S, 16e6).pressure_high_pa == 10e6


def test_pressure_rate() -> None:
    c = StateChecker(Limits(pressure_rate_max_pa_s=1e10), DT_S)  # 10 MPa per sample
    assert c.check(0, 0.0, 5e6, 5e6) == 0
    assert c.check(1, 0.0, 14e6, 5e6) == 0
    assert c.check(2, 0.0, 2e6, 5e6) == FLAG_P1_INVALID  # 12 MPa in 1 ms
    assert c.check(3, 0.0, 2e6, 5e6) == 0  # 12 MPa in 2 ms from the last good one
    assert c.counters == {"range": 0, "rate": 1, "non_finite": 0}


def test_an_impact_at_speed_is_plausible_a_reversal_is_not() -> None:
    """Into an inelastic end stop at 2 m/s the rod stops within one sample (2 mm short
    of where its speed would carry it); bouncing back 2 mm at once it cannot."""
    c = StateChecker(Limits(velocity_max_m_s=5.0, acceleration_max_m_s2=2000.0), DT_S)
    assert c.check(0, 0.000, P, P) == 0
    assert c.check(1, 0.002, P, P) == 0  # 2 m/s: 2 mm in 1 ms (no speed known yet)
    assert c.check(2, 0.004, P, P) == 0
    assert c.check(3, 0.004, P, P) == 0  # the stop
    c = StateChecker(Limits(velocity_max_m_s=5.0, acceleration_max_m_s2=2000.0), DT_S)
    for k, x in enumerate((0.000, 0.002, 0.004)):
        assert c.check(k, x, P, P) == 0
    assert c.check(3, 0.002, P, P) == FLAG_POSITION_INVALID  # back 2 mm: 4 m/s reversed
