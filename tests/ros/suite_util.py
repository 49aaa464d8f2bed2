"""Helpers of the node-suite tests: run the orchestrator, start single nodes, read bags."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config"

# One 2 s lockstep run takes about 2.5 s of stepping plus 4-6 s of start-up and
# shutdown here; the bound leaves room for a loaded machine.
RUN_TIMEOUT_S = 180.0


def run_suite(
    env: dict[str, str],
    out: Path,
    args: Sequence[str] = (),
    timeout_s: float = RUN_TIMEOUT_S,
) -> tuple[int, Path, dict[str, Any], str]:
    """``python -m elhs_bringup.run --out OUT ARGS``: (exit code, run dir, summary, output)."""
    out.mkdir(parents=True, exist_ok=True)
    before = set(out.iterdir())
    proc = subprocess.Popen(
        [sys.executable, "-m", "elhs_bringup.run", "--out", str(out), *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        text, _ = proc.communicate(timeout=timeout_s)
    finally:
        kill_group(proc)
    new = [p for p in out.iterdir() if p not in before and p.is_dir()]
    assert len(new) == 1, f"expected one run folder in {out}, got {new}; output:\n{text}"
    run_dir = new[0]
    summary_path = run_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    return proc.returncode, run_dir, summary, text


PEER = Path(__file__).with_name("fake_peer.py")


def run_child(
    script: Path, args: list[str], env: dict[str, str], timeout_s: float = 120.0
) -> tuple[dict[str, Any], subprocess.CompletedProcess[str]]:
    """A child script in its own process: the dict of its ``RESULT`` line and the
    process; fails the test with the child's output if it did not succeed."""
    proc = subprocess.run(
        [sys.executable, str(script), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT "))
    return dict(json.loads(line.removeprefix("RESULT "))), proc


def run_peer(env: dict[str, str], scenario: str, timeout_s: float = 120.0) -> dict[str, Any]:
    """``fake_peer.py SCENARIO`` in its own process: the dict of its ``RESULT`` line."""
    return run_child(PEER, [scenario], env, timeout_s)[0]


def kill_group(proc: subprocess.Popen[Any]) -> None:
    """Kill a child started with start_new_session=True and everything it started."""
    # also the grandchildren a child that died may have left behind
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    if proc.poll() is None:
        proc.wait(timeout=10)


def node_command(package: str, exe: str, *ros_args: str) -> list[str]:
    """A node executable as ``ros2 run`` would start it, with the suite's config."""
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(package)) / "lib" / package / exe
    return [
        str(path),
        "--ros-args",
        "-r",
        "__ns:=/elhs",
        "--params-file",
        str(CONFIG / "bench.yaml"),
        "--params-file",
        str(CONFIG / "nodes.yaml"),
        *ros_args,
    ]


def start_node(
    env: dict[str, str], package: str, exe: str, *ros_args: str, log: Path | None = None
) -> subprocess.Popen[Any]:
    out = open(log, "wb") if log is not None else subprocess.DEVNULL  # noqa: SIM115
    try:
        return subprocess.Popen(
            node_command(package, exe, *ros_args),
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    finally:
        if log is not None:
            out.close()  # type: ignore[union-attr]


def stop(proc: subprocess.Popen[Any], timeout_s: float = 10.0) -> int:
    """SIGINT, then SIGKILL after ``timeout_s``; the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=timeout_s)
    kill_group(proc)
    return int(proc.returncode)


def decode_bag(run_dir: Path) -> dict[str, list[Any]]:
    """Topic -> decoded messages (elhs_msgs types), in file order."""
    from rclpy.serialization import deserialize_message

    from elhs_lab.bags.bag import read_messages
    from elhs_msgs import msg as m

    types = {
        f"elhs_msgs/msg/{n}": getattr(m, n)
        for n in (
            "CylinderState",
            "ValveCommand",
            "ObserverEstimate",
            "ControllerStatus",
            "PlantGroundTruth",
            "BridgeStatus",
        )
    }
    out: dict[str, list[Any]] = {}
    for topic, type_name, _, data in read_messages(run_dir):
        cls = types.get(type_name)
        if cls is not None:
            out.setdefault(topic, []).append(deserialize_message(data, cls))
    return out


def start_emulator(
    env: dict[str, str],
    ready: Path,
    daq_port: int,
    bridge_port: int,
    extra: Sequence[str] = (),
) -> subprocess.Popen[str]:
    """The bench emulator in real time on the loopback UDP bus (``daq_port`` its own,
    ``bridge_port`` the bridge's), as the real DAQ already runs on its bus; returns once
    it has opened the bus (``ready``, its ready file, exists). ``extra``: its options."""
    from elhs_bringup.layout import EMULATOR
    from elhs_bringup.run import DEFAULT_RT_PRIORITY, emulator_argv, process_priority

    emulator = subprocess.Popen(
        emulator_argv(f"{daq_port}>{bridge_port}", "realtime", CONFIG / "bench.yaml", ready, extra),
        # a DAQ is real-time hardware: its stand-in at the SCHED_FIFO priority make run
        # gives it (elhs_bringup.run.process_priority; at normal
        # priority, beside the bridge's process at FIFO, it once went 5.4 ms without a
        # sample right after the arm: a sensor watchdog fault)
        env={**env, "ELHS_RT_PRIORITY": str(process_priority(EMULATOR, DEFAULT_RT_PRIORITY))},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    end = time.monotonic() + 30
    while not ready.exists():
        if emulator.poll() is not None or time.monotonic() > end:
            kill_group(emulator)
            raise AssertionError(f"the emulator did not open its bus: {emulator.communicate()[0]}")
        time.sleep(0.05)
    return emulator


def wait_for(predicate: Any, timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


SUITE_CHILD = Path(__file__).with_name("suite_child.py")


def run_child_scenario(scenario: str, tmp_path: Path, env: dict[str, str]) -> dict[str, Any]:
    """Run a scenario of suite_child.py (a run with a process killed) and return its
    RESULT line; fails the test with the child's output if it did not succeed."""
    return run_child(SUITE_CHILD, [scenario, str(tmp_path)], env, 180.0)[0]


def one_line_error(proc: subprocess.CompletedProcess[str], status: int = 2) -> str:
    """The one stderr line of a process that refused to start (exit ``status``)."""
    assert proc.returncode == status, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    return lines[0]


def loopback_rig_file(tmp_path: Path, bridge_port: int, daq_port: int, **bridge: Any) -> Path:
    """The template rig file (config/rigs/example.yaml) on the loopback UDP bus of an
    emulator started apart, named ``loopback``; ``bridge``: other bridge fields."""
    import yaml

    data = yaml.safe_load((CONFIG / "rigs" / "example.yaml").read_text())
    data["rig"]["name"] = "loopback"
    data["bridge"].update(interface="udp", channel=f"{bridge_port}>{daq_port}", **bridge)
    path = tmp_path / "loopback.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path
