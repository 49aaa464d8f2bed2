"""Parameters of the nodes: the core's validation at start-up and at runtime.

A node given a bad value exits at start with status 2 and one line
``error: <parameter> = <value>: <what is allowed>``; a runtime change the core refuses
is refused with that message as the reason and the node keeps running; a runtime
switch of controller is taken only when the command would not jump more than
``controller_node.max_switch_jump_v``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from suite_util import node_command, one_line_error, start_node, stop

PEER = Path(__file__).with_name("fake_peer.py")

BAD_START = [
    ("elhs_plant_sim", "plant_sim", "plant.substeps:=0", "plant.substeps"),
    ("elhs_plant_sim", "plant_sim", "mode:=fast", "mode"),
    ("elhs_controller", "controller", "controller.name:=nope", "controller.name"),
    ("elhs_controller", "controller", "controller.pid.kpp:=1.0", "controller.pid.kpp"),
    ("elhs_controller", "edo", "observer.l1:=-1.0", "observer.l1"),
    ("elhs_bringup", "recorder", "recorder.flush_period_s:=2.0", "recorder.flush_period_s"),
    ("elhs_plant_sim", "plant_sim", "preset:=lab", "preset"),
    # a CAN interface that cannot be opened (no SocketCAN device "elhs"): refused at start
    ("elhs_daq_bridge", "daq_bridge", "bridge.interface:=socketcan", "bridge.interface"),
]


@pytest.mark.parametrize(("package", "exe", "override", "name"), BAD_START)
def test_bad_parameter_at_start_exits_with_one_line(
    package: str, exe: str, override: str, name: str, ros_child_env: dict[str, str]
) -> None:
    proc = subprocess.run(
        node_command(package, exe, "-p", override),
        env=ros_child_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    line = one_line_error(proc)
    assert line.startswith(f"error: {name} = "), line


def test_runtime_changes_validated_by_the_core(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    ctl = start_node(
        ros_child_env,
        "elhs_controller",
        "controller",
        "-p",
        "controller.name:=gismc_ppc_paper",
        log=tmp_path / "controller.log",
    )
    try:
        proc = subprocess.run(
            [sys.executable, str(PEER), "set_params"],
            env=ros_child_env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
        alive = ctl.poll() is None
    finally:
        stop(ctl)
    assert alive, "the controller died"
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT "))
    r = json.loads(line.removeprefix("RESULT "))
    assert not r["bad_gain"]["successful"]
    # the descriptor's range (rclpy checks it before the node's callback) or the core's
    # one-line message: either way the reason names the parameter, the value and the bound
    reason = r["bad_gain"]["reason"]
    assert "controller.pid.kp" in reason and "-1.0" in reason, reason
    assert "0.0" in reason or ">= 0" in reason or "> 0" in reason, reason
    assert not r["bad_name"]["successful"]
    assert r["bad_name"]["reason"].startswith("controller.name = 'nope': ")
    assert not r["read_only"]["successful"]
    assert r["good_gain"]["successful"] and r["kp_after"] == 60.0
    assert r["name_after_bad"] == "gismc_ppc_paper"
    assert r["commands_before_switch"] == 20
    assert r["strict_limit"]["successful"]
    assert not r["switch_refused"]["successful"]
    assert "max_switch_jump_v" in r["switch_refused"]["reason"]
    assert r["name_after_refused"] == "gismc_ppc_paper"
    assert r["loose_limit"]["successful"] and r["switch_accepted"]["successful"]
    assert r["name_after_switch"] == "pid"
