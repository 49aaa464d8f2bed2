"""Summary of a run, computed from its bag (not from any process's memory).

``python -m elhs_lab.analysis.summary runs/<run>`` reads the bag, decodes ``status``
(every sample's error, PPF bounds and command), scores it with
:func:`elhs_core.metrics.compute_metrics` (RMSE, max and mean absolute error in
mm, time outside the PPF), counts the messages of every topic and compares them
with what each publisher said it sent (``stats/*.json`` of the run folder), and
writes ``summary.json`` in the run folder.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from elhs_core.metrics import compute_metrics
from elhs_lab.analysis.latency import trace_breakdown
from elhs_lab.bags.bag import BagDecoder, read_metadata_records, read_records
from elhs_lab.bags.runstats import PLANT_NODES, node_stats, read_stats

__all__ = ["BagSeries", "compare_counts", "format_summary", "load_series", "main", "summarize"]

# Topics whose completeness is checked: everything but /diagnostics, whose last
# messages (sent while the nodes stop) legitimately miss the recorder.
UNCHECKED = ("/diagnostics",)


class BagSeries:
    """The decoded control streams of a bag (decoded with its own embedded definitions).

    Messages that cannot be decoded are counted per topic in ``undecodable`` and
    skipped; every message still counts in ``counts``.
    """

    def __init__(self, bag: Path) -> None:
        decoder = BagDecoder()
        wanted = {
            "elhs_msgs/msg/CylinderState": "states",
            "elhs_msgs/msg/ValveCommand": "commands",
            "elhs_msgs/msg/ControllerStatus": "status",
        }
        self.counts: dict[str, int] = {}
        self.raw: dict[str, list[bytes]] = {}
        self.states: list[Any] = []
        self.commands: list[Any] = []
        self.status: list[Any] = []
        for topic, type_name, _, data, schema in read_records(bag):
            self.counts[topic] = self.counts.get(topic, 0) + 1
            self.raw.setdefault(topic, []).append(data)
            book = wanted.get(type_name)
            if book is None:
                continue
            msg = decoder.decode(topic, type_name, data, schema)
            if msg is not None:
                getattr(self, book).append(msg)
        self.undecodable = dict(decoder.undecodable)
        meta = read_metadata_records(bag).get("elhs_run", {})
        self.run_metadata = meta
        params = yaml.safe_load(meta.get("parameters", "")) if meta else None
        self.params: dict[str, Any] = (params or {}).get("/**", {}).get("ros__parameters", {})


def load_series(bag: Path) -> BagSeries:
    return BagSeries(bag)


def compare_counts(
    recorded: dict[str, int], sent: dict[str, int]
) -> tuple[dict[str, dict[str, int]], int]:
    table: dict[str, dict[str, int]] = {}
    missing_total = 0
    extra_total = 0
    for topic in sorted(set(recorded) | set(sent)):
        rec = recorded.get(topic, 0)
        entry = {"recorded": rec}
        if topic in sent:
            entry["sent"] = sent[topic]
            if topic not in UNCHECKED:
                entry["missing"] = max(0, sent[topic] - rec)
                missing_total += entry["missing"]
                # recorded but never sent by the suite's publishers: somebody else's
                entry["extra"] = max(0, rec - sent[topic])
                extra_total += entry["extra"]
        table[topic] = entry
    table["_total"] = {"missing": missing_total, "extra": extra_total}
    return table, missing_total


def _sent_counts(stats: Sequence[dict[str, Any]]) -> dict[str, int]:
    sent: dict[str, int] = {}
    for s in stats:
        for topic, n in s.get("sent", {}).items():
            sent[topic] = sent.get(topic, 0) + int(n)
    return sent


def _gaps(seqs: list[int]) -> int:
    if not seqs:
        return 0
    return (max(seqs) - min(seqs) + 1) - len(set(seqs))


def summarize(run_dir: Path, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Score the run in ``run_dir`` from its bag; write and return ``summary.json``."""
    series = BagSeries(run_dir)
    p = series.params
    rate = float(p.get("loop", {}).get("rate_hz", 1000.0))
    status = sorted(series.status, key=lambda m: m.state_seq)
    seen: set[int] = set()
    rows = []
    for m in status:
        if m.state_seq in seen:  # a stale-state repeat of the same sample
            continue
        seen.add(m.state_seq)
        rows.append((m.state_seq / rate, m.error_m, m.command_v, m.ppf_upper_m, m.ppf_lower_m))
    metrics: dict[str, Any] = {}
    if len(rows) >= 2:
        a = np.array(rows, dtype=np.float64)
        metrics = compute_metrics(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4]).as_dict_mm()
    stats = read_stats(run_dir)
    table, missing = compare_counts(series.counts, _sent_counts(stats))
    extra_msgs = table.pop("_total")["extra"]
    foreign: dict[str, list[str]] = {}
    for st in stats:
        for topic, names in (st.get("foreign_publishers") or {}).items():
            foreign[topic] = sorted(set(foreign.get(topic, [])) | set(names))
    controller = node_stats(stats, "/controller")
    plant = node_stats(stats, *PLANT_NODES)
    trace = trace_breakdown(stats)
    summary: dict[str, Any] = {
        "bag": str(run_dir),
        "controller": series.run_metadata.get("controller"),
        "trajectory": series.run_metadata.get("trajectory"),
        "preset": series.run_metadata.get("preset"),
        "mode": series.run_metadata.get("mode"),
        "git_revision": series.run_metadata.get("git_revision"),
        "samples": len(rows),
        "duration_s": len(rows) / rate,
        "metrics": metrics,
        "messages": table,
        "missing_messages": missing if stats else None,
        "state_seq_gaps": _gaps([m.seq for m in series.states]),
        "command_seq_gaps": _gaps([m.state_seq for m in series.commands]),
        "extra_messages": extra_msgs if stats else None,
        "foreign_publishers": foreign,
        "plant": plant.get("counters", {}),
        "controller_counters": controller.get("counters", {}),
        "undecodable_messages": series.undecodable,
    }
    if "error" not in trace:  # real time: where the state -> command time went
        summary["trace"] = trace
    if "frames" in plant:  # over CAN: the bridge's refused inputs, by reason
        summary["bridge_refusals"] = bridge_refusals(plant)
    if extra:
        summary.update(extra)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=_json) + "\n")
    return summary


