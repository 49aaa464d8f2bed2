"""The valve side's command rules (docs/safety.md): holding, refusing, timeout, invalid, fuzzing."""

from __future__ import annotations

import math
import random

import pytest

from elhs_core.errors import ParameterError
from elhs_core.valve_side import (
    FLAG_COMMAND_INVALID,
    FLAG_COMMAND_REFUSED,
    FLAG_COMMAND_TIMEOUT,
    FLAG_SAFE_COMMAND_ACTIVE,
    SAFE_COMMAND_V,
    Applied,
    ValveSide,
)

RATED_V = 10.0
TIMEOUT_S = 0.005
WINDOW = 3


def make(k: int | None = 10) -> ValveSide:
    v = ValveSide(RATED_V, TIMEOUT_S, WINDOW)
    if k is not None:
        v.published(k)
    return v


def zero_counters_but(v: ValveSide, **expected: int) -> None:
    want = dict.fromkeys(v.counters, 0)
    want.update(expected)
    assert v.counters == want


def test_constants() -> None:
    assert SAFE_COMMAND_V == 0.0
    assert (FLAG_SAFE_COMMAND_ACTIVE, FLAG_COMMAND_INVALID) == (64, 128)
    assert (FLAG_COMMAND_TIMEOUT, FLAG_COMMAND_REFUSED) == (256, 512)


def test_counter_keys() -> None:
    keys = set(make().counters)
    assert keys >= {
        "invalid_commands",
        "future_commands",
        "old_commands",
        "foreign_commands",
        "ignored_commands",
        "timeout_steps",
        "safe_command_steps",
        "fresh_command_steps",
        "stale_command_steps",
        "steps",
    }


@pytest.mark.parametrize(
    ("rated", "timeout", "window"),
    [(0.0, 1.0, 1), (math.nan, 1.0, 1), (10.0, 0.0, 1), (10.0, math.inf, 1), (10.0, 1.0, -1)],
)
def test_constructor_refuses(rated: float, timeout: float, window: int) -> None:
    with pytest.raises(ParameterError):
        ValveSide(rated, timeout, window)


def test_no_command_yet_is_timeout() -> None:
    v = make()
    a = v.step(0.0)
    assert a == Applied(SAFE_COMMAND_V, FLAG_COMMAND_TIMEOUT | FLAG_SAFE_COMMAND_ACTIVE, False)
    assert v.held_seq() is None
    zero_counters_but(v, timeout_steps=1, stale_command_steps=1, safe_command_steps=1, steps=1)


def test_fresh_then_stale_then_timeout() -> None:
    v = make(10)
    assert v.offer(2.5, 10, now_s=1.0)
    assert v.held_seq() == 10
    assert v.step(1.0) == Applied(2.5, 0, True)
    v.published(11)
    assert v.step(1.004) == Applied(2.5, 0, False)  # still within the timeout, stale
    assert v.step(1.0 + TIMEOUT_S) == Applied(2.5, 0, False)  # age == timeout: still held
    a = v.step(1.0 + TIMEOUT_S + 1e-6)
    assert a == Applied(SAFE_COMMAND_V, FLAG_COMMAND_TIMEOUT | FLAG_SAFE_COMMAND_ACTIVE, False)
    zero_counters_but(
        v,
        fresh_command_steps=1,
        stale_command_steps=3,
        timeout_steps=1,
        safe_command_steps=1,
        steps=4,
    )


def test_future_command_refused_flag_once() -> None:
    v = make(10)
    assert v.offer(1.0, 10, 0.0)
    assert not v.offer(9.0, 11, 0.0)
    assert v.held_seq() == 10
    a = v.step(0.0)
    assert a == Applied(1.0, FLAG_COMMAND_REFUSED, True)
    assert v.step(0.001) == Applied(1.0, 0, True)  # the refused flag is cleared
    zero_counters_but(v, future_commands=1, fresh_command_steps=2, steps=2)


def test_before_any_published_sample_every_command_is_future() -> None:
    v = make(None)
    assert not v.offer(1.0, 0, 0.0)
    assert v.counters["future_commands"] == 1
    a = v.step(0.0)
    assert a.voltage_v == SAFE_COMMAND_V
    assert a.flags == FLAG_COMMAND_TIMEOUT | FLAG_SAFE_COMMAND_ACTIVE | FLAG_COMMAND_REFUSED


def test_old_window_boundary() -> None:
    v = make(10)
    assert not v.offer(1.0, 10 - WINDOW - 1, 0.0)
    assert v.counters["old_commands"] == 1
    assert v.offer(1.0, 10 - WINDOW, 0.0)  # exactly at the window: held
    a = v.step(0.0)
    assert a == Applied(1.0, FLAG_COMMAND_REFUSED, False)
    assert v.counters["stale_command_steps"] == 1


