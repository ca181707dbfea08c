"""
rosbag2 bags (metadata.yaml + .mcap) written from serialized messages, read back into arrays.

Writing uses ``rosbags`` for the bag (rosbag2 metadata version 9, ros2msg schemas with the same
RIHS01 type hashes the live graph reports) and :class:`McapStorage` for the MCAP file: chunks with
their CRC-32 and the summary CRC in the footer, as rosbag2's MCAP writer writes them, the
data-section CRC in DataEnd too, chunks compressed with lz4 or zstd or not at all.  The project's
own message types are added to the Jazzy type store from the ``.msg`` files installed with
``vsfuzzy_msgs``.

Crash safety: the writer closes its current MCAP chunk and flushes the file on
:meth:`BagWriter.flush` (the recorder does it every second), so after a SIGKILL everything before
the last flush is on disk; :func:`read_mcap_stream` reads such a file without its summary or
metadata.yaml.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import re
import struct
from typing import Iterator
import zlib

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

__all__ = [
    'SequenceGaps',
    'BagWriter',
    'BagError',
    'project_typestore',
    'read_mcap_stream',
    'iter_intact_messages',
    'StreamCheck',
    'mcap_topic_types',
    'type_disagreements',
    'qos_for_bag',
    'COMPRESSIONS',
    'RUN_DESCRIPTION_KEY',
]

COMPRESSIONS = ('none', 'lz4', 'zstd')  # what a chunk's bytes are written as
CHUNK_SIZE = 1 << 20  # bytes of messages in one chunk before it is closed (1 MiB)
# metadata.yaml custom data: the scenario as run (JSON {name, planner, sim, controller}),
# written by the recorder from its run_description parameter (the experiment runner sets it).
RUN_DESCRIPTION_KEY = 'vsfuzzy.run'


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
        'vsfuzzy_msgs/msg/JointAcceleration',
        'vsfuzzy_msgs/msg/ReferenceInterval',
        'vsfuzzy_msgs/msg/ModelEstimates',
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


_MAGIC = b'\x89MCAP0\r\n'
_MESSAGE = struct.Struct('<BQHIQQ')  # opcode, length, channel, sequence, log / publish time
_HEAD = struct.Struct('<BQ')  # a record's opcode and length


def _string(text: str) -> bytes:
    data = text.encode()
    return struct.pack('<I', len(data)) + data


def _map(entries: dict[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in entries.items())
    return struct.pack('<I', len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return _HEAD.pack(opcode, len(body)) + body


class McapStorage:
    """
    rosbags' storage-writer interface: an MCAP file with every CRC (chunks, data section, summary).

    Chunks of :data:`CHUNK_SIZE` bytes of records, each with the CRC-32 of its uncompressed bytes
    and compressed per ``compression`` (:data:`COMPRESSIONS`), followed by their message indexes;
    schemas and channels inside the chunks (a file cut short still says what its messages are);
    DataEnd with the CRC of the whole data section; a summary (schemas, channels, chunk indexes,
    the rosbag2 metadata record's index, statistics, summary offsets) and the footer with the
    summary's CRC.  Written here rather than by the ``mcap`` package's writer: a third cheaper per
    message (scripts/bench --only recorder), which is what the recorder's lossless rate rests on.
    """

    def __init__(
        self, path: Path, compression: str = 'none', chunk_size: int = CHUNK_SIZE
    ) -> None:
        from importlib.metadata import version

        self.path = path / f'{path.name}.mcap'
        self.bio = self.path.open('xb')
        self._crc = 0  # of the data section so far
        self._compression = '' if compression == 'none' else compression
        self._compress = _compressor(compression)
        self._chunk_size = chunk_size
        self._schemas: list[bytes] = []  # schema records, in id order (id = index + 1)
        self._schema_ids: dict[str, int] = {}
        self._channels: list[bytes] = []  # channel records
        self._channel_ids: dict[int, int] = {}  # rosbags connection id -> MCAP channel id
        self._counts: dict[int, int] = {}  # channel -> messages
        self._chunk_indexes: list[bytes] = []
        self._metadata: list[tuple[int, int, str]] = []  # (offset, length, name)
        self._first, self._last = 2**64 - 1, 0  # log times of the file
        self._new_chunk()
        self._out(_MAGIC)
        library = f'vsfuzzy (rosbags {version("rosbags")})'
        self._out(_record(0x01, _string('ros2') + _string(library)))

    def _out(self, data: bytes) -> None:
        self._crc = zlib.crc32(data, self._crc)
        self.bio.write(data)

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._index: dict[int, list[int]] = {}  # channel -> [log time, offset, ...]
        self._start, self._end = 2**64 - 1, 0

    def add_msgtype(self, connection) -> None:
        from rosbags.interfaces import MessageDefinitionFormat

        fmt = connection.msgdef.format
        encoding = 'ros2msg' if fmt == MessageDefinitionFormat.MSG else 'ros2idl'
        schema_id = len(self._schemas) + 1
        data = connection.msgdef.data.encode()
        body = struct.pack('<H', schema_id) + _string(connection.msgtype) + _string(encoding)
        self._schemas.append(_record(0x03, body + struct.pack('<I', len(data)) + data))
        self._schema_ids[connection.msgtype] = schema_id
        self._chunk += self._schemas[-1]

    def add_connection(self, connection, offered_qos_profiles: str) -> None:
        channel_id = len(self._channels) + 1
        body = (
            struct.pack('<HH', channel_id, self._schema_ids[connection.msgtype])
            + _string(connection.topic)
            + _string(connection.ext.serialization_format)
            + _map({'offered_qos_profiles': offered_qos_profiles})
        )
        self._channels.append(_record(0x04, body))
        self._channel_ids[connection.id] = channel_id
        self._counts[channel_id] = 0
        self._chunk += self._channels[-1]

    def write(self, connection, timestamp: int, data: bytes | memoryview) -> None:
        channel = self._channel_ids[connection.id]
        chunk = self._chunk
        index = self._index.get(channel)
        if index is None:
            index = self._index[channel] = []
        index += (timestamp, len(chunk))
        chunk += _MESSAGE.pack(0x05, 22 + len(data), channel, 0, timestamp, timestamp)
        chunk += data
        self._counts[channel] += 1
        if timestamp < self._start:
            self._start = timestamp
        if timestamp > self._end:
            self._end = timestamp
        if len(chunk) > self._chunk_size:
            self._close_chunk()

    def _close_chunk(self) -> None:
        """Write the chunk under way (when it holds anything) and its message indexes."""
        raw = bytes(self._chunk)
        if not raw:
            return
        start, end = (self._start, self._end) if self._index else (0, 0)
        data = self._compress(raw)
        body = (
            struct.pack('<QQQI', start, end, len(raw), zlib.crc32(raw))
            + _string(self._compression)
            + struct.pack('<Q', len(data))
        )
        chunk_at = self.bio.tell()
        self._out(_record(0x06, body + data))
        index_at = self.bio.tell()
        offsets = b''
        for channel, entries in self._index.items():
            offsets += struct.pack('<HQ', channel, self.bio.tell())
            pairs = struct.pack(f'<{len(entries)}Q', *entries)
            self._out(_record(0x07, struct.pack('<HI', channel, len(pairs)) + pairs))
        self._chunk_indexes.append(
            _record(
                0x08,
                struct.pack('<QQQQI', start, end, chunk_at, index_at - chunk_at, len(offsets))
                + offsets
                + struct.pack('<Q', self.bio.tell() - index_at)
                + _string(self._compression)
                + struct.pack('<QQ', len(data), len(raw)),
            )
        )
        if self._index:
            self._first, self._last = min(self._first, start), max(self._last, end)
        self._new_chunk()

    def flush(self) -> None:
        """Close the chunk under way (when it holds anything) and flush the file."""
        self._close_chunk()
        self.bio.flush()

    def close(self, version: int, metadata: str) -> None:
        """Write the rosbag2 metadata record, the summary and the footer; close the file."""
        _ = version
        self._close_chunk()
        at = self.bio.tell()
        record = _record(0x0C, _string('rosbag2') + _map({'serialized_metadata': metadata}))
        self._out(record)
        self._metadata.append((at, len(record), 'rosbag2'))
        self._out(_record(0x0F, struct.pack('<I', self._crc)))
        summary_at = self.bio.tell()
        summary, offsets = bytearray(), bytearray()
        for opcode, records in self._summary_groups():
            if records:
                start = summary_at + len(summary)
                summary += b''.join(records)
                group = struct.pack('<BQQ', opcode, start, summary_at + len(summary) - start)
                offsets += _record(0x0E, group)
        tail = summary + offsets + _HEAD.pack(0x02, 20)
        tail += struct.pack('<QQ', summary_at, summary_at + len(summary))
        self.bio.write(bytes(tail) + struct.pack('<I', zlib.crc32(tail)) + _MAGIC)
        self.bio.close()

    def _summary_groups(self) -> list[tuple[int, list[bytes]]]:
        """Return the summary's record groups: (opcode, records) in file order."""
        counts = b''.join(struct.pack('<HQ', c, n) for c, n in sorted(self._counts.items()))
        statistics = struct.pack(
            '<QHIIIIQQI',
            sum(self._counts.values()),
            len(self._schemas),
            len(self._channels),
            0,  # attachments
            len(self._metadata),
            len(self._chunk_indexes),
            self._first if self._last else 0,
            self._last,
            len(counts),
        )
        metadata = [
            _record(0x0D, struct.pack('<QQ', at, n) + _string(name))
            for at, n, name in self._metadata
        ]
        return [
            (0x03, self._schemas),
            (0x04, self._channels),
            (0x08, self._chunk_indexes),
            (0x0D, metadata),
            (0x0B, [_record(0x0B, statistics + counts)]),
        ]

    def abort(self) -> None:
        self.bio.close()


def _compressor(compression: str):
    """Return the bytes -> bytes function of a chunk compression (:data:`COMPRESSIONS`)."""
    if compression == 'lz4':
        import lz4.frame

        return lz4.frame.compress
    if compression == 'zstd':
        import zstandard

        return zstandard.ZstdCompressor(level=1).compress
    return bytes


class BagWriter:
    """A rosbag2 bag written from serialized (CDR) messages; close() writes metadata.yaml."""

    def __init__(
        self,
        path: str | Path,
        *,
        compression: str = 'none',
        typestore=None,
        chunk_size: int = CHUNK_SIZE,
    ) -> None:
        """``compression``: one of :data:`COMPRESSIONS`, of the MCAP chunks."""
        self.path = Path(path)
        if compression not in COMPRESSIONS:
            raise BagError(
                f'compression {compression!r}: expected one of {", ".join(COMPRESSIONS)}'
            )
        if self.path.exists():
            raise BagError(f'{self.path} exists already: choose a new bag name (or remove it)')
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.typestore = typestore or project_typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.STORAGE_PLUGINS = {
            StoragePlugin.MCAP: lambda p, _mode: McapStorage(p, compression, chunk_size)
        }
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
        storage = self._writer.storage  # McapStorage: chunk in memory, file buffered
        if storage is not None:
            storage.flush()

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
    types: dict[str, str] = field(default_factory=dict)  # topic -> its channel's schema name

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
    bit, a broken zstd or lz4 stream) is skipped whole and named in ``check.damaged`` with its
    byte offset, and reading goes on with the next one; the file's statistics (``check.expected``)
    tell how many messages that cost.  A chunk without a CRC (0: written unchecked) is read but
    named, since its bytes cannot be checked.  The data-section CRC (DataEnd; 0, rosbag2's
    default, is accepted) and the summary CRC (footer) are checked too.  A file cut short (a
    killed writer) ends at its last complete record.
    """
    import struct

    from mcap.exceptions import McapError
    from mcap.records import Chunk, DataEnd, Footer
    from mcap.stream_reader import breakup_chunk, StreamReader

    name = Path(path).name
    handle = _RecordHandler(check)
    unchecked: list[int] = []
    with Path(path).open('rb') as f:
        reader = StreamReader(f, emit_chunks=True, validate_crcs=True)  # its stream sums the CRC
        reader._validate_crcs = False  # noqa: SLF001 - DataEnd checked here, reading goes on
        end, crc = 8, zlib.crc32(_MAGIC)  # where the next record starts, the CRC before it
        try:
            for record in reader.records:
                start, end = end, reader._stream.count  # noqa: SLF001 - the record's offsets
                if isinstance(record, DataEnd):
                    _check_data_crc(record, crc, name, start, check)
                crc = reader._stream.checksum()  # noqa: SLF001
                if isinstance(record, Footer):
                    _check_summary_crc(f, record, name, check)
                if not isinstance(record, Chunk):
                    yield from handle(record)
                    continue
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                    _check_chunk(record, inner, handle.channels)
                except Exception as exc:  # noqa: BLE001 - CRC, zstd, lz4 or layout errors
                    check.damaged.append(
                        f'{name}: a damaged chunk at byte {start} (log times '
                        f'{record.message_start_time * 1e-9:.3f}-'
                        f'{record.message_end_time * 1e-9:.3f} s) skipped: '
                        f'{type(exc).__name__}: {exc}'
                    )
                    continue
                if record.uncompressed_crc == 0:
                    unchecked.append(start)
                for r in inner:
                    yield from handle(r)
        except (McapError, EOFError, struct.error, ValueError) as exc:
            check.damaged.append(
                f'{name} ends early (a damaged or cut record after byte {end}): '
                f'{type(exc).__name__}: {exc}'
            )
    if unchecked:
        check.damaged.append(
            f'{name}: {len(unchecked)} chunk(s) carry no CRC (written unchecked; the first at '
            f'byte {unchecked[0]}): their bytes cannot be verified'
        )


def _check_data_crc(data_end, crc: int, name: str, start: int, check: StreamCheck) -> None:
    """
    Name a data section whose CRC (DataEnd) is not the CRC of its bytes.

    0 is no CRC, accepted: rosbag2's MCAP writer leaves it out by default (its chunks and summary
    carry theirs); the recorder writes it.
    """
    if data_end.data_section_crc not in (0, crc):
        check.damaged.append(
            f'{name}: the data section (bytes 0-{start}) fails its CRC (expected '
            f'{data_end.data_section_crc:#010x}, found {crc:#010x})'
        )


def _check_summary_crc(f, footer, name: str, check: StreamCheck) -> None:
    """Name a footer whose summary CRC does not match the summary's bytes (0: none written)."""
    import zlib

    if footer.summary_crc == 0:
        check.damaged.append(f'{name}: the summary carries no CRC: its bytes cannot be verified')
        return
    here = f.tell()
    f.seek(0, 2)
    footer_start = f.tell() - 8 - (1 + 8 + 8 + 8 + 4)  # magic, footer record
    start = footer.summary_start or footer_start
    f.seek(start)
    data = f.read(footer_start + 1 + 8 + 8 + 8 - start)  # up to the CRC field
    f.seek(here)
    if zlib.crc32(data) != footer.summary_crc:
        check.damaged.append(
            f'{name}: the summary (bytes {start}-{footer_start + 37}) fails its CRC '
            f'(expected {footer.summary_crc:#010x}, found {zlib.crc32(data):#010x})'
        )


