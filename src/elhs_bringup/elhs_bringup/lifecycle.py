"""``lifecycle``: get and set the lifecycle state of a managed node (the bridge), as
``ros2 lifecycle get|set`` does, for installs without ros2cli (the PyPI one).

    ros2 run elhs_bringup lifecycle get /elhs/daq_bridge
    ros2 run elhs_bringup lifecycle set /elhs/daq_bridge activate
    python -m elhs_bringup.lifecycle set /elhs/daq_bridge configure

The same services: ``<node>/get_state``, ``<node>/get_available_transitions`` (the
transition's label to its id, from where the node is now) and ``<node>/change_state``.
A failed transition prints the node's own account (its ``/diagnostics`` ``last
transition``, e.g. the bridge's ``arm refused: estop: ...``). Exit status: 0 done,
1 the node refused the transition, 2 a bad command line, no such node, or a
transition the node does not offer from its current state.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
from rclpy.node import Node

from elhs_ros import topics

__all__ = ["main"]

SERVICE_WAIT_S = 5.0


def _call(node: Node, srv_type: Any, name: str, request: Any, timeout_s: float) -> Any:
    client = node.create_client(srv_type, name)
    if not client.wait_for_service(timeout_sec=SERVICE_WAIT_S):
        raise LookupError(f"no service {name}: is the node running, in this ROS_DOMAIN_ID?")
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
    if not future.done() or future.result() is None:
        raise TimeoutError(f"{name} did not answer within {timeout_s:g} s")
    return future.result()


class _Account:
    """The target node's ``last transition`` on /diagnostics, as it publishes it (the
    subscription made before the transition, so that the node's report of it is seen)."""

    def __init__(self, node: Node, target: str) -> None:
        self.node = node
        self.target = target
        self.seen: list[str] = []
        self.sub = node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, topics.diagnostics_qos()
        )

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == self.target:
                self.seen.extend(kv.value for kv in status.values if kv.key == "last transition")

    def after(self, timeout_s: float = 1.5) -> str:
        """The account the node gives after the transition ('' if none in time)."""
        self.seen.clear()
        end = time.monotonic() + timeout_s
        while not self.seen and time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return self.seen[-1] if self.seen else ""


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="lifecycle", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="verb", required=True)
    get = sub.add_parser("get", help="print the node's lifecycle state")
    get.add_argument("node", help="fully qualified node name, e.g. /elhs/daq_bridge")
    put = sub.add_parser("set", help="take a transition (configure, activate, ...)")
    put.add_argument("node")
    put.add_argument("transition", help="configure, activate, deactivate, cleanup, shutdown")
    put.add_argument("--timeout", type=float, default=10.0, help="s to wait for the answer")
    args = parser.parse_args(argv)
    if not args.node.startswith("/"):
        print(f"error: node = {args.node!r}: a fully qualified name (/ns/name)", file=sys.stderr)
        return 2
    rclpy.init(args=None)
    node = Node("elhs_lifecycle_cli", start_parameter_services=False)
    try:
        if args.verb == "get":
            state = _call(node, GetState, f"{args.node}/get_state", GetState.Request(), 5.0)
            print(f"{state.current_state.label} [{state.current_state.id}]")
            return 0
        account = _Account(node, args.node)
        offered = _call(
            node,
            GetAvailableTransitions,
            f"{args.node}/get_available_transitions",
            GetAvailableTransitions.Request(),
            5.0,
        )
        by_label = {t.transition.label: t.transition.id for t in offered.available_transitions}
        if args.transition not in by_label:
            labels = ", ".join(sorted(by_label)) or "none"
            print(
                f"error: transition = {args.transition!r}: not offered by {args.node} "
                f"from its current state (offered: {labels})",
                file=sys.stderr,
            )
            return 2
        request = ChangeState.Request()
        request.transition.id = by_label[args.transition]
        answer = _call(node, ChangeState, f"{args.node}/change_state", request, args.timeout)
        if answer.success:
            print("Transitioning successful")
            return 0
        why = account.after()
        print("Transitioning failed" + (f": {why}" if why else ""))
        return 1
    except (LookupError, TimeoutError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main() -> int:
    return run(sys.argv[1:])


if __name__ == "__main__":
    sys.exit(main())
