"""``daq_bridge``: the bench's CAN bus <-> the suite's topics (node ``/elhs/daq_bridge``).

Publishes ``state`` (CylinderState, the same message and meaning as ``plant_sim``'s:
one sample when its sensor frames are complete, ``seq`` counting samples, a missing
channel NaN with its FLAG_*_INVALID bit) and ``bridge_status`` (BridgeStatus, at
``bridge.status_rate_hz`` and on every transition); takes ``command`` (ValveCommand)
exactly as ``plant_sim`` does (the valve side's rules of
:class:`elhs_core.valve_side.ValveSide`, ``command_source`` only), then the bridge's
output limits, and sends the ``VALVE_SETPOINT`` frame. The controller and the EDO
cannot tell it from the simulator.

A ROS 2 lifecycle node (rclpy.lifecycle; ``ros2 lifecycle set /elhs/daq_bridge
<transition>``): *unconfigured* holds no bus; *configure* opens the interface, sends
the DAQ its configuration and, with the CiA 408 backend, checks the valve (device
type, state machine); *inactive* is disarmed with the sensors published; *activate*
arms, and only when every pre-arm check passes (refused: the transition fails, the
node stays inactive, the reason on ``bridge_status`` and ``/diagnostics``);
*deactivate* disarms; *cleanup* closes the bus; *shutdown* disarms, closes and ends
the process. Every fault takes an active bridge back to *inactive* with the safe
command. ``~/arm`` and ``~/disarm`` (std_srvs/Trigger) are the same transitions as
activate and deactivate. ``bridge.configure_at_start`` (default true) configures at
start, so a wrong interface stops the process at once (exit 2).

Safety (:class:`elhs_daq_bridge.bridge_core.BridgeCore`): starts **disarmed** (the
valve frame carries 0 V with ``Enable`` 0) until armed and every pre-arm check
holds; ``~/disarm`` and a true on ``estop``
(std_msgs/Bool, latched until a false and a new arm) return to the safe command at
once; the command and sensor watchdogs, the over-pressure trip and bus faults latch
a fault until the next arm. At bring-up the DAQ's own output watchdog is set
(``DAQ_CONFIG``, ``bridge.output_watchdog_ms``), so the valve goes safe even if this
process dies. Bus faults are reported and the interface is reopened by itself; the
bridge stays disarmed until armed again. Every transition is logged once with its
cause on ``/rosout``, ``bridge_status`` and ``/diagnostics``.

Threads: python-can's notifier thread receives the frames and publishes each
completed sample at once (rclpy publishers are thread-safe), the executor thread
takes the commands and runs the watchdogs; one lock guards the bridge's state.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can
from lifecycle_msgs.msg import State as LifecycleStateMsg
from rclpy.lifecycle import LifecycleNodeMixin, LifecycleState, TransitionCallbackReturn
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from elhs_core.errors import ParameterError
from elhs_core.node_params import BridgeParams
from elhs_core.plant import Measurement
from elhs_core.valve_side import StopCategory
from elhs_daq_bridge.arming import PRE_ARM_PREFIX, ArmRefusal, Refusal
from elhs_daq_bridge.bridge_core import ARMED, BridgeCore, BusState, Frame, Sample
from elhs_daq_bridge.bus_link import BusLink
from elhs_daq_bridge.cia408 import (
    Cia408Config,
    Cia408Master,
    Cia408Output,
    attach_network,
    detach_network,
)
from elhs_daq_bridge.frames import Calibration, Codec
from elhs_daq_bridge.udp_bus import open_bus
from elhs_msgs.msg import BridgeStatus, CylinderState, ValveCommand
from elhs_ros import topics
from elhs_ros.convert import fill_state
from elhs_ros.node import ERROR, OK, WARN, ElhsNode, spin_nodes

__all__ = ["BridgeNode", "main"]

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
_CONFIGURED = ("inactive", "active")  # the lifecycle states with the bus open
_LIFECYCLE_IDS = {
    "unconfigured": LifecycleStateMsg.PRIMARY_STATE_UNCONFIGURED,
    "inactive": LifecycleStateMsg.PRIMARY_STATE_INACTIVE,
    "active": LifecycleStateMsg.PRIMARY_STATE_ACTIVE,
    "finalized": LifecycleStateMsg.PRIMARY_STATE_FINALIZED,
}


class BridgeNode(LifecycleNodeMixin, ElhsNode):
    """``local_commands``: composed with the EDO and controller in one process (real
    time only): each sample goes to ``local_state_sink`` on the receive thread, under
    ``self.lock`` (which the composed nodes share), and the controller's command comes
    back by :meth:`on_local_command` in the same call, so frame in -> valve frame out
    is one thread and no DDS hop."""

    def __init__(self, local_commands: bool = False) -> None:
        ElhsNode.__init__(
            self,
            "daq_bridge",
            ("loop", "plant", "model", "limits", "safe_stop"),
            (),
            (BridgeParams,),
        )
        p = self.cfg.params
        b: BridgeParams = self.cfg.section(BridgeParams)
        self.bp = b
        self.period_ns = round(1e9 / p.loop.rate_hz)
        self.period_s = p.loop.period_s
        self.codec = Codec(Path(b.dbc_file) if b.dbc_file else None)
        self.core = BridgeCore(
            self.codec,
            Calibration.from_params(b),
            b,
            rated_voltage_v=p.plant.rated_voltage_v,
            seq_window=self.common.seq_window,
            period_s=p.loop.period_s,
            lockstep=self.mode == "lockstep",
            limits=p.limits,
            supply_pa=p.model.supply_pressure_pa,
            hold_gain_v_m=p.safe_stop.hold_gain_v_m,
            hold_max_v=p.safe_stop.hold_max_v,
        )
        self.lock = threading.RLock()  # composed: the chain re-enters it on the same thread
        self.state_pub = self.stream_publisher(CylinderState, topics.STATE)
        self.status_pub = self.create_publisher(
            BridgeStatus, topics.BRIDGE_STATUS, topics.diagnostics_qos()
        )
        self._cmd_guard = self.control_input(
            ValveCommand,
            topics.COMMAND,
            self._on_command,
            self.common.command_source,
            local=local_commands,
        )
        self.local_state_sink: Callable[[CylinderState], None] | None = None
        self.create_subscription(Bool, topics.ESTOP, self._on_estop, topics.diagnostics_qos())
        self.create_service(Trigger, "~/start", self._on_start)
        self.create_service(Trigger, "~/arm", self._on_arm)
        self.create_service(Trigger, "~/disarm", self._on_disarm)
        self.create_service(Trigger, "~/test_daq_watchdog", self._on_test_daq_watchdog)
        self._watchdog_reported: tuple[float | None, str] | None = None
        self._state = CylinderState()
        self._status = BridgeStatus()
        self.cia: Cia408Output | None = None
        self.network: Any = None
        self.link = BusLink(
            self._open_bus,
            self.on_frame,
            self._on_bus_lost,
            self._on_bus_open,
            reconnect_period_s=b.reconnect_period_s,
        )
        self._done_reported = False
        self._next_status = 0.0
        self._next_config = 0.0
        self._status_period = 1.0 / b.status_rate_hz
        self._sent_at: dict[int, float] = {}
        self.frame_to_state_us = self.samples()
        self.command_to_frame_us = self.samples()
        self.health = "disarmed"
        self.latencies_us = self.samples()
        self._first_sample_t: float | None = None
        self._last_sample_t = 0.0
        self.core.accepting = False  # until every endpoint is matched (no state lost)
        self._activation = (False, "")  # the last activate transition: armed?, why
        self._configure_error: ParameterError | None = None
        self._device_problem = ""  # the CiA 408 valve's answer at bring-up ("" : fine)
        LifecycleNodeMixin.__init__(self)
        self._starting = True  # a failure now is the process's exit line, not a log line
        if b.configure_at_start:
            self.trigger_configure()
            if self.lifecycle_label() != "inactive":  # exit 2: nothing to run on
                raise self._configure_error or ParameterError(
                    "bridge.configure_at_start", True, "the configure transition failed (log)"
                )
        self._starting = False

    # -- lifecycle -------------------------------------------------------------------------
    def lifecycle_label(self) -> str:
        """The lifecycle state: unconfigured, inactive, active, finalized (or a transition)."""
        return str(self._state_machine.current_state[1])

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the interface, configure the DAQ and (CiA 408) check the valve."""
        self._configure_error = None
        self._device_problem = ""
        if not self.link.open():
            b = self.bp
            self._configure_error = ParameterError(
                "bridge.interface",
                f"{b.interface}:{b.channel}",
                f"cannot be opened: {self.link.open_error} (check the adapter, "
                "`ip -details link show <channel>` and bridge.channel)",
            )
            return self._transition_failed(f"configure failed: {self._configure_error}")
        if self._device_problem:
            self._close()
            why = f"configure failed: valve: {self._device_problem}"
            self._configure_error = ParameterError("bridge.backend", self.bp.backend, why)
            return self._transition_failed(why)
        self._transition_done("configured: bus open, disarmed, sensors published")
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Arm, if every pre-arm check passes (a refusal fails the transition)."""
        with self.lock:
            ok, why, frames = self.core.arm(time.monotonic())
        if ok and self.cia is not None:
            # the valve's state machine over SDO: without the lock, since its answers
            # come through the notifier thread, which takes the lock for sensor frames
            refused = self.cia.arm()
            if refused:
                ok, why = False, Refusal(ArmRefusal.VALVE, refused).message()
                with self.lock:
                    frames = self.core.fault(why)
        with self.lock:
            self._send(frames)
        self._activation = (ok, why)
        self._log_events()
        self.publish_status()
        if not ok:  # the operator's tools read why there (armed: the loop's next report;
            # the graph queries of a report hold this thread for milliseconds, and the
            # receive thread's 5 ms sensor watchdog runs from the arm on)
            self.publish_diagnostics()
        return SUCCESS if ok else FAILURE

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Disarm (a fault that took the bridge here stays latched, its stop as it is)."""
        with self.lock:
            if self.core.state == ARMED:
                self._send(self.core.disarm("deactivated"))
        self._log_events()
        self.publish_status()
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Back to unconfigured: the safe command, then the bus closed."""
        self._stop_and_close("cleanup")
        self._transition_done("cleaned up: bus closed")
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Finalized: the safe command, the bus closed, the process ends."""
        self._stop_and_close("shutdown")
        self._transition_done("shut down: bus closed, the process ends")
        self.stop_requested = True
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """A transition raised: the safe command, the bus closed, unconfigured."""
        self._stop_and_close("lifecycle error")
        self._transition_done(f"lifecycle error in {state.label}: valve safe, bus closed")
        return SUCCESS

    def _stop_and_close(self, cause: str) -> None:
        with self.lock:
            self._send(self.core.disarm(cause))
        self._log_events()
        self._close()
        with self.lock:
            self.core.bus_closed()

    def _transition_done(self, text: str) -> None:
        self.get_logger().info(text)
        self._status.last_transition = text
        self.publish_status()
        self.publish_diagnostics()

    def _transition_failed(self, text: str) -> TransitionCallbackReturn:
        if not self._starting:
            self.get_logger().error(text)
        self._status.last_transition = text
        self.publish_status()
        self.publish_diagnostics()
        return FAILURE

    # -- bus ----------------------------------------------------------------------------
    def _open_bus(self) -> can.BusABC:
        b = self.bp
        kwargs: dict[str, Any] = {}
        if b.interface not in ("virtual", "remote", "udp"):
            kwargs["bitrate"] = b.bitrate
            if b.fd:
                kwargs.update(fd=True, data_bitrate=b.data_bitrate)
        return open_bus(b.interface, b.channel, **kwargs)

    def _on_bus_open(self) -> None:
        """The interface is (back) up: the valve's bring-up, the DAQ's configuration."""
        if self.bp.backend == "canopen":
            self._open_canopen()
        with self.lock:
            if self.core.bus_state is not BusState.ACTIVE:
                self.core.reconnected()
            self._send([self.core.config_frame()])
        self._next_config = time.monotonic() + 1.0
        self._log_events()

    def _on_bus_lost(self, cause: str) -> None:
        """The interface failed (a send or the receive thread): fault, reopen later."""
        self.count("bus_losses")
        with self.lock:
            self.core.bus_error(BusState.DISCONNECTED)
        self.get_logger().error(
            f"CAN interface {self.bp.interface}:{self.bp.channel} lost ({cause}): valve "
            f"safe, reopened every {self.bp.reconnect_period_s:g} s, disarmed until armed"
        )

    def _open_canopen(self) -> None:
        """The CiA 408 valve on the same bus, sharing its one notifier; configured at
        bring-up (heartbeat consumer, RPDO deadline), left out of the active state."""
        b = self.bp
        deadline_ms = b.output_watchdog_ms
        if self.mode == "lockstep":  # no wall-clock deadline while the loop waits
            deadline_ms = max(deadline_ms, round(b.lockstep_timeout_s * 1000) + 100)
        assert self.link.bus is not None
        self.network = attach_network(self.link.bus, self.link.notifier)
        master = Cia408Master(
            self.network,
            Cia408Config(
                rated_voltage_v=self.cfg.params.plant.rated_voltage_v,
                rpdo_timeout_ms=deadline_ms,
                valve_consumer_ms=max(30, deadline_ms),
                valve_heartbeat_timeout_ms=max(50, deadline_ms),
                feedback_timeout_ms=deadline_ms,
            ),
        )
        self.cia = Cia408Output(master, self.codec)
        why = master.configure()
        if why:
            self._device_problem = why
            with self.lock:
                self.core.fault(f"valve: {why}")

    def _close_canopen(self) -> None:
        if self.cia is not None:
            with contextlib.suppress(Exception):
                self.cia.master.close()
                detach_network(self.network, owned=False)
            self.cia = None

    def _close(self) -> None:
        self._close_canopen()
        self.link.close()

    def _send(self, frames: list[Frame]) -> None:
        if not self.link.up:
            return
        if self.cia is not None:  # the valve's frames become RPDO + SYNC
            frames = self.cia.route(frames, self.core.state == ARMED)
        for f in frames:
            msg = can.Message(arbitration_id=f.frame_id, data=f.data, is_extended_id=False)
            if not self.link.send(msg):  # lost: _on_bus_lost has reported it
                self.count("send_errors")
                return

    # -- frames in (notifier thread) -------------------------------------------------------
    def on_frame(self, msg: can.Message) -> None:
        """A frame from the bus (python-can's receive thread; the CPU benchmark)."""
        now = time.monotonic()
        if self.cia is not None and msg.arbitration_id not in self.codec.by_id:
            return  # CANopen traffic: the canopen library's
        arrived = _arrival(msg, now)
        with self.lock:
            if msg.is_error_frame:
                self.core.bus_error_frame()
                return
            # the watchdogs on the wall clock first: a queue of old frames is not fresh
            self._send(self.core.tick(now))
            samples = self.core.on_frame(
                msg.arbitration_id, bytes(msg.data), arrived, msg.is_remote_frame
            )
            for s in samples:
                self._publish(s, now)
                self._send(self.core.sample_frames(s, now))

    def _publish(self, s: Sample, t_frame: float) -> None:
        m = self._state
        y = Measurement(
            s.seq, s.seq * self.period_s, s.position_m, s.p1_pa, s.p2_pa, s.supply_pa, s.flags
        )
        fill_state(m, y, s.seq * self.period_ns, 0, s.valve_command_v)
        if self.local_state_sink is None:
            self.send(self.state_pub, m)
        t = time.monotonic()  # the state is out (composed: handed over next)
        self.frame_to_state_us.append((t - t_frame) * 1e6)
        if self._first_sample_t is None:
            self._first_sample_t = t
        self._last_sample_t = t
        self._sent_at[s.seq] = t
        self._sent_at.pop(s.seq - 200, None)
        self.mark("state_out", s.seq, t)
        if self.local_state_sink is not None:  # the critical path first, DDS after
            self.local_state_sink(m)
            self.send(self.state_pub, m)

    # -- commands in (executor thread; composed: the receive thread) ----------------------------
    def on_local_command(self, msg: ValveCommand) -> None:
        """A command from the controller in this process (composition)."""
        self._on_command(msg, self._cmd_guard.trusted())

    def _on_command(self, msg: ValveCommand, trusted: bool) -> None:
        now = time.monotonic()
        sent = self._sent_at.get(msg.state_seq)
        if sent is not None and self.mode == "realtime":
            self.latencies_us.append((now - sent) * 1e6)
            self.mark("command_in", msg.state_seq, now)
        with self.lock:
            if not trusted and self.core.state == ARMED:
                self._send(self.core.fault("foreign publisher on command", StopCategory.HOLD))
            frames = self.core.on_command(msg.voltage_v, msg.state_seq, now, trusted)
            self._send(frames)
        if frames:
            self.command_to_frame_us.append((time.monotonic() - now) * 1e6)
        self._log_events()
        if self.core.done and not self._done_reported:
            self._done_reported = True  # the orchestrator waits for it
            self.publish_diagnostics()

    def _on_estop(self, msg: Bool) -> None:
        with self.lock:
            self._send(self.core.estop(bool(msg.data)))
        self._log_events()
        self.publish_status()

    def _on_start(self, request: Any, response: Any) -> Any:
        with self.lock:
            self.core.accepting = True
        response.success = True
        response.message = "publishing samples"
        return response

    def _on_arm(self, request: Any, response: Any) -> Any:
        """``~/arm``: the activate transition."""
        label = self.lifecycle_label()
        if label == "active":
            ok, why = True, "armed (already)"
        elif label != "inactive":
            why = Refusal(
                ArmRefusal.NOT_CONFIGURED, f"lifecycle state {label}: configure first"
            ).message()
            ok = False
            self._status.last_transition = f"arm refused: {why}"
            self.publish_status()
        else:
            self.trigger_activate()
            ok, why = self._activation
        response.success = ok
        response.message = why
        return response

    def _on_disarm(self, request: Any, response: Any) -> Any:
        """``~/disarm``: the deactivate transition; from a fault, the category 0 stop."""
        if self.lifecycle_label() == "active":
            self.trigger_deactivate()
        with self.lock:
            self._send(self.core.disarm("operator (~/disarm)"))
        response.success = True
        response.message = "disarmed"
        self._log_events()
        self.publish_status()
        return response

    def _on_test_daq_watchdog(self, request: Any, response: Any) -> Any:
        """Commissioning: armed at 0 V, stop the valve frames and see the DAQ cut its
        output by its own watchdog; the outcome on bridge_status (daq_watchdog_test*)."""
        with self.lock:
            why = self.core.start_watchdog_test(time.monotonic())
        self._log_events()
        response.success = not why
        response.message = why or "started: the outcome on bridge_status.daq_watchdog_test"
        return response

    # -- loop ---------------------------------------------------------------------------------
    def next_wake(self, now: float) -> float:
        return min(super().next_wake(now), 0.001)

    def poll(self, now: float) -> None:
        if self.cia is not None:
            for problem in self.cia.check(now):
                with self.lock:
                    self._send(self.core.fault(f"valve: {problem}"))
        if not self.core.accepting and self.bp.autostart and self.ready():
            with self.lock:
                self.core.accepting = True
        with self.lock:
            frames = self.core.tick(now)
            if self._cmd_guard.present and self.core.state == ARMED:
                frames += self.core.fault(
                    "foreign publisher on command: " + ", ".join(self._cmd_guard.present),
                    StopCategory.HOLD,
                )
            self._send(frames)
        label = self.lifecycle_label()
        if label == "active" and self.core.state != ARMED:
            self.trigger_deactivate()  # a fault, or the run's end: back to inactive
        configured = label in _CONFIGURED
        if not self.link.up:
            self._close_canopen()
        if configured:
            self.link.poll(now)  # a dead receive thread; the reconnection when due
        if now >= self._next_config and self.link.up:
            with self.lock:
                self._send([self.core.config_frame()])
            self._next_config = now + 1.0
        self._log_events()
        if self.core.watchdog_test is not self._watchdog_reported:
            self._watchdog_reported = self.core.watchdog_test
            self._next_status = now  # the test's outcome at once
        if now >= self._next_status:
            self._next_status = now + self._status_period
            self.publish_status()
        super().poll(now)

    def _log_events(self) -> None:
        with self.lock:
            events, self.core.events = self.core.events, []
            notices, self.core.notices = self.core.notices, []
        for n in notices:  # not transitions: bridge_status' last_transition stays
            self.get_logger().info(n)
        for e in events:
            if "fault" in e or "refused" in e or "bus" in e:
                self.get_logger().warning(e)
            else:
                self.get_logger().info(e)
            self.count("transitions")
            self._status.last_transition = e

    def publish_status(self) -> None:
        c = self.core
        st = self._status
        st.header.stamp = self.get_clock().now().to_msg()
        st.lifecycle_state = _LIFECYCLE_IDS.get(self.lifecycle_label(), 0)
        with self.lock:
            st.state = c.state
            st.estop = c.estopped
            st.faults = list(c.faults)
            st.command_v = float(c._sent_v)
            k = c.checker.counters
            st.samples = c.counters["samples"]
            st.frames_received = k["received"]
            st.frames_used = k["used"]
            st.frames_sent = c.counters["frames_sent"]
            st.rejected_unknown_id = k["unknown_id"]
            st.rejected_bad_length = k["bad_length"]
            st.rejected_bad_crc = k["bad_crc"]
            st.rejected_repeated_counter = k["repeated_counter"]
            st.rejected_counter_jump = k["counter_jump"]
            st.rejected_undecodable = k["undecodable"]
            st.rejected_old_sample = c.counters["old_sample_frames"]
            st.rejected_seq_jump = c.counters["seq_jump_frames"]
            st.seq_resyncs = c.counters["seq_resyncs"]
            st.implausible_samples = c.counters["implausible_samples"]
            st.implausible_range = c.counters["implausible_range"]
            st.implausible_rate = c.counters["implausible_rate"]
            st.incomplete_samples = c.counters["incomplete_samples"]
            st.bus_state = c.bus_state.value
            st.bus_error_frames = c.counters["bus_error_frames"]
            st.reconnects = c.counters["reconnects"]
            v = c.last_volts
            st.position_v, st.p1_v, st.p2_v, st.supply_v = (
                float(v["position"]),
                float(v["p1"]),
                float(v["p2"]),
                float(v["supply"]),
            )
            st.daq_output_enabled = bool(c.daq_status.get("OutputEnabled", 0.0))
            st.daq_watchdog_tripped = bool(c.daq_status.get("WatchdogTripped", 0.0))
            test = c.watchdog_test
            st.daq_watchdog_test_ms = (
                test[0] * 1e3 if test is not None and test[0] is not None else math.nan
            )
            st.daq_watchdog_test = test[1] if test is not None else ""
        self.status_pub.publish(st)

    def diagnostic_values(self) -> dict[str, Any]:
        c = self.core
        names = {0: "disarmed", 1: "armed", 2: "fault"}
        self.health = names[c.state] + (": " + "; ".join(c.faults) if c.faults else "")
        if c.done:
            self.health = "done: run complete, disarmed"
        label = self.lifecycle_label()
        if label not in _CONFIGURED:
            why = f" ({self._configure_error.allowed})" if self._configure_error else ""
            self.health = f"{label}: no bus open{why}; configure to open it"
        self.level = ERROR if c.faults else (OK if c.state == ARMED or c.done else WARN)
        out: dict[str, Any] = {
            "lifecycle": self.lifecycle_label(),
            "last transition": self._status.last_transition,
            "bridge state": names[c.state],
            "bus": c.bus_state.value,
            "done": c.done,
        }
        out.update({f"frames {k}": v for k, v in c.checker.counters.items()})
        out.update(c.counters)
        out.update({f"valve {k}": v for k, v in c.valve.counters.items()})
        if c.state != ARMED and self.link.up:  # what an arm would check now, for the operator
            for check in c.pre_arm_checks(time.monotonic()):
                out[f"{PRE_ARM_PREFIX}{check.check.value}"] = check.line()
        return out

    def on_stop(self, spin_once: Any) -> None:
        with self.lock:
            self._send(self.core.disarm("node stopping"))
        self._log_events()
        self._close()

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        # the valve side's counters where the summary looks for them (as plant_sim's)
        out["counters"].update(self.core.valve.counters)
        out["counters"]["faults_latched"] = len(self.core.faults)
        out["frame_to_state_us"] = self.frame_to_state_us.tolist()
        if self._first_sample_t is not None:
            out["wall_time_s"] = self._last_sample_t - self._first_sample_t
            out["samples"] = self.core.counters["samples"]
        if self.mode == "realtime":
            out["latencies_us"] = self.latencies_us.tolist()
        out["command_to_frame_us"] = self.command_to_frame_us.tolist()
        out["valve"] = dict(self.core.valve.counters)
        out["bridge"] = dict(self.core.counters)
        out["frames"] = dict(self.core.checker.counters)
        return out


def _arrival(msg: can.Message, now: float) -> float:
    """When the frame reached the interface, on the monotonic clock: the receive
    timestamp (the wall clock, SocketCAN's and the UDP bus' kernel time) moved to it;
    ``now`` where there is none, or where it would be in the future."""
    stamp = msg.timestamp
    if not stamp or stamp != stamp:
        return now
    return min(now, stamp - (time.time() - time.monotonic()))


def main(args: list[str] | None = None) -> int:
    return spin_nodes(lambda: [BridgeNode()], args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
