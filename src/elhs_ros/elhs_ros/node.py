"""The base of the elhs nodes and the loop that spins them.

:class:`ElhsNode` adds to ``rclpy.node.Node``: the node's parameters
(:class:`elhs_ros.parameters.SuiteParameters`, with the common node parameters
``mode``, ``stats_file`` and ``diagnostics_period_s``), a count of the messages it
sent per topic, its readiness (every publisher and subscription it needs is matched
to a peer), and its health on ``/diagnostics``.

:func:`spin_nodes` is every executable's ``main``: ``rclpy.init`` with the node's
own SIGINT/SIGTERM handling (the loop finishes its step, calls each node's
``on_stop``, writes the stats file, then destroys the nodes and shuts down), an
EventsExecutor driven by ``spin_once(timeout)`` (``spin()`` stopped from another
thread misbehaved here, see docs), and each node's ``poll`` after every wake-up (the
plant's real-time tick, the controller's stale-state watchdog, timeouts). Several
nodes given to one :func:`spin_nodes` share one process and one executor, as ROS 2
composition does. A bad parameter at start-up prints one line
``error: <parameter> = <value>: <what is allowed>`` and exits 2.

Real time: the loop wakes 50 us before a deadline and polls the rest, with 1 us
timer slack; the garbage collector is frozen after start-up and, in real-time mode,
its automatic runs are off; ``ELHS_RT_PRIORITY=N`` (environment, 1-99) runs the process with
SCHED_FIFO priority N, set before ``rclpy.init`` so the DDS threads inherit it.
"""

from __future__ import annotations

import contextlib
import gc
import inspect
import json
import signal
import sys
import time
from array import array
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions

from elhs_core.errors import ParameterError
from elhs_core.node_params import CommonNodeParams
from elhs_core.realtime import (
    limit_math_threads,
    quiet_collector,
    realtime_priority,
    scheduler,
    tight_timer_slack,
)
from elhs_ros import topics
from elhs_ros.cdr import encode_function
from elhs_ros.parameters import SuiteParameters
from elhs_ros.sources import SourceGuard

__all__ = [
    "ERROR",
    "OK",
    "WARN",
    "ElhsNode",
    "Samples",
    "prepare_loop",
    "spin_nodes",
    "without_node_name",
]

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def _make_executor() -> Any:
    try:
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    except ImportError:  # an rclpy without it: the portable executor
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()


