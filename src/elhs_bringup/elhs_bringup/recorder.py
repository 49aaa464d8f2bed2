"""``recorder``: writes every topic of the namespace to one MCAP bag (rosbag2 layout).

Subscribes (raw: the CDR bytes are written as received, never deserialised) to
``state``, ``truth``, ``command``, ``estimate``, ``status`` in its namespace, to
``/clock`` and ``/diagnostics``, and to any other topic that appears in the
namespace (graph checked every second). QoS: reliable, volatile, keep-last with the
publishers' depth, so it is compatible with every publisher of the suite.

The bag goes to ``recorder.bag_dir``, or when that is empty to
``<recorder.output_dir>/<UTC time>_<controller>_<trajectory>/``. MCAP metadata
record ``elhs_run``: the full parameter set (YAML, ``ros__parameters`` form), the
git revision, the preset, controller, trajectory and mode; on a rig, record
``elhs_rig`` holds the rig file (``recorder.rig_file``) as read. The current chunk is
closed and the file flushed every ``recorder.flush_period_s`` (at most 0.5 s).

On SIGINT/SIGTERM it keeps receiving until no message came for 0.3 s (at most
``recorder.drain_timeout_s``), then writes the MCAP summary and footer and
``metadata.yaml``. The stats file has the number of messages written per topic.
"""

from __future__ import annotations

import datetime as dt
import importlib
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from elhs_core.node_params import RecorderParams
from elhs_core.params import SuiteParams, to_mapping
from elhs_lab.bags.bag import BagWriter, TopicInfo, qos_dicts
from elhs_lab.revision import git_revision
from elhs_ros import topics
from elhs_ros.node import ElhsNode, spin_nodes

__all__ = ["RecorderNode", "main", "params_yaml", "run_folder_name"]

STATIC_TOPICS = (
    (topics.STATE, "elhs_msgs/msg/CylinderState", True),
    (topics.TRUTH, "elhs_msgs/msg/PlantGroundTruth", False),
    (topics.COMMAND, "elhs_msgs/msg/ValveCommand", True),
    (topics.ESTIMATE, "elhs_msgs/msg/ObserverEstimate", True),
    (topics.STATUS, "elhs_msgs/msg/ControllerStatus", True),
    (topics.CLOCK, "rosgraph_msgs/msg/Clock", False),
    (topics.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", False),
    (topics.BRIDGE_STATUS, "elhs_msgs/msg/BridgeStatus", False),
)


def run_folder_name(controller: str, trajectory: str, when: dt.datetime | None = None) -> str:
    when = when or dt.datetime.now(dt.UTC)
    return f"{when.strftime('%Y%m%dT%H%M%S')}Z_{controller}_{trajectory}"


def params_yaml(params: SuiteParams) -> str:
    tree = {"preset": params.preset}
    tree.update({k: v for k, v in to_mapping(params).items() if k != "preset"})
    return yaml.safe_dump({"/**": {"ros__parameters": tree}}, sort_keys=False)


def _msg_class(type_name: str) -> Any:
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class RecorderNode(ElhsNode):
    def __init__(self) -> None:
        super().__init__("recorder", SuiteParams.SECTIONS, (), (RecorderParams,))
        p = self.cfg.params
        bag_dir = str(self.cfg.value("recorder.bag_dir"))
        if not bag_dir:
            bag_dir = str(
                Path(str(self.cfg.value("recorder.output_dir")))
                / run_folder_name(p.controller.name, p.trajectory.name)
            )
        self.bag = BagWriter(Path(bag_dir))
        rev = str(self.cfg.value("recorder.git_revision")) or git_revision()
        self.bag.add_metadata(
            "elhs_run",
            {
                "parameters": params_yaml(p),
                "git_revision": rev,
                "preset": p.preset,
                "controller": p.controller.name,
                "trajectory": p.trajectory.name,
                "mode": self.mode,
                "created_utc": dt.datetime.now(dt.UTC).isoformat(),
            },
        )
        rig_file = str(self.cfg.value("recorder.rig_file"))
        if rig_file:  # the rig as the run saw it, beside the parameters
            text = Path(rig_file).read_text()
            self.bag.add_metadata("elhs_rig", {"path": rig_file, "text": text})
        self.bag.flush()
        self.flush_period_s = float(self.cfg.value("recorder.flush_period_s"))
        self._next_flush = time.monotonic() + self.flush_period_s
        self._next_discovery = time.monotonic() + 1.0
        self._last_message = time.monotonic()
        self._subs: dict[str, Any] = {}
        for rel, type_name, required in STATIC_TOPICS:
            self._record(rel, type_name, required)
        self.health = f"recording to {self.bag.dir}"

    def _record(self, topic: str, type_name: str, required: bool) -> None:
        sub = self.create_subscription(
            _msg_class(type_name),
            topic,
            self._writer_for(topic, type_name),
            topics.recorder_qos(),
            raw=True,
        )
        self._subs[sub.topic_name] = sub
        if required:
            self.required.append(sub)

    def _writer_for(self, topic: str, type_name: str) -> Callable[[bytes], None]:
        info: TopicInfo | None = None
        bag = self.bag

        def write(data: bytes) -> None:
            nonlocal info
            if info is None:  # the resolved name is known once the subscription exists
                name = self.resolve_topic_name(topic)
                info = bag.add_topic(TopicInfo(name, type_name, qos_dicts()))
            now = time.time_ns()
            bag.write(info, now, data)
            self._last_message = time.monotonic()

        return write

    def _discover(self) -> None:
        ns = self.get_namespace().rstrip("/") + "/"
        for name, types in self.get_topic_names_and_types():
            if name in self._subs or not name.startswith(ns) or not types:
                continue
            try:
                self._record(name, types[0], False)
                self.count("discovered_topics")
            except (ImportError, AttributeError, KeyError, ValueError) as exc:
                self.get_logger().warning(f"not recording {name} ({types[0]}): {exc}")
                self._subs[name] = None

    # -- loop hooks -----------------------------------------------------------------
    def next_wake(self, now: float) -> float:
        return min(super().next_wake(now), max(0.0, self._next_flush - now))

    def poll(self, now: float) -> None:
        if now >= self._next_flush:
            self.bag.flush()
            self._next_flush = now + self.flush_period_s
        if self.cfg.value("recorder.discover_topics") and now >= self._next_discovery:
            self._discover()
            self._next_discovery = now + 1.0
        super().poll(now)

    def on_stop(self, spin_once: Callable[[float], None]) -> None:
        deadline = time.monotonic() + float(self.cfg.value("recorder.drain_timeout_s"))
        quiet_s = 0.3
        self._last_message = time.monotonic()
        while time.monotonic() < deadline and time.monotonic() - self._last_message < quiet_s:
            spin_once(0.02)
        path = self.bag.close()
        self.get_logger().info(f"bag closed: {path.parent}")

    def recorded(self) -> dict[str, int]:
        return {name: info.count for name, info in self.bag.topics.items()}

    def diagnostic_values(self) -> dict[str, Any]:
        values: dict[str, Any] = {"bag": str(self.bag.dir)}
        values.update({f"recorded {k}": v for k, v in self.recorded().items()})
        return values

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        out["recorded"] = self.recorded()
        out["bag"] = str(self.bag.dir)
        return out


def main(args: list[str] | None = None) -> int:
    return spin_nodes(lambda: [RecorderNode()], args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
