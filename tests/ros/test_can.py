"""The whole loop closed over CAN (``--plant can``): controller nodes <-> daq_bridge <->
CAN frames (python-can-remote on 127.0.0.1) <-> the bench emulator (the core's plant).

A lockstep run over CAN must track as the offline core does within the ADC's
quantisation (the emulator's sensors go through the DBC's 16-bit signals, the same
grid as plant_sim's ADC); a short real-time run must record a complete bag with the
bridge's status.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from suite_util import decode_bag, run_suite

from elhs_core.paramfile import load_params_file
from elhs_core.params import from_mapping
from elhs_core.runner import run_closed_loop

LSB_M = 0.5 / 65536  # one count of the 16-bit position ADC over 500 mm
LSB_V = 20.0 / 65536  # one count of VALVE_SETPOINT's 16-bit setpoint over +-10 V


def test_lockstep_over_can_tracks_as_the_core_does(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    code, run_dir, summary, text = run_suite(
        ros_child_env,
        tmp_path,
        ["--plant", "can", "--controller", "pid", "--duration", "1", "--quiet"],
    )
    assert code == 0, text
    assert summary["samples"] == 1000 and summary["missing_messages"] == 0
    msgs = decode_bag(run_dir)
    states = {m.seq: m for m in msgs["/elhs/state"]}
    commands = {m.state_seq: m.voltage_v for m in msgs["/elhs/command"]}
    assert sorted(states) == list(range(1000)) == sorted(commands)
    assert "/elhs/truth" not in msgs  # a bench has no ground truth
    # every refusal reason of the bridge is counted, and a clean bus refuses nothing
    # (the lockstep hold's repeats of a sample are no refusal)
    refusals = summary["bridge_refusals"]
    assert {"bad_crc", "counter_jump", "old_sample_frames", "seq_jump_frames"} <= set(refusals)
    assert not any(refusals.values()), refusals
    status = msgs["/elhs/bridge_status"]
    assert status and status[-1].frames_received > 2000
    assert status[-1].rejected_bad_crc == 0 and status[-1].rejected_counter_jump == 0

    params = from_mapping(load_params_file(run_dir / "params.yaml"))
    offline = run_closed_loop(params)
    x_can = np.array([states[k].position_m for k in range(1000)])
    u_can = np.array([commands[k] for k in range(1000)])
    x_core = offline.series["position_m"][:1000]
    u_core = offline.series["command_v"][:1000]
    assert np.max(np.abs(x_can - x_core)) <= LSB_M, "position beyond one ADC count"
    # the valve got what the controller computed (no limit was active on this run)
    applied = np.array([states[k].valve_command_v for k in range(1, 1000)])
    assert np.array_equal(applied, u_can[:-1])
    rms_can = float(np.sqrt(np.mean((u_can - u_core) ** 2)))
    assert rms_can <= 1e-3, f"commands differ from the core's by {rms_can:.3g} V RMS"


@pytest.mark.realtime
def test_realtime_run_over_can_records_a_complete_bag(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    code, run_dir, summary, text = run_suite(
        ros_child_env,
        tmp_path,
        [
            "--plant",
            "can",
            "--mode",
            "realtime",
            "--controller",
            "pid",
            "--duration",
            "2",
            "--quiet",
        ],
    )
    # 4: safety events (a late command on this shared 2-core machine) are reported,
    # never hidden; anything else is a failure
    assert code in (0, 4), text
    assert summary["missing_messages"] == 0, text
    msgs = decode_bag(run_dir)
    assert len(msgs["/elhs/state"]) == 2000
    assert len(msgs["/elhs/command"]) >= 2000
    status = msgs["/elhs/bridge_status"]
    assert summary["composed"] == "all"  # the default in real time: one critical process
    assert (run_dir / "stats" / "critical_path_can.daq_bridge.json").exists()
    assert len(status) >= 20  # 20 Hz for 2 s
    assert any(s.state == 1 for s in status)  # armed through the service
    assert status[-1].faults == [] or code == 4
    # every sample carries the setpoint the emulated DAQ drove the valve with over its
    # period (its SetpointCounter), not the bridge's belief: late valve frames included
    truth = np.load(run_dir / "stats" / "emulator_truth.npz")
    x = np.array([m.position_m for m in msgs["/elhs/state"]])
    u = np.array([m.valve_command_v for m in msgs["/elhs/state"]])
    if len(truth["position_m"]) == 0:
        # the emulator never stepped: its output never came on (a fault at the arm, exit
        # 4), and every sample must say the valve was at null
        assert code == 4 and np.all(u == 0.0), text
        return
    off = _offset(x, truth["position_m"])  # truth step j <-> the bag's sample j + off
    j = np.arange(len(truth["position_m"]))
    j = j[(j + off + 1 >= 0) & (j + off + 1 < len(u))]
    driven = truth["valve_command_applied_v"][j]
    recorded = u[j + off + 1]  # the sample at the end of step j's period
    assert len(j) > 500  # the emulator's steps after the arm, nearly all in the bag
    assert code == 4 or np.abs(driven).max() > 0.02  # a clean run moved the valve
    wrong = np.abs(recorded - driven) > 2 * LSB_V
    assert wrong.mean() <= 1e-3, (
        f"{wrong.sum()} of {len(j)} samples wrong",
        j[wrong],
        recorded[wrong],
        driven[wrong],
        off,
    )


def _offset(x_bag: np.ndarray, x_truth: np.ndarray) -> int:
    """The shift that lays the emulator's steps on the bag's samples (positions equal
    within the ADC's quantisation): truth index j is bag index j + shift."""
    best = (np.inf, 0)
    need = min(len(x_bag), len(x_truth)) // 2  # samples in common, at least
    # every shift leaving that much in common: the emulator's record starts at the arm,
    # anywhere in the bag (a late arm: far into it)
    for shift in range(need - len(x_truth), len(x_bag) - need + 1):
        lo, hi = max(0, -shift), min(len(x_truth), len(x_bag) - shift)
        if hi - lo < need:
            continue
        err = float(np.sqrt(np.mean((x_bag[lo + shift : hi + shift] - x_truth[lo:hi]) ** 2)))
        best = min(best, (err, shift))
    assert best[0] < 2 * LSB_M, (
        f"the bag's positions ({len(x_bag)}) match no shift of the emulator's ({len(x_truth)}):"
        f" {best}"
    )
    return best[1]


def test_lockstep_over_canopen_with_the_cia408_valve(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    """``--plant canopen``: the valve is a CiA 408 device (state machine, RPDO + SYNC)."""
    code, run_dir, summary, text = run_suite(
        ros_child_env,
        tmp_path,
        ["--plant", "canopen", "--controller", "pid", "--duration", "1", "--quiet"],
    )
    assert code == 0, text
    assert summary["samples"] == 1000 and summary["missing_messages"] == 0
    assert summary["plant"]["fresh_command_steps"] == 1000, summary["plant"]
    assert summary["plant"]["faults_latched"] == 0
    log = (run_dir / "logs" / "daq_bridge.log").read_text()
    assert "armed" in log and "run complete" in log
    # tracking like the DAQ backend's (the setpoint's 16-bit scaling differs a little)
    assert summary["metrics"]["rmse_mm"] < 2.5 and not summary["metrics"]["diverged"]
