"""A bag as columns: every topic's fields as numpy arrays, read fast and ROS-free.

:func:`read_bag` reads the MCAP file(s) of a bag in one pass over the bytes (chunks
uncompressed, as the recorder writes them). The messages of a topic whose type has a
fixed CDR layout (only numbers, nested messages and strings of constant length, such
as every 1 kHz topic of the suite) are cut out of the file in bulk with numpy: one
array per field, no Python object per message. That layout is derived from the
definition embedded in the bag and checked against the rosbags decoder
(:class:`elhs_lab.bags.bag.BagDecoder`) on a sample of the messages; a topic that does not
fit, or whose sample disagrees, is decoded message by message instead (then
``Topic.messages`` holds the decoded objects).

A file whose writer died is read up to its last complete chunk, and
:attr:`BagContents.recovered` tells how much that is. Anything that is not a bag
raises :class:`BagError` with a one-line reason.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from elhs_lab.bags.bag import BagDecoder, read_records

__all__ = ["BagContents", "BagError", "RawTopic", "Topic", "read_bag", "read_raw"]

MAGIC = b"\x89MCAP0\r\n"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x03, 0x04, 0x05, 0x06
_OP_FOOTER, _OP_MESSAGE_INDEX, _OP_METADATA = 0x02, 0x07, 0x0C
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")

_PRIMITIVES: dict[str, str] = {
    "bool": "u1",
    "byte": "u1",
    "char": "u1",
    "uint8": "u1",
    "int8": "i1",
    "uint16": "<u2",
    "int16": "<i2",
    "uint32": "<u4",
    "int32": "<i4",
    "uint64": "<u8",
    "int64": "<i8",
    "float32": "<f4",
    "float64": "<f8",
}
SAMPLE_CHECKS = 16  # messages per bulk-read topic compared with the decoder

Array = npt.NDArray[Any]


class BagError(Exception):
    """A path that cannot be analysed: ``str()`` is one line naming it and the reason."""

    def __init__(self, path: Path, what: str) -> None:
        super().__init__(f"{path}: {what}")
        self.path = path
        self.what = what


@dataclass
class Topic:
    """One topic's messages: log times and one array per (flattened) field."""

    name: str
    type: str
    schema: bytes = b""
    qos: str = ""
    log_ns: Array = field(default_factory=lambda: np.zeros(0, np.int64))
    columns: dict[str, Array] = field(default_factory=dict)
    messages: list[Any] | None = None  # decoded objects (message-by-message path only)
    bulk: bool = False  # read with the fixed layout
    undecodable: int = 0

    @property
    def count(self) -> int:
        return int(self.log_ns.size)

    def col(self, name: str) -> Array:
        return self.columns[name]


@dataclass
class BagContents:
    path: Path
    files: list[Path]
    topics: dict[str, Topic]
    metadata: dict[str, dict[str, str]]
    complete: bool  # every file had its footer
    bytes_total: int
    bytes_read: int  # up to the end of the last complete record
    warnings: list[str] = field(default_factory=list)

    @property
    def recovered(self) -> float:
        """Fraction of the file(s) read (1.0 for a complete bag)."""
        return self.bytes_read / self.bytes_total if self.bytes_total else 0.0

    def by_type(self, type_name: str) -> list[Topic]:
        return sorted(
            (t for t in self.topics.values() if t.type == type_name), key=lambda t: -t.count
        )


@dataclass
class _Channel:
    topic: str
    schema_id: int
    metadata: dict[str, str]
    starts: list[Array] = field(default_factory=list)  # data offsets, one array per chunk
    ends: list[Array] = field(default_factory=list)

    def offsets(self) -> tuple[Array, Array]:
        if not self.starts:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return np.concatenate(self.starts), np.concatenate(self.ends)