class ElhsNode(Node):
    """A node of the suite. Subclasses set ``self.level``/``self.health`` as they run."""

    def __init__(
        self,
        name: str,
        sections: Sequence[str],
        tunable: Sequence[str] = (),
        node_classes: Sequence[type] = (),
        namespace: str = topics.DEFAULT_NAMESPACE,
    ) -> None:
        super().__init__(
            name, namespace=namespace, automatically_declare_parameters_from_overrides=True
        )
        self.cfg = SuiteParameters(self, sections, tunable, node_classes)
        self.common: CommonNodeParams = self.cfg.section(CommonNodeParams)
        self.mode: str = self.common.mode
        self.sent: dict[str, int] = {}
        self._topic_of: dict[int, str] = {}  # id of a stream publisher -> its topic
        self.counters: dict[str, int] = {}
        self.required: list[Any] = []
        self.source_guards: list[SourceGuard] = []
        self.stream_pubs: list[Any] = []
        self.level = OK
        self.health = "starting"
        self.stop_requested = False
        # composition: a node whose inputs may arrive on another thread (a direct call
        # from the CAN bridge's receive thread) shares that thread's lock; the loop
        # holds it around this node's poll
        self.critical_lock: contextlib.AbstractContextManager[Any] = contextlib.nullcontext()
        # real time: when each sample passed each point of the loop (monotonic s), in
        # the stats file as "trace" (elhs_lab.analysis.latency reads it: where late commands wait)
        self.tracing = self.mode == "realtime"
        self._trace: dict[str, tuple[Samples, Samples]] = {}
        self._series: list[Samples] = []
        self._diag_pub = self.create_publisher(
            DiagnosticArray, topics.DIAGNOSTICS, topics.diagnostics_qos()
        )
        self._diag_msg = DiagnosticArray()
        self._next_diag = 0.0
        self._was_ready = False

    # -- endpoints ------------------------------------------------------------
    def stream_publisher(self, msg_type: Any, topic: str, required: bool = True) -> Any:
        pub = self.create_publisher(msg_type, topic, topics.stream_publisher_qos())
        self.sent[pub.topic_name] = 0
        self._topic_of[id(pub)] = pub.topic_name
        self.stream_pubs.append(pub)
        if required:
            self.required.append(pub)
        return pub

    def control_subscription(
        self,
        msg_type: Any,
        topic: str,
        callback: Callable[[Any, bool], None],
        required: bool = True,
        source: str | None = None,
    ) -> Any:
        """Subscribe to a control stream; ``callback(msg, trusted)``.

        The bytes are decoded here, so a message that cannot be decoded is counted
        (``undecodable <topic>`` on /diagnostics) and dropped instead of reaching
        the executor. With ``source`` (a node name in this namespace), ``trusted``
        says whether that node is the only publisher on the topic
        (:class:`elhs_ros.sources.SourceGuard`); without, it is always True.
        """
        guard: SourceGuard | None = None
        key = [f"undecodable {topic}"]  # the resolved name once subscribed (as "sent ...")

        def on_bytes(data: bytes) -> None:
            trusted = guard.trusted() if guard is not None else True
            try:
                msg = deserialize_message(data, msg_type)
            except Exception:  # any decoding failure of foreign bytes
                self.count(key[0])
                return
            callback(msg, trusted)

        sub = self.create_subscription(
            msg_type, topic, on_bytes, topics.control_reader_qos(), raw=True
        )
        key[0] = f"undecodable {sub.topic_name}"
        if source is not None:
            guard = SourceGuard.for_subscription(self, sub, self.resolve_source(source))
            self.source_guards.append(guard)
        if required:
            self.required.append(sub)
        return sub

    def control_input(
        self,
        msg_type: Any,
        topic: str,
        callback: Callable[[Any, bool], None],
        source: str,
        local: bool,
    ) -> SourceGuard:
        """A control input from ``source``: a subscription, or with ``local`` (composed,
        real time only) the direct call of a node in this process. Its guard."""
        if not local:
            self.control_subscription(msg_type, topic, callback, source=source)
            return self.source_guards[-1]
        if self.mode != "realtime":
            raise ParameterError("mode", self.mode, "the composed critical path is realtime only")
        return self.local_input(topic, source)

    def local_input(self, topic: str, source: str) -> SourceGuard:
        """A control input handed over by a direct call from ``source`` in this process
        (composition) instead of a subscription: the guard that tells, per message,
        whether ``source`` is still the only publisher on ``topic`` (same rule)."""
        guard = SourceGuard.for_topic(self, topic, self.resolve_source(source))
        self.source_guards.append(guard)
        return guard

    def resolve_source(self, name: str) -> str:
        """A source node name as a fully qualified name (relative: in this namespace)."""
        if name.startswith("/"):
            return name
        ns = self.get_namespace().rstrip("/")
        return f"{ns}/{name}"

    def send(self, pub: Any, msg: Any) -> None:
        """Publish a stream message: as CDR bytes packed by :mod:`elhs_ros.cdr` where its
        type has an encoder (the suite's stream messages), else as the object."""
        encode = encode_function(type(msg))
        pub.publish(msg if encode is None else encode(msg))
        # the name once per publisher (Publisher.topic_name asks rcl every time)
        name = self._topic_of.get(id(pub))
        if name is None:
            name = self._topic_of[id(pub)] = pub.topic_name
        self.sent[name] = self.sent.get(name, 0) + 1

    def mark(self, event: str, seq: int, t_s: float) -> None:
        """Sample ``seq`` passed ``event`` at monotonic time ``t_s`` (real time only)."""
        if self.tracing:
            trace = self._trace.get(event)
            if trace is None:
                trace = self._trace[event] = (self.samples("q"), self.samples())
            trace[0].append(seq)
            trace[1].append(t_s)

    def samples(self, typecode: str = "d") -> Samples:
        """A series of this node for its stats file (bounded, see ``Samples``)."""
        series = Samples(typecode)
        self._series.append(series)
        return series

    def count(self, name: str, n: int = 1) -> None:
        self.counters[name] = self.counters.get(name, 0) + n

    def ready(self) -> bool:
        """Every required endpoint matched and every source's publisher known by name (so
        no sample is refused as coming from a not-yet-named node once the run starts)."""
        return self._matched() and self.sources_known()

    def _matched(self) -> bool:
        """Every required publisher has a subscriber and every subscription a publisher."""
        for ep in self.required:
            if hasattr(ep, "get_subscription_count"):
                if ep.get_subscription_count() < 1:
                    return False
            elif ep.get_publisher_count() < 1:
                return False
        return True

    def sources_known(self) -> bool:
        """Re-reads every source guard's graph; whether all their publishers are named."""
        return all([g.settled for g in self.source_guards])  # each guard, no short cut

    # -- loop hooks -----------------------------------------------------------------
    def next_wake(self, now: float) -> float:
        """Seconds until this node needs ``poll`` again (the loop waits at most this)."""
        return max(0.0, self._next_diag - now)

    def poll(self, now: float) -> None:
        if now >= self._next_diag:
            self.publish_diagnostics()
            self._next_diag = now + float(self.common.diagnostics_period_s)
        elif not self._was_ready and self.ready():
            self.publish_diagnostics()  # tell the orchestrator at once

    def on_stop(self, spin_once: Callable[[float], None]) -> None:
        """Called once after a stop request, before the stats are written."""

    def diagnostic_values(self) -> dict[str, Any]:
        return {}

    def stats(self) -> dict[str, Any]:
        return {
            "node": self.get_fully_qualified_name(),
            "mode": self.mode,
            "sent": dict(self.sent),
            "counters": dict(self.counters),
            "foreign_publishers": {
                g.topic: sorted(g.foreign) for g in self.source_guards if g.foreign
            },
            "trace": {
                k: {"seq": seq.tolist(), "t_s": t.tolist()} for k, (seq, t) in self._trace.items()
            },
            # the trace and the timing series keep their first TRACE_MAX_SAMPLES only
            "series_full": any(x.full for x in self._series),
            "scheduler": scheduler(),
        }

    # -- diagnostics ---------------------------------------------------------------
    def publish_diagnostics(self) -> None:
        # the graph once per guard: its foreign publishers below, and whether all are named
        known = self.sources_known()
        ready = self._matched() and known
        self._was_ready = ready
        status = DiagnosticStatus()
        status.level = self.level
        status.name = self.get_fully_qualified_name()
        status.message = self.health
        status.hardware_id = "elhs"
        values = {"ready": ready, "mode": self.mode}
        values.update({f"sent {k}": v for k, v in self.sent.items()})
        # writer-side matches: a reader that has matched a writer is not necessarily
        # matched by it yet, and only then does it get the writer's samples
        values.update(
            {f"subscribers {p.topic_name}": p.get_subscription_count() for p in self.stream_pubs}
        )
        values.update(self.counters)
        # every source's publisher named in the graph (until then its data is not used)
        values["sources known"] = known
        for guard in self.source_guards:
            if guard.foreign:
                values[f"foreign publishers {guard.topic}"] = ",".join(sorted(guard.foreign))
                values[f"untrusted messages {guard.topic}"] = guard.untrusted_messages
                if guard.present:
                    status.level = ERROR
                    status.message = (
                        f"foreign publisher on {guard.topic}: {', '.join(guard.present)}"
                    )
        values.update(self.diagnostic_values())
        status.values = [KeyValue(key=str(k), value=_text(v)) for k, v in values.items()]
        msg = self._diag_msg
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self._diag_pub.publish(msg)
        self.sent[self._diag_pub.topic_name] = self.sent.get(self._diag_pub.topic_name, 0) + 1


