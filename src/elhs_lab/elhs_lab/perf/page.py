"""The benchmark page, generated from ``results/bench.json``: docs/benchmarks-results.md.

``python -m elhs_lab.perf.benchmarks`` (the core) and ``python -m elhs_bringup.bench`` (the node
suite) write it with ``--markdown PATH`` after merging their keys into the JSON file,
so the page always shows what the last ``make bench`` measured on its machine. Keys
that were not measured yet are left out. ``python -m elhs_lab.perf.page JSON MD``
renders the page again from a JSON file without measuring anything.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["main", "render", "write"]

Format = Callable[[Any], str]


def _num(digits: int) -> Format:
    def fmt(value: Any) -> str:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return str(value)
        return f"{value:.{digits}f}"

    return fmt


def _cpu(value: Any) -> str:
    if not isinstance(value, Mapping):
        return str(value)
    return ", ".join(f"{name} {pct:g}" for name, pct in value.items())


US, RATIO, RATE, MM = _num(1), _num(3), _num(3), _num(4)

# (key in bench.json, what it is, unit, format)
Row = tuple[str, str, str, Format]

CORE_ROWS: list[Row] = [
    ("control_step_us_median", "estimator + gismc_ppc step, median", "us", US),
    ("control_step_us_p99", "estimator + gismc_ppc step, p99", "us", US),
    ("control_step_us_median_paper_law", "estimator + printed law step, median", "us", US),
    ("plant_step_us_median", "1 ms of the bench plant (10 RK4 sub-steps), median", "us", US),
    ("plant_step_us_p99", "1 ms of the bench plant, p99", "us", US),
    ("plant_step_us_median_paper", "1 ms of the paper plant (eq. 1), median", "us", US),
    ("plant_kernel_compiled", "plant kernel compiled by numba", "", str),
    ("offline_realtime_factor", "offline loop, pid on eq. 37, bench plant", "x real time", _num(1)),
    ("offline_realtime_factor_paper", "offline loop, pid on eq. 37, paper plant", "x real time",
     _num(1)),
]  # fmt: skip

SUITE_ROWS: list[Row] = [
    ("loop_rate_hz", "samples per wall second", "Hz", RATE),
    ("loop_period_us_p99", "plant tick period, p99", "us", US),
    ("state_to_command_latency_us_p50", "state k sent -> command k received, p50", "us", US),
    ("state_to_command_latency_us_p99", "state k sent -> command k received, p99", "us", US),
    ("state_to_command_latency_us_max", "state k sent -> command k received, max", "us", US),
    ("fresh_command_ratio", "steps with the command of the previous sample", "", RATIO),
    ("recorder_missing_messages", "sent minus recorded, control topics", "", str),
    ("exit_status", "exit status of the run (0: clean; 4: safety events, e.g. stale states)",
     "", str),
    ("cpu_percent_per_process", "CPU while stepping (100 = one core)", "%", _cpu),
    ("rmse_realtime_mm", "RMSE, 10 s in real time", "mm", MM),
    ("rmse_lockstep_mm", "RMSE, the same 10 s in lockstep", "mm", MM),
    ("lockstep_wall_time_s_10s_run", "wall time of the 10 s lockstep run (stepping)", "s",
     _num(2)),
    ("rclpy_pingpong_rtt_us_p50", "bare rclpy ping-pong round trip, p50", "us", US),
    ("rclpy_pingpong_rtt_us_p99", "bare rclpy ping-pong round trip, p99", "us", US),
    ("rclpy_pingpong_rtt_us_max", "bare rclpy ping-pong round trip, max", "us", US),
    ("rclpy_pingpong_lost", "ping-pong: pings without an answer", "", str),
    ("state_to_command_latency_p99_over_pingpong_rtt_p99", "suite latency p99 / ping-pong p99",
     "", _num(2)),
]  # fmt: skip

CLEAN_ROWS: list[Row] = [
    ("realtime_30s_runs", "real-time runs of the default layout (`make run MODE=realtime`)",
     "", str),
    ("realtime_30s_runs_clean", "of them, exit 0", "", str),
    ("realtime_30s_stalls", "stalls of the loop (a tick 5 ms or more late), all runs", "", str),
    ("realtime_30s_longest_stall_ms", "the longest stall", "ms", _num(1)),
    ("realtime_30s_stall_causes", "stalls by cause (`elhs_lab.analysis.stalls`)", "", str),
    ("realtime_30s_host_steal_s", "host steal time over the runs (all CPUs)", "s", _num(3)),
    ("rt_throttling_gaps_per_s", "a SCHED_FIFO thread taking a whole CPU: its gaps of 2 ms "
     "or more (the kernel's real-time throttling, `elhs_lab.analysis.rt_throttling`)", "1/s",
     _num(1)),
    ("rt_throttling_gap_ms_max", "its longest gap", "ms", _num(1)),
    ("rt_throttling_not_run_ms_per_s", "its time not run", "ms per s", _num(1)),
]  # fmt: skip

CAN_ROWS: list[Row] = [
    ("can_loop_rate_hz", "samples per wall second", "Hz", RATE),
    ("can_fresh_command_ratio", "valve frames computed from the latest sample", "", RATIO),
    ("can_state_to_command_latency_us_p50", "state k published -> command k received, p50",
     "us", US),
    ("can_state_to_command_latency_us_p99", "state k published -> command k received, p99",
     "us", US),
    ("bridge_frame_to_state_us_p50", "last sensor frame received -> state published, p50",
     "us", US),
    ("bridge_frame_to_state_us_p99", "last sensor frame received -> state published, p99",
     "us", US),
    ("bridge_command_to_frame_us_p50", "command received -> valve frame sent, p50", "us", US),
    ("bridge_command_to_frame_us_p99", "command received -> valve frame sent, p99", "us", US),
    ("can_layout", "process layout (`--compose`)", "", str),
    ("can_exit_status", "exit status of the run", "", str),
    ("can_exit_reasons", "why", "", str),
    ("can_cpu_percent_per_process", "CPU while stepping (100 = one core)", "%", _cpu),
    ("can_cpu_percent_critical", "CPU of the bridge's process (the critical path)", "%",
     _num(1)),
    ("can_bridge_timeouts", "the bridge's watchdogs (its defaults, a rig's)", "", str),
    ("can_bridge_faults", "faults the bridge latched", "", str),
    ("can_stale_safe_commands", "the controller's stale-state safe commands", "", str),
    ("can_rmse_mm", "RMSE", "mm", MM),
    ("can_max_error_mm", "largest tracking error", "mm", MM),
    ("can_rmse_ratio_to_sim", "RMSE against the same run on the simulated plant", "x",
     _num(2)),
    ("can_max_error_ratio_to_sim", "largest error against the same run on the simulated plant",
     "x", _num(2)),
    ("can_chain_cpu_us_per_sample", "the composed chain's CPU per sample, nobody subscribed "
     "(`elhs_bringup.chain_bench`; 1000 = a whole core at 1 kHz)", "us", US),
    ("can_chain_cpu_us_per_sample_subscribed", "the same, one subscriber to its four topics "
     "(as the recorder)", "us", US),
    ("publish_us_per_sample_object_subscribed", "a sample's four stream publishes as "
     "message objects, one subscriber (`elhs_bringup.publish_bench`, 1 kHz)", "us", US),
    ("publish_us_per_sample_cdr_subscribed", "the same four as `elhs_ros.cdr` bytes (what "
     "the nodes publish)", "us", US),
    ("publish_us_per_sample_object", "as objects, nobody subscribed", "us", US),
    ("publish_us_per_sample_cdr", "as CDR bytes, nobody subscribed", "us", US),
    ("commission_s", "`make commission` against the emulator, the whole procedure "
     "(default watchdogs)", "s", _num(1)),
    ("commission_steps_passed", "its steps passed (of 6)", "", str),
    ("commission_failed_step", "the step it stopped at, and why", "", str),
]  # fmt: skip

OTHER_ROWS: list[Row] = [
    ("cpu_percent_total", "node suite CPU in total, real time (100 = one core)", "%", _num(1)),
    ("analyze_60s_run_s", "analysing a 60 s run, figures and report included", "s", _num(2)),
    ("identify_60s_s", "identifying the plant from a 60 s bag, report included", "s", _num(1)),
    ("play_state_rate_hz", "play at 1x: achieved state rate", "Hz", RATE),
    ("play_state_period_jitter_us_std", "play at 1x: state period jitter (std)", "us", US),
    ("dask_speedup_2_vs_1", "tuning evaluations, 2 dask workers against 1", "x", _num(2)),
    ("tuning_runs_per_s_1_worker", "tuning runs per second, 1 worker", "1/s", _num(1)),
    ("tuning_runs_per_s_2_workers", "tuning runs per second, 2 workers", "1/s", _num(1)),
]  # fmt: skip

VARIANT_COLUMNS: list[Row] = [
    ("state_to_command_latency_us_p50", "latency p50", "us", US),
    ("state_to_command_latency_us_p99", "latency p99", "us", US),
    ("state_to_command_latency_us_max", "latency max", "us", US),
    ("loop_period_us_p99", "tick p99", "us", US),
    ("fresh_command_ratio", "fresh", "", RATIO),
    ("cpu_percent_total", "CPU total", "%", _num(1)),
    ("cpu_percent_per_process", "CPU", "%", _cpu),
]

SEGMENT_NAMES = {
    "plant_to_edo": "plant -> EDO",
    "edo_to_controller": "EDO -> controller",
    "controller_law": "control law",
    "controller_to_plant": "controller -> plant",
}


def _table(results: Mapping[str, Any], rows: Sequence[Row]) -> list[str]:
    present = [r for r in rows if results.get(r[0]) is not None]
    if not present:
        return []
    out = ["| quantity | value | unit | key |", "|---|---|---|---|"]
    for key, what, unit, fmt in present:
        out.append(f"| {what} | {fmt(results[key])} | {unit} | `{key}` |")
    return out


def _context(ctx: Mapping[str, Any]) -> str:
    return "; ".join(f"{k} = {ctx[k]}" for k in sorted(ctx))


def render(results: Mapping[str, Any]) -> str:
    """The Markdown page of a bench.json mapping."""
    lines = [
        "# Benchmark results",
        "",
        "Generated by `make bench` (`python -m elhs_lab.perf.benchmarks`,"
        " `python -m elhs_bringup.bench`)"
        " from `results/bench.json`; do not edit by hand. What each key measures:"
        " [benchmarks.md](benchmarks.md).",
        "",
        "## The core (offline, one process)",
        "",
    ]
    core = _table(results, CORE_ROWS)
    lines += core or ["Not measured yet: run `make bench`."]
    per_law = results.get("control_step_us")
    if isinstance(per_law, Mapping) and per_law:
        lines += ["", "Estimator + control step per law (us):", ""]
        lines += ["| law | median | p99 | max |", "|---|---|---|---|"]
        for law, s in per_law.items():
            lines.append(f"| `{law}` | {US(s['median'])} | {US(s['p99'])} | {US(s['max'])} |")
    ctx = results.get("core_bench_context")
    if isinstance(ctx, Mapping):
        lines += ["", f"Measured with {_context(ctx)}."]
    lines += ["", "## The node suite (real time, the default layout)", ""]
    cfg = results.get("suite_bench_config")
    if isinstance(cfg, Mapping):
        lines += [f"Configuration: {_context(cfg)}.", ""]
    suite = _table(results, SUITE_ROWS)
    lines += suite or ["Not measured yet: run `make bench`."]
    clean = _table(results, CLEAN_ROWS)
    if clean:
        lines += [
            "",
            "Repeated runs (the first is the run above). A stall's cause: `host`, the"
            " hypervisor's steal time covered it; `busy`, the loop thread ran; `blocked`,"
            " it slept; `preempted`, it waited for the CPU.",
            "",
            *clean,
        ]
        lines += _runs_table(results.get("realtime_30s_runs_detail"))
    can = _table(results, CAN_ROWS)
    if can:
        lines += [
            "",
            "## The loop over CAN (`--plant emulator`: bridge + bench emulator, UDP on 127.0.0.1)",
            "",
            *can,
        ]
        others = results.get("can_layouts")
        if isinstance(others, Mapping) and others:
            keys = [r for r in CAN_ROWS if r[0].endswith(("_p99", "ratio", "rate_hz"))]
            head = " | ".join(f"{r[1]} ({r[2]})" if r[2] else r[1] for r in keys)
            lines += ["", "Beside it, the other layouts over CAN (10 s each):", ""]
            lines += [f"| layout | {head} |", "|---" * (len(keys) + 1) + "|"]
            rows = {results.get("can_layout") or "all": results, **others}
            for name, v in rows.items():
                cells = " | ".join(
                    fmt(v.get(k)) if v.get(k) is not None else "" for k, _, _, fmt in keys
                )
                lines.append(f"| {name} | {cells} |")
    other = _table(results, OTHER_ROWS)
    if other:
        lines += ["", "## Tools and totals", "", *other]
    layouts = results.get("layouts")
    if isinstance(layouts, Mapping) and layouts:
        lines += [
            "",
            "## Process layouts (`--compose`, 10 s each, same priority)",
            "",
            "`none`: a process per node; `control`: EDO + controller in one; `all`: plant,"
            " EDO and controller in one with direct hand-over (the real-time default).",
            "",
            *_variant_table(layouts, "layout"),
            "",
            "Where the time from state k to command k goes (`elhs_lab.analysis.latency`: p50 / p99"
            " of each segment in us; a command is late when it reaches the plant after the"
            " next tick), and which segment was the largest in each late command:",
            "",
            *_trace_table(layouts),
        ]
    floors = results.get("pingpong_variants")
    if isinstance(floors, Mapping) and floors:
        lines += [
            "",
            "## The floor by transport (`python -m elhs_bringup.pingpong`, 10 s each)",
            "",
            "The bare rclpy round trip at 1 kHz with the suite's QoS, executor and priority:"
            " the suite's messages (a Header with a string: not bounded) or a bounded one"
            " (elhs_msgs/BoundedSample), with Fast DDS data sharing allowed or not"
            " (rmw_fastrtps turns it off unless the endpoints take their QoS from XML:"
            " config/fastdds_datasharing.xml; the segments it made are counted), in two"
            " processes or in one (intra-process delivery).",
            "",
            *_floor_table(floors),
        ]
    variants = results.get("suite_variants")
    if isinstance(variants, Mapping) and variants:
        lines += [
            "",
            "Other configurations (`python -m elhs_bringup.bench --variants`, 10 s each):",
            "",
            *_variant_table(variants, "configuration"),
        ]
    return "\n".join(lines) + "\n"


def _runs_table(detail: Any) -> list[str]:
    """One row per repeated real-time run: its exit status and stalls."""
    if not isinstance(detail, Sequence) or not detail:
        return []
    out = ["", "| run | exit | stalls | longest (ms) | causes | steal (s) |", "|---" * 6 + "|"]
    for i, r in enumerate(detail, 1):
        causes = ", ".join(f"{k} {n}" for k, n in sorted((r.get("stall_causes") or {}).items()))
        out.append(
            f"| {i} | {r.get('exit_status')} | {r.get('stalls')} | "
            f"{_num(1)(r.get('longest_stall_ms') or 0.0)} | {causes or '-'} | "
            f"{_num(3)(r.get('host_steal_s') or 0.0)} |"
        )
    return out


def _variant_table(variants: Mapping[str, Any], first: str) -> list[str]:
    head = " | ".join(f"{c[1]} ({c[2]})" if c[2] else c[1] for c in VARIANT_COLUMNS)
    out = [f"| {first} | {head} |", "|---" * (len(VARIANT_COLUMNS) + 1) + "|"]
    for name, v in variants.items():
        cells = " | ".join(
            fmt(v.get(key)) if v.get(key) is not None else "" for key, _, _, fmt in VARIANT_COLUMNS
        )
        out.append(f"| {name} | {cells} |")
    return out


def _floor_table(floors: Mapping[str, Any]) -> list[str]:
    out = [
        "| variant | processes | message | data sharing allowed |"
        " round trip p50 / p99 / max (us) | lost | data-sharing segments |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, v in floors.items():
        if not isinstance(v, Mapping):
            continue
        if "error" in v:
            out.append(f"| {name} | | | | {v['error']} | | |")
            continue
        procs = "two" if v.get("layout") == "processes" else "one"
        rtt = " / ".join(US(v.get(k)) for k in ("rtt_us_p50", "rtt_us_p99", "rtt_us_max"))
        allowed = "yes" if v.get("datasharing_allowed") else "no"
        out.append(
            f"| {name} | {procs} | {v.get('message')} | {allowed} | {rtt} | {v.get('lost')} |"
            f" {v.get('datasharing_segments')} |"
        )
    return out


def _share(x: float) -> str:
    return f"{100 * x:.0f} %" if x >= 0.005 else "< 1 %"


def _trace_table(layouts: Mapping[str, Any]) -> list[str]:
    names = list(SEGMENT_NAMES)
    head = " | ".join(SEGMENT_NAMES[n] for n in names)
    out = [
        f"| layout | late commands | {head} | largest in the late ones |",
        "|---" * (len(names) + 3) + "|",
    ]
    for layout, v in layouts.items():
        tr = v.get("trace") if isinstance(v, Mapping) else None
        if not isinstance(tr, Mapping) or "segments_us" not in tr:
            continue
        seg = tr["segments_us"]
        cells = " | ".join(
            f"{US(seg[n].get('p50'))} / {US(seg[n].get('p99'))}" if seg.get(n) else ""
            for n in names
        )
        share = tr.get("largest_segment_of_late") or {}
        late = ", ".join(f"{SEGMENT_NAMES[n]} {_share(share[n])}" for n in names if share.get(n))
        out.append(
            f"| {layout} | {tr['late_commands']} of {tr['samples']} | {cells} | {late or '-'} |"
        )
    return out


def write(results: Mapping[str, Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render(results))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="elhs_lab.perf.page", description=__doc__.splitlines()[0])
    parser.add_argument("json", type=Path, help="results/bench.json")
    parser.add_argument("markdown", type=Path, help="docs/benchmarks-results.md")
    args = parser.parse_args(argv)
    write(json.loads(args.json.read_text()), args.markdown)
    print(f"benchmarks page: wrote {args.markdown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
