"""A short real-time run of the suite: wall-clock 1 kHz, zero-order hold, nothing lost.

The targets of the benchmark (latency, fresh-command ratio) depend on the load of the
machine and are measured by ``make bench``; here only what must hold on any machine:
the plant ran its samples on the wall clock, every published message is in the bag,
the latency and stale-command counts are reported.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from suite_util import kill_group, one_line_error, run_suite

import elhs_bringup.run as run_module
from elhs_bringup.run import (
    DEFAULT_RT_PRIORITY,
    fifo_permitted,
    recorder_priority,
    resolve_rt_priority,
)
from elhs_core.errors import ParameterError
from elhs_lab.analysis.stalls import StallCause

# (--compose, the stats file of the plant: which process it ran in)
LAYOUTS = [
    (None, "critical_path_sim.plant_sim.json"),  # the default in real time: "all"
    ("control", "plant_sim.json"),
]


@pytest.mark.realtime
@pytest.mark.parametrize(("compose", "plant_stats"), LAYOUTS)
def test_realtime_run(
    ros_child_env: dict[str, str], tmp_path: Path, compose: str | None, plant_stats: str
) -> None:
    layout = ["--compose", compose] if compose else []
    code, run_dir, summary, text = run_suite(
        ros_child_env,
        tmp_path,
        ["--mode", "realtime", "--duration", "2", *layout, "--controller", "pid", "--quiet"],
    )
    assert summary["composed"] == (compose or "all")
    assert (run_dir / "stats" / plant_stats).exists()
    if summary["composed"] == "all":
        # the default layout: the plant, EDO and controller in one loop at SCHED_FIFO
        # where permitted; no safety event on this 2-core machine, loaded or not (a
        # host stall is a note, a stall of the suite itself fails)
        assert code == 0, text
    else:
        # another layout: stale states of the controller across a DDS hop, and stalls
        # of the loop, are its quality (make bench), never the valve side's own rules
        assert code in (0, 4), text
        quality = ("safe commands of the controller", "the suite stalled the loop")
        odd = [r for r in summary["exit_reasons"] if not any(q in r for q in quality)]
        assert not odd, summary["exit_reasons"]
        assert summary["plant"]["safe_command_steps"] == summary["plant"].get(
            "startup_safe_steps", 0
        ), "the valve side itself applied the safe command"
    t = summary["timing"]
    assert t["steps"] == 2000
    # the default layout keeps the wall-clock schedule: the median period is the loop's
    # (the rate is a make bench number: a stall pauses the simulator, and a loop that
    # falls 100 ms behind skips the ticks it missed; summary's host names each stall's
    # cause); the other layouts' ticks are make bench numbers
    if summary["composed"] == "all":
        assert abs(t["loop_period_us_p50"] - 1000.0) < 20.0, t
    host = summary["host"]
    assert host["sampled_s"] >= 1.9 and host["stall_count"] == summary["plant"].get("stalls", 0)
    assert all(st["cause"] in {c.value for c in StallCause} for st in host["stalls"])
    assert 0.0 <= t["fresh_command_ratio"] <= 1.0
    if summary["composed"] == "all":
        # the default layout hands each command over in the tick that published its
        # state: every sample's command is taken and nearly all are fresh, whatever the
        # load; the other layouts' share is a make bench number
        assert t["latency_samples"] > 1900, t
        assert t["fresh_command_ratio"] > 0.9, t
    assert summary["missing_messages"] == 0
    assert summary["mode"] == "realtime"
    assert (run_dir / "metadata.yaml").exists()
    # the default priority: in the layout all, the critical process at SCHED_FIFO 20
    # where the user may (root here), the recorder at FIFO 10 below it; else all normal
    permitted = fifo_permitted(DEFAULT_RT_PRIORITY)
    rt = DEFAULT_RT_PRIORITY if permitted and summary["composed"] == "all" else 0
    assert summary["rt_priority"] == rt
    assert summary["recorder_rt_priority"] == recorder_priority(rt) == (10 if rt else 0)
    sched = {
        f.name: json.loads(f.read_text())["scheduler"] for f in (run_dir / "stats").glob("*.json")
    }
    for name, got in sched.items():
        prio = recorder_priority(rt) if "recorder" in name else rt
        want = {"policy": "fifo", "priority": prio} if prio else None
        assert got == (want or {"policy": "other", "priority": 0}), (name, got)


def test_rt_priority_default_and_range(monkeypatch: pytest.MonkeyPatch) -> None:
    """Lockstep, or a layout with a process per node: normal priority; real time in the
    layout all: the default when permitted, else normal with a note; an explicit value
    is taken as given, within 0-99."""
    assert resolve_rt_priority(None, "lockstep", "none") == (0, "")
    assert resolve_rt_priority(None, "realtime", "control") == (0, "")
    assert resolve_rt_priority(20, "realtime", "none") == (20, "")
    assert resolve_rt_priority(0, "realtime") == (0, "")
    assert resolve_rt_priority(50, "realtime") == (50, "")
    with pytest.raises(ParameterError, match="--rt-priority"):
        resolve_rt_priority(100, "realtime")
    monkeypatch.setattr(run_module, "fifo_permitted", lambda priority: False)
    prio, note = resolve_rt_priority(None, "realtime")
    assert prio == 0 and "not permitted" in note
    monkeypatch.setattr(run_module, "fifo_permitted", lambda priority: True)
    assert resolve_rt_priority(None, "realtime") == (DEFAULT_RT_PRIORITY, "")


def test_compose_all_is_refused_in_lockstep(ros_child_env: dict[str, str]) -> None:
    """Nothing would pace a composed lockstep loop for the recorder: exit 2, one line."""
    proc = subprocess.run(
        [sys.executable, "-m", "elhs_bringup.run", "--mode", "lockstep", "--compose", "all"],
        env=ros_child_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    line = one_line_error(proc)
    assert line.startswith("error: --compose = 'all': "), line


def _summary(cause: str, duration_ms: float, timeouts: int = 0) -> dict[str, object]:
    stall = {
        "at_seq": 900,
        "duration_ms": duration_ms,
        "cause": cause,
        "steal_ms": 120.0 if cause == "host" else 0.0,
        "timeout_steps": 0,
        "beyond_timeout": duration_ms >= 50.0,
    }
    return {
        "plant": {"safe_command_steps": timeouts, "timeout_steps": timeouts},
        "host": {"stalls": [stall], "steal_s": 0.13},
    }


def test_a_host_stall_is_told_apart_from_a_stall_of_the_suite() -> None:
    from elhs_bringup.run import EXIT_SAFETY, exit_reasons, host_notes

    # the hypervisor did not run the PC for 130 ms: a note, not a failure
    s = _summary("host", 130.0)
    assert exit_reasons(s, "realtime") == []
    (note,) = host_notes(s)
    assert note.startswith("the host stalled the loop 1 time(s) (steal time"), note
    assert "130 ms" in note and "120 ms of steal" in note
    # the same stall with the loop thread running (or asleep) is the suite's: status 4
    for cause in ("busy", "blocked", "preempted", "unknown"):
        ((code, why),) = exit_reasons(_summary(cause, 130.0), "realtime")
        assert code == EXIT_SAFETY and why.startswith("the suite stalled the loop 1 time(s)")
        assert why.endswith(cause) and not host_notes(_summary(cause, 130.0))
    # shorter than the command timeout: reported in the summary only
    assert exit_reasons(_summary("busy", 20.0), "realtime") == []
    # a host stall does not excuse a timeout elsewhere
    ((code, why),) = exit_reasons(_summary("host", 130.0, timeouts=1), "realtime")
    assert code == EXIT_SAFETY and "1 command timeouts" in why


def _process_with(*args: str, timeout_s: float = 60.0) -> int:
    """The pid of the process whose command line holds every one of ``args``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for d in Path("/proc").iterdir():
            if d.name.isdigit():
                try:
                    cmdline = (d / "cmdline").read_bytes()
                except OSError:
                    continue
                if all(a.encode() in cmdline for a in args):
                    return int(d.name)
        time.sleep(0.05)
    raise AssertionError(f"no process with {args}")


