"""The floor of the real-time loop: a bare two-process rclpy ping-pong at 1 kHz.

``python -m elhs_bringup.pingpong echo`` answers every ``/elhs_pingpong/ping``
(elhs_msgs/CylinderState, the size of the plant's state) with a
``/elhs_pingpong/pong`` (elhs_msgs/ValveCommand, the size of the command) carrying
the same seq; ``python -m elhs_bringup.pingpong ping --duration 10 --ros-args -p
stats_file:=f.json`` sends a ping on an absolute 1 kHz schedule and records each
round trip. Same QoS
(elhs_ros.topics), executor and spin loop (elhs_ros.node.spin_nodes: EventsExecutor,
``spin_once`` with a 50 us early wake, 1 us timer slack, ``ELHS_RT_PRIORITY``) as
the suite, and no control computation: what rclpy itself allows for state -> command.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

from elhs_msgs.msg import CylinderState, ValveCommand
from elhs_ros.node import ElhsNode, spin_nodes

__all__ = ["EchoNode", "PingNode", "main"]

PING = "/elhs_pingpong/ping"
PONG = "/elhs_pingpong/pong"


class EchoNode(ElhsNode):
    def __init__(self) -> None:
        super().__init__("pingpong_echo", ("loop",))
        self.pub = self.stream_publisher(ValveCommand, PONG)
        self.control_subscription(CylinderState, PING, self._on_ping)
        self._msg = ValveCommand()

    def _on_ping(self, msg: CylinderState, trusted: bool) -> None:
        self._msg.state_seq = msg.seq
        self._msg.voltage_v = msg.position_m
        self.send(self.pub, self._msg)


class PingNode(ElhsNode):
    def __init__(self, duration_s: float) -> None:
        super().__init__("pingpong_ping", ("loop",))
        self.pub = self.stream_publisher(CylinderState, PING)
        self.control_subscription(ValveCommand, PONG, self._on_pong)
        self.n = round(duration_s * 1000)
        self._msg = CylinderState()
        self._sent: dict[int, float] = {}
        self.rtt_us: list[float] = []
        self.periods_us: list[float] = []
        self.k = 0
        self._next = 0.0
        self._last = 0.0
        self._started = False
        self._ready_at: float | None = None

    def _on_pong(self, msg: ValveCommand, trusted: bool) -> None:
        sent = self._sent.pop(msg.state_seq, None)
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
        return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="elhs_bringup.pingpong", description=__doc__.splitlines()[0]
    )
    parser.add_argument("role", choices=("ping", "echo"))
    parser.add_argument("--duration", type=float, default=10.0)
    args, rest = parser.parse_known_args(argv)
    ros_args = [sys.argv[0], *rest]
    if args.role == "echo":
        return spin_nodes(lambda: [EchoNode()], ros_args)
    return spin_nodes(lambda: [PingNode(args.duration)], ros_args)


if __name__ == "__main__":
    sys.exit(main())