class _RecordHandler:
    """Schemas, channels, messages and statistics of an MCAP stream, noted in a StreamCheck."""

    def __init__(self, check: StreamCheck) -> None:
        self.check = check
        self.channels: dict[int, tuple[str, str]] = {}  # id -> (topic, schema name)
        self.schema_names: dict[int, str] = {}

    def __call__(self, record) -> Iterator[tuple[str, str, int, bytes]]:
        from mcap.records import Channel, Message, Schema, Statistics

        check = self.check
        if isinstance(record, Schema):
            self.schema_names[record.id] = record.name
            check.schemas.setdefault(record.name, record.data.decode(errors='replace'))
        elif isinstance(record, Channel):
            entry = (record.topic, self.schema_names.get(record.schema_id, ''))
            self.channels[record.id] = entry
            check.types.setdefault(record.topic, entry[1])
        elif isinstance(record, Message):
            topic, schema = self.channels.get(record.channel_id, (None, ''))
            if topic is None:
                check.damaged.append(f'a message of unknown channel {record.channel_id}')
                return
            check.read[topic] = check.read.get(topic, 0) + 1
            yield topic, schema, record.log_time, record.data
        elif isinstance(record, Statistics):
            for cid, n in record.channel_message_counts.items():
                topic = self.channels.get(cid, (f'channel {cid}', ''))[0]
                check.expected[topic] = check.expected.get(topic, 0) + n


