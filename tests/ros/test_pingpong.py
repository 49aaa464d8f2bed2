"""The transport experiment of `make bench` does what its table says: the bounded type
goes by Fast DDS data sharing only when the endpoints take their QoS from
config/fastdds_datasharing.xml (rmw_fastrtps turns it off otherwise), and the pings are
answered in each variant. Behaviour only: the round-trip times are the benchmark's."""

from __future__ import annotations

import pytest

from elhs_bringup.bench import run_pingpong

pytestmark = pytest.mark.realtime  # timing is part of what is tested: run alone

# How many of the 1000 pings are answered is the scheduling's (the echo reads with the
# suite's control QoS, keep last 10: a stall drops a few; a fresh clone's run lost 29,
# one beside a CPU hog 232): a benchmark number, ``lost``. The test holds that pings are
# answered at all and that each answer is a real round trip.


def _answered(result: dict) -> int:
    assert "error" not in result, result
    assert result["pings"] == 1000, result
    assert result["rtt_us_p50"] > 0, result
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
    ros_child_env: dict[str, str], message: str, xml: bool, shared: bool
) -> None:
    r = run_pingpong(1.0, 0, "processes", message, xml, env=ros_child_env)
    assert _answered(r) > 0, r
    assert (r["datasharing_segments"] > 0) == shared, r["datasharing_segments"]


def test_one_process_pingpong_answers_the_pings(ros_child_env: dict[str, str]) -> None:
    r = run_pingpong(1.0, 0, "both", "unbounded", env=ros_child_env)
    assert _answered(r) > 0, r
