"""Child process of test_msgs_roundtrip: publishes or receives elhs_msgs/CylinderState.

Run by the test with ``sys.executable``, never imported by pytest::

    python roundtrip_child.py pub TOPIC JSON_FIELDS TIMEOUT_S
    python roundtrip_child.py sub TOPIC TIMEOUT_S

``pub`` waits for a subscriber, then publishes the message described by
JSON_FIELDS every 20 ms until killed or TIMEOUT_S elapses. ``sub`` prints
``READY`` once subscribed, then, on the first message, one line
``RESULT <json>`` with every field, the FLAG_* constants of the class and the
DDS environment it ran with, and exits 0 (1 on timeout).
"""

from __future__ import annotations

import json
import os
import sys
import time
from typing import Any

import rclpy
from rclpy.node import Node

from elhs_msgs.msg import CylinderState

FIELDS = (
    "seq",
    "position_m",
    "p1_pa",
    "p2_pa",
    "supply_pressure_pa",
    "valve_command_v",
    "flags",
)


def _flag_constants() -> dict[str, int]:
    return {k: getattr(CylinderState, k) for k in dir(CylinderState) if k.startswith("FLAG_")}


def publish(node: Node, topic: str, values: dict[str, Any], timeout_s: float) -> int:
    pub = node.create_publisher(CylinderState, topic, 10)
    msg = CylinderState()
    msg.header.stamp.sec = int(values["stamp_sec"])
    msg.header.stamp.nanosec = int(values["stamp_nanosec"])
    msg.header.frame_id = str(values["frame_id"])
    for name in FIELDS:
        setattr(msg, name, values[name])
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pub.get_subscription_count() > 0:
            pub.publish(msg)
        rclpy.spin_once(node, timeout_sec=0.02)
    return 0


def receive(node: Node, topic: str, timeout_s: float) -> int:
    received: list[CylinderState] = []
    node.create_subscription(CylinderState, topic, received.append, 10)
    print("READY", flush=True)
    deadline = time.monotonic() + timeout_s
    while not received and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not received:
        print("TIMEOUT", flush=True)
        return 1
    msg = received[0]
    result: dict[str, Any] = {name: getattr(msg, name) for name in FIELDS}
    result["stamp_sec"] = msg.header.stamp.sec
    result["stamp_nanosec"] = msg.header.stamp.nanosec
    result["frame_id"] = msg.header.frame_id
    result["constants"] = _flag_constants()
    result["env"] = {
        k: os.environ.get(k)
        for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION")
    }
    result["rmw"] = rclpy.get_rmw_implementation_identifier()
    print("RESULT " + json.dumps(result), flush=True)
    return 0


def main(argv: list[str]) -> int:
    mode, topic = argv[1], argv[2]
    rclpy.init()
    node = rclpy.create_node(f"elhs_roundtrip_{mode}")
    try:
        if mode == "pub":
            return publish(node, topic, json.loads(argv[3]), float(argv[4]))
        return receive(node, topic, float(argv[3]))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main(sys.argv))