class Samples:
    """A series of a run (timings in us, trace seqs and times): at most
    ``TRACE_MAX_SAMPLES`` values, the first ones, 8 bytes each (``typecode`` ``d`` for
    floats, ``q`` for integers), so a long run's memory and stats file stay bounded."""

    def __init__(self, typecode: str = "d") -> None:
        self.values: array[Any] = array(typecode)

    @property
    def full(self) -> bool:
        return len(self.values) >= TRACE_MAX_SAMPLES

    def append(self, value: float) -> None:
        if len(self.values) < TRACE_MAX_SAMPLES:
            self.values.append(value)

    def tolist(self) -> list[Any]:
        return self.values.tolist()


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


WAKE_MARGIN_S = 50e-6
TRACE_MAX_SAMPLES = 600_000
"""Marks kept per event (10 min at 1 kHz, 16 bytes each): a long bench run's trace is
its first ten minutes, so that the node's memory stays bounded."""


def prepare_loop(realtime: bool) -> None:
    """What a process does once its nodes are built, before its 1 kHz loop: the pauses
    that would otherwise come in the loop, taken now."""
    # rclpy's logger finds its caller with inspect.getframeinfo, whose first call
    # builds inspect's module-file cache: 48 ms of CPU here, and a 80-130 ms stall
    # of the loop where a node first logged mid-run (an impostor's appearance).
    # Built now, before the loop; a log call then costs about 1 ms.
    inspect.getframeinfo(inspect.currentframe())  # type: ignore[arg-type]
    # no automatic collection in the real-time loop: its pauses made most of the
    # latency tail (measured p99 1.2-1.4 ms with it, 0.84 ms without); the few
    # cycles are counted at exit
    quiet_collector(realtime)


