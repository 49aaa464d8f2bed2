"""Benchmark of the real-time node suite: ``python -m elhs_bringup.bench --out results/bench.json``.

``make bench`` runs it after the core's benchmark; it merges its keys into the JSON
file (other keys are kept). In one run:

1. 30 s of ``gismc_ppc`` on eq. 37 in real time, the configuration ``make run
   MODE=realtime`` uses (``--clean-runs``, default 10, such runs in all:
   ``realtime_30s_runs_clean`` of ``realtime_30s_runs`` exited 0,
   ``realtime_30s_stalls`` and ``realtime_30s_longest_stall_ms`` of the loop with
   ``realtime_30s_stall_causes`` (:mod:`elhs_lab.analysis.stalls`),
   ``realtime_30s_host_steal_s``; the keys below are the first run's): the critical
   path (plant, EDO, controller) composed in one process with direct hand-over
   (``--compose all``), the recorder in another; the critical process at SCHED_FIFO
   priority ``--rt-priority`` (default 20; 0 for none). Keys:
   ``loop_rate_hz`` (samples per wall second), ``loop_period_us_p99``,
   ``state_to_command_latency_us_p50/_p99/_max`` (plant publishes state k -> plant
   receives command k, one monotonic clock), ``fresh_command_ratio`` (steps whose
   command came from the previous state), ``recorder_missing_messages``,
   ``cpu_percent_per_process``, ``cpu_percent_total``.
   ``layouts``: 10 s of each process layout (``none``: a process per node;
   ``control``: EDO + controller in one; ``all``) with the same priority: the same
   keys, and ``trace`` (:func:`elhs_lab.analysis.latency.trace_breakdown`, in each run's
   summary: where the time from a state to its command goes, and which segment made
   each late command late); the default layout's entry is the 10 s run of step 2.
2. The same 10 s run in real time and in lockstep: ``rmse_realtime_mm``,
   ``rmse_lockstep_mm``.
3. The loop closed over CAN (``--plant can``, the default layout ``all``: bridge, EDO
   and controller in one process, the emulator apart, 10 s): ``can_loop_rate_hz``,
   ``can_fresh_command_ratio``, ``can_state_to_command_latency_us_p50/_p99``,
   ``bridge_frame_to_state_us_p50/_p99`` (last sensor frame of a sample received ->
   ``state`` published), ``bridge_command_to_frame_us_p50/_p99`` (``command`` received
   -> valve frame sent), ``can_exit_status``, ``can_cpu_percent_per_process``;
   ``can_layouts``: the same for the layout ``control`` beside it.
4. The floor, :mod:`elhs_bringup.pingpong`, 10 s at 1 kHz with the same message sizes,
   QoS, executor and priority: ``rclpy_pingpong_rtt_us_p50/_p99`` and
   ``state_to_command_latency_p99_over_pingpong_rtt_p99``; ``pingpong_variants``: the
   same floor with a bounded message type, with it and Fast DDS data sharing allowed
   (config/fastdds_datasharing.xml; the segments it made are counted), and with both
   nodes in one process (intra-process delivery).

``--variants`` adds 10 s real-time runs without real-time priority under
``suite_variants``. ``--markdown
PATH`` renders the merged JSON file as Markdown (:mod:`elhs_lab.perf.page`; ``make
bench`` writes docs/benchmarks-results.md).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from elhs_bringup.bench_analysis import bench_analysis
from elhs_bringup.layout import COMPOSE
from elhs_bringup.run import make_parser, run, workspace_root
from elhs_core.metrics import percentile
from elhs_core.node_params import BridgeParams
from elhs_lab.bags.runstats import node_stats, read_stats
from elhs_lab.perf import page as benchreport
from elhs_lab.revision import git_revision

__all__ = ["bench_pingpong", "bench_suite", "main"]


def _run(
    out: Path,
    mode: str,
    duration: float,
    compose: str | None,
    rt: int,
    controller: str,
    plant: str = "sim",
    node_set: Sequence[str] = (),
) -> dict[str, Any]:
    argv = [
        *[a for item in node_set for a in ("--node-set", item)],
        "--plant",
        plant,
        "--controller",
        controller,
        "--duration",
        str(duration),
        "--mode",
        mode,
        "--rt-priority",
        str(rt),
        "--out",
        str(out),
        "--quiet",
    ]
    if compose:
        argv += ["--compose", compose]
    code, summary = run(make_parser().parse_args(argv))
    summary["exit_status"] = code
    return summary


def suite_keys(s: dict[str, Any]) -> dict[str, Any]:
    """The suite keys of one real-time run's summary."""
    t = s.get("timing", {})
    return {
        "layout": s.get("composed"),
        "loop_rate_hz": t.get("loop_rate_hz"),
        "loop_period_us_p99": t.get("loop_period_us_p99"),
        "state_to_command_latency_us_p50": t.get("state_to_command_latency_us_p50"),
        "state_to_command_latency_us_p99": t.get("state_to_command_latency_us_p99"),
        "state_to_command_latency_us_max": t.get("state_to_command_latency_us_max"),
        "fresh_command_ratio": t.get("fresh_command_ratio"),
        "recorder_missing_messages": s.get("missing_messages"),
        "cpu_percent_per_process": s.get("cpu_percent"),
        "cpu_percent_total": sum((s.get("cpu_percent") or {}).values()) or None,
        "rmse_mm": (s.get("metrics") or {}).get("rmse_mm"),
        "bag": s.get("bag"),
        "exit_status": s.get("exit_status"),
        "exit_reasons": s.get("exit_reasons"),
        "trace": s.get("trace"),
        "stalls": (s.get("host") or {}).get("stall_count"),
        "longest_stall_ms": (s.get("host") or {}).get("longest_stall_ms"),
        "host_steal_s": (s.get("host") or {}).get("steal_s"),
    }


