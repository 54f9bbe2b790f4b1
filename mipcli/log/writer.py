"""Writing logs: MCAP as ROS 2 writes it, or a rosbag2 folder, atomically.

Output targets (``LogWriter(path)``):

- ``"-"``: an MCAP stream on standard output (non-seekable; for shell pipelines),
- ``*.mcap``: an MCAP file,
- anything else (a name without ``.mcap``, or ending in ``/``): a rosbag2 folder
  (``metadata.yaml`` + ``<name>.mcap``, by rosbags' rosbag2 writer) for ``ros2 bag play``.

Files and folders are written to a temporary name beside the target and renamed only when the
writer closes without error, so a failed run leaves no partial output and an existing output is
replaced in one step. MCAP output has the ``ros2`` profile, zstd-compressed chunks, ``cdr``
channels with ``offered_qos_profiles`` metadata and ``ros2msg`` schemas named ``pkg/msg/Type``
whose text carries every dependency after an 80-``=`` separator line, so any ROS 2 / MCAP tool
decodes it without this package.

``LogWriter.derived(path, reader, command=..., params=..., replaces=[...])`` is how a stage
writes: it carries the input's metadata (earlier provenance) over, skips the ``replaces`` topics
when copying (so rerunning a stage on its own output replaces its topics), and appends a
provenance record (command line, package version, parameters, input hash, time).
"""

from __future__ import annotations

import datetime as _dt
import errno
import functools
import json
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Iterator

from mcap.writer import CompressionType, Writer as McapWriter

from mipcli.errors import DataError, OutputError
from mipcli.log import messages as _messages
from mipcli.log.codecs.fast_write import Encoded
from mipcli.log.reader import PROVENANCE_RECORD, LogReader, Message
from mipcli.scratch import output_temp_prefix, umask

CHUNK_SIZE = 4 * 1024 * 1024  # bytes of uncompressed messages per MCAP chunk
LATCHED_TOPICS = frozenset({"/tf_static", "/map", "/goal_pose", "/sim/outcome", "/mip/metrics"})


def _qos_profiles(latched: bool) -> list[Any]:
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    forever = QosTime(sec=2147483647, nsec=4294967295)
    return [
        Qos(
            history=QosHistory.UNKNOWN,
            depth=0,
            reliability=QosReliability.RELIABLE,
            durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
            deadline=forever,
            lifespan=forever,
            liveliness=QosLiveliness.AUTOMATIC,
            liveliness_lease_duration=forever,
            avoid_ros_namespace_conventions=False,
        )
    ]


def default_qos(topic: str) -> str:
    """offered_qos_profiles YAML (ROS 2 Humble layout) for a topic mip writes: reliable, and
    transient-local for latched topics (``/tf_static``, ``/map``, ...), volatile otherwise."""
    return _qos_yaml(topic in LATCHED_TOPICS)


@functools.lru_cache(maxsize=2)
def _qos_yaml(latched: bool) -> str:
    # ruamel's YAML dump costs ~4 ms a channel, and a log has a dozen channels of two kinds.
    from rosbags.rosbag2.metadata import dump_qos_v8

    return dump_qos_v8(_qos_profiles(latched))


class _CountingStream:
    """A write-only stream that reports how much it wrote, for non-seekable stdout."""

    def __init__(self, raw: BinaryIO):
        self._raw = raw
        self._pos = 0

    def write(self, data: bytes) -> int:
        self._raw.write(data)
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        self._raw.flush()


@dataclass(frozen=True)
class _Channel:
    handle: Any
    msgtype: str
    schema: str


class _McapBackend:
    def __init__(self, stream: Any, library: str, chunk_size: int = CHUNK_SIZE):
        self._writer = McapWriter(stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=library)
        self._schemas: dict[tuple[str, str, str], int] = {}

    def add_channel(self, topic: str, msgtype: str, schema: str, encoding: str, qos: str) -> int:
        key = (msgtype, encoding, schema)
        if key not in self._schemas:
            self._schemas[key] = self._writer.register_schema(name=msgtype, encoding=encoding, data=schema.encode())
        return self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[key], metadata={"offered_qos_profiles": qos}
        )

    def write(self, handle: int, log_time: int, publish_time: int, data: bytes) -> None:
        self._writer.add_message(channel_id=handle, log_time=log_time, data=data, publish_time=publish_time)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name=name, data=data)

    def finish(self) -> None:
        self._writer.finish()


