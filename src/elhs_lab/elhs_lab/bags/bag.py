"""Bags in the rosbag2 MCAP layout, written without rosbag2.

A bag is a directory ``<bag>/`` holding ``<bag>_0.mcap`` and ``metadata.yaml``
(rosbag2 version 9), as ``ros2 bag record -s mcap`` leaves it, so ``ros2 bag info``,
``ros2 bag play`` (with elhs_msgs sourced), Foxglove, rosbags and the mcap reader
open it. In the MCAP file: profile ``ros2``; one schema per message type, encoding
``ros2msg``, holding the full definition with its dependencies (``=====`` /
``MSG: pkg/Name`` separators); one channel per topic, message encoding ``cdr``,
channel metadata ``offered_qos_profiles`` and ``topic_type_hash`` as rosbag2 writes
them; the messages' CDR bytes exactly as received.

:class:`BagWriter` closes the current chunk and flushes the file on :meth:`flush`
(the recorder calls it every ``recorder.flush_period_s``), so a writer killed
with SIGKILL leaves a file that is complete up to its last flush but has no
summary, footer or metadata.yaml. :func:`recover` turns that into a complete bag:
``python -m elhs_lab.bags.bag recover runs/<bag>`` (or ``elhs-bag recover``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

__all__ = [
    "BagDecoder",
    "BagWriter",
    "TopicInfo",
    "message_definition",
    "qos_dicts",
    "read_messages",
    "read_metadata_records",
    "read_records",
    "recover",
    "type_store",
    "write_metadata_yaml",
]

METADATA_VERSION = 9
ROS_DISTRO = "jazzy"

_typestore: Any = None


def type_store() -> Any:
    """A rosbags type store with the Jazzy types and this workspace's elhs_msgs."""
    global _typestore
    if _typestore is None:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        store = get_typestore(Stores.ROS2_JAZZY)
        for share in _share_dirs("elhs_msgs"):
            for path in sorted((share / "msg").glob("*.msg")):
                name = f"elhs_msgs/msg/{path.stem}"
                store.register(get_types_from_msg(path.read_text(), name))
            break
        _typestore = store
    return _typestore


