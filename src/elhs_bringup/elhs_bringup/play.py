"""``play``: republish a bag's recorded CDR bytes onto topics, like ``ros2 bag play``.

``python -m elhs_bringup.play BAG`` (or ``ros2 run elhs_bringup play BAG``) publishes
every recorded message unchanged (the bytes as recorded, never deserialised) in the
order of its log time, at the recorded rate (``--rate 2`` twice as fast, ``--fast``
as fast as possible). ``--start`` / ``--duration`` (s of the bag's time) cut it,
``--topics`` / ``--exclude`` filter it, ``--remap /elhs=/replay`` moves a namespace,
``--loop`` repeats it, ``--clock`` publishes ``/clock`` from the recorded sample
stamps (the header stamp of each state message) instead of the recorded ``/clock``.
Each topic is offered with the QoS recorded in its channel metadata
(``offered_qos_profiles``) unless ``--reliability`` / ``--durability`` / ``--depth``
override it. ``--stats FILE`` writes what was published and how close to schedule.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import signal
import struct
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from elhs_core.realtime import tight_timer_slack
from elhs_lab.bags.table import BagError, RawTopic, read_raw

__all__ = ["main", "qos_from_metadata"]

STATE_TYPE = "elhs_msgs/msg/CylinderState"
SPIN_US = 300.0  # the last part of each wait is spun, not slept (sleep wakes late)


def _msg_class(type_name: str) -> Any:
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def qos_from_metadata(
    metadata: dict[str, str],
    reliability: str | None = None,
    durability: str | None = None,
    depth: int | None = None,
) -> Any:
    """The recorded ``offered_qos_profiles`` (first profile) as a QoSProfile, overridden."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    prof: dict[str, Any] = {}
    with contextlib.suppress(yaml.YAMLError, TypeError, IndexError, KeyError):
        loaded = yaml.safe_load(metadata.get("offered_qos_profiles", "") or "[]")
        if isinstance(loaded, list) and loaded and isinstance(loaded[0], dict):
            prof = loaded[0]
    rel = str(reliability or prof.get("reliability", "reliable")).lower()
    dur = str(durability or prof.get("durability", "volatile")).lower()
    history = str(prof.get("history", "keep_last")).lower()
    n = int(depth or prof.get("depth", 1000) or 1000)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if history == "keep_all" else HistoryPolicy.KEEP_LAST,
        depth=n,
        reliability=(
            ReliabilityPolicy.BEST_EFFORT if rel == "best_effort" else ReliabilityPolicy.RELIABLE
        ),
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL
            if dur == "transient_local"
            else DurabilityPolicy.VOLATILE
        ),
    )


def _remap(name: str, rules: Sequence[tuple[str, str]]) -> str:
    for old, new in rules:
        if name == old or name.startswith(old.rstrip("/") + "/"):
            return new.rstrip("/") + name[len(old.rstrip("/")) :]
    return name


def _stamp_ns(data: bytes) -> int:
    sec, nsec = struct.unpack_from("<iI", data, 4)  # std_msgs/Header first, CDR LE
    return int(sec) * 1_000_000_000 + int(nsec)


def _wait_until(t: float) -> None:
    while True:
        left = t - time.perf_counter()
        if left <= 0:
            return
        if left * 1e6 > SPIN_US:
            time.sleep(left - SPIN_US * 1e-6)


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="play", description=__doc__.splitlines()[0])
    p.add_argument("bag", type=Path)
    p.add_argument("--rate", type=float, default=1.0, help="factor of the recorded rate")
    p.add_argument("--fast", action="store_true", help="as fast as possible")
    p.add_argument("--start", type=float, default=0.0, help="s into the bag")
    p.add_argument("--duration", type=float, default=0.0, help="s of the bag (0: all)")
    p.add_argument("--topics", nargs="*", default=[], help="only these (recorded names)")
    p.add_argument("--exclude", nargs="*", default=[], help="not these")
    p.add_argument("--remap", action="append", default=[], metavar="FROM=TO",
                   help="namespace or topic prefix, e.g. /elhs=/replay")  # fmt: skip
    p.add_argument("--loop", action="store_true")
    p.add_argument("--clock", action="store_true",
                   help="publish /clock from the state messages' stamps")  # fmt: skip
    p.add_argument("--reliability", choices=("reliable", "best_effort"))
    p.add_argument("--durability", choices=("volatile", "transient_local"))
    p.add_argument("--depth", type=int)
    p.add_argument("--wait-subscribers", type=int, default=0, metavar="N",
                   help="wait (up to 10 s) until each topic has N subscribers")  # fmt: skip
    p.add_argument("--stats", type=Path, help="write the playback statistics (JSON) here")
    p.add_argument("--quiet", action="store_true")
    return p


def _select(topics: list[RawTopic], args: argparse.Namespace) -> list[RawTopic]:
    out = []
    for t in topics:
        if args.topics and t.name not in args.topics:
            continue
        if t.name in args.exclude or (args.clock and t.name == "/clock"):
            continue
        out.append(t)
    return out