def test_foreign_refused_never_held() -> None:
    v = make(10)
    assert not v.offer(1.0, 10, 0.0, authorised=False)
    assert v.held_seq() is None
    a = v.step(0.0)
    assert a.flags == FLAG_COMMAND_TIMEOUT | FLAG_SAFE_COMMAND_ACTIVE | FLAG_COMMAND_REFUSED
    assert v.counters["foreign_commands"] == 1
    # A foreign command never replaces the held one either.
    assert v.offer(2.0, 10, 0.0)
    assert not v.offer(-9.0, 10, 0.0, authorised=False)
    assert v.step(0.0) == Applied(2.0, FLAG_COMMAND_REFUSED, True)


def test_older_than_held_is_ignored_not_a_fault() -> None:
    v = make(10)
    assert v.offer(1.0, 10, 0.0)
    assert not v.offer(3.0, 9, 0.0)
    assert v.step(0.0) == Applied(1.0, 0, True)  # no refused flag
    zero_counters_but(v, ignored_commands=1, fresh_command_steps=1, steps=1)
    assert v.offer(4.0, 10, 0.001)  # same seq replaces (a newer answer for sample 10)
    assert v.step(0.001) == Applied(4.0, 0, True)


def test_invalid_voltage_counted_once_per_held_command() -> None:
    v = make(10)
    for bad in (math.nan, math.inf, -math.inf, RATED_V + 1e-9, -RATED_V - 1e-9, 10**400):
        v.published(v.counters["steps"] + 10)
        k = v.counters["steps"] + 10
        assert v.offer(bad, k, 0.0)  # held: invalid is decided when applied
        for _ in range(3):
            a = v.step(0.0)
            assert a.voltage_v == SAFE_COMMAND_V
            assert a.flags == FLAG_COMMAND_INVALID | FLAG_SAFE_COMMAND_ACTIVE
    assert v.counters["invalid_commands"] == 6
    assert v.counters["safe_command_steps"] == 18
    assert v.counters["steps"] == 18
    assert v.counters["fresh_command_steps"] == 0
    assert v.counters["timeout_steps"] == 0


def test_rated_voltage_itself_is_valid() -> None:
    v = make(10)
    assert v.offer(-RATED_V, 10, 0.0)
    assert v.step(0.0) == Applied(-RATED_V, 0, True)


def test_valid_command_after_invalid_recovers() -> None:
    v = make(10)
    v.offer(math.nan, 10, 0.0)
    assert v.step(0.0).flags & FLAG_COMMAND_INVALID
    v.published(11)
    assert v.offer(3.0, 11, 0.001)
    assert v.step(0.001) == Applied(3.0, 0, True)


def test_lockout_attack_future_seq() -> None:
    """docs/safety.md: a command with state_seq = k + 1e6 is refused, real commands go on."""
    v = make(100)
    assert v.offer(1.0, 100, 0.0)
    assert not v.offer(10.0, 100 + 10**6, 0.0)
    assert v.step(0.0) == Applied(1.0, FLAG_COMMAND_REFUSED, True)
    for k in range(101, 110):
        v.published(k)
        t = (k - 100) * 0.001
        assert v.offer(0.01 * k, k, t)
        assert v.step(t) == Applied(0.01 * k, 0, True)
    assert v.counters["future_commands"] == 1
    assert v.counters["fresh_command_steps"] == 10


def test_lockout_attack_huge_seq_before_first_command() -> None:
    v = make(0)
    assert not v.offer(10.0, 10**6, 0.0)
    assert v.offer(1.0, 0, 0.0)
    assert v.step(0.0) == Applied(1.0, FLAG_COMMAND_REFUSED, True)


def test_restarted_valve_side_drops_held_future_command() -> None:
    v = make(1000)
    assert v.offer(1.0, 1000, 0.0)
    v.published(0)  # the valve side restarted: the command for 1000 refers to nothing
    assert v.held_seq() is None
    assert v.offer(2.0, 0, 0.001)  # not ignored as "older than held"
    assert v.step(0.001) == Applied(2.0, 0, True)


def test_timeout_step_and_safe_step() -> None:
    v = make(10)
    v.offer(1.0, 10, 0.0)
    assert v.timeout_step() == Applied(
        SAFE_COMMAND_V, FLAG_COMMAND_TIMEOUT | FLAG_SAFE_COMMAND_ACTIVE, False
    )
    v.offer(1.0, 11, 0.0)  # refused (future)
    assert v.safe_step(FLAG_COMMAND_INVALID) == Applied(
        SAFE_COMMAND_V,
        FLAG_COMMAND_INVALID | FLAG_SAFE_COMMAND_ACTIVE | FLAG_COMMAND_REFUSED,
        False,
    )
    assert v.safe_step(0) == Applied(SAFE_COMMAND_V, FLAG_SAFE_COMMAND_ACTIVE, False)
    zero_counters_but(v, timeout_steps=1, safe_command_steps=3, steps=3, future_commands=1)
    # The held command is still there afterwards.
    assert v.step(0.0) == Applied(1.0, 0, True)


