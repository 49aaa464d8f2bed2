"""``plant_sim``: the simulated cylinder (elhs_core.plant) as a ROS 2 node.

Publishes ``state`` (CylinderState: measured position, P1, P2), ``truth``
(PlantGroundTruth) and, in lockstep, ``/clock``; subscribes to ``command``
(ValveCommand). It starts stepping when its ``~/start`` service (std_srvs/Trigger)
is called, or by itself with ``plant_sim.autostart`` once its endpoints are matched,
and stops after ``plant_sim.steps`` samples (0: ``loop.duration_s * loop.rate_hz``).

Lockstep (``mode: lockstep``): publish sample k (stamp k * dt, also on /clock), wait
for the command whose ``state_seq`` is k, step to k+1 with it. A command for another
sample is ignored and counted. If none arrives within ``plant_sim.lockstep_timeout_s``
(wall time) the valve gets the safe command and the plant steps on.

Real time (``mode: realtime``): a wall-clock tick every 1 / loop.rate_hz on an
absolute schedule; each tick steps with the latest command (zero-order hold) and
publishes the new sample (its ground truth goes out once the command for it has
arrived, off the state -> command path). Ticks whose command was not computed from
the previous sample are counted (``stale_command_steps``). A command older than
``plant_sim.command_timeout_s``, or none, gives the safe command. A tick
``STALL_MIN_S`` or more after the previous one is a stall of the loop (the host's or
the process's): the simulated cylinder pauses with it (the schedule resumes from the
late tick, no catch-up) and the held command does not age over the stall, which is
recorded (``stalls`` in the stats file; ``elhs_lab.analysis.stalls`` names its cause).

The valve side's rules are :class:`elhs_core.valve_side.ValveSide`'s, the same the
CAN bridge uses: a command that is NaN, Inf or beyond +-plant.rated_voltage_v gives
the safe stop with FLAG_COMMAND_INVALID (on the simulated sensor, always trusted, a
category 2 stop: the rod held where it was, FLAG_SAFE_HOLD; ``safe_stop.*``); a
command for a sample not yet published or older than ``seq_window`` samples is
refused (FLAG_COMMAND_REFUSED) and never replaces the one held, so one bogus message
cannot lock the loop out. Only ``command_source`` (the
controller the bring-up names) may publish on ``command``: while another publisher is
matched there, every step applies the safe stop with FLAG_COMMAND_REFUSED and the
node reports the intruder on /diagnostics as an error. Each sample carries in
``valve_command_v`` what the valve applied over the period that ended at it, and
FLAG_SAFE_COMMAND_ACTIVE when that was the safe stop's, so the EDO uses exactly
what the valve had.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from elhs_core.assembly import make_plant
from elhs_core.node_params import PlantSimParams
from elhs_core.valve_side import (
    FLAG_COMMAND_REFUSED,
    FLAG_COMMAND_TIMEOUT,
    SAFE_COMMAND_V,
    Applied,
    ValveSide,
)
from elhs_msgs.msg import CylinderState, PlantGroundTruth, ValveCommand
from elhs_ros import topics
from elhs_ros.convert import fill_state, fill_truth, set_stamp
from elhs_ros.node import OK, WARN, ElhsNode, spin_nodes

__all__ = ["STALL_MIN_S", "PlantSimNode", "main"]

STALL_MIN_S = 0.005
"""Real time: a tick this long or longer after the previous one is a stall of the loop
(5 periods at 1 kHz, beyond the ticks' jitter: period p99 under 2 ms here). A loop
that falls behind by less at each tick is overloaded, not stalled: it catches up, and
resynchronises when 100 ms behind (``resyncs``)."""
MAX_STALLS = 10_000


class PlantSimNode(ElhsNode):
    """``local_commands``: composed with the controller in one process (real time
    only), which hands each command over by :meth:`on_local_command`; each sample
    goes to ``local_state_sink`` before it is published."""

    def __init__(self, local_commands: bool = False) -> None:
        super().__init__(
            "plant_sim", ("loop", "model", "plant", "safe_stop"), (), (PlantSimParams,)
        )
        p = self.cfg.params
        ps: PlantSimParams = self.cfg.section(PlantSimParams)
        self.plant = make_plant(p, warm=True)
        self.dt_s = p.loop.period_s
        self.period_ns = round(1e9 / p.loop.rate_hz)
        self.n_steps = ps.steps if ps.steps > 0 else round(p.loop.duration_s * p.loop.rate_hz)
        self.valve = ValveSide(
            p.plant.rated_voltage_v,
            ps.command_timeout_s,
            self.common.seq_window,
            p.safe_stop.hold_gain_v_m,
            p.safe_stop.hold_max_v,
        )
        self.counters = self.valve.counters  # one set of counters, on /diagnostics
        self.lockstep_timeout_s = ps.lockstep_timeout_s
        self.publish_truth = ps.publish_truth
        self.record_latency = ps.record_latency
        self.autostart_delay_s = ps.autostart_delay_s
        self.lockstep = self.mode == "lockstep"
        self.state_pub = self.stream_publisher(CylinderState, topics.STATE)
        self.truth_pub = self.stream_publisher(PlantGroundTruth, topics.TRUTH, required=False)
        self.clock_pub = (
            self.stream_publisher(Clock, topics.CLOCK, required=False) if self.lockstep else None
        )
        self._cmd_guard = self.control_input(
            ValveCommand,
            topics.COMMAND,
            self._on_command,
            self.common.command_source,
            local=local_commands,
        )
        self.local_state_sink: Callable[[CylinderState], None] | None = None
        self.create_service(Trigger, "~/start", self._on_start)
        self._state = CylinderState()
        self._truth = PlantGroundTruth()
        self._truth_due = False  # real time: truth of the last sample not sent yet
        self._clock_msg = Clock()
        self.running = False
        self.done = False
        self.k = 0  # seq of the sample last published
        self._published_at = 0.0  # monotonic time of that publication
        self._next_tick = 0.0
        self._last_tick = 0.0
        self._autostart_at: float | None = None
        self._autostart = ps.autostart
        # what the last step applied: it goes out with the next sample
        self._applied = Applied(SAFE_COMMAND_V, 0, False)
        self._had_command = False
        self.latencies_us = self.samples()  # every command of a published sample
        self._sent_at: dict[int, float] = {}  # real time: publication time per seq
        self.periods_us = self.samples()
        # real time: ticks STALL_MIN_S or more after the previous one (start, end, seq,
        # 1 if the late tick timed the command out, the CPU time this thread ran in
        # between); elhs_lab.analysis.stalls names their cause
        self.stalls: list[tuple[float, float, int, int, float]] = []
        self._last_cpu = 0.0
        self._paused_s = 0.0  # real time: the stalls the simulator paused over
        self.t_start = 0.0
        self.t_end = 0.0
        self.health = "waiting for start"

    # -- start ----------------------------------------------------------------------
    def _on_start(self, request: Any, response: Any) -> Any:
        if self.running or self.done:
            response.success = False
            response.message = "already started"
            return response
        self.start()
        response.success = True
        response.message = f"stepping {self.n_steps} samples in {self.mode} mode"
        return response

    def start(self) -> None:
        self.running = True
        self.health = f"running ({self.mode})"
        now = time.monotonic()
        self.t_start = now
        self._next_tick = now + self.dt_s
        self._last_tick = now
        self._last_cpu = time.thread_time()
        self._publish_sample(now)
        self.publish_diagnostics()

    # -- stepping ------------------------------------------------------------------
    def _flush_truth(self) -> None:
        if self._truth_due:
            self._truth_due = False
            self.send(self.truth_pub, self._truth)

    def _publish_sample(self, now: float) -> None:
        self._flush_truth()
        plant = self.plant
        y = plant.measure()
        stamp = y.seq * self.period_ns
        applied = self._applied
        fill_state(self._state, y, stamp, applied.flags, applied.voltage_v)
        self.k = y.seq
        self.valve.published(y.seq, y.position_m)  # the simulated sensor: trusted
        self._published_at = time.monotonic()
        if not self.lockstep and self.record_latency:
            self._sent_at[y.seq] = self._published_at
            self._sent_at.pop(y.seq - 200, None)
            self.mark("state_out", y.seq, self._published_at)
        if self.local_state_sink is not None:  # the critical path first, DDS after
            self.local_state_sink(self._state)
        if self.clock_pub is not None:
            set_stamp(self._clock_msg.clock, stamp)
            self.send(self.clock_pub, self._clock_msg)
        self.send(self.state_pub, self._state)
        if self.publish_truth:
            fill_truth(self._truth, plant.truth(), stamp)
            if self.lockstep or self.local_state_sink is not None:  # composed: it is in
                self.send(self.truth_pub, self._truth)
            else:  # off the state -> command path: sent once the command is in
                self._truth_due = True

    def _step(self, applied: Applied, now: float) -> None:
        self.plant.step(applied.voltage_v)
        self._applied = applied
        if self.plant.seq >= self.n_steps:
            self.running = False
            self.done = True
            self.t_end = now
            self.health = f"done: {self.n_steps} samples"
            self._flush_truth()
            self.publish_diagnostics()
            return
        self._publish_sample(now)

    def _intruded(self) -> bool:
        return bool(self._cmd_guard.present)

    def on_local_command(self, msg: ValveCommand) -> None:
        """A command from the controller in this process (composition)."""
        self._on_command(msg, self._cmd_guard.trusted())

    def _on_command(self, msg: ValveCommand, trusted: bool) -> None:
        now = time.monotonic()
        if not self.running:
            self.count("commands_outside_run")
            return
        seq = msg.state_seq
        taken = self.valve.offer(msg.voltage_v, seq, now, authorised=trusted)
        self._had_command = self._had_command or taken
        if self.lockstep:
            if not trusted and seq == self.k:  # answer the sample, safely
                self._step(self.valve.safe_step(FLAG_COMMAND_REFUSED), now)
            elif taken and self.valve.held_seq() == self.k:
                self._step(self.valve.step(now), now)
            return
        if taken and self.record_latency:
            sent = self._sent_at.get(seq)
            if sent is not None:
                self.latencies_us.append((now - sent) * 1e6)
                self.mark("command_in", seq, now)
        if taken and seq == self.k:
            self._flush_truth()

    def _tick(self, now: float, stalled_s: float = 0.0) -> None:
        """Real time: one period elapsed; step with the latest command (ZOH).

        ``stalled_s`` > 0: the loop stalled that much beyond one period: the
        simulated cylinder paused with it, and so does the valve side's clock for the
        command held (``ValveSide.pause``; ``_paused_s`` sums the stalls)."""
        period = now - self._last_tick
        self.periods_us.append(period * 1e6)
        last = self._last_tick
        self._last_tick = now
        cpu = time.thread_time()  # this thread's CPU time: what it ran over a stall
        ran = cpu - self._last_cpu
        self._last_cpu = cpu
        if stalled_s:
            # the command held does not age over the stall (one that came during it,
            # the stall having fallen inside the previous tick's chain, counts as new)
            self._paused_s += stalled_s
            self.valve.pause(stalled_s, now)
        if self._intruded():
            applied = self.valve.safe_step(FLAG_COMMAND_REFUSED)
        elif self.valve.held_seq() is None and not self._had_command:
            # before the first command: the valve is held safe, as it was at rest
            applied = self.valve.safe_step(FLAG_COMMAND_TIMEOUT)
            self.count("startup_safe_steps")
        else:
            applied = self.valve.step(now)
        if stalled_s and len(self.stalls) < MAX_STALLS:
            timed_out = int(bool(applied.flags & FLAG_COMMAND_TIMEOUT))
            self.stalls.append((last, now, self.k + 1, timed_out, ran))
        self._step(applied, now)

    # -- loop hooks -----------------------------------------------------------------
    def next_wake(self, now: float) -> float:
        wake = super().next_wake(now)
        if self.running:
            if self.lockstep:
                wake = min(wake, max(0.0, self._published_at + self.lockstep_timeout_s - now))
            else:
                wake = min(wake, max(0.0, self._next_tick - now))
        elif self._autostart and not self.done:
            wake = min(wake, 0.01)
        return wake

    def poll(self, now: float) -> None:
        if self.running:
            if self.lockstep:
                if now - self._published_at > self.lockstep_timeout_s:
                    self.level = WARN
                    self.health = "command timeout: safe command applied"
                    self._step(self.valve.timeout_step(), now)
            elif now >= self._next_tick:
                gap = now - self._last_tick
                if gap >= STALL_MIN_S:  # stalled: resume the schedule from now
                    self.count("stalls")
                    self._next_tick = now + self.dt_s
                    self._tick(now, stalled_s=gap - self.dt_s)
                else:
                    self._next_tick += self.dt_s
                    self._tick(now)
                    if now - self._next_tick > 0.1:  # far behind (overloaded): resync
                        self.count("resyncs")
                        self._next_tick = now + self.dt_s
        elif self._autostart and not self.done:
            if self._autostart_at is None and self.ready():
                self._autostart_at = now + self.autostart_delay_s
            if self._autostart_at is not None and now >= self._autostart_at:
                self._autostart = False
                self.start()
        super().poll(now)

    def diagnostic_values(self) -> dict[str, Any]:
        out: dict[str, Any] = {"seq": self.k, "running": self.running, "done": self.done}
        c = self.counters
        if self.done and c["timeout_steps"] == 0:
            self.level = OK
        refused = c["invalid_commands"] + c["future_commands"] + c["old_commands"]
        if (refused or c["foreign_commands"]) and self.level == OK:
            self.level = WARN
        return out

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        out["n_steps"] = self.n_steps
        out["wall_time_s"] = (self.t_end or time.monotonic()) - self.t_start if self.t_start else 0
        if not self.lockstep:
            out["latencies_us"] = self.latencies_us.tolist()
            out["periods_us"] = self.periods_us.tolist()
            out["stall_min_s"] = STALL_MIN_S
            out["command_timeout_s"] = self.valve.command_timeout_s
            out["paused_s"] = self._paused_s
            out["stalls"] = [list(row) for row in self.stalls]
        return out


def main(args: list[str] | None = None) -> int:
    return spin_nodes(lambda: [PlantSimNode()], args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