@pytest.mark.realtime
def test_a_stopped_loop_is_a_stall_of_the_suite_and_the_simulator_pauses(
    ros_child_env: dict[str, str], tmp_path: Path
) -> None:
    """SIGSTOP of the critical process for 0.3 s while it steps: the plant records one
    stall, not the host's (no steal covers it; the thread neither ran nor waited), the
    simulated valve did not time out over it (the simulator paused), and the run fails
    with status 4 naming the stall."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "elhs_bringup.run", "--mode", "realtime", "--duration", "4",
         "--controller", "pid", "--quiet", "--out", str(tmp_path)],
        env=ros_child_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True,
    )  # fmt: skip
    try:
        pid = _process_with(f"stats_file:={tmp_path}", "critical_path_sim")
        end = time.monotonic() + 60.0
        while time.monotonic() < end:  # stepping: the recorder's bag grows by its samples
            bags = list(tmp_path.glob("*/*.mcap"))
            if bags and bags[0].stat().st_size > 300_000:
                break
            time.sleep(0.05)
        os.kill(pid, signal.SIGSTOP)
        time.sleep(0.3)
        os.kill(pid, signal.SIGCONT)
        out, _ = proc.communicate(timeout=120)
    finally:
        kill_group(proc)
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    summary = json.loads((run_dir / "summary.json").read_text())
    stalls = [st for st in summary["host"]["stalls"] if st["duration_ms"] >= 250.0]
    assert len(stalls) == 1, summary["host"]
    (st,) = stalls
    assert st["cause"] == "blocked" and st["loop_ran_ms"] < 50.0, st
    assert st["beyond_timeout"] and st["timeout_steps"] == 0, st
    assert summary["plant"]["timeout_steps"] == 0, summary["plant"]
    assert summary["timing"]["paused_s"] >= 0.25, summary["timing"]
    assert summary["timing"]["steps"] == 4000 and summary["missing_messages"] == 0
    assert proc.returncode == 4, out
    assert any(r.startswith("the suite stalled the loop") for r in summary["exit_reasons"]), out
