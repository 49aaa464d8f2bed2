"""A short real-time run of the suite: wall-clock 1 kHz, zero-order hold, nothing lost.

The targets of the benchmark (latency, fresh-command ratio) depend on the load of the
machine and are measured by ``make bench``; here only what must hold on any machine:
the plant ran its samples on the wall clock, every published message is in the bag,
the latency and stale-command counts are reported.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from suite_util import one_line_error, run_suite

import elhs_bringup.run as run_module
from elhs_bringup.run import DEFAULT_RT_PRIORITY, fifo_permitted, resolve_rt_priority
from elhs_core.errors import ParameterError

# (--compose, the stats file of the plant: which process it ran in)
LAYOUTS = [
    (None, "critical_path_sim.plant_sim.json"),  # the default in real time: "all"
    ("control", "plant_sim.json"),
]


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
    # exit 4 only for stale-state safe commands of the controller (a late state on this
    # shared machine: reported, never hidden); any other reason fails the test
    assert code in (0, 4), text
    if code == 4:
        assert (
            summary["exit_reasons"]
            == [r for r in summary["exit_reasons"] if "safe commands of the controller" in r]
            and len(summary["exit_reasons"]) == 1
        ), summary["exit_reasons"]
        assert summary["plant"]["safe_command_steps"] == summary["plant"].get(
            "startup_safe_steps", 0
        ), "the valve side itself applied the safe command"
    t = summary["timing"]
    assert t["steps"] == 2000
    # the ticks keep the wall-clock schedule: the median period is the loop's; and over
    # the run the rate is 1 kHz unless the plant reported a resynchronisation (this
    # shared VM stalled for over 100 ms: the ticks it missed are skipped, not caught up)
    assert abs(t["loop_period_us_p50"] - 1000.0) < 20.0, t
    if summary["plant"].get("resyncs", 0) == 0:
        assert abs(t["loop_rate_hz"] - 1000.0) < 20.0, t
    assert t["latency_samples"] > 1500
    assert 0.5 < t["fresh_command_ratio"] <= 1.0
    assert summary["missing_messages"] == 0
    assert summary["mode"] == "realtime"
    assert (run_dir / "metadata.yaml").exists()
    # the default priority: in the layout all, the critical process at SCHED_FIFO 20
    # where the user may (root here), the recorder at normal priority; else all normal
    permitted = fifo_permitted(DEFAULT_RT_PRIORITY)
    rt = DEFAULT_RT_PRIORITY if permitted and summary["composed"] == "all" else 0
    assert summary["rt_priority"] == rt
    sched = {
        f.name: json.loads(f.read_text())["scheduler"] for f in (run_dir / "stats").glob("*.json")
    }
    for name, got in sched.items():
        want = {"policy": "fifo", "priority": rt} if rt and "recorder" not in name else None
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