def bench_clean_runs(
    out: Path, runs: int, duration: float, rt: int, controller: str, first: dict[str, Any]
) -> dict[str, Any]:
    """``runs`` real-time runs of ``make run MODE=realtime`` (the default layout),
    ``first`` (a summary's suite keys) among them: how many exit 0, the loop's stalls
    and their causes, the host's steal."""
    rows = [first]
    for i in range(1, runs):
        print(f"bench: real-time run {i + 1} of {runs}, {duration:g} s", flush=True)
        s = _run(out, "realtime", duration, None, rt, controller)
        rows.append({**suite_keys(s), "stall_causes": _causes(s)})
    return {
        "realtime_30s_runs": len(rows),
        "realtime_30s_runs_clean": sum(1 for r in rows if r.get("exit_status") == 0),
        "realtime_30s_stalls": sum(int(r.get("stalls") or 0) for r in rows),
        "realtime_30s_longest_stall_ms": max(
            (float(r.get("longest_stall_ms") or 0.0) for r in rows), default=0.0
        ),
        "realtime_30s_stall_causes": _merge_causes(r.get("stall_causes") or {} for r in rows),
        "realtime_30s_host_steal_s": round(sum(float(r.get("host_steal_s") or 0) for r in rows), 3),
        "realtime_30s_runs_detail": [
            {
                k: r.get(k)
                for k in (
                    "exit_status",
                    "exit_reasons",
                    "stalls",
                    "longest_stall_ms",
                    "stall_causes",
                    "host_steal_s",
                    "loop_period_us_p99",
                    "rmse_mm",
                )
            }
            for r in rows
        ],
    }


def _causes(s: dict[str, Any]) -> dict[str, int]:
    out: dict[str, int] = {}
    for st in (s.get("host") or {}).get("stalls", []):
        out[st["cause"]] = out.get(st["cause"], 0) + 1
    return out


def _merge_causes(parts: Any) -> dict[str, int]:
    out: dict[str, int] = {}
    for part in parts:
        for k, n in part.items():
            out[k] = out.get(k, 0) + int(n)
    return out


def bench_suite(
    out: Path, duration: float, compose: str | None, rt: int, controller: str
) -> dict[str, Any]:
    s = _run(out, "realtime", duration, compose, rt, controller)
    return {**suite_keys(s), "stall_causes": _causes(s)}


