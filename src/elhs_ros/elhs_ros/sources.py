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
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node

__all__ = ["SourceGuard"]

_UNKNOWN = "_NODE_NAME_UNKNOWN_"


class SourceGuard:
    """Checks that ``topic`` has exactly one publisher: the node ``source`` (FQN)."""

    def __init__(self, node: Node, subscription: Any, source_fqn: str) -> None:
        self.node = node
        self.subscription = subscription
        self.topic = subscription.topic_name
        self.source = source_fqn
        self._count = -1
        self._trusted = False
        self._known = False
        self.foreign: set[str] = set()  # every foreign publisher seen (node FQN or "unknown")
        self.intrusions = 0  # times a foreign publisher appeared
        self.untrusted_messages = 0

    def trusted(self) -> bool:
        """Whether the message just received may be used (call once per message)."""
        n = self.subscription.get_publisher_count()
        if n != self._count or not self._known:
            self._verify(n)
        if not self._trusted:
            self.untrusted_messages += 1
        return self._trusted

    def refresh(self) -> None:
        """Re-read the graph (for the periodic diagnostics)."""
        self._verify(self.subscription.get_publisher_count())

    def _verify(self, count: int) -> None:
        self._count = count
        infos = self.node.get_publishers_info_by_topic(self.topic)
        names = []
        for info in infos:
            if info.node_name == _UNKNOWN or not info.node_name:
                names.append("unknown")
            else:
                ns = info.node_namespace.rstrip("/")
                names.append(f"{ns}/{info.node_name}")
        self._known = "unknown" not in names and len(names) == count
        foreign = [n for n in names if n != self.source]
        ok = len(names) == 1 and not foreign and count == 1
        if foreign:
            new = set(foreign) - self.foreign
            if new or self._trusted:
                self.intrusions += 1
                self.node.get_logger().error(
                    f"foreign publisher on {self.topic}: {', '.join(sorted(set(foreign)))} "
                    f"(only {self.source} may publish there): its data is not used"
                )
            self.foreign.update(foreign)
        self._trusted = ok

    @property
    def present(self) -> list[str]:
        """Foreign publishers matched right now."""
        return sorted(self.foreign) if not self._trusted and self._count > 1 else []