def _share_dirs(package: str) -> list[Path]:
    out: list[Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory

        out.append(Path(get_package_share_directory(package)))
    except Exception:
        for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
            if prefix and (Path(prefix) / "share" / package).is_dir():
                out.append(Path(prefix) / "share" / package)
    return out


def message_definition(type_name: str) -> tuple[str, str]:
    """(full ``ros2msg`` definition with dependencies, RIHS01 type hash) of a type."""
    store = type_store()
    text, _ = store.generate_msgdef(type_name, ros_version=2)
    return text, store.hash_rihs01(type_name)


def qos_dicts(
    reliability: str = "reliable", durability: str = "volatile", depth: int = 1000
) -> list[dict[str, Any]]:
    """``offered_qos_profiles`` as rosbag2 (metadata version 9) writes it."""
    return [
        {
            "history": "keep_last",
            "depth": depth,
            "reliability": reliability,
            "durability": durability,
            "deadline": {"sec": 9223372036, "nsec": 854775807},
            "lifespan": {"sec": 9223372036, "nsec": 854775807},
            "liveliness": "automatic",
            "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
            "avoid_ros_namespace_conventions": False,
        }
    ]


@dataclass
class TopicInfo:
    name: str
    type: str
    qos: list[dict[str, Any]] = field(default_factory=qos_dicts)
    type_hash: str = ""
    count: int = 0
    channel_id: int = 0


def write_metadata_yaml(
    bag_dir: Path, files: Sequence[str], topics: Sequence[TopicInfo], start_ns: int, end_ns: int
) -> Path:
    """rosbag2's ``metadata.yaml`` (version 9) for the given files and topics."""
    count = sum(t.count for t in topics)
    duration = max(0, end_ns - start_ns) if count else 0
    start = start_ns if count else 0
    info = {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": t.qos,
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": list(files),
        "files": [
            {
                "path": f,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
            for f in files
        ],
        "custom_data": {},
        "ros_distro": ROS_DISTRO,
    }
    path = bag_dir / "metadata.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    tmp.replace(path)
    return path


class BagWriter:
    """One rosbag2-layout MCAP bag. Not thread-safe (the recorder has one thread)."""

    def __init__(self, bag_dir: Path) -> None:
        self.dir = bag_dir
        self.dir.mkdir(parents=True, exist_ok=True)
        self.file_name = f"{bag_dir.name}_0.mcap"
        self.path = bag_dir / self.file_name
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists already, not overwriting")
        self._stream = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(
            self._stream, chunk_size=4 * 1024 * 1024, compression=CompressionType.NONE
        )
        self._writer.start(profile="ros2", library="elhs_bringup")
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, TopicInfo] = {}
        self.start_ns: int | None = None
        self.end_ns = 0
        self.closed = False

    def add_topic(self, info: TopicInfo) -> TopicInfo:
        if info.type not in self._schemas:
            text, type_hash = message_definition(info.type)
            self._schemas[info.type] = self._writer.register_schema(
                name=info.type, encoding="ros2msg", data=text.encode()
            )
        _, type_hash = message_definition(info.type)
        info.type_hash = type_hash
        info.channel_id = self._writer.register_channel(
            topic=info.name,
            message_encoding="cdr",
            schema_id=self._schemas[info.type],
            metadata={
                "offered_qos_profiles": yaml.safe_dump(info.qos, sort_keys=False),
                "topic_type_hash": type_hash,
            },
        )
        self.topics[info.name] = info
        return info

    def write(self, info: TopicInfo, log_ns: int, data: bytes) -> None:
        info.count += 1
        self._writer.add_message(info.channel_id, log_ns, data, log_ns, info.count)
        if self.start_ns is None:
            self.start_ns = log_ns
        self.end_ns = max(self.end_ns, log_ns)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def flush(self) -> None:
        """Close the current chunk and push everything to the OS (survives SIGKILL)."""
        self._writer.flush()

    def close(self) -> Path:
        """Write the summary and footer, close the file, write metadata.yaml."""
        if not self.closed:
            self._writer.finish()
            self._stream.close()
            self.closed = True
        return write_metadata_yaml(
            self.dir,
            [self.file_name],
            list(self.topics.values()),
            self.start_ns or 0,
            self.end_ns,
        )


# -- reading -----------------------------------------------------------------------------
def mcap_files(bag: Path) -> list[Path]:
    if bag.is_file():
        return [bag]
    meta = bag / "metadata.yaml"
    if meta.exists():
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        return [bag / f for f in info["relative_file_paths"]]
    return sorted(bag.glob("*.mcap"))


def _records(path: Path) -> Iterator[Any]:
    """Every record of an MCAP file, also of one cut short (stops at the damage)."""
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False)
        # a cut can fall anywhere, also inside a record of a chunk: any parse error
        # (McapError, struct.error, EOFError...) marks the damage
        with contextlib.suppress(Exception):
            yield from reader.records


