"""Reading logs: MCAP files, standard input, rosbag2 folders and ROS 1 bags behind one API.

``open_log(path)`` returns a :class:`LogReader`; every reader exposes the same things:

- ``topics``: ``{topic: TopicInfo}`` (type, message count, schema text, QoS),
- ``messages(topics=None, start_ns=None, end_ns=None)``: :class:`Message` objects in log-time
  order, streamed (memory stays bounded by one MCAP chunk / one bag message batch),
  ``start_ns <= log_time_ns < end_ns``,
- ``metadata`` (MCAP metadata records, rosbag2 ``custom_data``) and ``provenance`` (the chain of
  ``mip`` steps that made the log, oldest first),
- ``start_ns`` / ``end_ns`` / ``message_count`` and ``sha256`` (hash of the input bytes).

Message payloads are always ROS 2 CDR: ROS 1 bags are converted on the fly to the ROS 2 type of
the same name (fields matched by name, e.g. ``Header.seq`` dropped; ROS 1-only types keep their
fields with ROS 2 nested types). ``Message.decode()`` uses the definition the log embeds when it
differs from the package's typestore, so logs recorded with other ROS 2 distributions decode too.

``"-"`` reads standard input: the stream is spooled to a temporary file (deleted on close) so
commands can make several passes, as they would over a file.
"""

from __future__ import annotations

import ast
import hashlib
import heapq
import io
import json
import os
import struct
import sys
import tempfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, DataEnd, Footer, Message as McapMessage, Metadata, Schema
from mcap.stream_reader import StreamReader
from rosbags.typesys import Stores, TypesysError, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.msg import normalize_msgtype
from rosbags.typesys.store import Typestore

from mipcli.errors import DataError, InputError, MipError
from mipcli.log import messages as _messages

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROS1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
PROVENANCE_RECORD = "mip.provenance"
REORDER_WINDOW_NS = 1_000_000_000  # how far back an unindexed MCAP may jump in log time

# Errors the mcap library and its decompressors raise on damaged input: McapError, EOFError,
# struct.error, zstd/lz4 errors, ... (none share a useful base class). Only library reading code
# runs inside the guarded blocks, and MipErrors are re-raised first.
_DAMAGE = (Exception,)


#: The message type(s) each topic role of the stages must have (docs/topics.md).
ROLE_TYPES: dict[str, tuple[str, ...]] = {
    "odom": ("nav_msgs/msg/Odometry",),
    "tf": ("tf2_msgs/msg/TFMessage",),
    "tf_static": ("tf2_msgs/msg/TFMessage",),
    "map": ("nav_msgs/msg/OccupancyGrid",),
    "goal": ("geometry_msgs/msg/PoseStamped",),
    "lidar": ("sensor_msgs/msg/PointCloud2",),
    "scan": ("sensor_msgs/msg/LaserScan",),
    "image": ("sensor_msgs/msg/Image",),
    "compressed": ("sensor_msgs/msg/CompressedImage",),
    "image_compressed": ("sensor_msgs/msg/CompressedImage",),
    "boxes": ("mip_msgs/msg/ImageDetections",),
    "camera_detections": ("mip_msgs/msg/ImageDetections",),
    "camera_info": ("sensor_msgs/msg/CameraInfo",),
    "truth": ("mip_msgs/msg/PersonArray",),
    "pedestrians": ("mip_msgs/msg/PersonArray",),
    "detections": ("mip_msgs/msg/DetectionArray",),
    "tracks": ("mip_msgs/msg/TrackedPersonArray",),
    "awareness": ("mip_msgs/msg/AwarenessArray",),
    "flow": ("mip_msgs/msg/FlowField",),
    "path": ("nav_msgs/msg/Path",),
    "candidates": ("mip_msgs/msg/PlanCandidates",),
    "markers": ("visualization_msgs/msg/MarkerArray",),
}


class CorruptIndex(InputError):
    """An MCAP's message indexes contradict the file: ``mip info`` warns and reads the messages
    instead (an input error, exit 3, to a caller that does not catch it)."""


@dataclass(frozen=True, kw_only=True)
class TopicInfo:
    """One topic of a log."""

    name: str
    msgtype: str  # ROS 2 name, pkg/msg/Type
    count: int  # messages on the topic
    schema: str = ""  # definition text as embedded in the log ("" when the log has none)
    schema_encoding: str = "ros2msg"  # ros2msg | ros2idl
    message_encoding: str = "cdr"
    qos: str = ""  # offered_qos_profiles (YAML text) as recorded, "" when unknown


class Message:
    """One message: raw CDR bytes plus where and when it was logged."""

    __slots__ = ("topic", "msgtype", "log_time_ns", "publish_time_ns", "data", "_reader")

    def __init__(self, topic: str, msgtype: str, log_time_ns: int, publish_time_ns: int, data: bytes, reader: "LogReader"):
        self.topic = topic
        self.msgtype = msgtype
        self.log_time_ns = log_time_ns
        self.publish_time_ns = publish_time_ns
        self.data = data
        self._reader = reader

    def decode(self) -> Any:
        """The message as a rosbags object (fields as in the ROS 2 definition)."""
        return self._reader.decode(self)

    def __repr__(self) -> str:
        return f"Message({self.topic!r}, {self.msgtype!r}, log_time_ns={self.log_time_ns}, {len(self.data)} bytes)"