def test_clock_inconsistency_is_timeout() -> None:
    v = make(10)
    assert v.offer(1.0, 10, 100.0)
    assert v.step(1.0).flags & FLAG_COMMAND_TIMEOUT  # receipt far "after" now
    assert v.step(math.nan).flags & FLAG_COMMAND_TIMEOUT
    assert not v.offer(1.0, 10, math.inf)
    assert v.counters["malformed_commands"] == 1


def test_non_integer_seq_refused() -> None:
    v = make(10)
    assert not v.offer(1.0, math.nan, 0.0)  # type: ignore[arg-type]
    assert not v.offer(1.0, 9.5, 0.0)  # type: ignore[arg-type]
    assert v.offer(1.0, 10.0, 0.0)  # type: ignore[arg-type]
    assert v.counters["malformed_commands"] == 2


_FLOATS = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324, 10.0, -10.0]
_INTS = [0, -1, 1, 2**63, -(2**63), 10**30, -(10**30)]


def _rand_float(rng: random.Random) -> float:
    r = rng.random()
    if r < 0.3:
        return rng.choice(_FLOATS)
    if r < 0.5:
        return rng.uniform(-1e6, 1e6)
    return rng.uniform(-2 * RATED_V, 2 * RATED_V)


def _rand_seq(rng: random.Random, k: int) -> int:
    r = rng.random()
    if r < 0.2:
        return rng.choice(_INTS)
    return k + rng.randint(-2 * WINDOW, 2)


def test_fuzz_never_raises_and_always_bounded() -> None:
    rng = random.Random(7)
    v = ValveSide(RATED_V, TIMEOUT_S, WINDOW)
    k = 0
    t = 0.0
    safe_seen = 0
    valid_seen = 0
    for _ in range(10_000):
        op = rng.random()
        if op < 0.2:
            k = rng.choice([k + 1, k + 1, k + 1, rng.choice(_INTS)])
            v.published(k)
        elif op < 0.6:
            now = t if rng.random() < 0.9 else _rand_float(rng)
            v.offer(_rand_float(rng), _rand_seq(rng, k), now, authorised=rng.random() < 0.9)
        else:
            t += rng.choice([0.0, 0.001, 0.001, 0.003, 0.01])
            r = rng.random()
            if r < 0.8:
                a = v.step(t if rng.random() < 0.95 else _rand_float(rng))
            elif r < 0.9:
                a = v.timeout_step()
            else:
                a = v.safe_step(rng.choice([0, FLAG_COMMAND_INVALID, -1, 2**70]))
            assert isinstance(a.voltage_v, float)
            assert math.isfinite(a.voltage_v)
            assert abs(a.voltage_v) <= RATED_V
            assert 0 <= a.flags <= 0xFFFFFFFF
            if a.flags & FLAG_SAFE_COMMAND_ACTIVE:
                assert a.voltage_v == SAFE_COMMAND_V
                safe_seen += 1
            else:
                valid_seen += 1
    # The fuzz exercised both outcomes and the counters add up.
    assert safe_seen > 100
    assert valid_seen > 100
    c = v.counters
    assert c["safe_command_steps"] == safe_seen
    assert c["steps"] == safe_seen + valid_seen
    assert c["fresh_command_steps"] + c["stale_command_steps"] - c["timeout_steps"] <= valid_seen


def test_a_pause_keeps_the_held_command_from_ageing_over_it() -> None:
    v = ValveSide(10.0, 0.05, 50)
    v.published(0)
    assert v.offer(1.0, 0, 1.000)
    v.published(1)
    # the valve side stalled 0.3 s until t = 1.302: the command held does not age over it
    v.pause(0.3, 1.302)
    a = v.step(1.302)
    assert a.voltage_v == 1.0 and not a.flags & FLAG_COMMAND_TIMEOUT
    # a command that came during a stall is as new as the stall's end, not in the future
    assert v.offer(2.0, 1, 1.5)
    v.pause(0.3, 1.501)
    assert v.step(1.502).voltage_v == 2.0
    assert v.step(1.54).voltage_v == 2.0
    # nonsense changes nothing; without a pause the timeout holds
    v.pause(float("nan"), 1.6)
    v.pause(-1.0, 1.6)
    assert v.step(1.6).flags & FLAG_COMMAND_TIMEOUT