def without_node_name(args: Sequence[str]) -> list[str]:
    """The command line of a composed process without global node-name remaps
    (``-r __node:=<name>``, which would give every node of the process that one name):
    launch_ros' ``LifecycleNode`` action adds one for the bridge that shares the
    critical path's process; its nodes keep their own names."""
    out: list[str] = []
    ros = False
    i = 0
    while i < len(args):
        a = args[i]
        if a == "--ros-args":
            ros = True
        elif a == "--":
            ros = False
        elif (
            ros
            and a in ("-r", "--remap")
            and i + 1 < len(args)
            and args[i + 1].startswith(("__node:=", "__name:="))
        ):
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def spin_nodes(
    make_nodes: Callable[[], list[ElhsNode]],
    argv: Sequence[str] | None = None,
    composed: bool = False,
) -> int:
    """Create the nodes, spin them until SIGINT/SIGTERM or a node asks to stop; exit code.
    ``composed``: several nodes in this process, each keeping its own name."""
    args = list(sys.argv if argv is None else argv)
    if composed:
        args = without_node_name(args)
    limit_math_threads()
    realtime_priority()  # before rclpy.init: the DDS threads inherit it
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = [False]

    def _request_stop(signum: int, frame: Any) -> None:
        stop[0] = True

    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    nodes: list[ElhsNode] = []
    try:
        try:
            nodes = make_nodes()
        except ParameterError as exc:
            print(f"error: {exc}", file=sys.stderr, flush=True)
            return 2
        executor = _make_executor()
        for node in nodes:
            executor.add_node(node)
        prepare_loop(realtime=any(n.mode == "realtime" for n in nodes))

        def spin_once(timeout_s: float) -> None:
            executor.spin_once(timeout_sec=timeout_s)

        tight_timer_slack()
        while not stop[0] and not any(n.stop_requested for n in nodes):
            now = time.monotonic()
            wait = min(min(n.next_wake(now) for n in nodes), 0.05)
            # wake WAKE_MARGIN_S early and poll the last stretch (measured: a plain
            # timed wait is ~50 us late at p50 even with 1 us timer slack)
            executor.spin_once(timeout_sec=max(0.0, wait - WAKE_MARGIN_S))
            now = time.monotonic()
            for node in nodes:
                with node.critical_lock:
                    node.poll(now)
        for node in nodes:
            node.on_stop(spin_once)
        cycles = gc.collect()
        for node in nodes:
            node.counters["gc_cycles_at_exit"] = cycles
        for node in nodes:
            path = node.common.stats_file
            if path:
                stats = node.stats()
                target = Path(path)
                if len(nodes) > 1:
                    target = target.with_name(f"{target.stem}.{node.get_name()}{target.suffix}")
                target.parent.mkdir(parents=True, exist_ok=True)
                tmp = target.with_suffix(target.suffix + ".tmp")
                tmp.write_text(json.dumps(stats) + "\n")
                tmp.replace(target)
        return 0
    except ExternalShutdownException:
        return 0
    finally:
        # A second SIGINT (a terminal's Ctrl-C and then the orchestrator's) must not
        # kill the process while it finishes: Python resets its own handlers to the
        # default at exit, but leaves an ignored signal ignored.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
