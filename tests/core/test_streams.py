"""Sequence windows (SeqGuard) and the state/estimate join (SampleJoin), docs/safety.md."""

from __future__ import annotations

import math
import random

import pytest

from elhs_core.errors import ParameterError
from elhs_core.streams import SampleJoin, SeqGuard, SeqVerdict

ACC, OLD, JMP = SeqVerdict.ACCEPT, SeqVerdict.OLD, SeqVerdict.JUMP


def run(g: SeqGuard, seqs: list[int]) -> list[SeqVerdict]:
    return [g.check(s) for s in seqs]


@pytest.mark.parametrize(("window", "resync"), [(0, 3), (1, 0), (-1, 1)])
def test_guard_constructor_refuses(window: int, resync: int) -> None:
    with pytest.raises(ParameterError):
        SeqGuard(window, resync)


def test_guard_basic_rules() -> None:
    assert SeqGuard(window=3, resync_samples=3).last is None
    g = SeqGuard(window=3, resync_samples=3)
    assert run(g, [5, 6, 8, 11, 11, 10, 15]) == [ACC, ACC, ACC, ACC, OLD, OLD, JMP]
    assert g.last == 11
    assert g.counters == {"accepted": 4, "old": 2, "jumps": 1, "resyncs": 0}
    assert not g.resynced


def test_guard_huge_seq_is_single_jump() -> None:
    """docs/safety.md: one state with seq + 1e6 is one JUMP; the real stream goes on."""
    g = SeqGuard(window=5, resync_samples=3)
    assert run(g, [0, 1, 2]) == [ACC, ACC, ACC]
    assert g.check(2 + 10**6) is JMP
    assert run(g, list(range(3, 20))) == [ACC] * 17
    assert g.counters == {"accepted": 20, "old": 0, "jumps": 1, "resyncs": 0}
    # Several bogus messages interleaved with the real stream never resync.
    for k in range(20, 40):
        assert g.check(k + 10**6) is JMP
        assert g.check(k) is ACC
    assert g.counters["resyncs"] == 0


def test_guard_restarted_publisher_adopted() -> None:
    g = SeqGuard(window=5, resync_samples=3)
    assert run(g, [100, 101, 102]) == [ACC, ACC, ACC]
    assert run(g, [0, 1, 2]) == [OLD, OLD, ACC]
    assert g.resynced
    assert g.last == 2
    assert g.counters == {"accepted": 4, "old": 2, "jumps": 0, "resyncs": 1}
    assert g.check(3) is ACC
    assert not g.resynced  # cleared by the next check


def test_guard_real_forward_jump_adopted() -> None:
    g = SeqGuard(window=5, resync_samples=4)
    run(g, [0, 1])
    assert run(g, [1000, 1001, 1002, 1003]) == [JMP, JMP, JMP, ACC]
    assert g.resynced and g.last == 1003
    assert g.counters["jumps"] == 3
    assert g.check(1001) is OLD  # the old stream is now behind


def test_guard_non_consecutive_candidates_do_not_resync() -> None:
    g = SeqGuard(window=2, resync_samples=3)
    run(g, [50])
    assert run(g, [0, 1, 3, 4, 10, 60, 70]) == [OLD, OLD, OLD, OLD, OLD, JMP, JMP]
    assert g.counters["resyncs"] == 0


def test_guard_accepted_sample_breaks_run() -> None:
    g = SeqGuard(window=2, resync_samples=3)
    run(g, [100])
    assert run(g, [0, 1, 101, 2, 102, 3]) == [OLD, OLD, ACC, OLD, ACC, OLD]
    assert g.counters["resyncs"] == 0
    assert g.last == 102


def test_guard_duplicates_do_not_disturb() -> None:
    g = SeqGuard(window=3, resync_samples=2)
    out = []
    for k in range(10):
        out += [g.check(k), g.check(k)]  # each sample delivered twice
    assert out == [ACC, OLD] * 10
    assert g.counters == {"accepted": 10, "old": 10, "jumps": 0, "resyncs": 0}
    # ACC duplicate inside a resync run neither breaks it nor starts one.
    assert run(g, [0, 9, 1]) == [OLD, OLD, ACC]
    assert g.counters["resyncs"] == 1


