"""
rosbag2 bags (metadata.yaml + .mcap) written from serialized messages, read back into arrays.

Writing uses ``rosbags`` (rosbag2 metadata version 9, MCAP storage, ros2msg schemas with the same
RIHS01 type hashes the live graph reports).  The project's own message types are added to the Jazzy
type store from the ``.msg`` files installed with ``vsfuzzy_msgs``.

Crash safety: the writer closes its current MCAP chunk and flushes the file on
:meth:`BagWriter.flush` (the recorder does it every second), so after a SIGKILL everything before
the last flush is on disk; :func:`read_mcap_stream` reads such a file without its summary or
metadata.yaml.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import re
from typing import Iterator

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

__all__ = [
    'SequenceGaps',
    'BagWriter',
    'BagError',
    'project_typestore',
    'read_mcap_stream',
    'iter_intact_messages',
    'StreamCheck',
    'qos_for_bag',
]


class BagError(RuntimeError):
    """A bag that cannot be written or read; the message names the file and what is wrong."""


_MSG_FIELD_TYPE = re.compile(r'^\s*([A-Za-z_][\w/]*)(?:\[[^\]]*\])?\s+\w+')


def _find_msg_file(msgtype: str) -> Path | None:
    from ament_index_python.packages import get_package_share_directory, PackageNotFoundError

    pkg, _, name = msgtype.split('/')
    try:
        path = Path(get_package_share_directory(pkg)) / 'msg' / f'{name}.msg'
    except PackageNotFoundError:
        return None
    return path if path.exists() else None


def project_typestore(extra_types: tuple[str, ...] = ()):
    """
    Return the Jazzy type store plus vsfuzzy_msgs.

    (and any ``extra_types`` found via the ament index).
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    wanted = [
        'vsfuzzy_msgs/msg/JointControlState',
        'vsfuzzy_msgs/msg/ControllerState',
        'vsfuzzy_msgs/msg/TipDisturbance',
        'vsfuzzy_msgs/msg/PlannerStatus',
        *extra_types,
    ]
    add_types(store, wanted)
    return store


def add_types(store, msgtypes) -> None:
    """Register message types (and the unknown types they use) from their installed .msg files."""
    pending = [t for t in msgtypes if t not in store.types]
    found = {}
    while pending:
        msgtype = pending.pop()
        if msgtype in found or msgtype in store.types:
            continue
        path = _find_msg_file(msgtype)
        if path is None:
            raise BagError(f'message type {msgtype} is unknown and no .msg file was found for it')
        text = path.read_text()
        found.update(get_types_from_msg(text, msgtype))
        pkg = msgtype.split('/')[0]
        for line in text.splitlines():
            m = _MSG_FIELD_TYPE.match(line.split('#')[0])
            if not m or '=' in line.split('#')[0]:
                continue
            ftype = m.group(1)
            if '/' in ftype:
                p, n = ftype.split('/')[0], ftype.split('/')[-1]
                full = f'{p}/msg/{n}'
            elif ftype[0].isupper() and ftype != 'Header':
                full = f'{pkg}/msg/{ftype}'
            else:
                continue
            if full not in store.types and full not in found:
                pending.append(full)
    store.register(found)


def qos_for_bag(reliable: bool, transient_local: bool, depth: int = 100) -> Qos:
    """Return the offered QoS profile as rosbag2 records it in metadata.yaml."""
    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


@dataclass
class _Topic:
    connection: object
    count: int = 0
    last_stamp: int = -1


