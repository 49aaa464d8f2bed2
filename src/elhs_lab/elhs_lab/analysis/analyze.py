"""Analysis of recorded runs: from bags to scores, figures and one HTML report, no ROS.

``elhs-analyze BAG [BAG ...]`` (``python -m elhs_lab.analysis.cli``, ``make analyze
BAGS="..."``) reads each bag with :func:`elhs_lab.bags.table.read_bag` and scores it
with the core's :func:`elhs_core.metrics.compute_metrics`, then adds the settling
time after each step of the reference, the time saturated, the observer's error
against the simulator's ground truth (when the bag has ``truth``), the loop's
statistics, the fault and safe-command intervals of the state and status flags, and
the parameters of the bag's ``elhs_run`` metadata. It writes one figure page per
run, overlays and a Table-4-style table per trajectory, and one self-contained HTML
report; the report's path is the last line printed.

``elhs-analyze verify BAG`` and ``elhs-analyze rerun BAG ...`` re-run the core's
estimator and controller on the recorded state stream (:mod:`elhs_lab.analysis.rerun`);
:mod:`elhs_lab.analysis.cli` dispatches the three.

Exit status: 0; 1 when ``verify`` finds a difference; 2 when a path is not a usable
bag (one line naming it and what is wrong).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from elhs_core.controllers.base import (
    FLAG_FAULT,
    FLAG_INVALID_STATE,
    FLAG_SAFE_COMMAND,
    FLAG_SATURATED,
    FLAG_STALE_STATE,
)
from elhs_core.errors import ParameterError
from elhs_core.flags import (
    FLAG_COMMAND_INVALID,
    FLAG_COMMAND_REFUSED,
    FLAG_COMMAND_TIMEOUT,
    FLAG_END_STOP,
    FLAG_P1_INVALID,
    FLAG_P2_INVALID,
    FLAG_POSITION_INVALID,
    FLAG_SAFE_COMMAND_ACTIVE,
    FLAG_SENSOR_FAULT,
)
from elhs_core.metrics import compute_metrics, percentile
from elhs_core.params import SuiteParams, from_mapping
from elhs_core.trajectories import make_trajectory
from elhs_lab.analysis.latency import trace_breakdown
from elhs_lab.analysis.run import Run
from elhs_lab.bags.runstats import PLANT_NODES, node_stats, read_stats
from elhs_lab.bags.table import BagContents, BagError, Topic, read_bag

__all__ = ["analyze_run", "load_run", "main", "report", "table", "write_json"]

Array = npt.NDArray[Any]
F64 = npt.NDArray[np.float64]

TYPES = {
    "state": "elhs_msgs/msg/CylinderState",
    "command": "elhs_msgs/msg/ValveCommand",
    "estimate": "elhs_msgs/msg/ObserverEstimate",
    "status": "elhs_msgs/msg/ControllerStatus",
    "truth": "elhs_msgs/msg/PlantGroundTruth",
    "clock": "rosgraph_msgs/msg/Clock",
    "diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
STATE_EVENTS = {
    FLAG_SAFE_COMMAND_ACTIVE: "safe command active",
    FLAG_COMMAND_INVALID: "command invalid",
    FLAG_COMMAND_TIMEOUT: "command timeout",
    FLAG_COMMAND_REFUSED: "command refused",
    FLAG_POSITION_INVALID: "position invalid",
    FLAG_P1_INVALID: "p1 invalid",
    FLAG_P2_INVALID: "p2 invalid",
    FLAG_SENSOR_FAULT: "sensor fault",
    FLAG_END_STOP: "end stop",
}
STATUS_EVENTS = {
    FLAG_FAULT: "fault",
    FLAG_SAFE_COMMAND: "safe command",
    FLAG_STALE_STATE: "stale state",
    FLAG_INVALID_STATE: "invalid state",
}
SETTLING_BAND = 0.02  # of the step size
# Table 4's rows: (key in metrics, label, unit); lower is better for each.
TABLE_ROWS = (
    ("rmse_mm", "RMSE", "mm"),
    ("max_abs_error_mm", "max |e|", "mm"),
    ("mean_abs_error_mm", "mean |e|", "mm"),
    ("time_outside_ppf_s", "time outside PPF", "s"),
    ("settling_s_mean", "settling time (mean)", "s"),
    ("time_saturated_s", "time saturated", "s"),
    ("control_effort", "control effort (RMS)", "V"),
    ("chattering", "chattering (TV)", "V"),
)


# -- loading ----------------------------------------------------------------------------
def _index(keys: Array, grid: Array) -> Array:
    """Index into ``keys`` of each ``grid`` value (first occurrence), -1 where absent."""
    k = keys.astype(np.int64)
    u, first = np.unique(k, return_index=True)
    if u.size == 0:
        return np.full(grid.size, -1, dtype=np.int64)
    pos = np.clip(np.searchsorted(u, grid), 0, u.size - 1)
    return np.where(u[pos] == grid, first[pos], -1)


def _take(col: Array, idx: Array) -> F64:
    out = np.full(idx.size, np.nan)
    ok = idx >= 0
    out[ok] = col[idx[ok]].astype(np.float64)
    return out


def _pick(contents: BagContents, role: str, warnings: list[str]) -> Topic | None:
    found = contents.by_type(TYPES[role])
    if len(found) > 1:
        warnings.append(
            f"{len(found)} topics of type {TYPES[role]} ({', '.join(t.name for t in found)}): "
            f"analysed {found[0].name}"
        )
    return found[0] if found and found[0].count else None


def _params(meta: dict[str, str], warnings: list[str]) -> tuple[SuiteParams, dict[str, Any]]:
    tree: dict[str, Any] = {}
    if meta.get("parameters"):
        try:
            doc = yaml.safe_load(meta["parameters"]) or {}
            tree = dict(doc.get("/**", {}).get("ros__parameters", doc))
        except (yaml.YAMLError, AttributeError):
            warnings.append("the bag's parameters are not readable YAML: defaults assumed")
    else:
        warnings.append("no elhs_run metadata in the bag: parameters unknown, defaults assumed")
    try:
        return from_mapping(tree), tree
    except (ParameterError, ValueError, TypeError) as exc:
        warnings.append(f"the bag's parameters do not validate ({exc}): defaults assumed")
        return from_mapping({"preset": tree.get("preset", "bench")}), tree


def load_run(path: Path) -> Run:
    """Read the bag at ``path`` and align its control streams on the sample grid."""
    contents = read_bag(path)
    warnings = list(contents.warnings)
    meta = contents.metadata.get("elhs_run", {})
    params, tree = _params(meta, warnings)
    streams = {r: t for r in TYPES if (t := _pick(contents, r, warnings)) is not None}
    if "state" not in streams and "status" not in streams:
        names = ", ".join(sorted(contents.topics)) or "none"
        raise BagError(
            path,
            f"no control topics (no CylinderState nor ControllerStatus messages; topics: {names})",
        )
    dt_s = params.loop.period_s
    status = streams.get("status")
    state = streams.get("state")
    base = status if status is not None else state
    assert base is not None
    base_key = "state_seq" if base is status else "seq"
    grid = np.unique(base.col(base_key).astype(np.int64))
    s: dict[str, F64] = {"seq": grid.astype(np.float64), "t_s": grid.astype(np.float64) * dt_s}
    if status is not None:
        i = _index(status.col("state_seq"), grid)
        for k in (
            "reference_m",
            "error_m",
            "ppf_upper_m",
            "ppf_lower_m",
            "command_v",
            "command_unsaturated_v",
            "z1",
            "sliding_variable",
            "compute_time_s",
            "flags",
        ):
            s["status." + k] = _take(status.col(k), i)
        # every status of a sample (stale-state repeats too), for the fault intervals
        pos = np.searchsorted(grid, status.col("state_seq").astype(np.int64))
        ok = (pos < grid.size) & (grid[np.clip(pos, 0, grid.size - 1)] == status.col("state_seq"))
        every = np.zeros(grid.size, dtype=np.int64)
        np.bitwise_or.at(every, pos[ok], status.col("flags").astype(np.int64)[ok])
        s["status.flags_any"] = every.astype(np.float64)
    if state is not None:
        i = _index(state.col("seq"), grid)
        for k in ("position_m", "p1_pa", "p2_pa", "supply_pressure_pa", "valve_command_v", "flags"):
            s["state." + k] = _take(state.col(k), i)
        s["state.log_ns"] = _take(state.log_ns, i)
    if status is None:  # reference from the run's trajectory, error on the measured position
        traj = make_trajectory(params.trajectory)
        s["status.reference_m"] = np.array([traj.sample(t)[0] for t in s["t_s"]])
        s["status.error_m"] = s["state.position_m"] - s["status.reference_m"]
        warnings.append("no ControllerStatus: reference recomputed from the trajectory parameters")
    for role, key, fields in (
        ("command", "state_seq", ("voltage_v", "flags")),
        (
            "estimate",
            "state_seq",
            (
                "position_m",
                "velocity_m_s",
                "acceleration_m_s2",
                "disturbance_m_s3",
                "adaptive_gain",
                "diff_velocity_m_s",
                "diff_acceleration_m_s2",
                "flags",
            ),
        ),
        (
            "truth",
            "seq",
            (
                "position_m",
                "velocity_m_s",
                "acceleration_m_s2",
                "lumped_disturbance_m_s3",
                "valve_command_applied_v",
            ),
        ),
    ):
        topic = streams.get(role)
        if topic is None:
            continue
        i = _index(topic.col(key), grid)
        for k in fields:
            s[f"{role}.{k}"] = _take(topic.col(k), i)
        s[f"{role}.log_ns"] = _take(topic.log_ns, i)
    if "status.command_v" not in s and "command.voltage_v" in s:
        s["status.command_v"] = s["command.voltage_v"]
    if "status.command_v" not in s:
        s["status.command_v"] = s.get("state.valve_command_v", np.zeros(grid.size))
    path = Path(path)
    label = f"{meta.get('controller') or params.controller.name} ({path.name})"
    return Run(path, label, meta, params, tree, s, streams, contents, warnings=warnings)


# -- per-run results -----------------------------------------------------------------------
def _pct(values: F64) -> dict[str, float | None]:
    v = values[np.isfinite(values)]
    if v.size == 0:
        return {"p50": None, "p99": None, "max": None}
    lst = v.tolist()
    return {"p50": percentile(lst, 50), "p99": percentile(lst, 99), "max": float(v.max())}


def _intervals(t: F64, mask: Array, flags: Array, names: dict[int, str]) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    if not mask.any():
        return out
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    dt_s = float(t[1] - t[0]) if t.size > 1 else 0.0
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        seen = int(np.bitwise_or.reduce(flags[a:b].astype(np.int64)))
        out.append(
            {
                "start_s": float(t[a]),
                "end_s": float(t[b - 1]) + dt_s,
                "samples": int(b - a),
                "flags": [n for bit, n in names.items() if seen & bit],
            }
        )
    return out


def _settling(run: Run) -> list[dict[str, Any]]:
    s = run.series
    t, r, e = s["t_s"], s["status.reference_m"], s["status.error_m"]
    if t.size < 3:
        return []
    try:
        jumps = make_trajectory(run.params.trajectory).jump_times(float(t[-1]))
    except (ValueError, AttributeError):
        return []
    out = []
    for n, tj in enumerate(jumps):
        a = int(np.searchsorted(t, tj))
        b = int(np.searchsorted(t, jumps[n + 1])) if n + 1 < len(jumps) else t.size
        if a <= 0 or b - a < 2:
            continue
        size = float(r[b - 1] - r[a - 1])
        if not math.isfinite(size) or abs(size) < 1e-9:
            continue
        band = SETTLING_BAND * abs(size)
        outside = np.flatnonzero(~(np.abs(e[a:b]) <= band))
        if outside.size == 0:
            settle: float | None = 0.0
        elif outside[-1] + 1 < b - a:
            settle = float(t[a + outside[-1] + 1] - tj)
        else:
            settle = None  # still outside the band when the next step came
        out.append(
            {"t_s": float(tj), "step_mm": size * 1e3, "band_mm": band * 1e3, "settling_s": settle}
        )
    return out


def _observer(s: dict[str, F64]) -> dict[str, Any]:
    if "truth.position_m" not in s or "estimate.position_m" not in s:
        return {}
    out: dict[str, Any] = {}
    for name, est, true, scale, unit in (
        ("position", "estimate.position_m", "truth.position_m", 1e3, "mm"),
        ("velocity", "estimate.velocity_m_s", "truth.velocity_m_s", 1e3, "mm/s"),
        ("velocity (differentiator)", "estimate.diff_velocity_m_s", "truth.velocity_m_s", 1e3,
         "mm/s"),
        ("acceleration", "estimate.acceleration_m_s2", "truth.acceleration_m_s2", 1.0, "m/s^2"),
        ("disturbance", "estimate.disturbance_m_s3", "truth.lumped_disturbance_m_s3", 1.0,
         "m/s^3"),
    ):  # fmt: skip
        d = (s[est] - s[true]) * scale
        d = d[np.isfinite(d)]
        if d.size:
            out[name] = {
                "rms": float(np.sqrt(np.mean(d * d))),
                "max_abs": float(np.max(np.abs(d))),
                "unit": unit,
            }
    return out


def _gaps(keys: Array) -> dict[str, int]:
    k = np.unique(keys.astype(np.int64))
    if k.size == 0:
        return {"messages": 0, "missing": 0, "duplicates": 0}
    return {
        "messages": int(keys.size),
        "missing": int(k[-1] - k[0] + 1 - k.size),
        "duplicates": int(keys.size - k.size),
    }


def _loop(run: Run) -> dict[str, Any]:
    s = run.series
    out: dict[str, Any] = {}
    for role, key in (
        ("state", "seq"),
        ("command", "state_seq"),
        ("estimate", "state_seq"),
        ("status", "state_seq"),
        ("truth", "seq"),
    ):
        topic = run.streams.get(role)
        if topic is not None:
            out.setdefault("sequence", {})[topic.name] = _gaps(topic.col(key))
    if "state.log_ns" in s:
        ln = s["state.log_ns"]
        out["state_period_us"] = _pct(np.diff(ln[np.isfinite(ln)]) / 1e3)
        if "command.log_ns" in s:
            out["state_to_command_us_recorder_clock"] = _pct((s["command.log_ns"] - ln) / 1e3)
    if "status.compute_time_s" in s:
        out["controller_compute_us"] = _pct(s["status.compute_time_s"] * 1e6)
    status = run.streams.get("status")
    if status is not None:
        f = status.col("flags").astype(np.int64)
        out["stale_commands"] = int(np.count_nonzero(f & FLAG_STALE_STATE))
        out["repeated_commands"] = int(status.count - np.unique(status.col("state_seq")).size)
    stats = read_stats(run.path)
    plant = node_stats(stats, *PLANT_NODES)
    trace = trace_breakdown(stats)
    if "error" not in trace:  # real time: where the state -> command time went
        out["trace"] = {
            "samples": trace["samples"],
            "late_commands": trace["late_commands"],
            "segment_p99_us": {k: v.get("p99") for k, v in trace["segments_us"].items()},
            "largest_segment_of_late": trace["largest_segment_of_late"],
        }
    if plant:
        c = plant.get("counters", {})
        steps = int(c.get("steps", 0))
        pl: dict[str, Any] = {"steps": steps}
        if steps:
            pl["fresh_command_ratio"] = int(c.get("fresh_command_steps", 0)) / steps
            pl["stale_command_steps"] = int(c.get("stale_command_steps", 0))
            pl["timeout_steps"] = int(c.get("timeout_steps", 0))
        if plant.get("wall_time_s") and steps:
            pl["loop_rate_hz"] = steps / float(plant["wall_time_s"])
        for key, name in (("periods_us", "tick_period_us"), ("latencies_us", "latency_us")):
            vals = plant.get(key) or []
            if vals:
                pl[name] = _pct(np.asarray(vals, dtype=np.float64))
        out["plant_clock"] = pl
    if stats and run.contents is not None:
        from elhs_lab.analysis.summary import compare_counts

        sent: dict[str, int] = {}
        for st in stats:
            for topic_name, n in (st.get("sent") or {}).items():
                sent[topic_name] = sent.get(topic_name, 0) + int(n)
        counts = {t.name: t.count + t.undecodable for t in run.contents.topics.values()}
        table, missing = compare_counts(counts, sent)
        table.pop("_total", None)
        out["messages"] = table
        out["missing_messages"] = missing
    return out


def _flags(values: F64 | None, n: int) -> npt.NDArray[np.int64]:
    if values is None:
        return np.zeros(n, dtype=np.int64)
    return np.where(np.isfinite(values), values, 0).astype(np.int64)


def analyze_run(run: Run) -> dict[str, Any]:
    """Every result of one run (also stored in ``run.results``); adds its warnings."""
    s = run.series
    t = s["t_s"]
    res: dict[str, Any] = {
        "label": run.label,
        "bag": str(run.path),
        "simulated": run.simulated,
        "controller": run.controller,
        "trajectory": run.trajectory,
        "preset": run.meta.get("preset") or run.params.preset,
        "mode": run.mode,
        "git_revision": run.meta.get("git_revision"),
        "created_utc": run.meta.get("created_utc"),
        "samples": int(t.size),
    }
    if t.size >= 2:
        m = compute_metrics(
            t, s["status.error_m"], s["status.command_v"], s.get("status.ppf_upper_m"),
            s.get("status.ppf_lower_m"),
        ).as_dict_mm()  # fmt: skip
    else:
        m = {}
        run.warnings.append(f"only {t.size} sample(s): no metrics")
    steps = _settling(run)
    settle = [x["settling_s"] for x in steps if x["settling_s"] is not None]
    m["settling_s_mean"] = float(np.mean(settle)) if settle else None
    m["settling_s_max"] = float(np.max(settle)) if settle else None
    dt_s = run.params.loop.period_s
    sflags = _flags(s.get("status.flags"), t.size)
    sat = (sflags & FLAG_SATURATED) != 0
    m["time_saturated_s"] = float(np.count_nonzero(sat) * dt_s)
    res["metrics"] = m
    res["steps"] = steps
    res["saturated"] = _intervals(t, sat, sflags, {FLAG_SATURATED: "saturated"})
    res["observer_error"] = _observer(s)
    stflags = _flags(s.get("state.flags"), t.size)
    anyflags = _flags(s.get("status.flags_any", s.get("status.flags")), t.size)
    state_mask = sum(STATE_EVENTS)
    status_mask = sum(STATUS_EVENTS)
    res["faults"] = {
        "valve side (state flags)": _intervals(
            t, (stflags & state_mask) != 0, stflags, STATE_EVENTS
        ),
        "controller (status flags)": _intervals(
            t, (anyflags & status_mask) != 0, anyflags, STATUS_EVENTS
        ),
    }
    res["loop"] = _loop(run) if not run.simulated else {}
    res["topics"] = (
        {
            name: {"type": tp.type, "messages": tp.count, "undecodable": tp.undecodable}
            for name, tp in sorted(run.contents.topics.items())
        }
        if run.contents is not None
        else {}
    )
    if run.contents is not None:
        res["recovered_fraction"] = run.contents.recovered
        res["complete"] = run.contents.complete
    res["parameters"] = run.tree
    _warn(run, res)
    res["warnings"] = run.warnings
    res["notes"] = run.notes
    run.results = res
    return res


def _warn(run: Run, res: dict[str, Any]) -> None:
    w = run.warnings
    m = res["metrics"]
    if m.get("diverged"):
        w.append("the run diverged (|e| beyond 50 mm, or a non-finite value)")
    if m.get("time_outside_ppf_s"):
        w.append(f"{m['time_outside_ppf_s']:.3f} s outside the PPF")
    if m.get("time_saturated_s"):
        w.append(
            f"command saturated for {m['time_saturated_s']:.3f} s "
            f"({len(res['saturated'])} interval(s))"
        )
    for who, intervals in res["faults"].items():
        if intervals:
            total = sum(i["samples"] for i in intervals) * run.params.loop.period_s
            kinds = sorted({f for i in intervals for f in i["flags"]})
            w.append(
                f"{who}: {len(intervals)} interval(s), {total:.3f} s in all: {', '.join(kinds)}"
            )
    loop = res["loop"]
    for name, g in (loop.get("sequence") or {}).items():
        if g["missing"]:
            w.append(f"{name}: {g['missing']} sample(s) missing in the sequence")
    if loop.get("missing_messages"):
        w.append(f"{loop['missing_messages']} message(s) sent but not in the bag")
    for name, info in res["topics"].items():
        if info["undecodable"]:
            w.append(f"{name}: {info['undecodable']} message(s) could not be decoded")
    if "truth" not in run.streams and not run.simulated:
        run.notes.append("no ground truth in the bag (a bench run): observer error not computed")
    known = {t.name for t in run.streams.values()}
    for name, tp in sorted((run.contents.topics if run.contents else {}).items()):
        if name not in known:
            run.notes.append(f"also recorded: {name} ({tp.type}, {tp.count} messages)")


# -- tables ----------------------------------------------------------------------------------
def table(runs: Sequence[Run]) -> dict[str, Any]:
    """Table 4's layout per trajectory: rows (experiment, index), columns runs; best marked."""
    groups: dict[str, list[Run]] = {}
    for r in runs:
        groups.setdefault(r.trajectory, []).append(r)
    out: dict[str, Any] = {"columns": [r.label for r in runs], "experiments": []}
    for traj, members in groups.items():
        rows = []
        for key, label, unit in TABLE_ROWS:
            values = [r.results.get("metrics", {}).get(key) for r in members]
            finite = [v for v in values if isinstance(v, (int, float)) and math.isfinite(v)]
            best = min(finite) if finite else None
            rows.append(
                {
                    "index": label,
                    "key": key,
                    "unit": unit,
                    "values": dict(zip((r.label for r in members), values, strict=True)),
                    "best": [
                        r.label
                        for r, v in zip(members, values, strict=True)
                        if best is not None and v == best and len(finite) > 1
                    ],
                }
            )
        out["experiments"].append(
            {"trajectory": traj, "runs": [r.label for r in members], "rows": rows}
        )
    return out


