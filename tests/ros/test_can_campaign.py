"""A fault campaign on the CAN bus (docs/safety.md): a node on the loopback bus of a
lockstep run over the emulator injects what an attacker on a CAN bus can, and the
bridge refuses or flags each, and the valve never gets a command computed from it.

``can_campaign_child.py`` runs the suite's own processes (emulator, bridge, EDO and
controller, recorder) with every frame passing through it. Lockstep, so each attack
lands on a known sample whatever the scheduling; the watchdogs' real-time deadlines
have their own tests (tests/bridge/test_bridge_inputs.py, test_bridge_core.py).
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

from suite_util import decode_bag, run_child

CHILD = Path(__file__).with_name("can_campaign_child.py")
POSITION_INVALID, P1_INVALID, SAFE_ACTIVE, SAFE_HOLD = 1, 2, 64, 1024
CMD_SAFE = 4  # ValveCommand.FLAG_SAFE


def test_a_node_on_the_bus_gets_nothing_used_and_the_safe_stop_holds(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    r, _ = run_child(CHILD, [str(tmp_path)], ros_child_env, 240.0)
    run_dir = Path(r["run_dir"])
    sent = r["sent"]
    assert sorted(sent) == ["future", "jump", "over_supply", "resigned", "verbatim"], sent
    (stats_file,) = (run_dir / "stats").glob("*daq_bridge*.json")
    stats = json.loads(stats_file.read_text())
    bridge, frames = stats["bridge"], stats["frames"]
    # SampleSeq + 3000: refused by the sequence window (both frames), nothing held back
    assert bridge["seq_jump_frames"] >= 2, bridge
    # a verbatim replay of a 1-s-old frame: its alive counter is old (the frame checks): a
    # jump, or the last counter again when the frames between were a multiple of 16 (the
    # lockstep hold repeats frames while it waits, so how many is the scheduling's)
    assert frames["counter_jump"] + frames["repeated_counter"] >= 2, frames
    # the same frames re-signed with the current counter: behind the last sample
    assert bridge["old_sample_frames"] >= 2, bridge
    msgs = decode_bag(run_dir)
    states = {m.seq: m for m in msgs["/elhs/state"]}
    commands = {m.state_seq: m for m in msgs["/elhs/command"]}
    assert sorted(states) == list(range(len(states))) and len(states) >= 1400, len(states)
    # the forged samples: published with their invalid bit, answered with the safe
    # command; no other sample is flagged, none carries what was forged unflagged
    jumped = [m for m in states.values() if m.flags & POSITION_INVALID]
    assert len(jumped) == 1, [(m.seq, m.flags) for m in jumped]
    (j,) = jumped
    assert abs(j.position_m - states[j.seq - 1].position_m) > 2.5e-3
    over = [m for m in states.values() if m.flags & P1_INVALID]
    assert len(over) == 1 and over[0].p1_pa > 17.5e6, [(m.seq, m.p1_pa) for m in over]
    for m in (j, over[0]):
        cmd = commands[m.seq]
        assert cmd.flags & CMD_SAFE and cmd.voltage_v == 0.0, (m.seq, cmd.flags, cmd.voltage_v)
    assert bridge["implausible_rate"] >= 1 and bridge["implausible_range"] >= 1, bridge
    # no unflagged sample jumps from the last unflagged one (the run stays below 0.2 m/s)
    good = [m for m in states.values() if not m.flags & POSITION_INVALID]
    steps = [abs(b.position_m - a.position_m) for a, b in itertools.pairwise(good)]
    assert max(steps) < 1e-3, max(steps)
    # the intruder on command: the bridge stops, category 2, and holds the rod where it
    # was (measured position) until the end of the run, without the controller
    held = [m for m in states.values() if m.flags & SAFE_HOLD]
    assert held and held[0].seq > r["intruder_at"] - 400, (held[:1], r["intruder_at"])
    assert all(m.flags & SAFE_ACTIVE for m in held)
    assert [m.seq for m in held] == list(range(held[0].seq, max(states) + 1))
    x0 = states[held[0].seq - 1].position_m
    moved = max(abs(m.position_m - x0) for m in held)
    print(f"held {len(held)} samples within {moved * 1e3:.3f} mm")
    assert moved < 0.5e-3, moved
    status = msgs["/elhs/bridge_status"]
    assert any(f.startswith("foreign publisher on command") for f in status[-1].faults), status[-1]
    assert r["exit_codes"] and all(c == 0 for c in r["exit_codes"].values()), r["exit_codes"]
