"""A ``ros2 topic echo --raw`` stand-in: subscribe raw to topics, write what came (pickle)."""

from __future__ import annotations

import pickle
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def main() -> int:
    out, seconds, *specs = sys.argv[1:]
    rclpy.init()
    node = rclpy.create_node("elhs_echo")
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
    got: dict[str, list[tuple[float, bytes]]] = {}
    subs = []
    for spec in specs:
        topic, type_name = spec.split(":")
        pkg, kind, name = type_name.split("/")
        cls = getattr(__import__(f"{pkg}.{kind}", fromlist=[name]), name)
        got[topic] = []

        def cb(data: bytes, topic: str = topic) -> None:
            got[topic].append((time.perf_counter(), data))

        subs.append(node.create_subscription(cls, topic, cb, qos, raw=True))
    print("READY", flush=True)
    end = time.monotonic() + float(seconds)
    last = time.monotonic()
    seen = 0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        n = sum(len(v) for v in got.values())
        if n != seen:
            seen, last = n, time.monotonic()
        elif n and time.monotonic() - last > 1.5:
            break  # quiet for 1.5 s after messages came: the replay is over
    with open(out, "wb") as f:
        pickle.dump(got, f)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