BRIDGE_SAMPLE_REFUSALS = (
    "old_sample_frames",
    "seq_jump_frames",
    "implausible_range",
    "implausible_rate",
    "implausible_non_finite",
)
"""The bridge's sequence window (frames behind the last sample or beyond the window)
and its plausibility rules (channels refused, by rule)."""


def bridge_refusals(bridge_stats: dict[str, Any]) -> dict[str, int]:
    """Every input the bridge refused, by reason, and its sequence resyncs (from its
    stats file's ``frames`` and ``bridge`` counters)."""
    frames = bridge_stats.get("frames") or {}  # the frame checks: all but these count refusals
    core = bridge_stats.get("bridge") or {}
    out = {k: int(v) for k, v in frames.items() if k not in ("received", "used")}
    out.update({k: int(core.get(k, 0)) for k in BRIDGE_SAMPLE_REFUSALS})
    out["seq_resyncs"] = int(core.get("seq_resyncs", 0))
    return out


def _json(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return str(value)


def format_summary(s: dict[str, Any]) -> str:
    m = s.get("metrics") or {}

    def num(key: str, unit: str) -> str:
        v = m.get(key)
        return f"{v:.4f} {unit}" if isinstance(v, (int, float)) else "n/a"

    lines = [
        f"run: {s.get('controller')} on {s.get('trajectory')}, preset {s.get('preset')}, "
        f"{s.get('mode')}, {s.get('duration_s', 0):g} s ({s.get('samples')} samples)",
        *([f"  gains                {s['gains']}"] if s.get("gains") else []),
        f"  RMSE                 {num('rmse_mm', 'mm')}",
        f"  max |e|              {num('max_abs_error_mm', 'mm')}",
        f"  mean |e|             {num('mean_abs_error_mm', 'mm')}",
        f"  time outside PPF     {num('time_outside_ppf_s', 's')}",
        f"  diverged             {m.get('diverged')}",
        "  messages (recorded / sent / missing):",
    ]
    for topic, e in s.get("messages", {}).items():
        lines.append(
            f"    {topic:<22} {e['recorded']:>7} / {e.get('sent', '-')!s:>7} / "
            f"{e.get('missing', '-')!s:>3}"
        )
    lines.append(f"  missing messages     {s.get('missing_messages')}")
    refused = s.get("bridge_refusals") or {}
    if any(refused.values()):
        reasons = ", ".join(f"{k} {v}" for k, v in refused.items() if v)
        lines.append(f"  bridge refused       {reasons}")
    if s.get("extra_messages"):
        lines.append(f"  recorded, not sent   {s['extra_messages']} (a foreign publisher?)")
    for topic, names in (s.get("foreign_publishers") or {}).items():
        lines.append(f"  FOREIGN PUBLISHERS   {topic}: {', '.join(names)}")
    if s.get("undecodable_messages"):
        lines.append(f"  undecodable          {s['undecodable_messages']}")
    t = s.get("timing") or {}
    if "loop_rate_hz" in t:
        label = "loop rate           " if s.get("mode") == "realtime" else "samples per wall s  "
        lines.append(f"  {label} {t['loop_rate_hz']:.2f} Hz")
    if "state_to_command_latency_us_p99" in t:
        line = (
            "  latency p50/p99/max  "
            f"{t['state_to_command_latency_us_p50']:.0f} / "
            f"{t['state_to_command_latency_us_p99']:.0f} / "
            f"{t['state_to_command_latency_us_max']:.0f} us"
        )
        if "loop_period_us_p99" in t:  # the simulator's ticks (over CAN: the emulator's)
            line += f"; period p99 {t['loop_period_us_p99']:.0f} us"
        if "fresh_command_ratio" in t:
            line += f"; fresh {t['fresh_command_ratio']:.4f}"
        lines.append(line)
    tr = s.get("trace") or {}
    if tr.get("late_commands"):
        share = tr["largest_segment_of_late"]
        worst = max(share, key=share.get)
        lines.append(
            f"  late commands        {tr['late_commands']} of {tr['samples']}; most made late "
            f"by {worst.replace('_', ' ')} ({100 * share[worst]:.0f} %)"
        )
    host = s.get("host") or {}
    if host:
        line = f"  host steal           {1e3 * host['steal_s']:.0f} ms over the run"
        if host.get("stall_count"):
            longest = max(host["stalls"], key=lambda st: st["duration_ms"])
            line += (
                f"; {host['stall_count']} stall(s) of the loop, the longest "
                f"{longest['duration_ms']:.0f} ms ({longest['cause']}, "
                f"{longest['steal_ms']:.0f} ms steal)"
            )
        lines.append(line)
    if s.get("cpu_percent"):
        lines.append(
            "  CPU                  "
            + ", ".join(f"{k} {v:.0f} %" for k, v in s["cpu_percent"].items())
        )
    if s.get("wall_time_s") is not None:
        lines.append(f"  wall time            {s['wall_time_s']:.2f} s")
    lines.append(f"  bag                  {s.get('bag')}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="elhs_lab.analysis.summary", description=__doc__.splitlines()[0]
    )
    parser.add_argument("run_dir", type=Path)
    args = parser.parse_args(argv)
    print(format_summary(summarize(args.run_dir)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