class SequenceGaps:
    """
    Messages lost on their way to a recorder, per topic, from the publishers' sequence numbers.

    Each publisher numbers its messages 1, 2, 3, ...; a jump is a loss.  The message info carries
    no publisher id, so a message is credited to the stream whose last number is the largest one
    below it (several publishers on one topic, each counting from 1, are told apart that way).
    """

    MAX_STREAMS = 8

    def __init__(self) -> None:
        self.lost: dict[str, int] = {}
        self._streams: dict[str, list[int]] = {}

    def record(self, topic: str, seq: int) -> int:
        """Note one received message; returns how many were found lost before it (0 usually)."""
        streams = self._streams.setdefault(topic, [])
        best = -1
        for i, last in enumerate(streams):
            if last < seq and (best < 0 or last > streams[best]):
                best = i
        if best < 0 or (seq == 1 and streams[best] != 0):
            streams.append(seq)  # a new publisher (or the first message)
            if len(streams) > self.MAX_STREAMS:
                streams.pop(0)
            return 0
        gap = seq - streams[best] - 1
        streams[best] = seq
        if gap > 0:
            self.lost[topic] = self.lost.get(topic, 0) + gap
        return gap

    @property
    def total(self) -> int:
        return sum(self.lost.values())


class BagWriter:
    """A rosbag2 bag written from serialized (CDR) messages; close() writes metadata.yaml."""

    def __init__(self, path: str | Path, *, compress: bool = False, typestore=None) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path} exists already: choose a new bag name (or remove it)')
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.typestore = typestore or project_typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self.topics: dict[str, _Topic] = {}
        self.closed = False

    def typestore_has(self, msgtype: str) -> None:
        """Make sure the type can be written (BagError when its definition cannot be found)."""
        if msgtype not in self.typestore.types:
            add_types(self.typestore, [msgtype])

    def add_topic(self, topic: str, msgtype: str, qos: Qos | list[Qos] | None = None) -> None:
        """
        Declare a topic before writing to it.

        ``msgtype`` like 'sensor_msgs/msg/JointState'; ``qos``: the publishers' offered profiles.
        """
        if topic in self.topics:
            return
        self.typestore_has(msgtype)
        profiles = qos if isinstance(qos, list) else [qos or qos_for_bag(True, False)]
        conn = self._writer.add_connection(
            topic,
            msgtype,
            typestore=self.typestore,
            offered_qos_profiles=profiles or [qos_for_bag(True, False)],
        )
        self.topics[topic] = _Topic(conn)

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        entry = self.topics[topic]
        self._writer.write(entry.connection, int(log_time_ns), data)
        entry.count += 1

    def flush(self) -> None:
        """Everything written so far reaches the file (survives a crash of this process)."""
        storage = self._writer.storage  # rosbags' MCAP storage: chunk in memory, file buffered
        if storage is not None and storage.chunk.bio.tell():
            storage.close_chunk()
        if storage is not None:
            storage.bio.flush()

    def set_custom_data(self, key: str, value: str) -> None:
        """Return a string stored in metadata.yaml's custom_data (written at close)."""
        self._writer.set_custom_data(key, value)

    def close(self) -> dict[str, int]:
        """Finish the MCAP summary and metadata.yaml; returns the message count per topic."""
        if not self.closed:
            self._writer.close()
            self.closed = True
        return {t: e.count for t, e in self.topics.items()}


def read_mcap_stream(
    path: str | Path, ended: dict | None = None, schemas: dict | None = None
) -> Iterator[tuple[str, str, int, bytes]]:
    """
    (topic, schema name, log time, data) of every complete message in an MCAP file.

    In file order — also for a file whose writer was killed (no summary, truncated last record).
    ``ended['error']`` says why reading stopped early, when it did; ``schemas`` collects each
    schema's definition text (name -> str) as it appears.
    """
    import struct

    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader

    path = Path(path)
    with path.open('rb') as f:
        reader = NonSeekingReader(f, validate_crcs=True)
        try:
            # File order, not log-time order: sorting would buffer everything and yield nothing
            # before the truncated tail raises.
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                if schema is not None and schemas is not None and schema.name not in schemas:
                    schemas[schema.name] = schema.data.decode(errors='replace')
                yield channel.topic, schema.name if schema else '', message.log_time, message.data
        except (McapError, EOFError, struct.error) as exc:
            # The truncated tail of a killed writer: everything before it was read.
            if ended is not None:
                ended['error'] = f'{type(exc).__name__}: {exc}'
            return