def _same_fields(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return False
    return [(n.lower(), d) for n, d in a[1]] == [(n.lower(), d) for n, d in b[1]]


def shown(text: str, limit: int | None = 80) -> str:
    """A name or snippet read from a file, fit for a one-line message: non-printable characters
    escaped (a corrupt ``tf2_m\\x15gs/msg/TFMessage`` stays one readable line) and cut to
    ``limit`` characters (None: not cut)."""
    out = "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)
    return out if limit is None or len(out) <= limit else out[: limit - 3] + "..."


def _parse_failure(exc: Exception, text: str) -> str:
    """Where a definition text fails to parse, in a few words. rosbags' message holds the text it
    parsed (``text``, perhaps behind a ``MSG:`` line of its own) as a repr, then the character
    position: ``Could not parse:\\n'<text>'\\n<pos>\\n...``."""
    lines = str(exc).split("\n")
    if len(lines) > 2 and lines[0].startswith("Could not parse") and lines[2].strip().isdigit():
        pos = int(lines[2])
        try:
            parsed = ast.literal_eval(lines[1])
        except (ValueError, SyntaxError):
            parsed = text
        if isinstance(parsed, str) and parsed.endswith(text):
            pos -= len(parsed) - len(text)
        if pos < 0:
            return "its type name"
        pos = min(pos, len(text))
        line = text.count("\n", 0, pos) + 1
        start = text.rfind("\n", 0, pos) + 1
        end = text.find("\n", pos)
        return f"line {line} of its text, '{shown(text[start : end if end >= 0 else len(text)], 60)}'"
    return shown(lines[0], 100)


def types_from_schema(msgtype: str, encoding: str, text: str, *, where: str) -> dict[str, Any]:
    """The type definitions in a schema text (``ros2msg`` with MSG: sections, or ``ros2idl``).

    A text that does not parse is a one-line InputError: ``where``, the type and the line that
    fails (never the whole text)."""
    try:
        if encoding == "ros2idl":
            sep = "=" * 80 + "\n"
            types: dict[str, Any] = {}
            parts = text.split(sep)[1:] if text.startswith(sep + "IDL: ") else [text]
            for part in parts:
                if part.startswith("IDL: "):
                    part = part.split("\n", 1)[1]
                try:
                    types.update(get_types_from_idl(part))
                except (TypesysError, ValueError, IndexError) as exc:
                    raise _PartFailed(exc, part) from None
            return types
        return get_types_from_msg(text, msgtype)
    except _PartFailed as failed:
        detail = _parse_failure(failed.exc, failed.part)
    except (TypesysError, ValueError, IndexError) as exc:
        detail = _parse_failure(exc, text)
    raise InputError(f"{where}: the embedded definition of {shown(msgtype)} does not parse at {detail}")


class _PartFailed(Exception):
    def __init__(self, exc: Exception, part: str):
        self.exc, self.part = exc, part


_PLACEHOLDER = {"structure_needs_at_least_one_member"}


def _check_known_fields(types: dict[str, Any], where: str) -> None:
    """A DataError when a log's definition of a type mip knows lacks one of mip's fields (names
    compared case-insensitively): the stages read those fields, so such a log (a corrupt schema,
    or another type under a standard name) is refused naming the field, not met deep in a stage
    as an AttributeError. Extra fields (a newer distribution's) are fine."""
    for name, definition in sorted(types.items()):
        own = _messages.TYPESTORE.fielddefs.get(name)
        if own is None:
            continue
        # An empty message's placeholder field is not in every definition text (constants only).
        missing = sorted({f.lower() for f, _d in own[1]} - {f.lower() for f, _d in definition[1]} - _PLACEHOLDER)
        if missing:
            raise DataError(
                f"{where}: the embedded definition of {shown(name)} lacks the field(s) {shown(', '.join(missing))} "
                "of the standard type"
            )


class _DecoderCache:
    """Chooses, per (type, schema text), the typestore that decodes it.

    The package typestore when the embedded definition matches it (the usual case, and the
    fastest), else a store built from the log's own definition. ``where(topic)`` starts error
    messages ("FILE: topic T, schema record at byte N").
    """

    def __init__(self, where: Callable[[str], str] = lambda topic: f"topic {shown(topic)}") -> None:
        self._stores: dict[tuple[str, str], Typestore | None] = {}
        self._where = where

    def store(self, msgtype: str, encoding: str, text: str, topic: str) -> Typestore:
        key = (msgtype, text)
        if key not in self._stores:
            self._stores[key] = self._build(msgtype, encoding, text, self._where(topic))
        store = self._stores[key]
        if store is None and not msgtype:
            raise DataError(f"{self._where(topic)}: unknown message type (the channel has no schema)")
        if store is None:
            raise DataError(
                f"{self._where(topic)}: unknown message type {shown(msgtype)} "
                "(the log embeds no definition of it and mip does not know it)"
            )
        return store

    @staticmethod
    def _build(msgtype: str, encoding: str, text: str, where: str) -> Typestore | None:
        if not text.strip():
            return _messages.TYPESTORE if _messages.has_type(msgtype) else None
        types = types_from_schema(msgtype, encoding, text, where=where)
        if all(_same_fields(_messages.TYPESTORE.fielddefs.get(n), d) for n, d in types.items()):
            return _messages.TYPESTORE
        _check_known_fields(types, where)
        store = get_typestore(Stores.EMPTY)
        try:
            store.register(types)
        except TypesysError as exc:
            raise InputError(
                f"{where}: the embedded definition of {shown(msgtype)} is inconsistent: {shown(str(exc).splitlines()[0] if str(exc) else type(exc).__name__, 120)}"
            ) from None
        return store


class LogReader:
    """Base of the readers; use :func:`open_log`."""

    kind = "log"

    def __init__(self, path: Path, display: str):
        self.path = path
        self.display = display  # what error messages call the input ("-" for stdin)
        self.topics: dict[str, TopicInfo] = {}
        self.metadata: list[tuple[str, dict[str, str]]] = []
        self.start_ns = 0
        self.end_ns = 0
        self._sha256: str | None = None
        self.notes: list[str] = []  # damage worked around while opening (a summary read past), one line each
        self._decoders = _DecoderCache(lambda topic: f"{self.display}: topic {shown(topic)}{self._schema_location(topic)}")
        self._spool: Path | None = None
        # The user's files this log was made from in-process (plan's and flowmap's intermediate
        # stages): an output must not overwrite them either.
        self.origins: tuple[Path, ...] = ()

    def stands_for(self, original: "LogReader") -> "LogReader":
        """Make this intermediate log (written in-process from ``original``) answer for it:
        error messages and provenance name the user's input and its hash, not a temporary file,
        and output checks protect the user's file. Returns self."""
        self.display = original.display
        self._sha256 = original.sha256
        own = () if original.display == "-" else (original.path,)
        self.origins = (*own, *original.origins)
        return self

    # -- common API -------------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    @property
    def provenance(self) -> list[dict[str, Any]]:
        """The ``mip`` steps that produced this log, oldest first (params decoded from JSON)."""
        steps = []
        for name, data in self.metadata:
            if name != PROVENANCE_RECORD:
                continue
            step: dict[str, Any] = dict(data)
            for key in ("argv", "params"):
                if key in step:
                    try:
                        step[key] = json.loads(step[key])
                    except json.JSONDecodeError:
                        pass
            steps.append(step)
        return steps

    @property
    def sha256(self) -> str:
        """SHA-256 of the input bytes (of every file, in name order, for a bag folder)."""
        if self._sha256 is None:
            digest = hashlib.sha256()
            files = sorted(p for p in self.path.rglob("*") if p.is_file()) if self.path.is_dir() else [self.path]
            for p in files:
                if self.path.is_dir():
                    digest.update(p.relative_to(self.path).as_posix().encode() + b"\0")
                with p.open("rb") as fh:
                    while block := fh.read(1 << 20):
                        digest.update(block)
            self._sha256 = digest.hexdigest()
        return self._sha256

    def topic_names(self, msgtype: str | None = None) -> list[str]:
        """Topic names, sorted; only those of ``msgtype`` when given."""
        return sorted(t for t, info in self.topics.items() if msgtype is None or info.msgtype == msgtype)

    def check_types(self, topics: dict[str, str], *, skip: Iterable[str] = ()) -> None:
        """A DataError when a topic named in ``topics`` (role -> topic) is present with another
        type than its role's (:data:`ROLE_TYPES`): a PoseStamped logged as ``/odom`` is refused
        up front, naming the topic, its type and the one expected, instead of failing deep in a
        stage. Roles in ``skip`` (a stage's own outputs, which it replaces) are not checked."""
        skipped = set(skip)
        for role, names in topics.items():
            expected = ROLE_TYPES.get(role.split("#")[0])
            if expected is None or role in skipped:
                continue
            for topic in (t.strip() for t in names.split(",")):
                info = self.topics.get(topic)
                if info is not None and info.msgtype not in expected:
                    want = " or ".join(expected)
                    raise DataError(f"{self.display}: topic {topic} has type {info.msgtype}, expected {want} "
                                    f"(use --topic {role}=TOPIC to read another topic)")

    def require(self, topic: str, msgtype: str | None = None) -> TopicInfo:
        """The TopicInfo of ``topic``, or a DataError naming what is missing."""
        info = self.topics.get(topic)
        if info is None:
            have = ", ".join(sorted(self.topics)) or "none"
            raise DataError(f"{self.display}: topic {topic} is not in the log (topics: {have})")
        if msgtype is not None and info.msgtype != msgtype:
            raise DataError(f"{self.display}: topic {topic} has type {info.msgtype}, expected {msgtype}")
        return info

    def messages(
        self, topics: Iterable[str] | None = None, start_ns: int | None = None, end_ns: int | None = None
    ) -> Iterator[Message]:
        raise NotImplementedError

    def decode(self, message: Message) -> Any:
        info = self.topics.get(message.topic)
        if info is None or info.msgtype != message.msgtype:
            store = self._decoders.store(message.msgtype, "ros2msg", "", message.topic)
        else:
            store = self._decoders.store(info.msgtype, info.schema_encoding, info.schema, info.name)
        try:
            return store.deserialize_cdr(message.data, message.msgtype)
        except Exception as exc:  # noqa: BLE001 - rosbags raises assorted errors on bad bytes
            raise InputError(
                f"{self.display}: message on {message.topic} at log time {message.log_time_ns} ns does not decode as {message.msgtype}: {exc}"
            ) from None

    def topic_times(self) -> dict[str, tuple[int, int, int]] | None:
        """{topic: (count, first log time ns, last log time ns)} from the index, or None when the
        format has no such index (then a pass over the messages gives it)."""
        return None

    def _schema_location(self, topic: str) -> str:
        """Where ``topic``'s schema lies in the file, for error messages ("" when unknown)."""
        return ""

    def typestore_for(self, topic: str) -> Typestore:
        """The typestore that decodes ``topic`` (for tools that serialize with the same definition)."""
        info = self.require(topic)
        return self._decoders.store(info.msgtype, info.schema_encoding, info.schema, topic)

    def close(self) -> None:
        if self._spool is not None:
            self._spool.unlink(missing_ok=True)
            self._spool = None

    def __enter__(self) -> "LogReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # the spool file of an unclosed stdin reader
        try:
            if self._spool is not None:
                self._spool.unlink(missing_ok=True)
        except Exception:  # noqa: BLE001
            pass

    def _topic_filter(self, topics: Iterable[str] | None) -> set[str] | None:
        if topics is None:
            return None
        wanted = set([topics] if isinstance(topics, str) else topics)
        return wanted


# -- MCAP ---------------------------------------------------------------------------------------------
class _CountingReader(io.RawIOBase):
    """A read-only file wrapper that knows its position, for pointing at where a file breaks."""

    def __init__(self, fh: io.BufferedReader):
        self._fh = fh
        self.pos = 0

    def readable(self) -> bool:
        return True

    def read(self, size: int = -1) -> bytes:
        data = self._fh.read(size)
        self.pos += len(data)
        return data

    def readinto(self, buffer: Any) -> int:
        n = self._fh.readinto(buffer)
        self.pos += n or 0
        return n or 0


def _channel_qos(channel: Channel) -> str:
    return channel.metadata.get("offered_qos_profiles", "") if channel.metadata else ""


class McapReader(LogReader):
    """A ROS 2 MCAP file (profile ros2, cdr messages)."""

    kind = "mcap"

    def __init__(self, path: Path, display: str, *, salvage: bool = False):
        super().__init__(path, display)
        self._salvage = salvage
        self.damage: str | None = None  # with salvage: what is wrong with the file (else None)
        self._fh = path.open("rb")
        self._size = path.stat().st_size
        self._channels: dict[int, Channel] = {}
        self._schemas: dict[int, Schema] = {}
        self._channel_topic: dict[int, tuple[str, str]] = {}
        self._ros1_channels: dict[int, str] = {}  # channel id -> ROS 1 type, for ROS 1 MCAPs
        self._ros1: Ros1Converter | None = None
        self._counts: dict[int, int] = {}
        self._schema_offsets: dict[int, int] | None = None
        try:
            self._open()
        except BaseException:
            self._fh.close()
            raise

    def _open(self) -> None:
        self._fh.seek(max(0, self._size - len(MCAP_MAGIC)))
        tail = self._fh.read(len(MCAP_MAGIC))
        summary = None
        self._fh.seek(0)
        if tail != MCAP_MAGIC:
            self._damaged()
            return
        try:
            self._reader = SeekingReader(self._fh, validate_crcs=True)
            summary = self._reader.get_summary()
            problem = self._summary_crc_problem()
        except _DAMAGE as exc:
            problem = shown(str(exc) or type(exc).__name__, 100)
        if problem is not None:
            # The summary is only an index of the data section (whose chunks have CRCs of their
            # own): read that section instead; _linear_index reports it if it is damaged too.
            summary = None
        self._fh.seek(0)
        self._reader = SeekingReader(self._fh, validate_crcs=True)
        self._indexed = bool(summary is not None and summary.chunk_indexes)
        if summary is None or summary.statistics is None or not summary.chunk_indexes:
            self._linear_index()
            if problem is not None and self.damage is None:
                self.notes.append(
                    f"{self.display}: the MCAP summary section is damaged ({problem}); read by a pass over the data section"
                )
        else:
            self._channels = dict(summary.channels)
            self._schemas = dict(summary.schemas)
            counts = summary.statistics.channel_message_counts
            self._counts = dict(counts)
            self._build_topics(counts)
            self.start_ns = summary.statistics.message_start_time
            self.end_ns = summary.statistics.message_end_time
            try:
                self.metadata = [(m.name, dict(m.metadata)) for m in self._reader.iter_metadata()]
            except _DAMAGE as exc:
                raise InputError(f"{self.display}: corrupt MCAP metadata: {exc}") from None

    def _summary_crc_problem(self) -> str | None:
        """Why the summary section fails the footer's CRC-32 (None when it passes or the file
        records no CRC). The check covers the summary start through the footer's
        summary_offset_start field (MCAP specification, Footer record)."""
        footer = self._size - len(MCAP_MAGIC) - 29  # opcode, length, 2 offsets and a CRC
        self._fh.seek(footer)
        opcode, _length, start, _offsets, crc = struct.unpack("<BQQQI", self._fh.read(29))
        if opcode != 0x02:
            return f"no footer record at byte {footer}"
        if start == 0 or crc == 0:
            return None
        if not len(MCAP_MAGIC) <= start < footer:
            return f"the footer puts the summary at byte {start}, outside the file's {self._size} bytes"
        self._fh.seek(start)
        value = 0
        left = footer + 25 - start
        while left > 0:
            block = self._fh.read(min(left, 1 << 20))
            value = zlib.crc32(block, value)
            left -= len(block)
        if value != crc:
            return f"CRC-32 of bytes {start}-{footer + 25} is {value:#010x}, the footer records {crc:#010x}"
        return None

    def _build_topics(self, counts: dict[int, int]) -> None:
        by_topic: dict[str, TopicInfo] = {}
        ros1 = {
            cid: normalize_msgtype(self._schemas[ch.schema_id].name)
            for cid, ch in self._channels.items()
            if ch.message_encoding == "ros1" and ch.schema_id in self._schemas
        }
        if ros1:
            # A ROS 1 MCAP (e.g. `mcap convert x.bag`): converted to ROS 2 CDR like a ROS 1 bag.
            self._ros1 = Ros1Converter(
                {ros1[cid]: self._schemas[self._channels[cid].schema_id].data.decode("utf-8", "replace") for cid in ros1}, self.display
            )
            self._ros1.register_decoders(self._decoders)
            self._ros1_channels = ros1
        for cid in sorted(self._channels):
            ch = self._channels[cid]
            schema = self._schemas.get(ch.schema_id)
            if cid in ros1:
                msgtype = Ros1Converter.ros2_name(ros1[cid])
                text, encoding = self._ros1.schema(ros1[cid]), "ros2msg"
            elif ch.message_encoding in ("cdr", ""):
                msgtype = schema.name if schema is not None else ""
                text = schema.data.decode("utf-8", "replace") if schema is not None else ""
                encoding = schema.encoding if schema is not None else "ros2msg"
            else:
                raise InputError(
                    f"{self.display}: topic {shown(ch.topic)} is encoded as {shown(ch.message_encoding)!r}; "
                    "mip reads ROS logs (cdr, ros1)"
                )
            self._channel_topic[cid] = (ch.topic, msgtype)
            count = counts.get(cid, 0)
            if ch.topic in by_topic:
                prev = by_topic[ch.topic]
                if prev.msgtype != msgtype:
                    raise InputError(
                        f"{self.display}: topic {shown(ch.topic)} carries two types, {shown(prev.msgtype)} and {shown(msgtype)}"
                    )
                by_topic[ch.topic] = TopicInfo(**{**prev.__dict__, "count": prev.count + count})
                continue
            by_topic[ch.topic] = TopicInfo(
                name=ch.topic,
                msgtype=msgtype,
                count=count,
                schema=text,
                schema_encoding=encoding,
                qos=_channel_qos(ch),
            )
        self.topics = dict(sorted(by_topic.items()))

    def _data(self, channel_id: int, data: bytes) -> bytes:
        """Message bytes as CDR (ROS 1 channels converted)."""
        ros1_type = self._ros1_channels.get(channel_id)
        return data if ros1_type is None else self._ros1.convert(data, ros1_type)

    def _schema_location(self, topic: str) -> str:
        ids = {ch.schema_id for ch in self._channels.values() if ch.topic == topic}
        offsets = self._summary_schema_offsets()
        found = sorted(offsets[i] for i in ids if i in offsets)
        return f", schema record at byte {found[0]}" if found else ""

    def _summary_schema_offsets(self) -> dict[int, int]:
        """Schema id -> byte offset of its record in the summary section (the copy an indexed
        file is read with); {} when the file has no readable summary. Every length is checked
        against the footer's position before it is followed. Computed once; the file position
        is restored (a message stream may be reading from it)."""
        if self._schema_offsets is not None:
            return self._schema_offsets
        footer = self._size - len(MCAP_MAGIC) - 29  # opcode, length, 2 offsets and a CRC
        offsets: dict[int, int] = {}
        if footer >= len(MCAP_MAGIC) and self._indexed:
            here = self._fh.tell()
            try:
                self._fh.seek(footer + 9)
                (pos,) = struct.unpack("<Q", self._fh.read(8))
                while len(MCAP_MAGIC) <= pos and pos + 11 <= footer:
                    self._fh.seek(pos)
                    opcode, length, schema_id = struct.unpack("<BQH", self._fh.read(11))
                    if pos + 9 + length > footer:
                        break
                    if opcode == 0x03:
                        offsets.setdefault(schema_id, pos)
                    pos += 9 + length
            finally:
                self._fh.seek(here)
        self._schema_offsets = offsets
        return offsets

    def _stream_records(self, *, whole: bool = False) -> Iterator[tuple[Any, int]]:
        """Every record of the data section (``whole``: of the file) with the byte offset just
        after it (chunks expanded). The summary section after DataEnd only repeats or indexes
        the data section, so a pass over the messages does not read it."""
        self._fh.seek(0)
        counting = _CountingReader(self._fh)
        for record in StreamReader(counting, validate_crcs=True).records:  # type: ignore[arg-type]
            yield record, counting.pos
            if isinstance(record, DataEnd) and not whole:
                return

    def _damaged(self) -> None:
        """A damaged file: raise the diagnosis, or with ``salvage`` keep what is readable before the break."""
        diagnosis = self._diagnose()
        if not self._salvage:
            raise InputError(f"{diagnosis} (mip import --salvage IN -o OUT keeps what is readable)")
        self.damage = diagnosis
        self._fh.seek(0)
        self._reader = SeekingReader(self._fh, validate_crcs=True)
        self._indexed = False
        self._linear_index()

    def _diagnose(self) -> str:
        """Read as far as the file allows; say where it breaks and what was readable before."""
        n_msgs = 0
        topics: set[str] = set()
        channels: dict[int, str] = {}
        first = last = None
        good_until = 0
        reason = "the file ends before the MCAP footer (truncated)"
        try:
            for record, pos in self._stream_records(whole=True):
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, McapMessage):
                    n_msgs += 1
                    topics.add(channels.get(record.channel_id, "?"))
                    first = record.log_time if first is None else min(first, record.log_time)
                    last = record.log_time if last is None else max(last, record.log_time)
                elif isinstance(record, Footer):
                    reason = "the summary section is damaged"
                good_until = pos
        except _DAMAGE as exc:
            detail = str(exc) or type(exc).__name__
            if not isinstance(exc, EOFError) and "EndOfFile" not in type(exc).__name__:
                reason = f"corrupt record ({detail})"
        readable = f"{n_msgs} message(s) on {len(topics)} topic(s)"
        if first is not None:
            readable += f", log time {first / 1e9:.3f}-{last / 1e9:.3f} s"
        return (
            f"{self.display}: damaged MCAP: {reason}; it breaks after byte {good_until} of {self._size}; "
            f"readable before that: {readable}"
        )

    def _linear_index(self) -> None:
        """Topics, counts and times of an MCAP without a usable summary, by one streaming pass."""
        counts: dict[int, int] = {}
        start = end = None
        metadata = []
        try:
            for record, _pos in self._stream_records():
                if isinstance(record, Schema):
                    self._schemas[record.id] = record
                elif isinstance(record, Channel):
                    self._channels[record.id] = record
                elif isinstance(record, McapMessage):
                    counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                    start = record.log_time if start is None else min(start, record.log_time)
                    end = record.log_time if end is None else max(end, record.log_time)
                elif isinstance(record, Metadata):
                    metadata.append((record.name, dict(record.metadata)))
        except _DAMAGE:
            if self.damage is None:
                self._damaged()
                return
        self._build_topics(counts)
        self.metadata = metadata
        self.start_ns, self.end_ns = start or 0, end or 0

    def messages(
        self, topics: Iterable[str] | None = None, start_ns: int | None = None, end_ns: int | None = None
    ) -> Iterator[Message]:
        wanted = self._topic_filter(topics)
        if wanted is not None:
            wanted &= set(self.topics)
            if not wanted:
                return
        if not self._indexed:
            yield from self._messages_unindexed(wanted, start_ns, end_ns)
            return
        n = 0
        last_ok = 0
        names = self._channel_topic
        try:
            chunks = self._sequential_chunks(wanted, start_ns, end_ns)
            if chunks is not None:
                records = self._chunk_messages(chunks, wanted, start_ns, end_ns)
            else:
                records = (
                    (channel.id, rec)
                    for _schema, channel, rec in self._reader.iter_messages(
                        topics=sorted(wanted) if wanted is not None else None, starting_at=start_ns, ending_before=end_ns
                    )
                )
            for channel_id, rec in records:
                topic, msgtype = names.get(channel_id) or self._unknown_channel(channel_id)
                n += 1
                last_ok = rec.log_time
                yield Message(topic, msgtype, rec.log_time, rec.publish_time, self._data(channel_id, rec.data), self)
        except MipError:
            raise
        except _DAMAGE as exc:
            where = self._bad_chunk() or ""
            good = f", last good log time {last_ok / 1e9:.3f} s" if n else ""
            raise InputError(
                f"{self.display}: damaged MCAP{where}: {str(exc) or type(exc).__name__}; "
                f"{n} message(s) were read before it{good}"
            ) from None

    def _unknown_channel(self, channel_id: int) -> tuple[str, str]:
        raise InputError(f"{self.display}: damaged MCAP: a message on channel {channel_id}, which the file does not define")

    def topic_times(self) -> dict[str, tuple[int, int, int]] | None:
        """Per-topic counts and first/last log times from the chunks' message indexes.

        Reads only the (uncompressed, 16 bytes per message) MessageIndex records, not the chunks,
        so ``mip info`` on a large log costs a fraction of a pass. None without indexes (an
        unindexed or salvaged file). The MessageIndex records carry no CRC, so nothing in them is
        trusted: each must lie in its chunk's index region (chunk end to chunk end +
        ``message_index_length``, inside the file), name its channel, hold whole 16-byte entries
        whose times lie in the chunk's time range and whose offsets lie in the chunk; a chunk's
        entries must reach both ends of its range, and the counts must equal the (CRC-checked)
        statistics. Anything else raises :class:`CorruptIndex`. A time moved inside its
        chunk's range, away from its ends, cannot be seen without reading the chunk (``mip info
        --verify`` does).
        """
        if not self._indexed or self.damage is not None:
            return None
        summary = self._reader.get_summary()
        if summary is None or summary.statistics is None:
            return None
        if any(not c.message_index_offsets for c in summary.chunk_indexes):
            return None  # written without message indexes
        per_channel: dict[int, list[int]] = {}  # id -> [count, first, last]
        for chunk in summary.chunk_indexes:
            span: list[int] = []  # the earliest and latest entry of the chunk, over its channels
            for channel_id, times in self._chunk_index_times(chunk):
                if not times.size:
                    continue
                lo, hi = int(times.min()), int(times.max())
                span = [min(span[0], lo), max(span[1], hi)] if span else [lo, hi]
                entry = per_channel.setdefault(channel_id, [0, lo, hi])
                if entry[0]:
                    entry[1], entry[2] = min(entry[1], lo), max(entry[2], hi)
                entry[0] += int(times.size)
            if span and span != [chunk.message_start_time, chunk.message_end_time]:
                # The writer sets the chunk's range from the same messages: an entry moved
                # inside it would otherwise go unseen at either end.
                raise CorruptIndex(
                    f"{self.display}: corrupt MCAP index: the message indexes of the chunk at byte {chunk.chunk_start_offset} "
                    f"span log times {span[0]}-{span[1]} ns, the chunk {chunk.message_start_time}-{chunk.message_end_time} ns"
                )
        counts = {cid: e[0] for cid, e in per_channel.items()}
        expected = {cid: n for cid, n in self._counts.items() if n}
        if counts != expected:
            raise CorruptIndex(
                f"{self.display}: corrupt MCAP index: the message indexes count {sum(counts.values())} message(s), "
                f"the statistics {sum(expected.values())}"
            )
        out: dict[str, tuple[int, int, int]] = {}
        for cid, (n, first, last) in per_channel.items():
            if cid not in self._channel_topic:
                raise CorruptIndex(f"{self.display}: corrupt MCAP index: it names channel {cid}, which the log does not have")
            topic = self._channel_topic[cid][0]
            if topic in out:
                m, f, l_ = out[topic]
                out[topic] = (m + n, min(f, first), max(l_, last))
            else:
                out[topic] = (n, first, last)
        return out

    def _chunk_index_times(self, chunk: Any) -> Iterator[tuple[int, np.ndarray]]:
        """(channel id, log times) of each MessageIndex record of one chunk, checked as
        :meth:`topic_times` says (a CorruptIndex naming the byte offset otherwise)."""
        region = chunk.chunk_start_offset + chunk.chunk_length  # the indexes follow their chunk
        region_end = region + chunk.message_index_length
        if region_end > self._size:
            raise CorruptIndex(
                f"{self.display}: corrupt MCAP index: the message indexes of the chunk at byte {chunk.chunk_start_offset} "
                f"would end at byte {region_end}, past the end of the file ({self._size})"
            )
        self._fh.seek(region)
        block = self._fh.read(chunk.message_index_length)
        for channel_id, offset in chunk.message_index_offsets.items():
            at = offset - region
            where = f"{self.display}: corrupt MCAP index: the MessageIndex record at byte {offset}"
            if at < 0 or at + 15 > len(block):
                raise CorruptIndex(f"{where} lies outside its chunk's index region (bytes {region}-{region_end})")
            opcode, length, cid, records_length = struct.unpack_from("<BQHI", block, at)
            if opcode != 0x07 or cid != channel_id:
                raise CorruptIndex(f"{where} is not the index of channel {channel_id}")
            if at + 9 + length > len(block) or records_length % 16 or 6 + records_length > length:
                raise CorruptIndex(f"{where} has a length ({length} bytes, {records_length} of entries) that does not fit")
            entries = np.frombuffer(block, dtype="<u8", count=records_length // 8, offset=at + 15).reshape(-1, 2)
            times, offsets = entries[:, 0], entries[:, 1]
            if times.size and (
                int(times.min()) < chunk.message_start_time
                or int(times.max()) > chunk.message_end_time
                or int(offsets.max()) >= chunk.uncompressed_size
            ):
                raise CorruptIndex(f"{where} has entries outside its chunk's time range or records")
            yield channel_id, times

    def _sequential_chunks(self, wanted: set[str] | None, start_ns: int | None, end_ns: int | None) -> list[Any] | None:
        """The chunks to read, in order, when their time ranges do not overlap (the usual case for
        a log written in time order); None when they do (then mcap's merge queue orders them)."""
        summary = self._reader.get_summary()
        if summary is None:
            return None
        ids = None if wanted is None else {cid for cid, (topic, _t) in self._channel_topic.items() if topic in wanted}
        chunks = [
            c
            for c in summary.chunk_indexes
            if (ids is None or ids & c.message_index_offsets.keys())
            and (start_ns is None or c.message_end_time >= start_ns)
            and (end_ns is None or c.message_start_time < end_ns)
        ]
        chunks.sort(key=lambda c: (c.message_start_time, c.chunk_start_offset))
        for a, b in zip(chunks, chunks[1:]):
            # Touching at one time is fine only in file order (equal times keep file order).
            if a.message_end_time > b.message_start_time or (
                a.message_end_time == b.message_start_time and a.chunk_start_offset > b.chunk_start_offset
            ):
                return None
        return chunks

    def _chunk_messages(
        self, chunks: list[Any], wanted: set[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[tuple[int, McapMessage]]:
        """Messages of non-overlapping chunks: one chunk in memory at a time, each sorted by log
        time (stable: file order among equal times, as mcap's own reader gives)."""
        from mcap.data_stream import ReadDataStream
        from mcap.stream_reader import breakup_chunk

        ids = None if wanted is None else {cid for cid, (topic, _t) in self._channel_topic.items() if topic in wanted}
        for index in chunks:
            self._fh.seek(index.chunk_start_offset + 1 + 8)
            records = [
                r
                for r in breakup_chunk(Chunk.read(ReadDataStream(self._fh)), validate_crc=True)
                if isinstance(r, McapMessage)
                and (ids is None or r.channel_id in ids)
                and (start_ns is None or r.log_time >= start_ns)
                and (end_ns is None or r.log_time < end_ns)
            ]
            records.sort(key=lambda r: r.log_time)
            for r in records:
                yield r.channel_id, r

    def _bad_chunk(self) -> str | None:
        """' chunk at bytes A-B of N' for the first chunk that does not decompress or check."""
        from mcap.data_stream import ReadDataStream
        from mcap.stream_reader import breakup_chunk

        summary = self._reader.get_summary()
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset) if summary else []:
            try:
                self._fh.seek(index.chunk_start_offset + 1 + 8)
                breakup_chunk(Chunk.read(ReadDataStream(self._fh)), validate_crc=True)
            except Exception:  # noqa: BLE001 - any failure marks the chunk
                end = index.chunk_start_offset + index.chunk_length
                return f" chunk at bytes {index.chunk_start_offset}-{end} of {self._size}"
        return None

    def _messages_unindexed(self, wanted: set[str] | None, start_ns: int | None, end_ns: int | None) -> Iterator[Message]:
        """Messages of an MCAP without chunk indexes, in file order put right by a bounded buffer.

        A message more than ``REORDER_WINDOW_NS`` older than one already passed on cannot be
        placed without reading the whole file into memory: that is an InputError.
        """
        heap: list[tuple[int, int, Message]] = []
        emitted = -1
        newest = -1
        seq = 0
        names = self._channel_topic
        try:
            for record, _pos in self._stream_records():
                if not isinstance(record, McapMessage):
                    continue
                topic, msgtype = names.get(record.channel_id) or self._unknown_channel(record.channel_id)
                if wanted is not None and topic not in wanted:
                    continue
                t = record.log_time
                if (start_ns is not None and t < start_ns) or (end_ns is not None and t >= end_ns):
                    continue
                if t < emitted:
                    raise InputError(
                        f"{self.display}: messages out of time order: {topic} at log time {t / 1e9:.3f} s comes after "
                        f"{emitted / 1e9:.3f} s (more than {REORDER_WINDOW_NS / 1e9:g} s back) and the file has no index "
                        "to sort by"
                    )
                seq += 1
                data = self._data(record.channel_id, record.data)
                heapq.heappush(heap, (t, seq, Message(topic, msgtype, t, record.publish_time, data, self)))
                newest = max(newest, t)
                while heap and heap[0][0] < newest - REORDER_WINDOW_NS:
                    emitted, _s, m = heapq.heappop(heap)
                    yield m
        except MipError:
            raise
        except _DAMAGE as exc:
            if self.damage is None:
                raise InputError(f"{self.display}: damaged MCAP: {str(exc) or type(exc).__name__}") from None
            # salvage: the readable part ends here
        while heap:
            _t, _s, m = heapq.heappop(heap)
            yield m

    def close(self) -> None:
        self._fh.close()
        super().close()


# -- rosbag2 folders and ROS 1 bags (rosbags) ------------------------------------------------------------
ROS1_RENAMES = {
    # ROS 1 types whose ROS 2 counterpart has another name (same fields).
    "tf/msg/tfMessage": "tf2_msgs/msg/TFMessage",
}


def _convert(obj: Any, typename: str, store: Typestore) -> Any:
    """A ROS 1 message object as the ROS 2 type ``typename`` of ``store``, fields matched by name.

    Names match case-insensitively: ROS 2 lower-cased some (CameraInfo ``D K R P`` -> ``d k r p``).
    """
    source = {name.lower(): name for name in getattr(obj, "__dataclass_fields__", {})}
    kwargs = {}
    for name, desc in store.fielddefs[typename][1]:
        src = name if hasattr(obj, name) else source.get(name.lower())
        if src is None:
            kwargs[name] = _messages._default(desc, store)
            continue
        value = getattr(obj, src)
        kind = desc[0]
        if kind == 2:
            value = _convert(value, desc[1], store)
        elif kind in (3, 4) and desc[1][0][0] == 2:
            sub = desc[1][0][1]
            value = [_convert(v, sub, store) for v in value]
        kwargs[name] = value
    return store.types[typename](**kwargs)

class Ros1Converter:
    """ROS 1 message bytes -> ROS 2 CDR bytes of the ROS 2 type (see _convert).

    ``definitions`` maps each ROS 1 type (``pkg/msg/Type``) to its ROS 1 definition text (with
    ``MSG:`` sections). ROS 1-only types keep their fields, with nested standard types in their
    ROS 2 form; ``typestore`` holds them (the package store when there are none).
    """

    def __init__(self, definitions: dict[str, str], where: str):
        types: dict[str, Any] = {}
        for msgtype, text in definitions.items():
            try:
                types.update(get_types_from_msg(text, msgtype))
            except (TypesysError, ValueError, IndexError) as exc:
                raise InputError(
                    f"{where}: the ROS 1 definition of {shown(msgtype)} does not parse at {_parse_failure(exc, text)}"
                ) from None
        self.ros1 = get_typestore(Stores.EMPTY)
        try:
            self.ros1.register(types)
        except TypesysError as exc:
            raise InputError(f"{where}: the ROS 1 definitions are inconsistent: {_parse_failure(exc, '')}") from None
        self.typestore: Typestore = _messages.TYPESTORE
        unknown = {k: v for k, v in types.items() if k not in _messages.TYPESTORE.fielddefs and k not in ROS1_RENAMES}
        if unknown:
            self.typestore = _messages._new_store()
            _messages.load_msg_files(store=self.typestore)
            self.typestore.register(unknown)
        self.own_types = sorted(types)

    @staticmethod
    def ros2_name(ros1_type: str) -> str:
        return ROS1_RENAMES.get(ros1_type, ros1_type)

    def schema(self, ros1_type: str) -> str:
        """The ros2msg definition text the converted messages follow."""
        return _messages.msgdef(self.ros2_name(ros1_type), self.typestore)

    def convert(self, raw: bytes, ros1_type: str) -> bytes:
        ros2_type = self.ros2_name(ros1_type)
        obj = self.ros1.deserialize_ros1(raw, ros1_type)
        return bytes(self.typestore.serialize_cdr(_convert(obj, ros2_type, self.typestore), ros2_type))

    def register_decoders(self, cache: "_DecoderCache") -> None:
        """Let ``cache`` decode the converted messages with the store that made them."""
        if self.typestore is not _messages.TYPESTORE:
            cache._stores.update({(self.ros2_name(k), self.schema(k)): self.typestore for k in self.own_types})


class RosbagsReader(LogReader):
    """A rosbag2 folder (sqlite3 or mcap storage) or a ROS 1 bag, through rosbags."""

    def __init__(self, path: Path, display: str, *, ros1: bool):
        super().__init__(path, display)
        self.kind = "ros1" if ros1 else "rosbag2"
        try:
            if ros1:
                from rosbags.rosbag1 import Reader as Reader1

                self._bag: Any = Reader1(path)
            else:
                from rosbags.rosbag2 import Reader as Reader2

                self._bag = Reader2(path)
            self._bag.open()
        except Exception as exc:  # noqa: BLE001 - rosbags' reader errors vary by format and damage
            raise InputError(f"{display}: not a readable {'ROS 1 bag' if ros1 else 'rosbag2 folder'}: {exc}") from None
        self._conn: dict[int, tuple[str, str, str]] = {}  # id -> (topic, type, type in the bag)
        self._ros1: Ros1Converter | None = None
        if ros1:
            self._ros1 = Ros1Converter({c.msgtype: c.msgdef.data for c in self._bag.connections}, display)
            self._ros1.register_decoders(self._decoders)
        by_topic: dict[str, TopicInfo] = {}
        for conn in self._bag.connections:
            msgtype = Ros1Converter.ros2_name(conn.msgtype) if ros1 else conn.msgtype
            if self._ros1 is not None:
                schema, enc = self._ros1.schema(conn.msgtype), "ros2msg"
                qos = ""
            else:
                fmt = getattr(conn.msgdef.format, "name", "")
                schema = conn.msgdef.data if fmt in ("MSG", "IDL") else ""
                enc = "ros2idl" if fmt == "IDL" else "ros2msg"
                if not schema and _messages.has_type(msgtype):
                    schema = _messages.msgdef(msgtype)
                qos = _dump_qos(getattr(conn.ext, "offered_qos_profiles", []))
            self._conn[conn.id] = (conn.topic, msgtype, conn.msgtype)
            prev = by_topic.get(conn.topic)
            if prev is not None:
                by_topic[conn.topic] = TopicInfo(**{**prev.__dict__, "count": prev.count + conn.msgcount})
            else:
                by_topic[conn.topic] = TopicInfo(
                    name=conn.topic, msgtype=msgtype, count=conn.msgcount, schema=schema, schema_encoding=enc, qos=qos
                )
        self.topics = dict(sorted(by_topic.items()))
        if self._bag.message_count:
            self.start_ns = self._bag.start_time
            self.end_ns = self._bag.end_time - 1  # rosbags reports one past the last message
        custom = {} if ros1 else (self._bag.storage.metadata.custom or {}) if hasattr(self._bag, "storage") else {}
        self.metadata = _custom_to_metadata(custom)

    def messages(
        self, topics: Iterable[str] | None = None, start_ns: int | None = None, end_ns: int | None = None
    ) -> Iterator[Message]:
        wanted = self._topic_filter(topics)
        conns = [c for c in self._bag.connections if wanted is None or c.topic in wanted]
        if wanted is not None and not conns:
            return
        n = 0
        try:
            for conn, t_ns, raw in self._bag.messages(connections=conns, start=start_ns, stop=end_ns):
                topic, msgtype, bag_type = self._conn[conn.id]
                if self._ros1 is not None:
                    raw = self._ros1.convert(raw, bag_type)
                n += 1
                yield Message(topic, msgtype, t_ns, t_ns, bytes(raw), self)
        except InputError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise InputError(f"{self.display}: damaged {self.kind} data after {n} message(s): {exc}") from None

    def close(self) -> None:
        try:
            self._bag.close()
        except Exception:  # noqa: BLE001 - closing twice
            pass
        super().close()


def _dump_qos(profiles: list[Any]) -> str:
    if not profiles:
        return ""
    from rosbags.rosbag2.metadata import dump_qos_v8

    try:
        return dump_qos_v8(list(profiles))
    except Exception:  # noqa: BLE001 - a profile rosbags cannot express
        return ""


def _custom_to_metadata(custom: dict[str, str]) -> list[tuple[str, dict[str, str]]]:
    """rosbag2 custom_data holds our metadata records as ``name#index`` -> JSON of the record."""
    records = []
    for key in sorted(custom, key=lambda k: (int(k.rsplit("#", 1)[1]) if "#" in k and k.rsplit("#", 1)[1].isdigit() else 0, k)):
        name = key.rsplit("#", 1)[0]
        try:
            data = json.loads(custom[key])
            if isinstance(data, dict):
                records.append((name, {str(k): str(v) for k, v in data.items()}))
                continue
        except json.JSONDecodeError:
            pass
        records.append((name, {"value": custom[key]}))
    return records


# -- entry point --------------------------------------------------------------------------------------
def _spool_stdin() -> tuple[Path, str]:
    from mipcli.scratch import scratch_prefix

    stream = sys.stdin.buffer
    if stream.isatty():
        raise InputError("-: standard input is a terminal; pipe a log into it (mip X in.mcap -o - | mip Y -)")
    fd, name = tempfile.mkstemp(prefix=scratch_prefix("stdin"), suffix=".log")
    digest = hashlib.sha256()
    with os.fdopen(fd, "wb") as out:
        while block := stream.read(1 << 20):
            digest.update(block)
            out.write(block)
    return Path(name), digest.hexdigest()


def _sniff(path: Path) -> bytes:
    with path.open("rb") as fh:
        return fh.read(16)


def open_log(path: str | os.PathLike[str], *, salvage: bool = False) -> LogReader:
    """Open a log for reading: an MCAP file, ``"-"`` (stdin), a rosbag2 folder or a ROS 1 .bag.

    The format is recognised from the content (magic bytes), not the file name. Raises
    :class:`~mipcli.errors.InputError` for a missing path, something that is not a log, or a
    damaged file (the message says where it breaks and what was readable). With ``salvage``, a
    damaged MCAP opens instead with the messages readable before the break (``reader.damage``
    says what is wrong).
    """
    display = str(path)
    spool: Path | None = None
    digest: str | None = None
    if display == "-":
        spool, digest = _spool_stdin()
        p = spool
        if p.stat().st_size == 0:
            spool.unlink()
            raise InputError("-: standard input is empty (the upstream command wrote no log)")
    else:
        p = Path(path)
        if not p.exists():
            raise InputError(f"{display}: no such file or folder")
    try:
        reader = _open_path(p, display, salvage=salvage)
    except BaseException:
        if spool is not None:
            spool.unlink(missing_ok=True)
        raise
    reader._spool = spool
    if digest is not None:
        reader._sha256 = digest
    return reader


def _open_path(p: Path, display: str, *, salvage: bool = False) -> LogReader:
    if p.is_dir():
        if (p / "metadata.yaml").is_file():
            return RosbagsReader(p, display, ros1=False)
        raise InputError(f"{display}: a folder without metadata.yaml is not a rosbag2 bag")
    try:
        head = _sniff(p)
    except OSError as exc:
        raise InputError(f"{display}: cannot read: {exc.strerror or exc}") from None
    if head.startswith(MCAP_MAGIC):
        return McapReader(p, display, salvage=salvage)
    if head.startswith(ROS1_MAGIC):
        return RosbagsReader(p, display, ros1=True)
    if head.startswith(SQLITE_MAGIC):
        raise InputError(f"{display}: is a rosbag2 sqlite3 database; pass the bag folder that holds it and metadata.yaml")
    if not head:
        raise InputError(f"{display}: is empty, not a log")
    if p.name == "metadata.yaml":
        raise InputError(f"{display}: is a rosbag2 bag's metadata; pass the bag folder {p.parent}")
    raise InputError(f"{display}: not a log (neither an MCAP file, a rosbag2 folder nor a ROS 1 bag)")


__all__ = ["open_log", "LogReader", "McapReader", "RosbagsReader", "Message", "TopicInfo", "CorruptIndex", "PROVENANCE_RECORD"]
