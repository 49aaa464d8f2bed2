"""Where the CPU of a real-time run goes: ``python -m elhs_bringup.profile`` (``make profile``).

Starts one real-time run (:mod:`elhs_bringup.run`, ``--compose`` as given), and in
the middle of it, for ``--sample-s`` seconds, measures each of its processes two ways:

* per thread, from ``/proc/<pid>/task/*/stat``: the CPU of the Python main thread
  (the executor and the nodes) against the threads Fast DDS and python-can start
  (receive, event, notifier threads), in % of one core;
* the Python stacks of every thread, sampled by py-spy (``--nonblocking``, so the
  process is not paused; ``--threads``, the share of each thread given): the share of
  the samples whose innermost frame is in each
  category (``CATEGORIES``), and the innermost frames that take most. Time inside a
  C extension shows as the Python line that called it (``Publisher.publish``,
  ``executor.spin_once``).

Writes ``results/cpu_profile.json`` and, with ``--markdown``, a page
(``docs/cpu-profile.md``). py-spy needs to attach to the processes (ptrace); where
the system refuses, the JSON says so and the per-thread numbers are still measured.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from elhs_bringup.layout import COMPOSE, layout_for
from elhs_bringup.run import workspace_root
from elhs_lab.revision import git_revision

__all__ = ["CATEGORIES", "categorize", "main"]

# (category, substrings of a py-spy frame "function (file:line)"), first match wins
CATEGORIES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("rclpy publish (serialization + DDS write, native)", ("Publisher.publish",)),
    (
        "executor wait and dispatch, DDS take and decode (native, in spin_once)",
        ("spin_nodes (elhs_ros/node.py", "spin_once", "Subscription.handle"),
    ),
    (
        "graph queries (source guards, readiness)",
        ("count_publishers", "_count_publishers_or_subscribers", "expand_topic_name",
         "get_publisher_count", "get_subscription_count", "get_publishers_info"),
    ),
    ("the algorithms (elhs_core: plant, EDO, controller)", ("elhs_core/",)),
    ("message conversion (elhs_ros.convert)", ("elhs_ros/convert.py",)),
    ("bag writing (mcap, elhs_lab.bags.bag)", ("mcap/", "elhs_lab/bags/bag.py", "recorder.py")),
    ("CAN frames (python-can, cantools, the bridge)", ("can/", "cantools/", "elhs_daq_bridge/")),
    ("node logic (elhs_ros, nodes)", ("elhs_",)),
)  # fmt: skip


def categorize(frame: str) -> str:
    for name, keys in CATEGORIES:
        if any(k in frame for k in keys):
            return name
    return "other Python"


def _children(pid: int) -> dict[int, str]:
    """Every descendant process of ``pid``: pid -> a short name from its command line."""
    parents: dict[int, int] = {}
    names: dict[int, str] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        parents[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
        names[int(d.name)] = _program(cmd)
    out: dict[int, str] = {}
    frontier = [pid]
    while frontier:
        p = frontier.pop()
        for child, parent in parents.items():
            if parent == p and child not in out:
                out[child] = names[child]
                frontier.append(child)
    return out


def _program(cmd: list[bytes]) -> str:
    args = [a.decode(errors="replace") for a in cmd if a]
    if "-m" in args:
        return args[args.index("-m") + 1].rsplit(".", 1)[-1]
    for a in args:
        if "/lib/" in a:
            return Path(a).name
    return Path(args[0]).name if args else "?"


def _thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds per thread name (threads of the same name summed)."""
    out: dict[str, float] = {}
    tick = os.sysconf("SC_CLK_TCK")
    try:
        comm = Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        comm = ""
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            stat = (task / "stat").read_text()
        except OSError:
            continue
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat.rsplit(")", 1)[1].split()
        label = "main (Python)" if task.name == str(pid) else name
        if label == comm:  # a thread Python started (python-can's receive thread...)
            label = "other Python threads"
        out[label] = out.get(label, 0.0) + (int(fields[11]) + int(fields[12])) / tick
    return out