@dataclass
class _Scan:
    buf: bytes
    schemas: dict[int, tuple[str, bytes]] = field(default_factory=dict)
    channels: dict[int, _Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = False
    good_end: int = 0
    compressed: bool = False
    walked: dict[int, tuple[list[int], list[int]]] = field(default_factory=dict)


def _string(buf: bytes, off: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, off)
    return buf[off + 4 : off + 4 + n].decode(errors="replace"), off + 4 + n


def _string_map(buf: bytes, off: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, off)
    end = off + 4 + n
    off += 4
    out: dict[str, str] = {}
    while off < end:
        k, off = _string(buf, off)
        v, off = _string(buf, off)
        out[k] = v
    return out, end


def _record(scan: _Scan, op: int, body: int, end: int) -> None:
    buf = scan.buf
    if op == _OP_MESSAGE:
        (cid,) = _U16.unpack_from(buf, body)
        got = scan.walked.setdefault(cid, ([], []))
        got[0].append(body + 22)
        got[1].append(end)
    elif op == _OP_SCHEMA:
        (sid,) = _U16.unpack_from(buf, body)
        name, off = _string(buf, body + 2)
        _, off = _string(buf, off)  # encoding
        (n,) = _U32.unpack_from(buf, off)
        scan.schemas.setdefault(sid, (name, buf[off + 4 : off + 4 + n]))
    elif op == _OP_CHANNEL:
        cid, sid = struct.unpack_from("<HH", buf, body)
        topic, off = _string(buf, body + 4)
        _, off = _string(buf, off)  # message encoding
        meta, _ = _string_map(buf, off)
        scan.channels.setdefault(cid, _Channel(topic, sid, meta))
    elif op == _OP_METADATA:
        name, off = _string(buf, body)
        meta, _ = _string_map(buf, off)
        scan.metadata[name] = meta


def _walk(scan: _Scan, r: int, r_end: int) -> None:
    """Every record in ``buf[r:r_end]`` (inside a chunk), one by one."""
    buf = scan.buf
    while r + 9 <= r_end:
        op = buf[r]
        (rl,) = _U64.unpack_from(buf, r + 1)
        if r + 9 + rl > r_end:
            return
        _record(scan, op, r + 9, r + 9 + rl)
        r += 9 + rl


def _chunk(scan: _Scan, r0: int, r_end: int, index: list[tuple[int, Array]]) -> None:
    """The messages of one chunk: from its message indexes, walking only what lies between
    indexed messages (schemas, channels); without indexes, walking it all."""
    scan.walked = {}
    arr = np.frombuffer(scan.buf, dtype=np.uint8)
    found: dict[int, list[Array]] = {}
    if index:
        pos = r0 + np.concatenate([o for _, o in index]).astype(np.int64)
        cids = np.concatenate([np.full(o.size, c, np.int64) for c, o in index])
        order = np.argsort(pos, kind="stable")
        pos, cids = pos[order], cids[order]
        if pos.size and (pos[-1] + 9 > r_end or pos[0] < r0):
            index = []  # an index that does not fit its chunk: walk instead
    if not index:
        _walk(scan, r0, r_end)
    else:
        lengths = arr[(pos + 1)[:, None] + np.arange(8)].view("<u8").reshape(-1).astype(np.int64)
        ends = pos + 9 + lengths
        ok = (arr[pos] == _OP_MESSAGE) & (ends <= r_end)
        if not bool(ok.all()):
            pos, cids, ends = pos[ok], cids[ok], ends[ok]
        gap_starts = np.concatenate([[r0], ends])
        gap_ends = np.concatenate([pos, [r_end]])
        for a, b in zip(gap_starts[gap_starts < gap_ends], gap_ends[gap_starts < gap_ends],
                        strict=True):  # fmt: skip
            _walk(scan, int(a), int(b))
        for c in np.unique(cids):
            sel = cids == c
            found.setdefault(int(c), []).extend([pos[sel] + 31, ends[sel]])
    for c, (wst, wen) in scan.walked.items():
        found.setdefault(c, []).extend([np.array(wst, np.int64), np.array(wen, np.int64)])
    for c, parts in found.items():
        ch = scan.channels.get(c)
        if ch is None:
            continue
        st = np.concatenate(parts[0::2])
        en = np.concatenate(parts[1::2])
        order = np.argsort(st, kind="stable")
        ch.starts.append(st[order])
        ch.ends.append(en[order])


def _scan(path: Path) -> _Scan:
    try:
        buf = path.read_bytes()
    except OSError as exc:
        raise BagError(path, f"cannot be read ({exc.strerror})") from exc
    if not buf.startswith(MAGIC):
        raise BagError(path, "not an MCAP file (no MCAP magic at its start)")
    scan = _Scan(buf, good_end=len(MAGIC))
    off, n = len(MAGIC), len(buf)
    u64 = _U64.unpack_from
    chunk: tuple[int, int] | None = None
    index: list[tuple[int, Array]] = []
    try:
        while off + 9 <= n:
            op = buf[off]
            (length,) = u64(buf, off + 1)
            body, end = off + 9, off + 9 + length
            if end > n:
                break  # cut inside this record: everything before it is kept
            if op == _OP_MESSAGE_INDEX and chunk is not None:
                (cid,) = _U16.unpack_from(buf, body)
                (nbytes,) = _U32.unpack_from(buf, body + 2)
                pairs = np.frombuffer(buf, "<u8", count=nbytes // 8, offset=body + 6)
                index.append((cid, pairs[1::2]))
                off = end
                scan.good_end = end
                continue
            if chunk is not None:  # the chunk's indexes are complete
                _chunk(scan, chunk[0], chunk[1], index)
                chunk, index = None, []
            if op == _OP_CHUNK:
                comp, rec_off = _string(buf, body + 28)
                if comp:
                    scan.compressed = True
                    return scan
                (rec_len,) = u64(buf, rec_off)
                if rec_off + 8 + rec_len > end:
                    break
                chunk = (rec_off + 8, rec_off + 8 + rec_len)
            elif op == _OP_FOOTER:
                scan.complete = True
                scan.good_end = n
                break
            else:
                _record(scan, op, body, end)
                if scan.walked:  # a message outside any chunk
                    for c, (st, en) in scan.walked.items():
                        if c in scan.channels:
                            scan.channels[c].starts.append(np.array(st, np.int64))
                            scan.channels[c].ends.append(np.array(en, np.int64))
                    scan.walked = {}
            off = end
            scan.good_end = end
    except (struct.error, IndexError, UnicodeDecodeError, ValueError):
        pass  # damaged record: keep what came before it
    if chunk is not None:  # the file ends after this chunk: its indexes may be cut
        _chunk(scan, chunk[0], chunk[1], [])
    return scan


def _mcap_files(bag: Path) -> list[Path]:
    if bag.is_file():
        return [bag]
    if not bag.is_dir():
        raise BagError(bag, "no such file or folder")
    meta = bag / "metadata.yaml"
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            files = [bag / f for f in info["relative_file_paths"]]
            if all(f.is_file() for f in files) and files:
                return files
        except (yaml.YAMLError, KeyError, TypeError):
            pass
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise BagError(bag, "not a bag (no metadata.yaml and no .mcap file in the folder)")
    return files


# -- fixed CDR layout ---------------------------------------------------------------------
@dataclass
class _Layout:
    fields: list[tuple[str, str, int]]  # (name, numpy dtype, byte offset)
    strings: list[tuple[str, int, int]]  # (name, offset of the length prefix, length)
    size: int


def _align(pos: int, a: int) -> int:
    return 4 + (pos - 4 + a - 1) // a * a


def _layout(store: Any, type_name: str, data: bytes) -> _Layout | None:
    """Where each field of ``type_name`` sits in ``data`` (little-endian CDR)."""
    if len(data) < 4 or data[:2] != b"\x00\x01":
        return None
    out = _Layout([], [], len(data))

    def walk(name: str, prefix: str, pos: int) -> int | None:
        defs = store.fielddefs.get(name)
        if defs is None:
            return None
        for fname, (node, detail) in defs[1]:
            key = prefix + fname
            kind = getattr(node, "name", str(node))
            if kind == "NAME":
                got = walk(detail, key + ".", pos)
                if got is None:
                    return None
                pos = got
            elif kind == "BASE":
                base = detail[0]
                if base == "string":
                    pos = _align(pos, 4)
                    if pos + 4 > len(data):
                        return None
                    (n,) = _U32.unpack_from(data, pos)
                    out.strings.append((key, pos, n))
                    pos += 4 + n
                elif base in _PRIMITIVES:
                    size = np.dtype(_PRIMITIVES[base]).itemsize
                    pos = _align(pos, size)
                    out.fields.append((key, _PRIMITIVES[base], pos))
                    pos += size
                else:
                    return None
            else:  # arrays and sequences: no fixed layout
                return None
        return pos

    end = walk(type_name, "", 4)
    if end is None or end > len(data):
        return None
    return out


def _flatten(msg: Any, prefix: str = "", out: dict[str, Any] | None = None) -> dict[str, Any]:
    out = {} if out is None else out
    for name in getattr(msg, "__dataclass_fields__", {}):
        if name.startswith("__"):
            continue
        value = getattr(msg, name)
        if hasattr(value, "__dataclass_fields__"):
            _flatten(value, prefix + name + ".", out)
        elif isinstance(value, (bool, int, float, str)):
            out[prefix + name] = value
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return bool(np.float64(a).tobytes() == np.float64(b).tobytes())
    return bool(a == b)


def _rows(buf: bytes, starts: Array, size: int) -> Array:
    """The ``size`` bytes at each of ``starts`` as an (n, size) uint8 array (row copies)."""
    arr = np.frombuffer(buf, dtype=np.uint8)
    return np.lib.stride_tricks.sliding_window_view(arr, size)[starts]


def _bulk(buf: bytes, starts: Array, ends: Array, layout: _Layout) -> dict[str, Array] | None:
    if not np.all(ends - starts == layout.size):
        return None
    rows = _rows(buf, starts, layout.size)
    cols: dict[str, Array] = {}
    for name, pos, n in layout.strings:
        if not np.all(rows[:, pos : pos + 4] == rows[0, pos : pos + 4]):
            return None
        text = rows[:, pos + 4 : pos + 4 + n]
        first = bytes(text[0]).rstrip(b"\0").decode(errors="replace")
        if np.all(text == text[0]):
            values = np.empty(starts.size, dtype=object)
            values[:] = first
        else:
            values = np.array(
                [bytes(r).rstrip(b"\0").decode(errors="replace") for r in text], dtype=object
            )
        cols[name] = values
    for name, dtype, pos in layout.fields:
        size = np.dtype(dtype).itemsize
        cols[name] = np.ascontiguousarray(rows[:, pos : pos + size]).view(dtype).reshape(-1)
    return cols


def _columns_from(msgs: Iterable[Any]) -> dict[str, Array]:
    rows = [_flatten(m) for m in msgs]
    if not rows:
        return {}
    cols: dict[str, Array] = {}
    for key in rows[0]:
        values = [r.get(key) for r in rows]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            ints = [v for v in values if isinstance(v, int)]
            if len(ints) == len(values):
                cols[key] = np.array(ints, dtype=np.int64 if min(ints) < 0 else np.uint64)
            else:
                cols[key] = np.array(values, dtype=np.float64)
        else:
            cols[key] = np.array(values, dtype=object)
    return cols


def _topic_from(scan: _Scan, ch: _Channel, decoder: BagDecoder, warnings: list[str]) -> Topic:
    type_name, schema = scan.schemas.get(ch.schema_id, ("", b""))
    topic = Topic(ch.topic, type_name, schema, ch.metadata.get("offered_qos_profiles", ""))
    starts, ends = ch.offsets()
    if starts.size:
        topic.log_ns = _rows(scan.buf, starts - 16, 8).copy().view("<i8").reshape(-1)
    buf = scan.buf
    if not starts.size:
        return topic
    first = buf[starts[0] : ends[0]]
    layout = None
    if decoder.decode(ch.topic, type_name, first, schema) is not None:
        layout = _layout(decoder.store, type_name, first)
    cols = _bulk(buf, starts, ends, layout) if layout is not None else None
    if cols is not None:
        n = starts.size
        picks = sorted({0, n - 1, *np.linspace(0, n - 1, SAMPLE_CHECKS).astype(int).tolist()})
        for i in picks:
            msg = decoder.decode(ch.topic, type_name, buf[starts[i] : ends[i]], schema)
            flat = _flatten(msg) if msg is not None else {}
            if msg is None or any(not _same(flat[k], cols[k][i]) for k in cols if k in flat):
                warnings.append(
                    f"{ch.topic}: the fixed-layout read disagrees with the decoder at message "
                    f"{i}; decoded message by message"
                )
                cols = None
                break
    if cols is not None:
        topic.columns = cols
        topic.bulk = True
        return topic
    msgs: list[Any] = []
    keep: list[int] = []
    for i, (s, e) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True)):
        msg = decoder.decode(ch.topic, type_name, buf[s:e], schema)
        if msg is not None:
            msgs.append(msg)
            keep.append(i)
    topic.undecodable = starts.size - len(msgs)
    topic.messages = msgs
    topic.log_ns = topic.log_ns[keep]
    topic.columns = _columns_from(msgs)
    return topic