class _Rosbag2Backend:
    def __init__(self, folder: Path):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

        self._writer = Writer(folder, version=8, storage_plugin=StoragePlugin.MCAP)
        self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._records: list[tuple[str, dict[str, str]]] = []

    def add_channel(self, topic: str, msgtype: str, schema: str, encoding: str, qos: str) -> Any:
        from rosbags.rosbag2.metadata import parse_qos

        store = _messages.TYPESTORE
        if not (msgtype in store.fielddefs and _messages.msgdef(msgtype) == schema):
            from rosbags.typesys import Stores, get_typestore

            from mipcli.log.reader import types_from_schema

            store = get_typestore(Stores.EMPTY)
            store.register(types_from_schema(msgtype, encoding, schema, where=f"topic {topic}"))
        try:
            profiles = parse_qos(qos) if qos else []
        except Exception:  # noqa: BLE001 - unparseable recorded QoS: fall back to ours
            profiles = _qos_profiles(topic in LATCHED_TOPICS)
        return self._writer.add_connection(
            topic, msgtype, msgdef=schema, rihs01=store.hash_rihs01(msgtype), offered_qos_profiles=profiles
        )

    def write(self, handle: Any, log_time: int, publish_time: int, data: bytes) -> None:
        self._writer.write(handle, log_time, data)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._records.append((name, data))

    def finish(self) -> None:
        for i, (name, data) in enumerate(self._records):
            self._writer.set_custom_data(f"{name}#{i}", json.dumps(data, sort_keys=True))
        self._writer.close()


