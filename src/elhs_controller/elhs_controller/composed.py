"""``edo_controller``: the EDO and controller nodes composed in one process.

Two ordinary nodes in one executor (rclpy has no component container; this is the
Python form of ROS 2 composition). The EDO hands each state (with its source check)
and then each estimate to the controller by a direct call (before publishing the
estimate), so the control path is one DDS hop (state -> EDO/controller -> command)
instead of two, and the state is received and decoded once. Everything published
is the same as with the two separate executables; the controller's results are the
same (same inputs).
"""

from __future__ import annotations

import sys

from elhs_controller.controller_node import ControllerNode
from elhs_controller.edo_node import EdoNode
from elhs_ros.node import ElhsNode, spin_nodes

__all__ = ["main", "make_nodes"]


def make_nodes() -> list[ElhsNode]:
    edo = EdoNode()
    controller = ControllerNode(subscribe=False)
    edo.local_state_sink = controller.on_state
    edo.local_sink = controller.on_estimate
    return [edo, controller]


def main(args: list[str] | None = None) -> int:
    return spin_nodes(make_nodes, args)


if __name__ == "__main__":
    sys.exit(main())