@dataclass
class StreamCheck:
    """What reading an MCAP file chunk by chunk found: messages read, expected, damaged chunks."""

    read: dict[str, int] = field(default_factory=dict)  # topic -> messages read intact
    schemas: dict[str, str] = field(default_factory=dict)  # schema name -> its definition
    expected: dict[str, int] = field(default_factory=dict)  # topic -> per the file's statistics
    damaged: list[str] = field(default_factory=list)  # one line per damaged chunk or tail

    def missing(self) -> dict[str, int]:
        """Messages the file's statistics count that could not be read, per topic."""
        return {
            t: n - self.read.get(t, 0) for t, n in self.expected.items() if n > self.read.get(t, 0)
        }

    def problems(self) -> list[str]:
        out = list(self.damaged)
        missing = self.missing()
        if missing:
            names = ', '.join(f'{t} {n}' for t, n in sorted(missing.items()))
            out.append(f'{sum(missing.values())} messages could not be read ({names})')
        if not self.expected and self.read:
            out.append('the file has no statistics (not closed): what is missing is unknown')
        return out


def _check_chunk(chunk, records, channels: dict[int, str]) -> None:
    """
    Refuse a chunk whose records do not fit its header (a writer may leave the CRC at 0).

    Every message of a known channel (before it or inside it) and within the chunk's time range.
    """
    from mcap.records import Channel, Message

    known = set(channels) | {r.id for r in records if isinstance(r, Channel)}
    for r in records:
        if isinstance(r, Message):
            if r.channel_id not in known:
                raise ValueError(f'a message of unknown channel {r.channel_id}')
            if not chunk.message_start_time <= r.log_time <= chunk.message_end_time:
                raise ValueError(f'a message at {r.log_time} ns, outside the chunk')


def iter_intact_messages(
    path: str | Path, check: StreamCheck
) -> Iterator[tuple[str, str, int, bytes]]:
    """
    (topic, schema name, log time, data) of every message of an MCAP file whose chunk is intact.

    In file order.

    Each chunk's CRC is checked before any of its messages is yielded: a damaged chunk (a flipped
    bit, a broken zstd stream) is skipped whole and named in ``check.damaged``, and reading goes
    on with the next one; the file's statistics (``check.expected``) tell how many messages that
    cost.  A file cut short (a killed writer) ends at its last complete record.
    """
    import struct

    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Message, Schema, Statistics
    from mcap.stream_reader import breakup_chunk, StreamReader

    channels: dict[int, tuple[str, str]] = {}  # id -> (topic, schema name)
    schema_names: dict[int, str] = {}

    def handle(record):
        if isinstance(record, Schema):
            schema_names[record.id] = record.name
            check.schemas.setdefault(record.name, record.data.decode(errors='replace'))
        elif isinstance(record, Channel):
            channels[record.id] = (record.topic, schema_names.get(record.schema_id, ''))
        elif isinstance(record, Message):
            topic, schema = channels.get(record.channel_id, (None, ''))
            if topic is None:
                check.damaged.append(f'a message of unknown channel {record.channel_id}')
                return None
            check.read[topic] = check.read.get(topic, 0) + 1
            return topic, schema, record.log_time, record.data
        elif isinstance(record, Statistics):
            for cid, n in record.channel_message_counts.items():
                topic = channels.get(cid, (f'channel {cid}', ''))[0]
                check.expected[topic] = check.expected.get(topic, 0) + n
        return None

    with Path(path).open('rb') as f:
        reader = StreamReader(f, emit_chunks=True)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                        _check_chunk(record, inner, channels)
                    except Exception as exc:  # noqa: BLE001 - CRC, zstd, lz4 or layout errors
                        check.damaged.append(
                            f'{Path(path).name}: a damaged chunk (log times '
                            f'{record.message_start_time * 1e-9:.3f}-'
                            f'{record.message_end_time * 1e-9:.3f} s) skipped: '
                            f'{type(exc).__name__}: {exc}'
                        )
                        continue
                    for r in inner:
                        out = handle(r)
                        if out is not None:
                            yield out
                else:
                    out = handle(record)
                    if out is not None:
                        yield out
        except (McapError, EOFError, struct.error, ValueError) as exc:
            check.damaged.append(f'{Path(path).name} ends early: {type(exc).__name__}: {exc}')