def bench_can(
    out: Path,
    duration: float,
    rt: int,
    controller: str,
    compose: str | None = None,
    sim: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The real-time loop closed over CAN (bridge + emulator on UDP over 127.0.0.1, the
    layout ``compose``, default ``all``) with the bridge's default watchdogs (a rig's):
    the ``can_*`` and ``bridge_*`` keys; with ``sim`` (the summary of the same run on
    the simulated plant) the tracking against it."""
    b = BridgeParams()
    timeouts = (
        f"bridge.command_timeout_s={b.command_timeout_s:g}",
        f"bridge.sensor_timeout_s={b.sensor_timeout_s:g}",
    )
    s = _run(out, "realtime", duration, compose, rt, controller, plant="emulator")
    metrics = s.get("metrics") or {}
    cpu = s.get("cpu_percent") or {}
    result: dict[str, Any] = {
        "can_layout": s.get("composed"),
        "can_exit_status": s.get("exit_status"),
        "can_exit_reasons": s.get("exit_reasons"),
        "can_cpu_percent_per_process": cpu,
        # the process of the bridge: the critical path composed, or the bridge alone
        "can_cpu_percent_critical": cpu.get("critical_path_can", cpu.get("daq_bridge")),
        "can_rmse_mm": metrics.get("rmse_mm"),
        "can_max_error_mm": metrics.get("max_abs_error_mm"),
        "can_bridge_timeouts": list(timeouts),
    }
    ref = (sim or {}).get("metrics") or {}
    for key, metric in (("rmse", "rmse_mm"), ("max_error", "max_abs_error_mm")):
        if ref.get(metric) and metrics.get(metric) is not None:
            result[f"can_{key}_ratio_to_sim"] = metrics[metric] / ref[metric]
    stats = read_stats(Path(str(s.get("bag", ""))))
    ctl = node_stats(stats, "/controller")
    if ctl:
        result["can_stale_safe_commands"] = int(ctl.get("counters", {}).get("stale_commands", 0))
    st = node_stats(stats, "/daq_bridge")
    if not st:
        return result
    result["can_trace"] = s.get("trace")
    c = st.get("counters", {})
    result["can_bridge_faults"] = int(c.get("faults_latched", 0))
    wall = float(st.get("wall_time_s") or 0.0)
    if wall > 0:
        result["can_loop_rate_hz"] = (int(st.get("samples", 0)) - 1) / wall
    steps = int(c.get("steps", 0))
    if steps:
        result["can_fresh_command_ratio"] = int(c.get("fresh_command_steps", 0)) / steps
    for key, values in (
        ("can_state_to_command_latency_us", st.get("latencies_us") or []),
        ("bridge_frame_to_state_us", st.get("frame_to_state_us") or []),
        ("bridge_command_to_frame_us", st.get("command_to_frame_us") or []),
    ):
        if values:
            result[f"{key}_p50"] = percentile(values, 50)
            result[f"{key}_p99"] = percentile(values, 99)
    return result


def bench_can_chain() -> dict[str, Any]:
    """The composed CAN chain's CPU per sample, bare and with one subscriber
    (:mod:`elhs_bringup.chain_bench`): the ``can_chain_*`` keys."""
    out: dict[str, Any] = {}
    for key, extra in (("", []), ("_subscribed", ["--subscribed"])):
        done = subprocess.run(
            [sys.executable, "-m", "elhs_bringup.chain_bench", *extra],
            capture_output=True,
            text=True,
            timeout=300,
        )
        lines = [ln for ln in done.stdout.splitlines() if ln.startswith("{")]
        if done.returncode != 0 or not lines:
            out[f"can_chain{key}_error"] = (done.stderr.strip().splitlines() or ["failed"])[-1]
            continue
        r = json.loads(lines[-1])
        out[f"can_chain_cpu_us_per_sample{key}"] = r["cpu_us_per_sample"]
        out[f"can_chain{key}_faults"] = r["faults"]
    return out


def bench_publish() -> dict[str, Any]:
    """A sample's four stream publishes as objects and as :mod:`elhs_ros.cdr` bytes
    (:mod:`elhs_bringup.publish_bench`): the ``publish_us_per_sample_*`` keys."""
    done = subprocess.run(
        [sys.executable, "-m", "elhs_bringup.publish_bench"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("{")]
    if done.returncode != 0 or not lines:
        return {"publish_error": (done.stderr.strip().splitlines() or ["failed"])[-1]}
    return dict(json.loads(lines[-1]))


def bench_commission(runs: Path) -> dict[str, Any]:
    """``make commission`` against the bench emulator (the rig's DAQ started apart, the
    rod mid-stroke, no load), with the example rig file's default watchdogs: how long the
    whole procedure takes and where it ended (the ``commission_*`` keys)."""
    import yaml

    from elhs_bringup.layout import EMULATOR
    from elhs_bringup.run import (
        DEFAULT_RT_PRIORITY,
        START_TIMEOUT_S,
        emulator_argv,
        free_port,
        process_priority,
    )
    from elhs_core.rig import load_rig

    root = workspace_root()
    folder = runs / "commission"
    folder.mkdir(parents=True, exist_ok=True)
    bridge_port, daq_port = free_port(), free_port()
    rig = yaml.safe_load((root / "config" / "rigs" / "example.yaml").read_text())
    rig["rig"]["name"] = "bench_emulator"
    rig["bridge"].update(interface="udp", channel=f"{bridge_port}>{daq_port}")
    rig_file = folder / "bench_emulator.yaml"
    rig_file.write_text(yaml.safe_dump(rig, sort_keys=False))
    load_rig(rig_file)
    ready = folder / "emulator.ready"
    ready.unlink(missing_ok=True)
    env = {**os.environ, "ELHS_RT_PRIORITY": str(process_priority(EMULATOR, DEFAULT_RT_PRIORITY))}
    mid_stroke = ["--set", "plant.initial_position_m=0.01", "--set", "plant.load=false"]
    emulator = subprocess.Popen(
        emulator_argv(
            f"{daq_port}>{bridge_port}", "realtime", root / "config" / "bench.yaml", ready,
            mid_stroke,
        ),
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        end = time.monotonic() + START_TIMEOUT_S
        while not ready.exists() and time.monotonic() < end and emulator.poll() is None:
            time.sleep(0.05)
        started = time.monotonic()
        done = subprocess.run(
            [sys.executable, "-m", "elhs_bringup.commission", "--rig", str(rig_file),
             "--out", str(folder / "out")],
            capture_output=True, text=True, timeout=600,
        )  # fmt: skip
        took = time.monotonic() - started
    finally:
        emulator.terminate()
        emulator.wait(timeout=10)
    reports = sorted((folder / "out").glob("*/*/commission.json"))
    if not reports:
        return {"commission_error": (done.stdout + done.stderr).strip().splitlines()[-1:]}
    report = json.loads(reports[-1].read_text())
    failed = next((st for st in report["steps"] if not st["passed"]), None)
    return {
        "commission_s": round(took, 1),
        "commission_exit_status": done.returncode,
        "commission_steps_passed": sum(st["passed"] for st in report["steps"]),
        "commission_failed_step": None
        if failed is None
        else f"{failed['step']}: {failed['message']}",
    }


PINGPONG_VARIANTS = (
    # (name, layout: two processes or one, --message, Fast DDS data sharing allowed)
    ("processes_unbounded", "processes", "unbounded", False),
    ("processes_bounded", "processes", "bounded", False),
    ("processes_bounded_datasharing", "processes", "bounded", True),
    ("one_process_unbounded", "both", "unbounded", False),
)
DATASHARING_PROFILES = "config/fastdds_datasharing.xml"


def run_pingpong(
    duration: float,
    rt: int,
    layout: str,
    message: str,
    datasharing: bool = False,
    env: dict[str, str] | None = None,
) -> dict[str, Any]:
    """One ping-pong: ``layout`` ``processes`` (echo apart) or ``both`` (one process);
    ``datasharing``: the endpoints take their QoS from :data:`DATASHARING_PROFILES`
    (rmw_fastrtps otherwise turns data sharing off); ``env``: of the processes (default
    this one's)."""
    env = dict(os.environ if env is None else env)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if rt:
        env["ELHS_RT_PRIORITY"] = str(rt)
    if datasharing:
        env["RMW_FASTRTPS_USE_QOS_FROM_XML"] = "1"
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(workspace_root() / DATASHARING_PROFILES)
    mod = [sys.executable, "-m", "elhs_bringup.pingpong"]
    with tempfile.TemporaryDirectory() as tmp:
        stats = Path(tmp) / "stats" / "ping.json"
        args = ["--duration", str(duration), "--message", message]
        role = "ping" if layout == "processes" else "both"
        echo = None
        if layout == "processes":
            echo = subprocess.Popen(
                [*mod, "echo", "--message", message], env=env, stdout=subprocess.DEVNULL
            )
        try:
            ping = subprocess.run(
                [*mod, role, *args, "--ros-args", "-p", f"stats_file:={stats}"],
                env=env,
                timeout=duration + 60,
                check=False,
            )
        finally:
            if echo is not None:
                echo.terminate()
                try:
                    echo.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    echo.kill()
        data = node_stats(read_stats(Path(tmp)), "/pingpong_ping")
    if ping.returncode != 0 or not data:
        return {"error": f"ping exited {ping.returncode}"}
    rtt = data["rtt_us"]
    return {
        "layout": layout,
        "message": message,
        "datasharing_allowed": datasharing,
        "rtt_us_p50": percentile(rtt, 50),
        "rtt_us_p99": percentile(rtt, 99),
        "rtt_us_max": max(rtt),
        "pings": data["pings"],
        "lost": data["pings"] - len(rtt),
        "period_us_p99": percentile(data["periods_us"], 99),
        "datasharing_segments": data.get("datasharing_segments", 0),
    }


def bench_pingpong(duration: float, rt: int) -> dict[str, Any]:
    """The floor (two processes, the suite's messages) under the historic keys, and the
    transports side by side under ``pingpong_variants``."""
    variants = {
        name: run_pingpong(duration, rt, layout, message, datasharing)
        for name, layout, message, datasharing in PINGPONG_VARIANTS
    }
    floor = variants["processes_unbounded"]
    if "error" in floor:
        return {"rclpy_pingpong_error": floor["error"], "pingpong_variants": variants}
    return {
        "rclpy_pingpong_rtt_us_p50": floor["rtt_us_p50"],
        "rclpy_pingpong_rtt_us_p99": floor["rtt_us_p99"],
        "rclpy_pingpong_rtt_us_max": floor["rtt_us_max"],
        "rclpy_pingpong_lost": floor["lost"],
        "rclpy_pingpong_period_us_p99": floor["period_us_p99"],
        "pingpong_variants": variants,
    }


def bench_rt_throttling(priority: int, seconds: float = 3.0) -> dict[str, Any]:
    """:mod:`elhs_lab.analysis.rt_throttling` in a process of its own: what a SCHED_FIFO thread
    that takes a whole CPU loses to the kernel's real-time budget."""
    cmd = [sys.executable, "-m", "elhs_lab.analysis.rt_throttling", "--seconds", f"{seconds:g}"]
    cmd += ["--priority", str(max(1, priority))]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 30)
    if done.returncode != 0:
        return {"rt_throttling": {"error": done.stderr.strip()[-500:]}}
    probe = json.loads(done.stdout)
    return {
        "rt_throttling": probe,
        "rt_throttling_gaps_per_s": probe.get("gaps_per_s"),
        "rt_throttling_gap_ms_max": probe.get("gap_ms_max"),
        "rt_throttling_not_run_ms_per_s": probe.get("not_run_ms_per_s"),
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="elhs_bringup.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/bench.json")
    parser.add_argument("--duration", type=float, default=30.0, help="real-time run (s)")
    parser.add_argument("--rt-priority", type=int, default=20)
    parser.add_argument("--variants", action="store_true")
    parser.add_argument(
        "--clean-runs", type=int, default=10, help="real-time runs counted for exit 0 (>= 1)"
    )
    parser.add_argument("--runs", default="runs/bench", help="where the bench runs go")
    parser.add_argument("--markdown", type=Path, help="also write the results page here")
    args = parser.parse_args(argv)
    revision = git_revision(workspace_root())  # of the tree measured, before any page is written
    controller = "gismc_ppc"
    runs = Path(args.runs)
    compose = None  # the default layout of a real-time run
    started = time.monotonic()
    print(f"bench: {controller}, {args.duration:g} s real time -> {runs}/", flush=True)
    result: dict[str, Any] = bench_suite(runs, args.duration, compose, args.rt_priority, controller)
    result.update(
        bench_clean_runs(
            runs, args.clean_runs, args.duration, args.rt_priority, controller, dict(result)
        )
    )
    print("bench: the kernel's real-time throttling (a SCHED_FIFO spinner, 3 s)", flush=True)
    result.update(bench_rt_throttling(args.rt_priority))
    print("bench: 10 s real time vs lockstep", flush=True)
    rt10 = _run(runs, "realtime", 10.0, compose, args.rt_priority, controller)
    ls10 = _run(runs, "lockstep", 10.0, compose, 0, controller)
    result["rmse_realtime_mm"] = (rt10.get("metrics") or {}).get("rmse_mm")
    result["rmse_lockstep_mm"] = (ls10.get("metrics") or {}).get("rmse_mm")
    result["lockstep_wall_time_s_10s_run"] = ls10.get("wall_time_s")
    print("bench: analysis of a 60 s lockstep run; replay of the real-time bag at 1x", flush=True)
    result.update(bench_analysis(runs, result.get("bag")))
    print("bench: the other process layouts, 10 s each", flush=True)
    result["layouts"] = {
        layout: bench_suite(runs, 10.0, layout, args.rt_priority, controller)
        for layout in COMPOSE
        if layout != rt10.get("composed")
    }
    result["layouts"][str(rt10.get("composed"))] = suite_keys(rt10)  # the default's 10 s run
    print("bench: the real-time loop over CAN (bridge + emulator), 10 s", flush=True)
    result.update(bench_can(runs, 10.0, args.rt_priority, controller, sim=rt10))
    print("bench: the loop over CAN, layout control, 10 s", flush=True)
    result["can_layouts"] = {
        "control": bench_can(runs, 10.0, args.rt_priority, controller, compose="control", sim=rt10)
    }
    print("bench: the CAN chain's CPU per sample (bare, with a subscriber)", flush=True)
    result.update(bench_can_chain())
    print("bench: a sample's four publishes, objects against CDR bytes", flush=True)
    result.update(bench_publish())
    print("bench: make commission against the emulator (the default watchdogs)", flush=True)
    result.update(bench_commission(runs))
    print("bench: rclpy ping-pong floor (four transports, 10 s each)", flush=True)
    result.update(bench_pingpong(10.0, args.rt_priority))
    p99 = result.get("state_to_command_latency_us_p99")
    floor = result.get("rclpy_pingpong_rtt_us_p99")
    if p99 and floor:
        result["state_to_command_latency_p99_over_pingpong_rtt_p99"] = p99 / floor
    if args.variants:
        variants = {}
        for name, comp, rt in (
            ("all_no_rt_priority", "all", 0),
            ("control_no_rt_priority", "control", 0),
            ("none_no_rt_priority", "none", 0),
        ):
            print(f"bench: variant {name}", flush=True)
            variants[name] = bench_suite(runs, 10.0, comp, rt, controller)
        result["suite_variants"] = variants
    result["suite_bench_config"] = {
        "controller": controller,
        "trajectory": "sine",
        "duration_s": args.duration,
        "layout": result.get("layout"),
        "rt_priority": args.rt_priority,
        "executor": "EventsExecutor, spin_once loop",
        "qos": "reliable, volatile, keep_last (writers 5000, control readers 10)",
        "bench_wall_time_s": round(time.monotonic() - started, 1),
        "processor_count": os.cpu_count() or 0,
        "git_revision": revision,
        "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    merged: dict[str, Any] = {}
    if out.exists():
        try:
            merged = json.loads(out.read_text())
        except json.JSONDecodeError:
            merged = {}
    merged.update(result)
    out.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    if args.markdown is not None:
        benchreport.write(merged, args.markdown)
    for key in (
        "loop_rate_hz",
        "loop_period_us_p99",
        "state_to_command_latency_us_p50",
        "state_to_command_latency_us_p99",
        "state_to_command_latency_us_max",
        "fresh_command_ratio",
        "recorder_missing_messages",
        "rmse_realtime_mm",
        "rmse_lockstep_mm",
        "rclpy_pingpong_rtt_us_p50",
        "rclpy_pingpong_rtt_us_p99",
        "state_to_command_latency_p99_over_pingpong_rtt_p99",
        "analyze_60s_run_s",
        "play_state_rate_hz",
        "play_state_period_jitter_us_std",
    ):
        print(f"  {key:<52} {result.get(key)}")
    print(f"  cpu_percent_per_process {result.get('cpu_percent_per_process')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