def read_messages(bag: Path) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, type, log time ns, CDR bytes) of every message, in file order."""
    for topic, type_name, log_ns, data, _ in read_records(bag):
        yield topic, type_name, log_ns, data


def read_records(bag: Path) -> Iterator[tuple[str, str, int, bytes, bytes]]:
    """(topic, type, log time ns, CDR bytes, schema bytes) of every message, in file order.

    Uses the indexed reader when the file is complete, the record stream otherwise
    (a bag whose writer died is read up to its damage).
    """
    for path in mcap_files(bag):
        try:
            with open(path, "rb") as f:
                reader = make_reader(f)
                summary = reader.get_summary()
                if summary is None:
                    raise McapError("no summary")
                for schema, channel, message in reader.iter_messages(log_time_order=False):
                    name = schema.name if schema is not None else ""
                    sdata = schema.data if schema is not None else b""
                    yield channel.topic, name, message.log_time, message.data, sdata
            continue
        except (McapError, EOFError, ValueError, OSError, AssertionError):
            pass
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for rec in _records(path):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message) and rec.channel_id in channels:
                ch = channels[rec.channel_id]
                sch = schemas.get(ch.schema_id)
                name = sch.name if sch else ""
                yield ch.topic, name, rec.log_time, rec.data, sch.data if sch else b""


class BagDecoder:
    """Decodes CDR messages with the definitions embedded in the bag (no ROS needed).

    :meth:`decode` returns None for a message it cannot decode (unknown type,
    damaged bytes) and counts it in :attr:`undecodable` per topic.
    """

    def __init__(self) -> None:
        from rosbags.typesys import Stores, get_typestore

        self._store = get_typestore(Stores.EMPTY)
        self._known: set[str] = set()
        self._failed_types: set[str] = set()
        self.undecodable: dict[str, int] = {}

    def _register(self, type_name: str, schema: bytes) -> bool:
        if type_name in self._known:
            return True
        if type_name in self._failed_types or not schema:
            return False
        from rosbags.typesys import get_types_from_msg

        try:
            types = get_types_from_msg(schema.decode(), type_name)
            self._store.register({k: v for k, v in types.items() if k not in self._known})
        except Exception:  # a schema the parser refuses: its messages are undecodable
            self._failed_types.add(type_name)
            return False
        self._known.update(types)
        return True

    @property
    def store(self) -> Any:
        """The rosbags type store holding every type registered so far."""
        return self._store

    def decode(self, topic: str, type_name: str, data: bytes, schema: bytes) -> Any:
        if self._register(type_name, schema):
            try:
                return self._store.deserialize_cdr(data, type_name)
            except Exception:
                pass
        self.undecodable[topic] = self.undecodable.get(topic, 0) + 1
        return None


def read_metadata_records(bag: Path) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    for path in mcap_files(bag):
        for rec in _records(path):
            if isinstance(rec, Metadata):
                out[rec.name] = dict(rec.metadata)
    return out


# -- recovery -----------------------------------------------------------------------------
def recover(bag: Path) -> Path:
    """Rebuild a complete bag from one whose writer died (no footer, no metadata.yaml).

    Every record up to the damage is kept; the original file is kept beside it as
    ``<name>.mcap.unfinished``. Returns the path of the new metadata.yaml.
    """
    bag_dir = bag if bag.is_dir() else bag.parent
    files = sorted(p for p in bag_dir.glob("*.mcap"))
    if not files:
        raise FileNotFoundError(f"no .mcap file in {bag_dir}")
    src = files[0]
    backup = src.with_name(src.name + ".unfinished")
    src.replace(backup)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    metadata: list[Metadata] = []
    messages = 0
    out_stream = open(src, "wb")  # noqa: SIM115
    writer = Writer(out_stream, compression=CompressionType.NONE)
    writer.start(profile="ros2", library="elhs_bringup recover")
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    topics: dict[int, TopicInfo] = {}
    start_ns: int | None = None
    end_ns = 0
    for rec in _records(backup):
        if isinstance(rec, Schema) and rec.id not in schemas:
            schemas[rec.id] = rec
            schema_ids[rec.id] = writer.register_schema(rec.name, rec.encoding, rec.data)
        elif isinstance(rec, Channel) and rec.id not in channels:
            channels[rec.id] = rec
            channel_ids[rec.id] = writer.register_channel(
                rec.topic, rec.message_encoding, schema_ids.get(rec.schema_id, 0), rec.metadata
            )
            qos = yaml.safe_load(rec.metadata.get("offered_qos_profiles", "[]")) or []
            sch = schemas.get(rec.schema_id)
            topics[rec.id] = TopicInfo(
                rec.topic,
                sch.name if sch else "",
                qos,
                rec.metadata.get("topic_type_hash", ""),
            )
        elif isinstance(rec, Message) and rec.channel_id in channel_ids:
            writer.add_message(
                channel_ids[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence
            )
            topics[rec.channel_id].count += 1
            messages += 1
            start_ns = rec.log_time if start_ns is None else min(start_ns, rec.log_time)
            end_ns = max(end_ns, rec.log_time)
        elif isinstance(rec, Metadata):
            metadata.append(rec)
    for rec in metadata:
        writer.add_metadata(rec.name, dict(rec.metadata))
    writer.add_metadata("elhs_recovery", {"recovered_from": backup.name, "messages": str(messages)})
    writer.finish()
    out_stream.close()
    return write_metadata_yaml(bag_dir, [src.name], list(topics.values()), start_ns or 0, end_ns)


def info(bag: Path) -> str:
    """A short text like ``ros2 bag info`` prints."""
    counts: dict[tuple[str, str], int] = {}
    for topic, type_name, _, _ in read_messages(bag):
        counts[(topic, type_name)] = counts.get((topic, type_name), 0) + 1
    out = io.StringIO()
    for (topic, type_name), n in sorted(counts.items()):
        out.write(f"  {topic:<24} {type_name:<36} {n}\n")
    return out.getvalue()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="elhs_lab.bags.bag", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("recover", help="rebuild a bag whose writer died")
    rec.add_argument("bag", type=Path)
    inf = sub.add_parser("info", help="topics and message counts")
    inf.add_argument("bag", type=Path)
    args = parser.parse_args(argv)
    if args.command == "recover":
        path = recover(args.bag)
        print(f"recovered: {path.parent}")
        print(info(path.parent), end="")
        return 0
    print(info(args.bag), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