def _read_compressed(bag: Path, decoder: BagDecoder) -> dict[str, Topic]:
    """A bag with compressed chunks (not the recorder's): the mcap reader, per message."""
    per: dict[str, tuple[str, bytes, list[int], list[Any]]] = {}
    for topic, type_name, log_ns, data, schema in read_records(bag):
        entry = per.setdefault(topic, (type_name, schema, [], []))
        msg = decoder.decode(topic, type_name, data, schema)
        if msg is not None:
            entry[2].append(log_ns)
            entry[3].append(msg)
    out: dict[str, Topic] = {}
    for name, (type_name, schema, logs, msgs) in per.items():
        t = Topic(name, type_name, schema, "", np.array(logs, np.int64), _columns_from(msgs), msgs)
        t.undecodable = decoder.undecodable.get(name, 0)
        out[name] = t
    return out


def read_bag(bag: Path) -> BagContents:
    """Every topic of the bag at ``bag`` (folder or .mcap file) as columns."""
    bag = Path(bag)
    files = _mcap_files(bag)
    decoder = BagDecoder()
    topics: dict[str, Topic] = {}
    metadata: dict[str, dict[str, str]] = {}
    warnings: list[str] = []
    complete = True
    total = read = 0
    for path in files:
        scan = _scan(path)
        total += len(scan.buf)
        metadata.update(scan.metadata)
        if scan.compressed:
            read += len(scan.buf)
            topics.update(_read_compressed(path, decoder))
            continue
        read += scan.good_end
        if not scan.complete:
            complete = False
        for ch in scan.channels.values():
            t = _topic_from(scan, ch, decoder, warnings)
            if ch.topic in topics:  # split bag: append
                old = topics[ch.topic]
                old.log_ns = np.concatenate([old.log_ns, t.log_ns])
                old.columns = {
                    k: np.concatenate([v, t.columns[k]])
                    for k, v in old.columns.items()
                    if k in t.columns
                }
                if old.messages is not None or t.messages is not None:
                    old.messages = (old.messages or []) + (t.messages or [])
            else:
                topics[ch.topic] = t
    if total == 0 or read <= len(MAGIC) * len(files):
        raise BagError(bag, "empty bag (an MCAP file with no records)")
    contents = BagContents(bag, files, topics, metadata, complete, total, read, warnings)
    if not complete:
        n = sum(t.count for t in topics.values())
        logs = [t.log_ns for t in topics.values() if t.count]
        span = (
            (max(int(x.max()) for x in logs) - min(int(x.min()) for x in logs)) / 1e9 if logs else 0
        )
        warnings.insert(
            0,
            f"the bag was not closed (writer killed?): read up to its last complete chunk, "
            f"{read / 1e6:.2f} of {total / 1e6:.2f} MB of the file ({contents.recovered:.1%}): "
            f"{n} messages over {span:.2f} s",
        )
    if not topics or not any(t.count for t in topics.values()):
        raise BagError(bag, "empty bag (no messages)")
    return contents


