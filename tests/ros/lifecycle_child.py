"""Child process of test_lifecycle: an operator's node beside a ``daq_bridge`` started
unconfigured (``bridge.configure_at_start`` false) on the loopback UDP bus of a running
bench emulator. It takes the bridge through its lifecycle with the ``lifecycle``
command line (``python -m elhs_bringup.lifecycle``, the calls of ``ros2 lifecycle``),
the ``~/arm`` service and the ``estop`` topic, and watches ``state`` and
``bridge_status``. It is the bridge's ``command_source`` too: while ``answer`` is on
it answers every sample with 0 V, as a controller would, so that an armed bridge
stays armed until the test stops answering (its command watchdog then faults).

    python lifecycle_child.py

Prints one line ``RESULT <json>``: what was seen at each step.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from elhs_msgs.msg import BridgeStatus, CylinderState, ValveCommand
from elhs_ros import topics

BRIDGE = "/elhs/daq_bridge"


class Operator(Node):
    def __init__(self) -> None:
        super().__init__("operator", namespace="/elhs")
        self.states = 0
        self.status: BridgeStatus | None = None
        self.create_subscription(
            CylinderState, topics.STATE, self._on_state, topics.control_reader_qos()
        )
        self.create_subscription(
            BridgeStatus, topics.BRIDGE_STATUS, self._on_status, topics.diagnostics_qos()
        )
        self.estop_pub = self.create_publisher(Bool, topics.ESTOP, topics.diagnostics_qos())
        self.command_pub = self.create_publisher(
            ValveCommand, topics.COMMAND, topics.stream_publisher_qos()
        )
        self.answer = False
        self._command = ValveCommand()
        # spun on a thread of its own, so that the answers go on while the main thread
        # waits for a command line
        self.executor_ = SingleThreadedExecutor()
        self.executor_.add_node(self)
        self._spinner = threading.Thread(target=self.executor_.spin, daemon=True)
        self._spinner.start()

    def _on_state(self, msg: CylinderState) -> None:
        self.states += 1
        if self.answer:
            self._command.voltage_v = 0.0
            self._command.state_seq = msg.seq
            self.command_pub.publish(self._command)

    def _on_status(self, msg: BridgeStatus) -> None:
        self.status = msg

    def spin_for(self, seconds: float) -> None:
        time.sleep(seconds)

    def wait_until(self, predicate: Callable[[], bool], seconds: float, what: str) -> float:
        start = time.monotonic()
        while not predicate():
            if time.monotonic() - start > seconds:
                raise AssertionError(f"timed out after {seconds} s waiting for {what}")
            time.sleep(0.005)
        return time.monotonic() - start

    def trigger(self, service: str) -> tuple[bool, str]:
        client = self.create_client(Trigger, f"{BRIDGE}/{service}")
        assert client.wait_for_service(timeout_sec=20.0), service
        answer = client.call(Trigger.Request(), timeout_sec=10.0)
        assert answer is not None, service
        return bool(answer.success), str(answer.message)

    def status_is(self, **want: Any) -> bool:
        s = self.status
        return s is not None and all(getattr(s, k) == v for k, v in want.items())

    def estop(self, active: bool) -> None:
        self.wait_until(lambda: self.estop_pub.get_subscription_count() > 0, 20.0, "estop match")
        self.estop_pub.publish(Bool(data=active))
        self.wait_until(lambda: self.status_is(estop=active), 5.0, f"estop {active}")


def lifecycle(*args: str) -> tuple[int, str]:
    proc = subprocess.run(
        [sys.executable, "-m", "elhs_bringup.lifecycle", *args],
        capture_output=True,
        text=True,
        timeout=60,
    )
    return proc.returncode, (proc.stdout + proc.stderr).strip()


def main() -> int:
    rclpy.init()
    op = Operator()
    out: dict[str, Any] = {}
    try:
        # unconfigured: no bus, nothing published; arming refused, activate not offered
        out["get_0"] = lifecycle("get", BRIDGE)
        op.spin_for(0.5)
        out["states_unconfigured"] = op.states
        out["arm_unconfigured"] = op.trigger("arm")
        out["activate_unconfigured"] = lifecycle("set", BRIDGE, "activate")

        # configure: the bus open, the sensors published (once started), disarmed
        out["configure"] = lifecycle("set", BRIDGE, "configure")
        out["get_1"] = lifecycle("get", BRIDGE)
        op.trigger("start")
        op.wait_until(lambda: op.states > 200, 10.0, "samples after configure")
        op.wait_until(lambda: op.status_is(lifecycle_state=2), 5.0, "status inactive")
        out["inactive_state"] = op.status.state if op.status else None

        # activate with the estop latched: refused, still inactive, the reason given
        op.estop(True)
        out["activate_estop"] = lifecycle("set", BRIDGE, "activate")
        out["get_2"] = lifecycle("get", BRIDGE)
        op.spin_for(0.2)
        out["last_transition_estop"] = op.status.last_transition if op.status else ""

        # ~/arm is the same transition: armed, lifecycle active
        op.estop(False)
        op.answer = True
        out["arm"] = op.trigger("arm")
        out["get_3"] = lifecycle("get", BRIDGE)
        op.wait_until(lambda: op.status_is(state=1, lifecycle_state=3), 5.0, "status armed")

        # a fault (the commands stop: the command watchdog) takes it back to inactive
        op.answer = False
        out["fault_after_s"] = op.wait_until(
            lambda: op.status_is(state=2, lifecycle_state=2), 10.0, "the fault, inactive"
        )
        out["faults"] = list(op.status.faults) if op.status else []
        out["get_4"] = lifecycle("get", BRIDGE)

        # activate clears it; deactivate disarms: 0 V
        op.answer = True
        out["activate"] = lifecycle("set", BRIDGE, "activate")
        op.wait_until(lambda: op.status_is(state=1, lifecycle_state=3), 5.0, "armed again")
        out["deactivate"] = lifecycle("set", BRIDGE, "deactivate")
        op.wait_until(lambda: op.status_is(state=0, lifecycle_state=2), 5.0, "disarmed")
        out["command_v_deactivated"] = op.status.command_v if op.status else None
        op.answer = False

        # cleanup: the bus closed, nothing published any more
        out["cleanup"] = lifecycle("set", BRIDGE, "cleanup")
        out["get_5"] = lifecycle("get", BRIDGE)
        op.spin_for(0.3)
        before = op.states
        op.spin_for(0.5)
        out["states_after_cleanup"] = op.states - before

        # shutdown: finalized, the process ends
        out["shutdown"] = lifecycle("set", BRIDGE, "shutdown")
    finally:
        print("RESULT " + json.dumps(out), flush=True)
        rclpy.try_shutdown()  # ends the spinning thread's spin
        op._spinner.join(timeout=10.0)
        op.destroy_node()
    return 0


if __name__ == "__main__":
    sys.exit(main())