def _aggregate(raw: Path) -> dict[str, Any]:
    """Innermost frames of py-spy's raw stacks (``--threads``: each stack starts with
    its thread, ``thread (<tid>): <name>``, counted per thread name too)."""
    leaf: Counter[str] = Counter()
    threads: Counter[str] = Counter()
    total = 0
    for line in raw.read_text().splitlines():
        stack, _, n = line.rpartition(" ")
        if not stack:
            continue
        frames = stack.split(";")
        if frames[0].startswith("thread ("):
            threads[frames[0].split("): ", 1)[-1]] += int(n)
            frames = frames[1:]
        if not frames:
            continue
        count = int(n)
        total += count
        leaf[frames[-1]] += count
    cats: Counter[str] = Counter()
    for frame, k in leaf.items():
        cats[categorize(frame)] += k
    return {
        "samples": total,
        "threads": {k: round(v / sum(threads.values()), 4) for k, v in threads.most_common()},
        "categories": {k: round(v / total, 4) for k, v in cats.most_common()} if total else {},
        "top_frames": [[f, round(k / total, 4)] for f, k in leaf.most_common(8)] if total else [],
    }


def profile(
    duration_s: float, sample_s: float, compose: str, rate_hz: int, plant: str = "sim"
) -> dict[str, Any]:
    py_spy = shutil.which("py-spy")
    expected = len(layout_for(plant, compose, "realtime").programs())  # every process
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    with tempfile.TemporaryDirectory() as tmp:
        run = subprocess.Popen(
            [
                sys.executable, "-m", "elhs_bringup.run", "--mode", "realtime",
                "--compose", compose, "--duration", str(duration_s), "--quiet",
                "--plant", plant,
                "--out", str(Path(tmp) / "runs"),
            ],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True,
        )  # fmt: skip
        try:
            procs: dict[int, str] = {}
            run_dir: list[Path] = []
            end = time.monotonic() + 60.0
            while time.monotonic() < end and run.poll() is None:
                run_dir = list((Path(tmp) / "runs").glob("*/stats"))
                # the plant is stepping once the bag has its first chunk of states
                if run_dir and any(run_dir[0].parent.glob("*.mcap")):
                    procs = {p: n for p, n in _children(run.pid).items() if n != "py-spy"}
                    if len(procs) >= expected:
                        break
                time.sleep(0.2)
            time.sleep(min(3.0, duration_s / 4))  # past the start-up
            cpu0 = {p: _thread_cpu(p) for p in procs}
            t0 = time.monotonic()
            spies = {}
            if py_spy:
                for p in procs:
                    out = Path(tmp) / f"{p}.txt"
                    spies[p] = (
                        subprocess.Popen(
                            [
                                py_spy, "record", "--pid", str(p), "-d", str(int(sample_s)),
                                "-r", str(rate_hz), "-f", "raw", "-o", str(out), "--nonblocking",
                                "--threads",
                            ],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                        ),
                        out,
                    )  # fmt: skip
            time.sleep(sample_s)
            cpu1 = {p: _thread_cpu(p) for p in procs}
            wall = time.monotonic() - t0
            result: dict[str, Any] = {"processes": {}}
            for p, name in procs.items():
                threads = {
                    k: round(100.0 * (v - cpu0[p].get(k, 0.0)) / wall, 1)
                    for k, v in cpu1[p].items()
                }
                entry: dict[str, Any] = {
                    "cpu_percent": round(sum(threads.values()), 1),
                    "threads_cpu_percent": dict(sorted(threads.items(), key=lambda kv: -kv[1])),
                }
                if p in spies:
                    proc, out = spies[p]
                    text, _ = proc.communicate(timeout=sample_s + 30)
                    if out.exists():
                        # every thread's stacks since --threads (the key kept for the JSON)
                        entry["python_main_thread"] = _aggregate(out)
                    else:
                        entry["py_spy_error"] = text.strip().splitlines()[-1:] or ["failed"]
                result["processes"][name] = entry
            if not py_spy:
                result["py_spy_error"] = "py-spy not on PATH"
            text, _ = run.communicate(timeout=duration_s + 120)
            result["run_exit_status"] = run.returncode
            return result
        finally:
            if run.poll() is None:
                os.killpg(run.pid, signal.SIGINT)
                run.wait(timeout=60)


def _title(key: str) -> str:
    plant, _, layout = key.rpartition(":")
    if plant:
        return f"Over CAN (plant `{plant}`), layout `{layout}`"
    return f"Layout `{layout}`"