def mcap_topic_types(path: str | Path) -> dict[str, str]:
    """
    Each topic's type as the MCAP file says it (channel -> schema name).

    From the summary; a file without one (a killed writer) is scanned to its last complete record.
    """
    from mcap.reader import make_reader

    with Path(path).open('rb') as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:  # noqa: BLE001 - a damaged summary: scan the data section instead
            summary = None
    if summary is not None and summary.channels:
        names = {i: s.name for i, s in summary.schemas.items()}
        return {c.topic: names.get(c.schema_id, '') for c in summary.channels.values()}
    check = StreamCheck()
    for _ in iter_intact_messages(path, check):
        pass
    return dict(check.types)


def type_disagreements(bag: str | Path) -> list[str]:
    """
    One line per topic whose type in metadata.yaml is not its type in the bag's MCAP files.

    Empty for a bare .mcap file or a bag without a readable metadata.yaml (nothing to disagree).
    """
    import yaml

    bag = Path(bag)
    meta = bag / 'metadata.yaml'
    if not bag.is_dir() or not meta.exists():
        return []
    try:
        info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
        claimed = {
            t['topic_metadata']['name']: t['topic_metadata']['type']
            for t in info['topics_with_message_count']
        }
    except (yaml.YAMLError, KeyError, TypeError):
        return []
    actual: dict[str, str] = {}
    for mcap in sorted(bag.glob('*.mcap')):
        actual.update(mcap_topic_types(mcap))
    return [
        f'{topic}: metadata.yaml says {claimed[topic]}, the MCAP schema is {actual[topic]} '
        '(an edited or mismatched metadata.yaml)'
        for topic in sorted(claimed)
        if topic in actual and actual[topic] != claimed[topic]
    ]
