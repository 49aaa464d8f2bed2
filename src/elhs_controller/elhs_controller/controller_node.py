"""``controller``: the position controller (elhs_core.controllers) as a node.

Subscribes to ``state`` (CylinderState) and ``estimate`` (ObserverEstimate);
publishes ``command`` (ValveCommand) and ``status`` (ControllerStatus). The law is
``controller.name`` (any of elhs_core.params.CONTROLLER_NAMES), the reference
``trajectory.name`` with its parameters.

For sample k it waits for state k and estimate k (matched by seq), then computes
command k from them at t = k / loop.rate_hz, and publishes command and status with
the state's stamp and ``state_seq`` k. Safety:

* each state passes :class:`elhs_core.sample_gate.SampleGate`: duplicates, back-steps
  and sequence jumps are dropped (one state with seq + 1e6 cannot lock the loop out);
  a state that is invalid (NaN/Inf, a FLAG_*_INVALID / FLAG_SENSOR_FAULT bit, out of
  ``limits.*`` range, a step faster than ``limits.velocity_max_m_s``) or that arrives
  while a node other than ``state_source`` publishes on ``state`` gives the safe
  command at once, without waiting for the estimate, with FLAG_INVALID_STATE; so does
  an estimate flagged FLAG_FAULT;
* real time: no new state for ``controller_node.stale_timeout_s`` (wall time) gives the
  safe command with FLAG_STALE_STATE, repeated every stale timeout while it lasts;
  they are counted as safety events (``stale_commands``, ``safe_commands``) when the
  stream resumes after them; those after the last state of the run (the plant has
  finished) are counted apart, ``stale_commands_after_last_state``;
* the core's Controller never returns NaN (non-finite law output -> safe command).

Runtime changes of ``controller.*``, ``trajectory.*`` or ``ppf.*`` (set_parameters)
build a new, reset controller; the change is taken only if that controller's command
for the last sample is within ``controller_node.max_switch_jump_v`` of the command in
force, or closer to the safe command than it (a step toward safety is never refused);
otherwise it is refused with the jump as the reason.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from elhs_core.assembly import make_controller
from elhs_core.controllers.base import (
    FLAG_INVALID_STATE,
    FLAG_SAFE_COMMAND,
    FLAG_STALE_STATE,
    Controller,
    ControlOutput,
)
from elhs_core.node_params import ControllerNodeParams
from elhs_core.observer import EdoState
from elhs_core.params import SuiteParams, gains_text
from elhs_core.sample_gate import Admission, SampleGate
from elhs_core.streams import SampleJoin
from elhs_core.valve_side import SAFE_COMMAND_V
from elhs_msgs.msg import ControllerStatus, CylinderState, ObserverEstimate, ValveCommand
from elhs_ros import topics
from elhs_ros.convert import admit_state, edo_from_msg, fill_command, fill_status
from elhs_ros.node import OK, WARN, ElhsNode, spin_nodes

__all__ = ["ControllerNode", "main"]

ESTIMATE_SOURCE = "edo"  # the node whose `estimate` the controller uses

_NAN_EDO = EdoState(math.nan, math.nan, math.nan, math.nan, math.nan)


class ControllerNode(ElhsNode):
    def __init__(self, subscribe: bool = True) -> None:
        super().__init__(
            "controller",
            ("loop", "model", "ppf", "limits", "controller", "trajectory"),
            ("ppf", "controller", "trajectory"),
            (ControllerNodeParams,),
        )
        p = self.cfg.params
        self.controller: Controller = make_controller(p)
        self.gains = gains_text(p.controller)  # on /diagnostics: what runs
        self.controller_name = p.controller.name
        self.trajectory_name = p.trajectory.name
        self.dt_s = p.loop.period_s
        self.lockstep = self.mode == "lockstep"
        node: ControllerNodeParams = self.cfg.section(ControllerNodeParams)
        self.stale_timeout_s = node.stale_timeout_s
        self.gate = SampleGate.for_params(p, self.common.seq_window, self.common.seq_resync_samples)
        self.cmd_pub = self.stream_publisher(ValveCommand, topics.COMMAND)
        self.status_pub = self.stream_publisher(ControllerStatus, topics.STATUS, required=False)
        if subscribe:  # composed with the EDO, which hands both over directly
            self.control_subscription(
                CylinderState, topics.STATE, self.on_state, source=self.common.state_source
            )
            self.control_subscription(
                ObserverEstimate, topics.ESTIMATE, self.on_estimate, source=ESTIMATE_SOURCE
            )
        # composition: the plant or bridge in this process takes each command by a
        # direct call, before it is published
        self.local_command_sink: Callable[[ValveCommand], None] | None = None
        self._cmd = ValveCommand()
        self._status = ControllerStatus()
        self._join: SampleJoin[CylinderState, ObserverEstimate] = SampleJoin()
        self._last_seq = -1  # seq of the last sample a command was computed for
        self._last_state: CylinderState | None = None
        self._stale_at = 0.0  # next time a stale safe command is due
        self._stale_pending = 0  # stale safe commands since the last state
        self._last_inputs: tuple[Any, ...] | None = None
        self._candidate: Controller | None = None
        self.cfg.accept = self._accept
        self.cfg.commit = self._commit
        self.counters.update(
            {"commands": 0, "safe_commands": 0, "stale_commands": 0, "untrusted_estimates": 0}
        )
        self.health = "waiting for state"

    # -- inputs ---------------------------------------------------------------------
    def on_state(self, msg: CylinderState, trusted: bool) -> None:
        now = time.monotonic()
        self.mark("state_in", msg.seq, now)
        verdict = admit_state(self.gate, msg, trusted)
        if verdict is Admission.DROP:
            return
        self._last_state = msg
        self._stale_at = now + self.stale_timeout_s
        if self._stale_pending:  # the stream resumed: the gap was a safety event
            self.counters["stale_commands"] += self._stale_pending
            self.counters["safe_commands"] += self._stale_pending
            self._stale_pending = 0
        if verdict is Admission.UNSAFE:
            self._compute(msg, _NAN_EDO, 0.0, 0.0, FLAG_INVALID_STATE)
            return
        pair = self._join.add_state(msg.seq, msg)
        if pair is not None:
            self._use(*pair)

    def on_estimate(self, msg: ObserverEstimate, trusted: bool) -> None:
        self.mark("estimate_in", msg.state_seq, time.monotonic())
        if not trusted:
            self.counters["untrusted_estimates"] += 1
            return
        pair = self._join.add_estimate(msg.state_seq, msg)
        if pair is not None:
            self._use(*pair)

    def _use(self, state: CylinderState, est: ObserverEstimate) -> None:
        flags = FLAG_INVALID_STATE if est.flags & ObserverEstimate.FLAG_FAULT else 0
        self._compute(
            state, edo_from_msg(est), est.diff_velocity_m_s, est.diff_acceleration_m_s2, flags
        )

    # -- output -------------------------------------------------------------------------
    def _compute(
        self, state: CylinderState, edo: EdoState, vel: float, acc: float, flags: int
    ) -> None:
        seq = state.seq
        t_s = seq * self.dt_s
        pl = state.p1_pa - state.p2_pa
        inputs = (t_s, state.position_m, pl, vel, acc, edo, flags)
        out = self.controller.compute(*inputs)
        if not flags:
            self._last_inputs = inputs
        self._publish(out, seq, state)
        self._last_seq = max(self._last_seq, seq)
        self._join.done(seq)

    def _publish(
        self, out: ControlOutput, seq: int, state: CylinderState, stale: bool = False
    ) -> None:
        stamp = state.header.stamp
        fill_command(self._cmd, out, seq, stamp, self.controller_name)
        if not stale:
            self.mark("compute_done", seq, time.monotonic())
        if self.local_command_sink is not None:
            self.local_command_sink(self._cmd)
        fill_status(self._status, out, seq, stamp, self.controller_name, self.trajectory_name)
        self.send(self.cmd_pub, self._cmd)
        self.send(self.status_pub, self._status)
        self.counters["commands"] += 1
        if out.flags & FLAG_SAFE_COMMAND:
            if stale:
                self._stale_pending += 1
            else:
                self.counters["safe_commands"] += 1
            self.level = WARN
            self.health = "safe command: " + (
                "stale state" if out.flags & FLAG_STALE_STATE else "invalid input"
            )
        elif self.level != OK or self.health == "waiting for state":
            self.level = OK
            self.health = "running"

    # -- stale watchdog (real time) ----------------------------------------------------------
    def next_wake(self, now: float) -> float:
        wake = super().next_wake(now)
        if not self.lockstep and self._last_state is not None:
            wake = min(wake, max(0.0, self._stale_at - now))
        return wake

    def poll(self, now: float) -> None:
        state = self._last_state
        if not self.lockstep and state is not None and now >= self._stale_at:
            self._stale_at = now + self.stale_timeout_s
            out = self.controller.compute(
                state.seq * self.dt_s,
                state.position_m,
                state.p1_pa - state.p2_pa,
                0.0,
                0.0,
                _NAN_EDO,
                FLAG_STALE_STATE,
            )
            self._publish(out, state.seq, state, stale=True)
        super().poll(now)

    # -- runtime switch ----------------------------------------------------------------------
    def _accept(self, params: SuiteParams, changed: set[str]) -> str | None:
        with self.critical_lock:
            return self._try_switch(params)

    def _try_switch(self, params: SuiteParams) -> str | None:
        candidate = make_controller(params)
        candidate.continue_reference(self.controller)
        limit = float(self.cfg.section(ControllerNodeParams).max_switch_jump_v)
        if self._last_inputs is not None:
            trial = candidate.compute(*self._last_inputs)
            current = self.controller.last_command_v
            jump = abs(trial.command_v - current)
            # a switch toward the safe command is a step toward safety: always taken
            toward_safe = abs(trial.command_v - SAFE_COMMAND_V) <= abs(current - SAFE_COMMAND_V)
            if not (jump <= limit or toward_safe):
                return (
                    f"refused: switching to controller {params.controller.name!r} / trajectory "
                    f"{params.trajectory.name!r} would jump the command by {jump:.3g} V away "
                    f"from the safe command > controller_node.max_switch_jump_v = {limit:g} V"
                )
            candidate.reset()
        self._candidate = candidate
        return None

    def _commit(self, params: SuiteParams) -> None:
        with self.critical_lock:
            self._switch(params)

    def _switch(self, params: SuiteParams) -> None:
        if self._candidate is not None:
            self.controller = self._candidate
            self._candidate = None
            self.controller_name = params.controller.name
            self.trajectory_name = params.trajectory.name
            self.gains = gains_text(params.controller)
            self.count("switches")
            self.get_logger().info(
                f"switched to controller {self.controller_name}, trajectory "
                f"{self.trajectory_name} (state reset)"
            )

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        out["counters"]["stale_commands_after_last_state"] = self._stale_pending
        return out

    def diagnostic_values(self) -> dict[str, Any]:
        return {
            "controller": self.controller_name,
            "gains": self.gains,
            "stale_commands_pending": self._stale_pending,
            "trajectory": self.trajectory_name,
            "last_seq": self._last_seq,
            **self.gate.counters,
            "join_dropped": self._join.counters["dropped"],
        }


def main(args: list[str] | None = None) -> int:
    return spin_nodes(lambda: [ControllerNode()], args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
