"""The floor of the real-time loop: a bare rclpy ping-pong at 1 kHz.

``python -m elhs_bringup.pingpong echo`` answers every ``/elhs_pingpong/ping`` with a
``/elhs_pingpong/pong`` carrying the same seq; ``python -m elhs_bringup.pingpong ping
--duration 10 --ros-args -p stats_file:=f.json`` sends a ping on an absolute 1 kHz
schedule and records each round trip; ``both`` runs the two nodes in one process
(Fast DDS's intra-process delivery). ``--message unbounded`` (default) sends the
suite's messages (elhs_msgs/CylinderState out, ValveCommand back: a Header with its
frame_id string, so not a bounded type); ``bounded`` sends elhs_msgs/BoundedSample
both ways, a fixed-size type that Fast DDS may deliver by data sharing: the ping's
stats count the data-sharing segments (``/dev/shm/fast_datasharing_*``) that appeared
during the run. Same QoS (elhs_ros.topics), executor and spin loop
(elhs_ros.node.spin_nodes: EventsExecutor, ``spin_once`` with a 50 us early wake, 1 us
timer slack, ``ELHS_RT_PRIORITY``) as the suite, and no control computation: what
rclpy itself allows for state -> command.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

from elhs_msgs.msg import BoundedSample, CylinderState, ValveCommand
from elhs_ros.node import ElhsNode, spin_nodes

__all__ = ["EchoNode", "PingNode", "main"]

PING = "/elhs_pingpong/ping"
PONG = "/elhs_pingpong/pong"
MESSAGES: dict[str, tuple[type, type]] = {
    # --message: (ping type, pong type)
    "unbounded": (CylinderState, ValveCommand),
    "bounded": (BoundedSample, BoundedSample),
}
SHM = "/dev/shm"


def datasharing_segments() -> set[str]:
    """Fast DDS's data-sharing segments on this host (a writer's pool, a reader's
    notification: they exist only while an endpoint uses data sharing)."""
    try:
        return {n for n in os.listdir(SHM) if n.startswith("fast_datasharing")}
    except OSError:
        return set()


def _seq(msg: Any) -> int:
    return int(msg.seq if hasattr(msg, "seq") else msg.state_seq)


class EchoNode(ElhsNode):
    def __init__(self, message: str = "unbounded") -> None:
        super().__init__("pingpong_echo", ("loop",))
        ping_type, pong_type = MESSAGES[message]
        self.pub = self.stream_publisher(pong_type, PONG)
        self.control_subscription(ping_type, PING, self._on_ping)
        self._msg = pong_type()
        self._bounded = pong_type is BoundedSample

    def _on_ping(self, msg: Any, trusted: bool) -> None:
        if self._bounded:
            self._msg.seq = msg.seq
            self._msg.values[0] = msg.values[0]
        else:
            self._msg.state_seq = msg.seq
            self._msg.voltage_v = msg.position_m
        self.send(self.pub, self._msg)


class PingNode(ElhsNode):
    def __init__(self, duration_s: float, message: str = "unbounded") -> None:
        super().__init__("pingpong_ping", ("loop",))
        ping_type, pong_type = MESSAGES[message]
        self._segments_before = datasharing_segments()
        self.pub = self.stream_publisher(ping_type, PING)
        self.control_subscription(pong_type, PONG, self._on_pong)
        self.n = round(duration_s * 1000)
        self._msg = ping_type()
        self._segments: set[str] = set()
        self._sent: dict[int, float] = {}
        self.rtt_us: list[float] = []
        self.periods_us: list[float] = []
        self.k = 0
        self._next = 0.0
        self._last = 0.0
        self._started = False
        self._ready_at: float | None = None

    def _on_pong(self, msg: Any, trusted: bool) -> None:
        sent = self._sent.pop(_seq(msg), None)
        if sent is not None:
            self.rtt_us.append((time.monotonic() - sent) * 1e6)

    def next_wake(self, now: float) -> float:
        wake = super().next_wake(now)
        return min(wake, max(0.0, self._next - now)) if self._started else min(wake, 0.01)

    def poll(self, now: float) -> None:
        super().poll(now)
        if not self._started:
            if self._ready_at is None and self.ready():
                self._ready_at = now + 1.0
            if self._ready_at is not None and now >= self._ready_at:
                self._started = True
                self._next = self._last = now
            return
        if now < self._next:
            return
        if self.k >= self.n:
            if now > self._next + 0.2:  # the last pongs are in
                self._segments = datasharing_segments() - self._segments_before
                self.stop_requested = True
            return
        self.periods_us.append((now - self._last) * 1e6)
        self._last = now
        self._next += 0.001
        self._msg.seq = self.k
        self._sent[self.k] = time.monotonic()
        self._sent.pop(self.k - 500, None)
        self.send(self.pub, self._msg)
        self.k += 1

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        out["rtt_us"] = self.rtt_us
        out["periods_us"] = self.periods_us[1:]
        out["pings"] = self.k
        out["datasharing_segments"] = len(self._segments)
        return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="elhs_bringup.pingpong", description=__doc__.splitlines()[0]
    )
    parser.add_argument("role", choices=("ping", "echo", "both"))
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--message", choices=sorted(MESSAGES), default="unbounded")
    args, rest = parser.parse_known_args(argv)
    ros_args = [sys.argv[0], *rest]
    if args.role == "echo":
        return spin_nodes(lambda: [EchoNode(args.message)], ros_args)
    if args.role == "both":
        return spin_nodes(
            lambda: [PingNode(args.duration, args.message), EchoNode(args.message)], ros_args
        )
    return spin_nodes(lambda: [PingNode(args.duration, args.message)], ros_args)


if __name__ == "__main__":
    sys.exit(main())
