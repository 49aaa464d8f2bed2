"""The topic attacks of docs/safety.md, each from a separate rclpy process against real
node processes.

Real DDS (own domain, LOCALHOST discovery), nodes started as the suite starts them;
``fake_peer.py`` plays the attacker, or the named source the nodes trust when a test
needs to inject one bad message into an otherwise good stream. Each test asserts what
the valve got (``truth.valve_command_applied_v``, the state's ``valve_command_v`` and
flags) and the nodes' counters.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from suite_util import (
    decode_bag,
    kill_group,
    node_command,
    one_line_error,
    run_peer,
    start_node,
    stop,
)

from elhs_bringup.run import EXIT_BAD_PARAMETER, EXIT_INTRUDER
from elhs_core.paramfile import load_params_file
from elhs_core.params import from_mapping

# CylinderState flags
SAFE_ACTIVE, CMD_INVALID, CMD_TIMEOUT, CMD_REFUSED, SAFE_HOLD = 64, 128, 256, 512, 1024
# ValveCommand / ControllerStatus / ObserverEstimate flags
CMD_SAFE = 4
STATUS_INVALID_STATE, STATUS_SAFE = 16, 32
EST_FAULT, EST_RESET = 1, 2
ERROR = 2  # diagnostic_msgs/DiagnosticStatus.ERROR

PLANT = ("elhs_plant_sim", "plant_sim")
EDO = ("elhs_controller", "edo")
CONTROLLER = ("elhs_controller", "controller")


def _int_keys(d: dict[str, Any]) -> dict[int, Any]:
    return {int(k): v for k, v in d.items()}


def _one_line_exit_2(env: dict[str, str], package: str, exe: str, *args: str) -> str:
    proc = subprocess.run(
        node_command(package, exe, *args), env=env, capture_output=True, text=True, timeout=60
    )
    return one_line_error(proc)


# -- 4. an impostor on `command` ---------------------------------------------------------


@pytest.mark.realtime
@pytest.mark.parametrize("compose", ["none", "all"])
def test_impostor_on_command_never_drives_the_valve_and_the_run_fails(
    ros_child_env: dict[str, str], tmp_path: Path, compose: str
) -> None:
    """``none``: the impostor's messages reach the plant's subscription and are refused;
    ``all`` (the real-time default): the plant takes commands only by the direct call
    from its own process, and the graph guard still sees the intruder: safe, exit 5."""
    run = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "elhs_bringup.run",
            "--compose",
            compose,
            "--mode",
            "realtime",
            "--controller",
            "pid",
            # Table 2's gentle gains: the controller's own commands stay below 4 V, so
            # that the impostor's 5 V would stand out (the tuned PID saturates at 10 V
            # after the safe command held the rod while the reference moved on)
            "--gains",
            "paper",
            "--duration",
            "6",  # the impostor's window of 4000 states fits if it joins by state 1900
            "--quiet",
            "--out",
            str(tmp_path),
        ],
        env=ros_child_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        r = run_peer(ros_child_env, "impostor")
        out, _ = run.communicate(timeout=120)
    finally:
        kill_group(run)
    sent = r["sent"]
    # it published (how long its publisher lasted is the scheduling's: it answers the
    # states it sees, over a window of 4000; beside a CPU hog it saw 318-1791 of its
    # first 2500 only, starved at normal priority); the refusal below must come before
    # its last message, whatever that window was
    assert len(sent) >= 100, ("the impostor did not get to publish", sent[:20])
    # what the valve applied: the ground truth of every sample, from the bag
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    msgs = decode_bag(run_dir)
    truth = {m.seq: m.valve_command_applied_v for m in msgs["/elhs/truth"]}
    summary = json.loads((run_dir / "summary.json").read_text())
    assert len(truth) >= 5900, (len(truth), summary.get("missing_messages"), summary["timing"], out)
    assert 5.0 not in truth.values()
    assert all(abs(v) < 4.0 for v in truth.values()), max(truth.values(), key=abs)
    # and what the states say it applied: never 5 V; from the plant's first refusal of
    # the intruder (when discovery has matched the impostor's writer: no message of it
    # can be used before, the guard reads the matched count first; how soon is the
    # scheduling's, 0-161 samples here, 1160 with a CPU hog beside the test) until it
    # left: the safe command, refused, every sample. The intruder's refusal is the safe
    # command with FLAG_COMMAND_REFUSED alone; a refusal of one of the controller's own
    # commands by the sequence window (late beside a CPU hog) sets FLAG_COMMAND_REFUSED
    # on a sample that applies the held command, so it does not mark the guard in force
    states = {m.seq: m for m in msgs["/elhs/state"]}
    assert all(m.valve_command_v != 5.0 for m in states.values())
    verdict = SAFE_ACTIVE | CMD_REFUSED | CMD_TIMEOUT | CMD_INVALID
    refused_from = min(
        k
        for k, m in states.items()
        if k >= sent[0] and m.flags & verdict == SAFE_ACTIVE | CMD_REFUSED
    )
    print(f"first refusal {refused_from - sent[0]} samples after the first foreign message")
    assert refused_from < sent[-1], (refused_from, sent[-1])
    during = [states[k] for k in range(refused_from, sent[-1]) if k in states]
    assert len(during) == sent[-1] - refused_from  # the bag holds each of those states
    # the safe stop of a trusted position: category 2, the valve side's own position
    # hold, never above its clamp, never the impostor's 5 V
    params = from_mapping(load_params_file(run_dir / "params.yaml"))
    hold_max = params.safe_stop.hold_max_v
    bad = [(m.seq, m.valve_command_v) for m in during if not abs(m.valve_command_v) <= hold_max]
    assert not bad, (sent[0], sent[-1], bad[:20])
    want = SAFE_ACTIVE | CMD_REFUSED | SAFE_HOLD
    bad = [(m.seq, m.flags) for m in during if m.flags & want != want]
    assert not bad, bad[:20]
    # the plant's input lags the valve side by the DAQ's I/O latency: the last command
    # before the refusal (the controller's, < 4 V above) is still in that pipe
    lag = params.plant.io_latency_samples
    late = [(m.seq, truth[m.seq]) for m in during[lag:] if not abs(truth[m.seq]) <= hold_max]
    assert not late, late[:20]
    # and the rod stayed where it was when the stop began (docs/safety.md: it drifted into
    # the lower end stop at 0 V), the true position, every sample of the window
    where = {m.seq: m.position_m for m in msgs["/elhs/truth"]}
    moved = max(abs(where[m.seq] - where[refused_from]) for m in during)
    print(f"the rod held within {moved * 1e3:.3f} mm over {len(during)} samples")
    assert moved < 0.5e-3, moved
    # the plant named the intruder on /diagnostics, at ERROR level
    assert r["plant_max_level"] == ERROR, r["plant_error_messages"]
    assert any("/impostor" in m for m in r["plant_error_messages"]), r["plant_error_messages"]
    assert "/impostor" in r["plant_values"].get("foreign publishers /elhs/command", "")
    # refused and counted: what reached the plant while the topic was not trusted (none:
    # the impostor's and the controller's; all: the controller's, the impostor's never
    # reach it). How many did is the scheduling's: a keep-last reader on a loaded
    # machine drops some, and a sample is refused (flagged above) whether or not a
    # command came for it.
    refused = int(summary["plant"]["foreign_commands"])  # the plant's final counters
    assert refused > 0, summary["plant"]
    # and the run does not end as if nothing happened: status 5 (foreign publisher),
    # said in one line and in the summary
    assert run.returncode == EXIT_INTRUDER, out
    # (its node may show as unnamed while discovery was naming it)
    foreign = summary["foreign_publishers"]
    assert list(foreign) == ["/elhs/command"] and "/impostor" in foreign["/elhs/command"]
    assert set(foreign["/elhs/command"]) <= {"/impostor", "unknown node"}, foreign
    assert summary["exit_status"] == EXIT_INTRUDER
    failed = [ln for ln in out.splitlines() if ln.startswith("run: FAILED (5)")]
    assert len(failed) == 1 and "/impostor" in failed[0], out


# -- 2. one message must never lock the loop out --------------------------------------------


def test_one_future_command_does_not_lock_out_the_controller(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    """The peer is the named controller (`/elhs/controller`, so its commands are trusted)
    of a lockstep plant; among its good commands one has state_seq = 5 + 1e6."""
    stats = tmp_path / "plant.json"
    plant = start_node(
        ros_child_env,
        *PLANT,
        "-p",
        "plant_sim.steps:=30",
        "-p",
        "plant_sim.autostart_delay_s:=0.5",
        "-p",
        f"stats_file:={stats}",
        log=tmp_path / "plant.log",
    )
    try:
        r = run_peer(ros_child_env, "future_command")
    finally:
        code = stop(plant)
    assert code == 0
    states = _int_keys(r["states"])
    applied = _int_keys(r["applied"])
    sent = _int_keys(r["sent"])
    assert sorted(states) == list(range(30))
    # every later real command reached the valve, exactly: the valve side's applied
    # command of sample k+1 is the command for sample k
    for k in range(29):
        flags, valve_v = states[k + 1]
        assert valve_v == sent[k], (k, valve_v, sent[k])
        assert not flags & (SAFE_ACTIVE | CMD_INVALID | CMD_TIMEOUT), (k + 1, flags)
        # the refusal is flagged on the sample after it, and only there
        assert bool(flags & CMD_REFUSED) == (k + 1 == 6), (k + 1, flags)
    # the plant's input (truth; after the DAQ's DAC and I/O latency, when the preset
    # models them) never saw the 9 V and kept following the real commands
    assert max(abs(v) for v in applied.values()) < 0.3, applied
    assert applied[29] > 0.2
    counters = json.loads(stats.read_text())["counters"]
    assert counters["future_commands"] == 1
    assert counters["safe_command_steps"] == 0 and counters["timeout_steps"] == 0
    assert counters["fresh_command_steps"] == counters["steps"] == 30


def _control_nodes(env: dict[str, str], tmp_path: Path) -> list[subprocess.Popen[Any]]:
    args = ("-p", "controller.name:=pid", "-p", "diagnostics_period_s:=0.2")
    return [
        start_node(env, *EDO, *args, log=tmp_path / "edo.log"),
        start_node(env, *CONTROLLER, *args, log=tmp_path / "controller.log"),
    ]


def _run_against_control_nodes(
    env: dict[str, str], tmp_path: Path, scenario: str
) -> dict[str, Any]:
    procs = _control_nodes(env, tmp_path)
    try:
        r = run_peer(env, scenario)
        assert all(p.poll() is None for p in procs), "a node died"
    finally:
        codes = [stop(p) for p in procs]
    assert codes == [0, 0]
    return r


def test_one_future_state_does_not_lock_out_the_edo_and_controller(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    """The peer is the named plant (`/elhs/plant_sim`) of the real EDO and controller in
    lockstep; just before state 30 it sends one state with seq 30 + 1e6."""
    r = _run_against_control_nodes(ros_child_env, tmp_path, "future_state")
    cmds = _int_keys(r["commands"])
    ests = _int_keys(r["estimates"])
    assert not [k for k in cmds if k >= 1_000_000], "the jump was answered"
    assert not [k for k in ests if k >= 1_000_000], "the jump was estimated"
    # every real state, before and after the jump, got one real (not safe) command
    assert sorted(cmds) == list(range(80))
    for k, answers in cmds.items():
        assert len(answers) == 1, (k, answers)
        voltage, flags = answers[0]
        assert not flags & CMD_SAFE and math.isfinite(voltage), (k, answers)
    assert sorted(ests) == list(range(80))
    assert all(not f & EST_FAULT for f, _ in ests.values())
    assert r["controller"]["seq_jumps"] == "1" and r["edo"]["seq_jumps"] == "1"
    assert r["controller"]["invalid_states"] == "0" and r["edo"]["invalid_states"] == "0"


# -- 3. a measurement is plausible before it is used ------------------------------------------


def test_implausible_positions_give_the_safe_command_and_the_edo_recovers(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    """The named plant sends a finite, unflagged 1e6 m at sample 40, a NaN at 55 and a
    step glitch inside the range (0.03 m, 10 mm away) at sample 70 among a slow sine
    (lockstep: every sample is answered, whatever the scheduling)."""
    r = _run_against_control_nodes(ros_child_env, tmp_path, "implausible_state")
    cmds = _int_keys(r["commands"])
    status = _int_keys(r["status"])
    ests = _int_keys(r["estimates"])
    assert sorted(cmds) == sorted(ests) == list(range(100))
    for bad in (40, 55, 70):
        # the controller answers that very sample with the safe command
        assert cmds[bad] == [[0.0, cmds[bad][0][1]]] and cmds[bad][0][1] & CMD_SAFE, cmds[bad]
        assert status[bad] & STATUS_INVALID_STATE and status[bad] & STATUS_SAFE, status[bad]
        # the EDO does not use it, and re-initialises on the next valid sample
        assert ests[bad][0] & EST_FAULT, ests[bad]
        assert ests[bad + 1][0] & EST_RESET and not ests[bad + 1][0] & EST_FAULT, ests[bad + 1]
    for k in set(range(100)) - {40, 55, 70}:
        assert len(cmds[k]) == 1 and not cmds[k][0][1] & CMD_SAFE, (k, cmds[k])
        assert not ests[k][0] & EST_FAULT, (k, ests[k])
    # within a few samples the differentiator's velocity is physical again
    # (the sine moves at <= 0.032 m/s)
    late = [
        k
        for k in range(100)
        if k not in (40, 55, 70) and not 40 < k <= 45 and not 55 < k <= 60 and not 70 < k <= 75
    ]
    assert all(abs(ests[k][1]) < 1.0 for k in late), {k: ests[k][1] for k in late}
    assert r["controller"]["invalid_states"] == "3" and r["edo"]["invalid_states"] == "3"


# -- 5. bad data ---------------------------------------------------------------------------


def test_undecodable_states_are_counted_and_nothing_crashes(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    r = _run_against_control_nodes(ros_child_env, tmp_path, "garbage_state")
    n = r["garbage_sent"]
    for node in ("edo", "controller"):
        assert r[node].get("undecodable /elhs/state") == str(n), (node, r[node])
    # the good states around the garbage were all answered with real commands
    cmds = _int_keys(r["commands"])
    assert sorted(cmds) == list(range(20))
    assert all(not flags & CMD_SAFE for _, flags in cmds.values()), (cmds, r["controller"])


def test_unknown_node_parameter_names_the_closest_and_exits_2(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    line = _one_line_exit_2(ros_child_env, *PLANT, "-p", "plant_sim.command_timeout:=0.01")
    assert line.startswith("error: plant_sim.command_timeout = 0.01: "), line
    assert "plant_sim.command_timeout_s" in line, line
    # the orchestrator: caught before any process starts, no run folder left
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "elhs_bringup.run",
            "--node-set",
            "plant_sim.command_timeout=0.01",
            "--out",
            str(tmp_path / "runs"),
        ],
        env=ros_child_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == EXIT_BAD_PARAMETER, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "plant_sim.command_timeout_s" in lines[0], lines
    runs = tmp_path / "runs"
    assert not runs.exists() or not any(runs.iterdir())


# -- 6. describe ----------------------------------------------------------------------------


def test_running_nodes_describe_their_parameters(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    procs = [
        start_node(ros_child_env, *PLANT, "-p", "plant_sim.autostart:=false", log=tmp_path / "p"),
        start_node(ros_child_env, *CONTROLLER, log=tmp_path / "c"),
    ]
    try:
        r = run_peer(ros_child_env, "describe")
    finally:
        for p in procs:
            stop(p)
    double = 3  # rcl_interfaces/ParameterType.PARAMETER_DOUBLE
    timeout = r["plant_sim"]["plant_sim.command_timeout_s"]
    assert timeout["type"] == double and timeout["read_only"] and not timeout["dynamic_typing"]
    assert "safe command" in timeout["description"] and timeout["description"].endswith("[s]")
    assert timeout["floating_point_range"] == [[1e-4, 10.0, 0.0]]
    kp = r["controller"]["controller.pid.kp"]
    assert kp["type"] == double and not kp["read_only"], kp
    assert kp["description"] and kp["floating_point_range"][0][0] == 0.0, kp
    for node in ("plant_sim", "controller"):
        mass = r[node]["model.mass_kg"]
        assert mass["type"] == double and mass["read_only"], (node, mass)
        assert mass["description"].endswith("[kg]"), mass
        assert mass["floating_point_range"] and mass["floating_point_range"][0][0] >= 0.0
    jump = r["controller"]["controller_node.max_switch_jump_v"]
    assert not jump["read_only"] and jump["floating_point_range"] == [[0.0, 20.0, 0.0]]
    assert jump["description"].endswith("[V]")


# -- 1. the safe command is not a tuning knob ------------------------------------------------


def test_safe_command_is_no_parameter_and_a_switch_toward_it_is_always_taken(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    line = _one_line_exit_2(ros_child_env, *CONTROLLER, "-p", "controller.safe_command_v:=9.0")
    assert line.startswith("error: controller.safe_command_v = 9.0: "), line
    ctl = start_node(
        ros_child_env,
        *CONTROLLER,
        "-p",
        "controller.name:=pid",
        "-p",
        "controller.pid.kp:=500.0",
        # the peer's rod sits 2 mm off the trajectory's start: without a bumpless start
        # that is an error of 2 mm, so that the commands before the switch are not ~0 V
        "-p",
        "trajectory.start_tolerance_m:=1.0",
        log=tmp_path / "controller.log",
    )
    try:
        r = run_peer(ros_child_env, "safe_command")
        alive = ctl.poll() is None
    finally:
        stop(ctl)
    assert alive
    assert not r["runtime_safe_command"]["successful"], r["runtime_safe_command"]
    assert r["strict_limit"]["successful"]
    # a bigger gain (away from the safe command) is refused by max_switch_jump_v = 0...
    assert not r["away_from_safe"]["successful"]
    assert "max_switch_jump_v" in r["away_from_safe"]["reason"]
    # ...a smaller one (toward it) is taken although it jumps the command by > 0 V
    assert r["toward_safe"]["successful"], r["toward_safe"]
    cmds = _int_keys(r["commands"])
    before, after = cmds[9][0], cmds[10][0]
    assert abs(after) < abs(before) and abs(before - after) > 0.1, (before, after)
    assert not cmds[10][1] & CMD_SAFE
