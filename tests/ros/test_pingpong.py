"""The transport experiment of `make bench` does what its table says: the bounded type
goes by Fast DDS data sharing only when the endpoints take their QoS from
config/fastdds_datasharing.xml (rmw_fastrtps turns it off otherwise), and the pings are
answered in each variant. Behaviour only: the round-trip times are the benchmark's."""

from __future__ import annotations

import pytest

from elhs_bringup.bench import run_pingpong
from elhs_bringup.run import DEFAULT_RT_PRIORITY, fifo_permitted

pytestmark = pytest.mark.realtime  # timing is part of what is tested: run alone

MOST_ANSWERED = 900
"""Pings answered of 1000: the echo reads with the suite's control QoS (keep last 10,
the newest wins), so a stall of a process on this shared machine drops a few (a fresh
clone's run lost 29); the benchmark reports them as ``lost``."""


@pytest.fixture(scope="module")
def rt() -> int:
    """The suite's real-time priority where permitted, as the benchmark runs it: at
    normal priority a busy neighbour (a CPU hog of a CI job) starves the echo."""
    return DEFAULT_RT_PRIORITY if fifo_permitted(DEFAULT_RT_PRIORITY) else 0


def _answered(result: dict) -> int:
    assert "error" not in result, result
    assert result["pings"] == 1000, result
    return int(result["pings"] - result["lost"])


@pytest.mark.parametrize(
    ("message", "xml", "shared"),
    [
        ("unbounded", False, False),
        ("unbounded", True, False),  # a Header's string: not bounded, no data sharing
        ("bounded", False, False),
        ("bounded", True, True),
    ],
)
def test_data_sharing_only_for_the_bounded_type_with_the_xml_profiles(
    ros_child_env: dict[str, str], rt: int, message: str, xml: bool, shared: bool
) -> None:
    r = run_pingpong(1.0, rt, "processes", message, xml, env=ros_child_env)
    assert _answered(r) >= MOST_ANSWERED, r
    assert (r["datasharing_segments"] > 0) == shared, r["datasharing_segments"]


def test_one_process_pingpong_answers_the_pings(ros_child_env: dict[str, str], rt: int) -> None:
    r = run_pingpong(1.0, rt, "both", "unbounded", env=ros_child_env)
    assert _answered(r) >= MOST_ANSWERED, r