def _same_path(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


def _inside(path: Path, folder: Path) -> bool:
    try:
        path.resolve().relative_to(folder.resolve())
    except ValueError:
        return False
    return True


def _input_paths(inputs: Iterable[Any]) -> Iterator[tuple[str, Path]]:
    for item in inputs:
        if isinstance(item, LogReader):
            if item.display != "-":
                yield item.display, item.path
            for origin in item.origins:
                yield str(origin), origin
        elif str(item) != "-":
            yield str(item), Path(item)


def check_output(output: str | os.PathLike[str], inputs: Iterable[Any] = ()) -> None:
    """Refuse an output target before any work is done (raises OutputError).

    ``inputs`` are LogReaders or paths. Refused: ``-`` when standard output is a terminal; a
    target that is an input, compared by device and inode as well as by resolved path (so
    ``./in.mcap``, a symlink and a hard link count as the input); a target inside an input bag
    folder; a target whose folder is missing or not writable.
    """
    display = str(output)
    if display == "-":
        if sys.stdout.isatty():
            raise OutputError("-o -: standard output is a terminal; redirect it to a file or a pipe, or name a file with -o")
        return
    target = Path(output)
    for shown, path in _input_paths(inputs):
        if _same_path(target, path):
            raise OutputError(f"-o {display}: the output would overwrite the input {shown}; inputs are never modified")
        if path.is_dir() and _inside(target, path):
            raise OutputError(f"-o {display}: is inside the input bag folder {shown}; inputs are never modified")
    parent = target.parent if target.name else Path(".")
    if not parent.is_dir():
        raise OutputError(f"-o {display}: output folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"-o {display}: output folder {parent} is not writable")


class LogWriter:
    """Writes a ROS 2 log; use as a context manager (an exception inside discards the output)."""

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        command: str | None = None,
        params: Any = None,
        argv: list[str] | None = None,
        inputs: Iterable[LogReader] = (),
        replaces: Iterable[str] = (),
        metadata: Iterable[tuple[str, dict[str, str]]] = (),
        chunk_size: int = CHUNK_SIZE,
    ):
        """Open ``path`` for writing (see the module doc for targets).

        ``command``/``params``/``argv``/``inputs`` make the provenance record appended on close
        (none when ``command`` is None); ``metadata`` records are written first (carried over from
        inputs); ``chunk_size`` is the uncompressed MCAP chunk size (bytes). Raises OutputError
        when the target's folder is missing or not writable, or the target is (inside) an input.
        """
        self.display = str(path)
        self.command = command
        self.params = params
        self.argv = list(sys.argv) if argv is None else list(argv)
        self.inputs = list(inputs)
        self.replaces = frozenset(replaces)
        self.counts: dict[str, int] = {}
        self._channels: dict[tuple[str, str], _Channel] = {}
        self._topic_type: dict[str, str] = {}
        self._closed = False
        self._tmp: Path | None = None
        self._staging: Path | None = None
        self._stream: Any = None
        self._target: Path | None = None
        from mipcli import __version__

        self._version = __version__
        library = f"mip {__version__}"
        if self.display == "-":
            out = sys.stdout.buffer
            check_output("-")
            self._stream = _CountingStream(out)
            self._backend: Any = _McapBackend(self._stream, library, chunk_size)
        else:
            target = Path(path)
            check_output(self.display, self.inputs)
            as_folder = self.display.endswith(("/", os.sep)) or target.is_dir() or target.suffix.lower() != ".mcap"
            parent = target.parent if target.name else Path(".")
            self._target = target
            if as_folder:
                if target.exists() and not target.is_dir():
                    raise OutputError(f"-o {self.display}: exists and is not a folder (name MCAP outputs *.mcap)")
                if target.is_dir() and any(target.iterdir()) and not (target / "metadata.yaml").is_file():
                    raise OutputError(f"-o {self.display}: is a non-empty folder that is not a rosbag2 bag; not overwriting")
                try:
                    self._staging = Path(tempfile.mkdtemp(prefix=output_temp_prefix(target.name), suffix=".tmp", dir=parent))
                except OSError as exc:
                    raise OutputError(f"-o {self.display}: cannot create a temporary folder in {parent}: {exc.strerror or exc}") from None
                self._backend = _Rosbag2Backend(self._staging / target.name)
            else:
                if target.is_dir():
                    raise OutputError(f"-o {self.display}: is a folder")
                try:
                    fd, tmp = tempfile.mkstemp(prefix=output_temp_prefix(target.name), suffix=".tmp", dir=parent)
                except OSError as exc:
                    raise OutputError(f"-o {self.display}: cannot create a temporary file in {parent}: {exc.strerror or exc}") from None
                self._tmp = Path(tmp)
                self._stream = os.fdopen(fd, "wb", buffering=1 << 20)
                self._backend = _McapBackend(self._stream, library, chunk_size)
        for name, data in metadata:
            self._backend.add_metadata(name, dict(data))

    @classmethod
    def derived(
        cls,
        path: str | os.PathLike[str],
        reader: LogReader,
        *,
        command: str,
        params: Any = None,
        replaces: Iterable[str] = (),
        argv: list[str] | None = None,
    ) -> "LogWriter":
        """A writer for a stage's output: the input's metadata carried over, ``replaces`` topics
        skipped by :meth:`copy`, and this step's provenance appended on close."""
        return cls(
            path, command=command, params=params, argv=argv, inputs=[reader], replaces=replaces, metadata=reader.metadata
        )

    # -- writing ------------------------------------------------------------------------------------
    def _channel(self, topic: str, msgtype: str, schema: str, encoding: str, qos: str) -> _Channel:
        key = (topic, msgtype)
        channel = self._channels.get(key)
        if channel is None:
            have = self._topic_type.get(topic)
            if have is not None and have != msgtype:
                raise DataError(f"topic {topic} would carry two types, {have} and {msgtype}")
            if not schema:
                if not msgtype:
                    raise DataError(f"topic {topic}: unknown message type (the input channel has no schema)")
                if not _messages.has_type(msgtype):
                    raise DataError(f"topic {topic}: unknown message type {msgtype} (no definition to embed)")
                schema, encoding = _messages.msgdef(msgtype), "ros2msg"
            handle = self._backend.add_channel(topic, msgtype, schema, encoding, qos or default_qos(topic))
            channel = self._channels[key] = _Channel(handle, msgtype, schema)
            self._topic_type[topic] = msgtype
            self.counts.setdefault(topic, 0)
        return channel

    def copy(self, message: Message, *, topic: str | None = None) -> bool:
        """Pass a read message through unchanged (raw bytes, its own schema and QoS).

        Returns False (and writes nothing) when the topic is one this writer replaces. ``topic``
        renames it.
        """
        if message.topic in self.replaces:
            return False
        out_topic = message.topic if topic is None else topic
        channel = self._channels.get((out_topic, message.msgtype))
        if channel is None:
            info = message._reader.topics.get(message.topic)
            schema, encoding, qos = (info.schema, info.schema_encoding, info.qos) if info is not None else ("", "ros2msg", "")
            channel = self._channel(out_topic, message.msgtype, schema, encoding, qos)
        try:
            self._backend.write(channel.handle, message.log_time_ns, message.publish_time_ns, message.data)
        except OSError as exc:
            raise self._write_error(exc) from None
        self.counts[out_topic] += 1
        return True

    def write(
        self, topic: str, msgtype: str, msg: Any, log_time_ns: int, *, publish_time_ns: int | None = None
    ) -> None:
        """Serialize ``msg`` (a rosbags object of ``msgtype``) to CDR and write it at ``log_time_ns``;
        an :class:`~mipcli.log.codecs.fast_write.Encoded` message is written as it was encoded."""
        channel = self._channels.get((topic, msgtype)) or self._channel(topic, msgtype, "", "ros2msg", "")
        if isinstance(msg, Encoded):
            if msg.msgtype != msgtype:
                raise DataError(f"topic {topic}: a {msg.msgtype} message written as {msgtype}")
            data = msg.data
        else:
            try:
                data = _messages.TYPESTORE.serialize_cdr(msg, msgtype)
            except Exception as exc:  # noqa: BLE001 - rosbags' serializer errors are a programming error here
                raise DataError(f"topic {topic}: cannot serialize the message as {msgtype}: {exc}") from None
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise DataError(f"topic {topic}: negative log time {log_time_ns} ns")
        try:
            self._backend.write(channel.handle, log_time_ns, log_time_ns if publish_time_ns is None else int(publish_time_ns), bytes(data))
        except OSError as exc:
            raise self._write_error(exc) from None
        self.counts[topic] += 1

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """An extra MCAP metadata record (string values)."""
        self._backend.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def _write_error(self, exc: OSError) -> BaseException:
        """An OSError while writing, as the user sees it: a closed pipe stays a BrokenPipeError
        (exit 141), anything else (a full disk, a quota, an I/O error) is an OutputError naming
        the output (exit 5); the temporary file is discarded by the caller's ``with``."""
        if isinstance(exc, BrokenPipeError) or exc.errno == errno.EPIPE:
            return exc
        return OutputError(f"-o {self.display}: cannot write: {exc.strerror or exc}")

    # -- closing ------------------------------------------------------------------------------------
    def _provenance(self) -> dict[str, str]:
        epoch = os.environ.get("SOURCE_DATE_EPOCH")
        when = (
            _dt.datetime.fromtimestamp(int(epoch), _dt.timezone.utc)
            if epoch and epoch.isdigit()
            else _dt.datetime.now(_dt.timezone.utc)
        )
        params = self.params
        if params is not None and hasattr(params, "__dataclass_fields__"):
            from mipcli.config import to_table

            params = to_table(params)
        record = {
            "command": str(self.command),
            "argv": json.dumps(self.argv),
            "version": self._version,
            "params": json.dumps(params, sort_keys=True, default=str),
            "time": when.isoformat(timespec="seconds"),
            "replaces": json.dumps(sorted(self.replaces)),
            "output_counts": json.dumps(dict(sorted(self.counts.items()))),
        }
        if self.inputs:
            record["input"] = ", ".join(r.display for r in self.inputs)
            record["input_sha256"] = ", ".join(r.sha256 for r in self.inputs)
        return record

    def close(self) -> None:
        """Finish the log and move it into place."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.command is not None:
                self._backend.add_metadata(PROVENANCE_RECORD, self._provenance())
            self._backend.finish()
            if self._stream is not None:
                self._stream.flush()
                if self._tmp is not None:
                    os.fsync(self._stream.fileno())
                    self._stream.close()
        except OSError as exc:
            self._discard()
            raise self._write_error(exc) from None
        except BaseException:
            self._discard()
            raise
        assert self._target is not None or self.display == "-"
        if self._tmp is not None:
            os.chmod(self._tmp, 0o666 & ~umask())
            os.replace(self._tmp, self._target)  # type: ignore[arg-type]
            self._tmp = None
        elif self._staging is not None:
            built = self._staging / self._target.name  # type: ignore[union-attr]
            target = self._target
            assert target is not None
            if target.exists():
                old = self._staging / ".previous"
                target.rename(old)
            built.rename(target)
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None

    def abort(self) -> None:
        """Discard the output (nothing is left at the target)."""
        if self._closed:
            return
        self._closed = True
        self._discard()

    def _discard(self) -> None:
        if self._tmp is not None:
            try:
                self._stream.close()
            except Exception:  # noqa: BLE001
                pass
            self._tmp.unlink(missing_ok=True)
            self._tmp = None
        if self._staging is not None:
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None
        if self.display == "-" and self._stream is not None:
            try:
                self._stream.flush()
            except Exception:  # noqa: BLE001 - the reader end may be gone
                pass

    def __enter__(self) -> "LogWriter":
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            self.abort()


__all__ = ["LogWriter", "check_output", "default_qos", "LATCHED_TOPICS", "CHUNK_SIZE"]