def test_guard_resync_one_sample() -> None:
    g = SeqGuard(window=1, resync_samples=1)
    run(g, [10])
    assert g.check(10) is OLD  # the duplicate is not adopted
    assert g.check(3) is ACC and g.resynced
    assert g.counters["resyncs"] == 1


def test_guard_reset_and_bad_seq() -> None:
    g = SeqGuard(window=3, resync_samples=2)
    run(g, [10, 11])
    g.reset()
    assert g.last is None
    assert g.check(0) is ACC
    assert g.check(math.nan) is JMP  # type: ignore[arg-type]
    assert g.check(1.0) is ACC  # type: ignore[arg-type]
    assert g.counters == {"accepted": 4, "old": 0, "jumps": 1, "resyncs": 0}


def test_guard_fuzz_never_raises() -> None:
    rng = random.Random(3)
    g = SeqGuard(window=4, resync_samples=3)
    for _ in range(5000):
        s = rng.choice([rng.randint(-100, 100), 2**64, -(2**64), rng.randint(0, 10**9)])
        assert g.check(s) in (ACC, OLD, JMP)
    c = g.counters
    assert c["accepted"] + c["old"] + c["jumps"] == 5000


# --- SampleJoin -------------------------------------------------------------


def test_join_any_order() -> None:
    j: SampleJoin[str, str] = SampleJoin()
    assert j.add_state(1, "s1") is None
    assert j.add_estimate(1, "e1") == ("s1", "e1")
    assert j.add_estimate(2, "e2") is None
    assert j.add_state(2, "s2") == ("s2", "e2")
    assert j.pending() == 0
    assert j.counters == {"dropped": 0}


def test_join_done_drops_older_and_refuses_late() -> None:
    j: SampleJoin[str, str] = SampleJoin()
    j.add_state(1, "s1")
    j.add_estimate(2, "e2")
    j.add_state(3, "s3")
    j.add_state(4, "s4")
    assert j.add_estimate(3, "e3") == ("s3", "e3")
    j.done(3)
    assert j.counters["dropped"] == 2  # s1 and e2 never got their other half
    assert j.pending() == 1
    assert j.add_estimate(3, "late") is None  # <= last done
    assert j.add_state(2, "late") is None
    assert j.counters["dropped"] == 4
    assert j.add_estimate(4, "e4") == ("s4", "e4")
    j.done(2)  # done never goes back
    assert j.last_done == 3


def test_join_duplicate_half_replaces_and_counts() -> None:
    j: SampleJoin[str, str] = SampleJoin()
    j.add_state(5, "a")
    j.add_state(5, "b")
    assert j.counters["dropped"] == 1
    assert j.add_estimate(5, "e") == ("b", "e")


def test_join_bounded() -> None:
    j: SampleJoin[int, int] = SampleJoin(max_pending=10)
    for k in range(100):
        j.add_state(k, k)
        assert j.pending() <= 10
    assert j.counters["dropped"] == 90
    assert j.add_estimate(95, -95) == (95, -95)  # the newest are kept
    assert j.add_estimate(50, -50) is None  # evicted long ago: waits (and will be evicted)
    # ACC huge estimate seq does not flush the real ones.
    j2: SampleJoin[int, int] = SampleJoin(max_pending=3)
    j2.add_state(1, 1)
    j2.add_estimate(10**6, 0)
    j2.add_state(2, 2)
    j2.add_state(3, 3)  # 4 pending: the oldest (1) goes
    assert j2.counters["dropped"] == 1
    assert j2.add_estimate(2, -2) == (2, -2)


def test_join_bad_seq_and_constructor() -> None:
    j: SampleJoin[int, int] = SampleJoin()
    assert j.add_state(math.nan, 0) is None  # type: ignore[arg-type]
    assert j.counters["dropped"] == 1
    j.done(math.inf)  # type: ignore[arg-type]
    assert j.last_done is None
    with pytest.raises(ParameterError):
        SampleJoin(0)
