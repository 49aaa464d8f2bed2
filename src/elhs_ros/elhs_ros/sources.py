"""Who publishes on a control topic: the one node the bring-up names, or a fault.

Jazzy's rclpy gives a subscription callback no publisher identity (its MessageInfo
has no publisher GID), so a message from a second publisher cannot be told apart
from the named one's. The rule is therefore about the topic: while any publisher
other than the named node is matched on it (an impostor, a stray test tool, a second
controller), nothing received on that topic is trusted, so the valve side applies
the safe command and the consumers answer with it; the intruder is named on
``/diagnostics`` as an error and counted, and the run exits non-zero.

The matched-publisher count of the subscription is read on every message (cheap,
and DDS matches a writer before it accepts its data, so no message of a new
publisher can be taken before the count shows it); the graph (node names) is asked
only when that count changes, and again while a publisher's node is still unknown.
A node fed by a direct call from a node in its own process (composition) has no
subscription on that topic: its guard counts the topic's publishers in the graph
instead (:meth:`SourceGuard.for_topic`), so the policy is the same.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rclpy.node import Node

__all__ = ["SourceGuard"]

_UNKNOWN = "_NODE_NAME_UNKNOWN_"

QUARANTINE_S = 0.2
"""After a foreign publisher leaves, the topic stays untrusted this long: messages it
sent before it left may still wait in the reader's queue, and nothing tells them
apart from the named source's (found by test_attacks: a 5 V command queued before
the impostor left reached the valve)."""

UNKNOWN_GRACE_S = 1.0
"""A matched publisher whose node the graph does not name yet (discovery in progress)
makes the topic untrusted at once, but is reported as a foreign publisher only when it
stays unnamed this long (else every start-up could report a false intruder)."""


VERIFY_PERIOD_S = 0.01
"""How often the graph is asked again while a source's publisher is not named yet."""

TOPIC_COUNT_PERIOD_S = 0.005
"""A composed node's guard (no subscription) reads the topic's publisher count in the
graph at most this often, not at every hand-over: a foreign publisher's data cannot
reach a direct call, so the guard is the policy (nothing trusted while it is there)
and 5 ms is nothing beside DDS discovery; the count took 14 % of the CAN critical
path's receive thread when read at each of its hand-overs."""


class SourceGuard:
    """Checks that ``topic`` has exactly one publisher: the node ``source`` (FQN)."""

    def __init__(
        self,
        node: Node,
        topic: str,
        source_fqn: str,
        publisher_count: Callable[[], int],
        count_period_s: float = 0.0,
    ) -> None:
        self.node = node
        self.topic = topic
        self.publisher_count = publisher_count
        self.count_period_s = count_period_s
        self._next_count = 0.0
        self.source = source_fqn
        self._count = -1
        self._trusted = False
        self._known = False
        self._intruded = False
        self._quarantine_until = 0.0
        # while a publisher is not named yet the graph is asked again at most this often,
        # not at every message (at three hand-overs a sample that overloaded the loop:
        # a 109 ms stall when an impostor joined); its messages are untrusted meanwhile
        self._next_verify = 0.0
        self.foreign: set[str] = set()  # every foreign publisher seen (node FQN or "unknown")
        self.intrusions = 0  # times a foreign publisher appeared
        self.untrusted_messages = 0

    @classmethod
    def for_subscription(cls, node: Node, subscription: Any, source_fqn: str) -> SourceGuard:
        """The publishers ``subscription`` has matched."""
        return cls(node, subscription.topic_name, source_fqn, subscription.get_publisher_count)

    @classmethod
    def for_topic(cls, node: Node, topic: str, source_fqn: str) -> SourceGuard:
        """No subscription (a composed node fed by a direct call): the graph's publishers."""
        resolved = node.resolve_topic_name(topic)
        handle = node.handle

        def count() -> int:
            # the graph's count for the resolved name, as Node.count_publishers ends up
            # asking, without expanding and validating the name again at each message
            # (that took most of the check's time: 15 % of the composed loop's CPU)
            with handle:
                return int(handle.get_count_publishers(resolved))

        return cls(node, resolved, source_fqn, count, TOPIC_COUNT_PERIOD_S)

    def trusted(self) -> bool:
        """Whether the message just received may be used (call once per message)."""
        now = time.monotonic()
        n = self._count
        if now >= self._next_count:
            n = self.publisher_count()
            self._next_count = now + self.count_period_s
        if n != self._count or (not self._known and now >= self._next_verify):
            self._verify(n)
        trusted = self._trusted and now >= self._quarantine_until
        if not trusted:
            self.untrusted_messages += 1
        return trusted

    def refresh(self) -> None:
        """Re-read the graph (for the periodic diagnostics)."""
        self._verify(self.publisher_count())

    def _verify(self, count: int) -> None:
        self._count = count
        self._next_verify = time.monotonic() + VERIFY_PERIOD_S
        infos = self.node.get_publishers_info_by_topic(self.topic)
        names = []
        for info in infos:
            if info.node_name == _UNKNOWN or not info.node_name:
                names.append(_UNKNOWN)  # its node is not in the graph yet: pending
            else:
                ns = info.node_namespace.rstrip("/")
                names.append(f"{ns}/{info.node_name}")
        self._known = _UNKNOWN not in names and len(names) == count
        foreign = [n for n in names if n not in (self.source, _UNKNOWN)]
        # more publishers than the one allowed is an intrusion even before their names
        # are known; one publisher whose name is still unknown is only pending
        intruded = bool(foreign) or count > 1
        if intruded:
            shown = set(foreign) or {"unknown node"}
            if shown - self.foreign or self._trusted or not self._intruded:
                self.intrusions += 1
                self.node.get_logger().error(
                    f"foreign publisher on {self.topic}: {', '.join(sorted(shown))} "
                    f"(only {self.source} may publish there): its data is not used"
                )
            self.foreign.update(shown)
        if self._intruded and not intruded:  # the foreign publisher just left
            self._quarantine_until = time.monotonic() + QUARANTINE_S
        self._intruded = intruded
        self._trusted = count == 1 and names == [self.source]

    @property
    def settled(self) -> bool:
        """Every publisher's node is known (the orchestrator starts a run only then)."""
        self._verify(self.publisher_count())
        return self._known

    @property
    def present(self) -> list[str]:
        """Foreign publishers matched right now (empty while all is well)."""
        return sorted(self.foreign) if self._intruded else []
