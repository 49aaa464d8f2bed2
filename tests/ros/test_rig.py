"""``--plant rig`` (``make run PLANT=rig RIG=...``): the bridge on the bus a rig file names,
the recorder, nothing else; armed only when the operator says so.

The rig here is the bench emulator started apart, as the real DAQ already runs on its
bus, over the loopback UDP bus (elhs_daq_bridge.udp_bus); the rig file is the template
with that bus.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from suite_util import (
    decode_bag,
    kill_group,
    loopback_rig_file,
    one_line_error,
    run_suite,
    start_emulator,
)

from elhs_bringup.run import free_port
from elhs_lab.bags.bag import read_metadata_records

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "config" / "rigs" / "example.yaml"


@pytest.fixture
def rig(ros_child_env: dict[str, str], tmp_path: Path) -> Iterator[Path]:
    """The emulator on its bus, then the rig file that names that bus."""
    bridge_port, daq_port = free_port(), free_port()
    emulator = start_emulator(ros_child_env, tmp_path / "emulator.ready", daq_port, bridge_port)
    try:
        yield loopback_rig_file(tmp_path, bridge_port, daq_port)
    finally:
        kill_group(emulator)


@pytest.mark.realtime
def test_a_rig_run_armed_by_the_operator_records_a_complete_bag(
    ros_child_env: dict[str, str], tmp_path: Path, rig: Path
) -> None:
    code, run_dir, summary, text = run_suite(
        ros_child_env,
        tmp_path / "runs",
        ["--plant", "rig", "--rig", str(rig), "--arm", "yes", "--duration", "2"],
    )
    # 4: safety events of this shared 2-core machine (a late frame) are reported, never
    # hidden; anything else is a failure
    assert code in (0, 4), text
    assert "run: rig loopback" in text and "run: arming (--arm yes)" in text, text
    # the pre-arm checks and their values, each passed, before the arm
    checks = [ln for ln in text.splitlines() if ln.startswith("run:   ")]
    for name in ("estop", "bus", "sensor_stale", "sample_invalid", "pressure", "position"):
        assert any(ln.startswith(f"run:     {name}: ok: ") for ln in checks), (name, checks)
    (ctl,) = [ln for ln in checks if ln.startswith("run:   controller: ")]
    assert ctl.startswith("run:   controller: ok: ready, pidff: kd="), ctl
    assert summary["mode"] == "realtime" and summary["composed"] == "all"
    assert summary["missing_messages"] == 0, text
    # the bridge composed with EDO and controller, the recorder, and nothing else
    assert sorted(p.stem for p in (run_dir / "logs").glob("*.log")) == [
        "critical_path_can",
        "recorder",
    ]
    msgs = decode_bag(run_dir)
    assert len(msgs["/elhs/state"]) == 2000
    assert any(s.state == 1 for s in msgs["/elhs/bridge_status"])  # armed
    # the rig's gains and the rig file itself are in the bag
    assert summary["gains"].startswith(f"of the rig file {rig}"), summary["gains"]
    assert summary["rig"] == {"name": "loopback", "file": str(rig)}
    records = read_metadata_records(run_dir)
    assert records["elhs_rig"]["text"] == rig.read_text()
    params = yaml.safe_load(records["elhs_run"]["parameters"])["/**"]["ros__parameters"]
    assert params["controller"]["name"] == "pidff"
    assert (
        params["controller"]["pidff"]["kp"]
        == yaml.safe_load(rig.read_text())["controller"]["pidff"]["kp"]
    )


@pytest.mark.realtime
def test_a_rig_never_arms_without_the_operator(
    ros_child_env: dict[str, str], tmp_path: Path, rig: Path
) -> None:
    """No terminal and no ``--arm yes``: the run stops before arming, the valve never armed."""
    code, run_dir, _, text = run_suite(
        ros_child_env, tmp_path / "runs", ["--plant", "rig", "--rig", str(rig), "--duration", "2"]
    )
    # 1: the run failed (4 as well when the controller answered the disarmed bridge's
    # last samples with the safe command)
    assert code in (1, 4), text
    (failed,) = [ln for ln in text.splitlines() if ln.startswith("run: FAILED")]
    assert "not armed: a rig arms only when the operator confirms" in failed, text
    status = decode_bag(run_dir).get("/elhs/bridge_status", [])
    assert status and all(s.state != 1 for s in status)


def _refused(env: dict[str, str], tmp_path: Path, *args: str) -> str:
    out = tmp_path / "runs"
    proc = subprocess.run(
        [sys.executable, "-m", "elhs_bringup.run", "--out", str(out), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    line = one_line_error(proc)
    assert not out.exists() or not any(out.iterdir()), "something started"
    return line


def test_rig_refusals_name_the_option(ros_child_env: dict[str, str], tmp_path: Path) -> None:
    env = ros_child_env
    ex = str(EXAMPLE)
    assert _refused(env, tmp_path, "--plant", "rig", "--rig", ex, "--mode", "lockstep") == (
        "error: --mode = 'lockstep': a rig runs in realtime only (a real cylinder does not wait)"
    )
    assert _refused(env, tmp_path, "--plant", "rig").startswith(
        "error: --rig = '': a rig file is needed with --plant rig"
    )
    assert _refused(env, tmp_path, "--rig", ex).startswith(
        "error: --rig = '" + ex + "': given with --plant rig only"
    )
    assert _refused(env, tmp_path, "--plant", "rig", "--rig", ex, "--gains", "paper") == (
        "error: --gains = 'paper': not with a rig: the rig file's"
    )
    bad = tmp_path / "bad.yaml"
    data = yaml.safe_load(EXAMPLE.read_text())
    data["bridge"]["sensor_timeout_s"] = 5.0
    bad.write_text(yaml.safe_dump(data))
    line = _refused(env, tmp_path, "--plant", "rig", "--rig", str(bad))
    assert line.startswith("error: bridge.sensor_timeout_s = 5.0: must be in"), line
    assert line.endswith(f"(rig file {bad})"), line
    # a bus that cannot be opened (no such adapter): refused before anything starts
    data = yaml.safe_load(EXAMPLE.read_text())
    data["bridge"]["channel"] = "nosuchcan9"
    bad.write_text(yaml.safe_dump(data))
    line = _refused(env, tmp_path, "--plant", "rig", "--rig", str(bad))
    assert line.startswith(
        f"error: bridge.interface = 'socketcan:nosuchcan9': cannot be opened ({bad}): "
    ), line
    # a file a person mistyped: one line with the file, the line and what is wrong
    bad.write_text(EXAMPLE.read_text().replace("  backend: daq\n", "  backend: daq\n   x: [1\n"))
    line = _refused(env, tmp_path, "--plant", "rig", "--rig", str(bad))
    assert line.startswith(f"error: --rig = '{bad}': must be valid YAML: line "), line
    params = tmp_path / "params.yaml"
    params.write_text("controller:\n  name: pid\n pid: {kp: 1\n")
    line = _refused(env, tmp_path, "--params", str(params))
    assert line.startswith(f"error: --params = '{params}': must be valid YAML: line 3, "), line