def _fmt(v: Any, unit: str) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v)
    if unit == "mm":
        return f"{v:.4f}"
    return f"{v:.3f}"


def table_markdown(tab: dict[str, Any]) -> str:
    lines = []
    for exp in tab["experiments"]:
        runs = exp["runs"]
        lines.append(f"### {exp['trajectory']}\n")
        lines.append("| experiment | index | " + " | ".join(runs) + " |")
        lines.append("|---|---|" + "---|" * len(runs))
        for row in exp["rows"]:
            cells = []
            for r in runs:
                text = _fmt(row["values"][r], row["unit"])
                cells.append(f"**{text}**" if r in row["best"] else text)
            lines.append(
                f"| {exp['trajectory']} | {row['index']} ({row['unit']}) | " + " | ".join(cells)
                + " |"
            )  # fmt: skip
        lines.append("")
    lines.append("Bold: the best (lowest) value of the row.")
    return "\n".join(lines) + "\n"


# -- command line ------------------------------------------------------------------------
def _json_default(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return str(value)


def _clean(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def write_json(path: Path, value: Any) -> None:
    path.write_text(json.dumps(_clean(value), indent=2, default=_json_default) + "\n")


def default_out(bags: Sequence[Path]) -> Path:
    if len(bags) == 1:
        b = bags[0]
        return (b if b.is_dir() else b.parent) / "analysis"
    return Path("analysis") / dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%SZ")


def report(
    runs: Sequence[Run], out: Path, title: str = "elhs run analysis", extra: str = ""
) -> Path:
    """Results, figures, tables and the HTML report of ``runs`` in ``out``."""
    from elhs_lab.analysis import figures
    from elhs_lab.analysis.report import write_report

    out.mkdir(parents=True, exist_ok=True)
    for r in runs:
        if not r.results:
            analyze_run(r)
    pages = {r.label: figures.run_page(r) for r in runs}
    overlays = figures.overlays(runs) if len(runs) > 1 else {}
    fig_dir = out / "figures"
    fig_dir.mkdir(exist_ok=True)
    for i, (_, png) in enumerate(pages.items()):
        (fig_dir / f"run_{i + 1}.png").write_bytes(png)
    for traj, png in overlays.items():
        (fig_dir / f"overlay_{traj}.png").write_bytes(png)
    tab = table(runs)
    write_json(out / "table.json", tab)
    md = table_markdown(tab)
    (out / "table.md").write_text(md)
    write_json(out / "runs.json", [r.results for r in runs])
    return write_report(out / "report.html", title, runs, pages, overlays, tab, extra)


def _analyze(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    runs = []
    for bag in args.bags:
        try:
            runs.append(load_run(bag))
        except BagError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    out = args.out or default_out(args.bags)
    for r in runs:
        analyze_run(r)
        m = r.results["metrics"]
        print(
            f"{r.label}: {r.trajectory}, {r.results['samples']} samples, RMSE "
            f"{_fmt(m.get('rmse_mm'), 'mm')} mm, max |e| {_fmt(m.get('max_abs_error_mm'), 'mm')}"
            f" mm, {len(r.warnings)} warning(s)"
        )
        for w in r.warnings:
            print(f"  warning: {w}")
    path = report(runs, out)
    if not args.quiet:
        print(f"analysis: {time.perf_counter() - t0:.2f} s, tables in {out}")
    print(path)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """The report: ``elhs-analyze [report] BAG [BAG ...]`` (``verify`` and ``rerun`` are
    dispatched by :mod:`elhs_lab.analysis.cli`, the ``elhs-analyze`` command)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "report":
        argv = argv[1:]
    parser = argparse.ArgumentParser(
        prog="elhs-analyze",
        description="Analyse recorded runs: metrics, figures, tables, an HTML report. "
        "Also: elhs-analyze verify BAG; elhs-analyze rerun BAG --controller X --set K=V.",
    )
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG")
    parser.add_argument("--out", type=Path, help="output folder (default: BAG/analysis)")
    parser.add_argument("--quiet", action="store_true")
    return _analyze(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