def play(args: argparse.Namespace) -> dict[str, Any]:
    import rclpy

    topics = _select(read_raw(args.bag), args)
    rules = []
    for r in args.remap:
        old, sep, new = r.partition("=")
        if not sep or not old.startswith("/") or not new.startswith("/"):
            raise SystemExit(f"error: --remap {r!r}: must look like /from=/to")
        rules.append((old, new))
    rclpy.init(args=None)
    node = rclpy.create_node("elhs_play")
    pubs: list[Any] = []
    skipped: dict[str, str] = {}
    for t in topics:
        try:
            cls = _msg_class(t.type)
        except (ImportError, AttributeError, ValueError) as exc:
            skipped[t.name] = f"type {t.type} not importable ({exc})"
            pubs.append(None)
            continue
        qos = qos_from_metadata(t.metadata, args.reliability, args.durability, args.depth)
        pubs.append(node.create_publisher(cls, _remap(t.name, rules), qos))
    clock_pub = None
    clock_src = next((i for i, t in enumerate(topics) if t.type == STATE_TYPE), None)
    if args.clock:
        from rclpy.qos import QoSProfile
        from rosgraph_msgs.msg import Clock

        clock_pub = node.create_publisher(Clock, "/clock", QoSProfile(depth=1000))
    # the merged schedule: every message of every kept topic, in log-time order
    which = np.concatenate([np.full(t.log_ns.size, i, np.int64) for i, t in enumerate(topics)])
    index = np.concatenate([np.arange(t.log_ns.size, dtype=np.int64) for t in topics])
    logs = np.concatenate([t.log_ns for t in topics]).astype(np.int64)
    order = np.argsort(logs, kind="stable")
    which, index, logs = which[order], index[order], logs[order]
    if logs.size:
        t0 = int(logs[0]) + int(args.start * 1e9)
        keep = logs >= t0
        if args.duration > 0:
            keep &= logs < t0 + int(args.duration * 1e9)
        which, index, logs = which[keep], index[keep], logs[keep]
    if args.wait_subscribers:
        end = time.monotonic() + 10.0
        live = [p for p in pubs if p is not None]
        while time.monotonic() < end and any(
            p.get_subscription_count() < args.wait_subscribers for p in live
        ):
            rclpy.spin_once(node, timeout_sec=0.05)
    stop = threading.Event()

    def _on_signal(signum: int, frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    tight_timer_slack()
    rate = 0.0 if args.fast else float(args.rate)
    sent = [0] * len(topics)
    lateness_us: list[float] = []
    pub_times: list[float] = []
    data = [t.data for t in topics]
    clock_msg = None
    if clock_pub is not None:
        from rosgraph_msgs.msg import Clock

        clock_msg = Clock()
    loops = 0
    wall0 = time.perf_counter()
    while not stop.is_set():
        start = time.perf_counter()
        base = int(logs[0]) if logs.size else 0
        for w, i, ln in zip(which.tolist(), index.tolist(), logs.tolist(), strict=True):
            if stop.is_set():
                break
            pub = pubs[w]
            if pub is None:
                continue
            if rate > 0:
                due = start + (ln - base) * 1e-9 / rate
                _wait_until(due)
                lateness_us.append((time.perf_counter() - due) * 1e6)
            raw = data[w][i]
            if clock_msg is not None and w == clock_src:
                ns = _stamp_ns(raw)
                clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(ns, 1_000_000_000)
                clock_pub.publish(clock_msg)  # type: ignore[union-attr]
            pub.publish(raw)
            sent[w] += 1
            if w == clock_src:
                pub_times.append(time.perf_counter())
        loops += 1
        if not args.loop:
            break
    wall = time.perf_counter() - wall0
    stats: dict[str, Any] = {
        "bag": str(args.bag),
        "rate_factor": rate,
        "loops": loops,
        "wall_s": wall,
        "published": {_remap(t.name, rules): n for t, n in zip(topics, sent, strict=True) if n},
        "skipped": skipped,
    }
    if len(pub_times) > 2:
        periods = np.diff(np.array(pub_times)) * 1e6
        stats["state_rate_hz"] = (len(pub_times) - 1) / (pub_times[-1] - pub_times[0])
        stats["state_period_us_p50"] = float(np.percentile(periods, 50))
        stats["state_period_us_p99"] = float(np.percentile(periods, 99))
        stats["state_period_jitter_us_std"] = float(np.std(periods))
    if lateness_us:
        late = np.array(lateness_us)
        stats["lateness_us_p50"] = float(np.percentile(late, 50))
        stats["lateness_us_p99"] = float(np.percentile(late, 99))
        stats["lateness_us_max"] = float(late.max())
    # let reliable subscribers catch up before the publishers go away
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    return stats


def main(argv: Sequence[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        stats = play(args)
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.stats:
        args.stats.write_text(json.dumps(stats, indent=2) + "\n")
    if not args.quiet:
        total = sum(stats["published"].values())
        extra = ""
        if "state_rate_hz" in stats:
            extra = (
                f", state {stats['state_rate_hz']:.2f} Hz, lateness p99 "
                f"{stats.get('lateness_us_p99', 0):.0f} us"
            )
        print(f"play: {total} messages in {stats['wall_s']:.2f} s{extra}")
        for name, why in stats["skipped"].items():
            print(f"  not published: {name}: {why}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
