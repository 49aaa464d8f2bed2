"""Safe commands: invalid and stale state, bad and missing commands, a killed
controller, Ctrl-C.

Real processes (own domain, LOCALHOST discovery); ``fake_peer.py`` plays the other
side where a test needs to inject faults.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from suite_util import (
    decode_bag,
    kill_group,
    run_child_scenario,
    run_peer,
    start_node,
    stop,
    wait_for,
)

from elhs_core.paramfile import load_params_file
from elhs_core.params import from_mapping

ROOT = Path(__file__).resolve().parents[2]
CHILD = Path(__file__).with_name("suite_child.py")
STATUS_STALE = 8  # ControllerStatus.FLAG_STALE_STATE
STATE_SAFE_ACTIVE, STATE_CMD_INVALID, STATE_CMD_TIMEOUT, STATE_SAFE_HOLD = 64, 128, 256, 1024


def _daq() -> tuple[int, Any]:
    """The preset's DAQ output side: (I/O latency in samples, DAC quantiser): the ground
    truth's valve_command_applied_v of sample k + latency is the DAC of what the valve
    side applied over the step to sample k (the state's valve_command_v)."""
    plant = from_mapping(load_params_file(ROOT / "config" / "bench.yaml")).plant
    q = 2.0 * plant.rated_voltage_v / 2**plant.dac_bits if plant.dac_bits else 0.0
    return plant.io_latency_samples, (lambda v: round(v / q) * q) if q else (lambda v: v)


@pytest.mark.realtime
def test_stale_state_gives_the_safe_command_within_5_ms(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    args = (
        "-p",
        "mode:=realtime",
        "-p",
        "controller.name:=pid",
        "-p",
        "controller_node.stale_timeout_s:=0.002",
    )
    # real-time priority, as on a real-time box: on this 2-core machine other jobs
    # otherwise delay the wake-ups by milliseconds
    env = {**ros_child_env, "ELHS_RT_PRIORITY": "20"}
    procs = [
        start_node(env, "elhs_controller", "edo", *args, log=tmp_path / "edo.log"),
        start_node(env, "elhs_controller", "controller", *args, log=tmp_path / "ctl.log"),
    ]
    try:
        r = run_peer(env, "stale_state")
        assert all(p.poll() is None for p in procs), "a node died"
    finally:
        for p in procs:
            stop(p)
    # the loop answers with real commands while the states come (how many of them in
    # time is the scheduling's: a state whose estimate comes more than 2 ms late is
    # stale). A NaN or implausible state is answered with the safe command in
    # test_attacks (lockstep: every sample, whatever the scheduling).
    assert r["good_answers"] >= 1, r
    # no state for stale_timeout_s (2 ms) -> safe command, FLAG_STALE_STATE, within 5 ms
    # of the last state. The delay measured here includes the hop back to this peer, so
    # a loop slower than 3 ms for its normal answers (their p99 round trip: state out,
    # estimate, command back) widens the transport part to that round trip; and the time
    # the hypervisor did not run this VM over the test (steal, /proc/stat) adds to it.
    assert r["stale_voltage"] == 0.0 and r["stale_status_flags"] & STATUS_STALE, r
    bound = 0.002 + max(0.003, r["answer_delay_p99_s"]) + r["steal_s"]
    assert r["stale_delay_s"] <= bound, (bound, r)


def test_plant_replaces_bad_commands_by_the_safe_command(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    plant = start_node(
        ros_child_env,
        "elhs_plant_sim",
        "plant_sim",
        "-p",
        "plant_sim.steps:=20",
        "-p",
        "plant_sim.autostart_delay_s:=0.5",
        log=tmp_path / "plant.log",
    )
    try:
        r = run_peer(ros_child_env, "plant_commands")
    finally:
        stop(plant)
    flags = {int(k): v for k, v in r["flags"].items()}
    valve = {int(k): v for k, v in r["valve"].items()}
    applied = {int(k): v for k, v in r["applied"].items()}
    latency, dac = _daq()
    for k in (4, 6, 8):  # the samples after the NaN, Inf and 50 V commands
        assert flags[k] & STATE_CMD_INVALID and flags[k] & STATE_SAFE_ACTIVE, (k, flags[k])
        assert valve[k] == 0.0
        assert applied[k + latency] == 0.0
    for k in (2, 10):
        assert not flags[k] & (STATE_CMD_INVALID | STATE_SAFE_ACTIVE)
        assert valve[k] == 1.0
        assert applied[k + latency] == dac(1.0)


@pytest.mark.realtime
def test_plant_goes_safe_when_commands_stop(ros_child_env: dict[str, str], tmp_path: Path) -> None:
    plant = start_node(
        ros_child_env,
        "elhs_plant_sim",
        "plant_sim",
        "-p",
        "mode:=realtime",
        "-p",
        "plant_sim.steps:=2000",
        "-p",
        "plant_sim.autostart_delay_s:=0.5",
        log=tmp_path / "plant.log",
    )
    try:
        r = run_peer(ros_child_env, "plant_timeout")
    finally:
        stop(plant)
    states = r["states"]
    late = [f for seq, f in states if seq >= 150]  # 100 ms after the last command
    assert late and all(f & STATE_CMD_TIMEOUT and f & STATE_SAFE_ACTIVE for f in late)
    early = [f for seq, f in states if 5 <= seq < 45]
    assert sum(1 for f in early if not f & STATE_SAFE_ACTIVE) >= 30


@pytest.mark.realtime
def test_killed_controller_drives_the_valve_safe_and_the_bag_stays_readable(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    result = run_child_scenario("kill_controller", tmp_path, ros_child_env)
    codes = result["exit_codes"]
    assert codes["controller"] == -signal.SIGKILL
    assert codes["plant_sim"] == 0 and codes["recorder"] == 0 and codes["edo"] == 0
    run_dir = Path(result["run_dir"])
    assert (run_dir / "metadata.yaml").exists()
    msgs = decode_bag(run_dir)
    states = msgs["/elhs/state"]
    # the last command the plant got may be one the recorder did not (the kill came
    # between its two deliveries): the safe stop starts at most a sample later
    last_cmd = max(m.state_seq for m in msgs["/elhs/command"])
    after = [m for m in states if m.seq > last_cmd + 2]
    assert len(after) >= 5, "the plant did not keep stepping on the safe command"
    # the plant's own safe stop, without the controller: category 2 (the simulated
    # sensor is trusted), the rod held where it was, the hold within its clamp
    want = STATE_CMD_TIMEOUT | STATE_SAFE_ACTIVE | STATE_SAFE_HOLD
    assert all(m.flags & want == want for m in after)
    stop = from_mapping(load_params_file(run_dir / "params.yaml")).safe_stop
    assert all(abs(m.valve_command_v) <= stop.hold_max_v for m in after)
    truth = {m.seq: m.valve_command_applied_v for m in msgs["/elhs/truth"]}
    latency, dac = _daq()
    assert all(
        truth[m.seq + latency] == dac(m.valve_command_v) for m in after if m.seq + latency in truth
    )
    where = {m.seq: m.position_m for m in msgs["/elhs/truth"]}
    moved = max(abs(where[m.seq] - where[after[0].seq]) for m in after if m.seq in where)
    assert moved < 0.5e-3, moved


@pytest.mark.realtime
def test_ctrl_c_shuts_down_cleanly_with_metadata(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "elhs_bringup.run", "--duration", "60", "--out", str(tmp_path)],
        env=ros_child_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:

        def running() -> bool:
            runs = list(tmp_path.glob("*/stats"))
            return bool(runs) and any(runs[0].parent.glob("*.mcap")) and _plant_started(runs[0])

        wait_for(running, 60.0, "the run to start")
        time.sleep(2.0)
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
        out, _ = proc.communicate(timeout=60)
    finally:
        kill_group(proc)
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    assert (run_dir / "metadata.yaml").exists(), out
    summary = json.loads((run_dir / "summary.json").read_text())
    assert all(code == 0 for code in summary["exit_codes"].values()), summary["exit_codes"]
    assert summary["samples"] > 500
    assert summary["missing_messages"] == 0


def _plant_started(stats_dir: Path) -> bool:
    log = stats_dir.parent / "logs" / "plant_sim.log"
    mcap = next(stats_dir.parent.glob("*.mcap"), None)
    return log.exists() and mcap is not None and mcap.stat().st_size > 200_000
