"""Benchmark of the offline tools on recorded bags (part of ``make bench``).

* ``analyze_60s_run_s``: wall time of ``python -m elhs_lab.analysis.analyze BAG`` (interpreter
  start, reading, metrics, figures and the HTML report) on a 60 s lockstep run at
  1 kHz with every topic (state, truth, command, estimate, status, /clock,
  /diagnostics: about 360 000 messages); ``analyze_60s_run_in_process_s`` is the
  same without the interpreter's start and imports, as the tool reports it.
* ``play_*``: :mod:`elhs_bringup.play` republishing 10 s of a real-time bag (1 kHz)
  at 1x, every recorded topic, into another namespace: the achieved rate of the state
  topic against the recorded one, the period's p99 and standard deviation (jitter),
  and how late messages went out against their schedule.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from elhs_lab.bags.table import read_raw

__all__ = ["bench_analysis", "bench_play"]


def bench_analyze(bag: Path) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "elhs_lab.analysis.analyze", str(bag), "--out", tmp],
            capture_output=True,
            text=True,
            timeout=600,
            check=False,
        )
        wall = time.perf_counter() - start
    if proc.returncode != 0:
        return {"analyze_error": (proc.stdout + proc.stderr)[-300:]}
    m = re.search(r"analysis: ([0-9.]+) s", proc.stdout)
    out: dict[str, Any] = {"analyze_60s_run_s": round(wall, 3)}
    if m:
        out["analyze_60s_run_in_process_s"] = float(m.group(1))
    return out


def bench_play(bag: Path, seconds: float = 10.0) -> dict[str, Any]:
    state = next((t for t in read_raw(bag) if t.type == "elhs_msgs/msg/CylinderState"), None)
    with tempfile.TemporaryDirectory() as tmp:
        stats = Path(tmp) / "play.json"
        proc = subprocess.run(
            [sys.executable, "-m", "elhs_bringup.play", str(bag), "--duration", str(seconds),
             "--remap", "/elhs=/elhs_play", "--remap", "/diagnostics=/elhs_play/diagnostics",
             "--remap", "/clock=/elhs_play/clock", "--stats", str(stats), "--quiet"],
            capture_output=True, text=True, timeout=seconds + 120, check=False,
        )  # fmt: skip
        if proc.returncode != 0 or not stats.exists():
            return {"play_error": (proc.stdout + proc.stderr)[-300:]}
        s = json.loads(stats.read_text())
    out: dict[str, Any] = {
        "play_state_rate_hz": s.get("state_rate_hz"),
        "play_state_period_us_p99": s.get("state_period_us_p99"),
        "play_state_period_jitter_us_std": s.get("state_period_jitter_us_std"),
        "play_lateness_us_p50": s.get("lateness_us_p50"),
        "play_lateness_us_p99": s.get("lateness_us_p99"),
        "play_messages_per_s": sum(s["published"].values()) / s["wall_s"] if s["wall_s"] else None,
        "play_topics": len(s["published"]),
    }
    if state is not None and state.log_ns.size > 2:
        logs = np.sort(state.log_ns)
        logs = logs[logs < logs[0] + int(seconds * 1e9)]
        recorded = (logs.size - 1) / ((logs[-1] - logs[0]) * 1e-9)
        out["play_recorded_state_rate_hz"] = recorded
        if out["play_state_rate_hz"]:
            out["play_rate_error_percent"] = 100.0 * (out["play_state_rate_hz"] / recorded - 1.0)
    return out


def bench_analysis(runs: Path, realtime_bag: str | None) -> dict[str, Any]:
    """Record a 60 s lockstep run, time its analysis; replay the real-time bag at 1x."""
    from elhs_bringup.run import make_parser, run

    argv = ["--controller", "gismc_ppc", "--duration", "60", "--out", str(runs), "--quiet"]
    _, summary = run(make_parser().parse_args(argv))
    result: dict[str, Any] = {}
    if summary.get("bag"):
        result.update(bench_analyze(Path(summary["bag"])))
    if realtime_bag:
        result.update(bench_play(Path(realtime_bag)))
    return result
