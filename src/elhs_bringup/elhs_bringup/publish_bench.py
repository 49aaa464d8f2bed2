"""What publishing one sample's stream messages costs: ``python -m elhs_bringup.publish_bench``.

A sample of the critical path publishes four messages (``state``, ``estimate``,
``command``, ``status``). This publishes them at 1 kHz (a sleep between samples, as
the loop sleeps between sensor frames) as message objects and as the CDR bytes of
:mod:`elhs_ros.cdr`, alternating the two in blocks of 300 samples so that both see the
same machine, first with nobody subscribed and then with one subscriber in another
process taking them raw, as the recorder does. It prints one JSON object: the
publishing thread's CPU per sample in microseconds, the median over the blocks
(``publish_us_per_sample_object``, ``publish_us_per_sample_cdr``, and the same keys
with ``_subscribed``); ``make bench`` merges them into results/bench.json.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from typing import Any

SUBSCRIBER = """
import sys, time, rclpy
from elhs_ros import topics
from elhs_bringup.publish_bench import STREAMS
rclpy.init()
node = rclpy.create_node("publish_bench_subscriber")
for name, kind in STREAMS:
    node.create_subscription(kind, "/publish_bench/" + name, lambda m: None,
                             topics.recorder_qos(), raw=True)
print("ready", flush=True)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
"""


def _streams() -> list[tuple[str, type]]:
    from elhs_msgs.msg import ControllerStatus, CylinderState, ObserverEstimate, ValveCommand

    return [
        ("state", CylinderState),
        ("estimate", ObserverEstimate),
        ("command", ValveCommand),
        ("status", ControllerStatus),
    ]


STREAMS = _streams()
PERIOD_S = 0.0008  # the sleep between samples: about 1 kHz with the publishes


def publishers(node: Any) -> list[tuple[Any, Any, Any]]:
    """(publisher, a filled message, its CDR encoder) of each stream."""
    from elhs_ros import topics
    from elhs_ros.cdr import encoder_for

    out = []
    for name, kind in STREAMS:
        msg = kind()
        for field in ("controller", "trajectory"):
            if hasattr(msg, field):
                setattr(msg, field, "gismc_ppc" if field == "controller" else "sine")
        pub = node.create_publisher(kind, "/publish_bench/" + name, topics.stream_publisher_qos())
        out.append((pub, msg, encoder_for(kind).encode))
    return out


def measure(pubs: list[tuple[Any, Any, Any]], blocks: int, samples: int) -> dict[str, float]:
    """Median CPU per sample (us) of the four publishes, object and CDR alternating."""
    per: dict[str, list[float]] = {"object": [], "cdr": []}
    for _ in range(blocks):
        for form in per:
            cpu = 0.0
            for _ in range(samples):
                c0 = time.thread_time()
                for pub, msg, encode in pubs:
                    pub.publish(msg if form == "object" else encode(msg))
                cpu += time.thread_time() - c0
                time.sleep(PERIOD_S)
            per[form].append(cpu / samples * 1e6)
    return {form: round(statistics.median(v), 1) for form, v in per.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="elhs_bringup.publish_bench", description=__doc__)
    parser.add_argument("--blocks", type=int, default=10, help="blocks of each form")
    parser.add_argument("--samples", type=int, default=300, help="samples per block")
    args = parser.parse_args(argv)
    import rclpy

    rclpy.init()
    out: dict[str, Any] = {}
    sub = None
    try:
        pubs = publishers(rclpy.create_node("publish_bench"))
        for key in ("", "_subscribed"):
            if key:
                sub = subprocess.Popen(
                    [sys.executable, "-c", SUBSCRIBER, "600"], stdout=subprocess.PIPE, text=True
                )
                assert sub.stdout is not None and sub.stdout.readline().strip() == "ready"
                _wait_matched(pubs)
            r = measure(pubs, args.blocks, args.samples)
            out[f"publish_us_per_sample_object{key}"] = r["object"]
            out[f"publish_us_per_sample_cdr{key}"] = r["cdr"]
        print(json.dumps(out), flush=True)
    finally:
        if sub is not None:
            sub.kill()
            sub.wait(timeout=10)
        rclpy.try_shutdown()
    return 0


def _wait_matched(pubs: list[tuple[Any, Any, Any]], timeout_s: float = 30.0) -> None:
    end = time.monotonic() + timeout_s
    while not all(pub.get_subscription_count() >= 1 for pub, _, _ in pubs):
        if time.monotonic() > end:
            raise RuntimeError(f"the subscriber did not match within {timeout_s:g} s")
        time.sleep(0.05)
    time.sleep(1.0)  # discovery's own traffic settles


if __name__ == "__main__":
    sys.exit(main())