def render(out: dict[str, Any]) -> str:
    """The page of a profile JSON mapping: per layout, per process, per thread."""
    cfg = out.get("config", {})
    lines = [
        "# Where the CPU of a real-time run goes",
        "",
        "Generated by `make profile` (`python -m elhs_bringup.profile`) into"
        " `results/cpu_profile.json`; do not edit by hand. Configuration: "
        + "; ".join(f"{k} = {cfg[k]}" for k in sorted(cfg))
        + ".",
        "",
    ]
    for layout in cfg.get("layouts", []):
        r = out[layout]
        lines += [
            f"## {_title(layout)}: {r['total_cpu_percent']:g} % of one core in total",
            "",
        ]
        for name, p in r.get("processes", {}).items():
            lines += [
                f"### {name}: {p['cpu_percent']:g} %",
                "",
                "| thread | CPU (%) |",
                "|---|---|",
            ]
            lines += [f"| {t} | {v:g} |" for t, v in p["threads_cpu_percent"].items() if v >= 0.5]
            main = p.get("python_main_thread")
            if main and main["samples"]:
                shares = ", ".join(
                    f"{k} {100 * v:.0f} %" for k, v in main.get("threads", {}).items()
                )
                lines += ["", f"Python stacks, {main['samples']} py-spy samples ({shares}):", ""]
                lines += ["| innermost frame in | share of samples |", "|---|---|"]
                lines += [f"| {k} | {100 * v:.1f} % |" for k, v in main["categories"].items()]
                lines += ["", "| innermost frame | share |", "|---|---|"]
                lines += [f"| `{f}` | {100 * v:.1f} % |" for f, v in main["top_frames"]]
            elif p.get("py_spy_error"):
                lines += ["", f"py-spy: {p['py_spy_error']}"]
            lines.append("")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="elhs_bringup.profile", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--compose", default="all", choices=COMPOSE)
    parser.add_argument("--duration", type=float, default=15.0, help="the run (s of samples)")
    parser.add_argument("--sample-s", type=float, default=6.0, help="the measuring window (s)")
    parser.add_argument("--rate", type=int, default=250, help="py-spy samples per second")
    parser.add_argument(
        "--plants",
        default="sim,emulator",
        help="comma-separated: sim (both layouts, --compose and none), emulator (the loop "
        "over CAN against the bench emulator, --compose only; its result key emulator:<layout>)",
    )
    parser.add_argument("--out", type=Path, default=Path("results/cpu_profile.json"))
    parser.add_argument("--markdown", type=Path)
    args = parser.parse_args(argv)
    if args.sample_s > args.duration - 6.0:
        parser.error("--sample-s must leave 6 s of the run for start-up and the end")
    plants = [x for x in args.plants.split(",") if x]
    if not plants or set(plants) - {"sim", "emulator"}:
        parser.error(f"--plants = {args.plants!r}: sim and/or emulator, comma-separated")
    runs: list[tuple[str, str, str]] = []  # (key, plant, layout)
    if "sim" in plants:
        runs += [(x, "sim", x) for x in dict.fromkeys((args.compose, "none"))]
    if "emulator" in plants:
        runs.append((f"emulator:{args.compose}", "emulator", args.compose))
    result: dict[str, Any] = {}
    for key, plant, layout in runs:
        print(f"profile: plant {plant}, layout {layout}, {args.duration:g} s real time", flush=True)
        # over CAN the run arms after its pre-arm checks: 10 s more, so that the window
        # falls in the stepping and not on the stats written at the end
        duration = args.duration + (10.0 if plant == "emulator" else 0.0)
        r = profile(duration, args.sample_s, layout, args.rate, plant)
        r["total_cpu_percent"] = round(sum(p["cpu_percent"] for p in r["processes"].values()), 1)
        result[key] = r
    out = {
        "config": {
            "layouts": list(result),
            "plants": plants,
            "duration_s": args.duration,
            "sample_s": args.sample_s,
            "py_spy_rate_hz": args.rate,
            "controller": "gismc_ppc (the run's default)",
            "git_revision": git_revision(workspace_root()),
            "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        },
        **result,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(render(out))
    for layout, r in result.items():
        print(f"  {layout}: total {r['total_cpu_percent']} % of one core")
        for name, p in r["processes"].items():
            print(f"    {name:<22} {p['cpu_percent']:>6} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
