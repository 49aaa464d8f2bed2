"""The bag of a run, read back with rosbags and with the mcap reader; crash safety.

* A 1 s lockstep run: ``metadata.yaml`` and the MCAP file agree, every topic of the
  namespace is there with its message definition embedded (decodable from the file
  alone, with mcap_ros2's decoder), the run's parameters, git revision and preset are
  MCAP metadata, and the counts match what the publishers sent.
* A file cut short (no summary, no footer, no metadata.yaml) is recovered into a
  complete bag by ``python -m elhs_lab.bags.bag recover``.
* ``kill -9`` of the recorder mid-run loses at most the last 0.5 s.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_typestore
from suite_util import run_child_scenario, run_suite

from elhs_core.params import from_mapping

CHILD = Path(__file__).with_name("suite_child.py")
NAMESPACE_TOPICS = {
    "/elhs/state": "elhs_msgs/msg/CylinderState",
    "/elhs/truth": "elhs_msgs/msg/PlantGroundTruth",
    "/elhs/command": "elhs_msgs/msg/ValveCommand",
    "/elhs/estimate": "elhs_msgs/msg/ObserverEstimate",
    "/elhs/status": "elhs_msgs/msg/ControllerStatus",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


@pytest.fixture(scope="module")
def run(ros_module_env: dict[str, str], tmp_path_factory: Any) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("bag")
    code, run_dir, summary, text = run_suite(
        ros_module_env, out, ["--controller", "pid", "--duration", "1", "--quiet"]
    )
    assert code == 0, text
    return run_dir, summary


def test_rosbags_reads_the_bag(run: tuple[Path, dict[str, Any]]) -> None:
    run_dir, summary = run
    with Rosbag2Reader(run_dir) as reader:
        topics = {c.topic: c for c in reader.connections}
        assert {t: c.msgtype for t, c in topics.items()} == NAMESPACE_TOPICS
        for conn in reader.connections:
            assert "MSG: builtin_interfaces/Time" in conn.msgdef.data, conn.topic
            assert conn.digest.startswith("RIHS01_")
            assert conn.ext.offered_qos_profiles[0].reliability.name == "RELIABLE"
        assert topics["/elhs/state"].msgcount == 1000
    # messages decode with the definitions in the bag alone (no elhs_msgs typestore)
    store = get_typestore(Stores.EMPTY)
    with AnyReader([run_dir], default_typestore=store) as reader:
        conns = [c for c in reader.connections if c.topic == "/elhs/state"]
        seqs = [reader.deserialize(raw, c.msgtype).seq for c, _, raw in reader.messages(conns)]
    assert seqs == list(range(1000))
    for topic, entry in summary["messages"].items():
        if topic != "/diagnostics":
            assert entry["recorded"] == entry["sent"], topic


def test_mcap_reader_reads_the_bag(run: tuple[Path, dict[str, Any]]) -> None:
    run_dir, _ = run
    meta = yaml.safe_load((run_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"
    (name,) = meta["relative_file_paths"]
    counts: dict[str, int] = {}
    with open(run_dir / name, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg"
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert "offered_qos_profiles" in channel.metadata
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        for _, channel, _, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/elhs/command":
                assert decoded.state_seq == counts[channel.topic] - 1
    expected = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
    }
    assert counts == expected
    run_meta = records["elhs_run"]
    assert run_meta["preset"] == "bench" and run_meta["controller"] == "pid"
    assert len(run_meta["git_revision"]) >= 40
    params = yaml.safe_load(run_meta["parameters"])["/**"]["ros__parameters"]
    assert from_mapping(params, complete=True).controller.name == "pid"


def test_recover_a_bag_cut_short(run: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    run_dir, _ = run
    src = next(run_dir.glob("*.mcap"))
    broken = tmp_path / "broken"
    broken.mkdir()
    data = src.read_bytes()
    (broken / "broken_0.mcap").write_bytes(data[: int(len(data) * 0.6)])  # no footer
    proc = subprocess.run(
        [sys.executable, "-m", "elhs_lab.bags.bag", "recover", str(broken)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert (broken / "metadata.yaml").exists()
    with Rosbag2Reader(broken) as reader:
        n = {c.topic: c.msgcount for c in reader.connections}
        assert 0 < n["/elhs/state"] < 1000
        got = sum(1 for _ in reader.messages())
        assert got == reader.message_count


@pytest.mark.realtime
def test_kill_9_recorder_loses_at_most_half_a_second(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    result = run_child_scenario("kill_recorder", tmp_path, ros_child_env)
    run_dir = Path(result["run_dir"])
    assert not (run_dir / "metadata.yaml").exists()  # the writer died
    shutil.copytree(run_dir, tmp_path / "copy")
    code = subprocess.run(
        [sys.executable, "-m", "elhs_lab.bags.bag", "recover", str(run_dir)], timeout=120
    ).returncode
    assert code == 0
    with Rosbag2Reader(run_dir) as reader:
        last_ns = max(t for _, t, _ in reader.messages())
        states = next(c for c in reader.connections if c.topic == "/elhs/state").msgcount
    # what the recorder had written a flush before the kill is on disk
    assert states >= result["recorded_before_kill"] >= 1000, (states, result)
    assert result["kill_ns"] - last_ns <= 0.5e9, "more than 0.5 s lost"
