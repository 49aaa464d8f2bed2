"""``edo``: the Levant differentiator and the enhanced disturbance observer as a node.

Subscribes to ``state`` (CylinderState) and publishes ``estimate`` (ObserverEstimate,
same stamp and ``state_seq`` as the state used). The estimator of sample k needs the
command the valve held since sample k-1: the state carries it (``valve_command_v``,
set by the valve side, the safe command when it applied one), so a rejected,
invalid or foreign command never reaches the observer and the result does not
depend on the order in which messages arrive.

Each state passes :class:`elhs_core.sample_gate.SampleGate` first: duplicates,
back-steps and sequence jumps are dropped; a sample that is invalid (flagged or
implausible) or arrives while a foreign publisher is on ``state`` is not fed to the
estimator: the estimate of that sample goes out with FLAG_FAULT (the controller
answers it with the safe command), and the next valid sample re-initialises the
differentiator and the EDO (FLAG_RESET).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from elhs_core.assembly import make_estimator
from elhs_core.sample_gate import Admission, SampleGate
from elhs_msgs.msg import CylinderState, ObserverEstimate
from elhs_ros import topics
from elhs_ros.convert import admit_state, fill_estimate
from elhs_ros.node import OK, WARN, ElhsNode, spin_nodes

__all__ = ["EdoNode", "main"]


class EdoNode(ElhsNode):
    """``subscribe=False``: composed with the plant or bridge in one process, which
    hands each state over by :meth:`on_local_state` (no ``state`` subscription)."""

    def __init__(self, subscribe: bool = True) -> None:
        super().__init__("edo", ("loop", "model", "differentiator", "observer", "limits"))
        p = self.cfg.params
        self.estimator = make_estimator(p)
        self.gate = SampleGate.for_params(p, self.common.seq_window, self.common.seq_resync_samples)
        self.pub = self.stream_publisher(ObserverEstimate, topics.ESTIMATE)
        self._state_guard = self.control_input(
            CylinderState, topics.STATE, self.on_state, self.common.state_source, not subscribe
        )
        self._msg = ObserverEstimate()
        # composition: the controller in the same process gets state and estimate by a
        # direct call, before the estimate is published (off the critical path)
        self.local_state_sink: Callable[[CylinderState, bool], None] | None = None
        self.local_sink: Callable[[ObserverEstimate, bool], None] | None = None
        self.counters.update({"estimates": 0, "invalid_estimates": 0, "resets": 0})
        self.health = "waiting for state"

    def on_local_state(self, msg: CylinderState) -> None:
        """A state from the plant or bridge in this process (composition)."""
        self.on_state(msg, self._state_guard.trusted())

    def on_state(self, msg: CylinderState, trusted: bool) -> None:
        self.mark("state_in", msg.seq, time.monotonic())
        if self.local_state_sink is not None:
            self.local_state_sink(msg, trusted)
        verdict = admit_state(self.gate, msg, trusted)
        if verdict is Admission.DROP:
            return
        if verdict is Admission.UNSAFE:
            est = self.estimator.invalid()
            reset = False
        else:
            reset = self.estimator.restarting
            est = self.estimator.update(msg.position_m, msg.p1_pa - msg.p2_pa, msg.valve_command_v)
            reset = reset and est.valid
        out = self._msg
        fill_estimate(out, est, msg.seq, msg.header.stamp, reset)
        if est.valid:
            self.counters["estimates"] += 1
            if reset and self.counters["estimates"] > 1:
                self.counters["resets"] += 1
            if self.level != OK or self.health != "running":
                self.level = OK
                self.health = "running"
        else:
            self.counters["invalid_estimates"] += 1
            self.level = WARN
            self.health = "invalid or untrusted state: estimates held, reset on the next valid"
        if self.local_sink is not None:
            self.local_sink(out, True)
        self.send(self.pub, out)

    def diagnostic_values(self) -> dict[str, Any]:
        return dict(self.gate.counters)


def main(args: list[str] | None = None) -> int:
    return spin_nodes(lambda: [EdoNode()], args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