@dataclass
class RawTopic:
    """One topic's messages as recorded: CDR bytes, log times, channel metadata."""

    name: str
    type: str
    schema: bytes
    metadata: dict[str, str]
    log_ns: Array
    data: list[bytes]


def read_raw(bag: Path) -> list[RawTopic]:
    """Every topic's recorded CDR bytes, unchanged, in file order (for replay)."""
    out: dict[str, RawTopic] = {}
    for path in _mcap_files(Path(bag)):
        scan = _scan(path)
        if scan.compressed:
            raise BagError(path, "compressed chunks are not supported for replay")
        for ch in scan.channels.values():
            starts, ends = ch.offsets()
            type_name, schema = scan.schemas.get(ch.schema_id, ("", b""))
            logs = (
                _rows(scan.buf, starts - 16, 8).copy().view("<i8").reshape(-1)
                if starts.size
                else np.zeros(0, np.int64)
            )
            data = [scan.buf[a:b] for a, b in zip(starts.tolist(), ends.tolist(), strict=True)]
            if ch.topic in out:
                t = out[ch.topic]
                t.log_ns = np.concatenate([t.log_ns, logs])
                t.data.extend(data)
            else:
                out[ch.topic] = RawTopic(ch.topic, type_name, schema, ch.metadata, logs, data)
    if not out:
        raise BagError(Path(bag), "empty bag (no channels)")
    return list(out.values())
