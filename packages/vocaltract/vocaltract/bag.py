"""Recorded runs: rosbag2-compatible MCAP bags, written, repaired and read back into arrays.

A bag is a folder holding ``metadata.yaml`` (rosbag2 format, version 9) and one ``.mcap``
file whose channels carry ``cdr``-encoded ROS 2 messages with ``ros2msg`` schemas (the
message's ``.msg`` text followed, for every nested type, by a line of 80 ``=`` and a line
``MSG: pkg/Type``). Such a bag opens in ``ros2 bag``, Foxglove and the ``rosbags`` library.

No ROS is needed here: :class:`BagWriter` takes already serialised messages (the recorder
node gets them from the middleware; without ROS, ``rosbags`` serialises them), and
:func:`read_bag` decodes with ``rosbags`` using the schemas stored in the file.

A recording that was killed (SIGKILL, power loss of the process) leaves an MCAP file without
its summary and footer, and a ``metadata.yaml`` that still says "recording". Every chunk
that was completely written survives: :func:`repair_bag` cuts the file after its last
complete record, closes it with a footer and regenerates ``metadata.yaml`` from the file's
contents; :func:`read_bag` reads such a bag through a repaired temporary copy without
touching the original. From a shell::

    python -m vocaltract.bag info FOLDER      # topics, types, counts, complete or not
    python -m vocaltract.bag repair FOLDER    # make a killed recording whole, in place
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import io
import logging
import os
import shutil
import struct
import sys
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from vocaltract.errors import VocalTractError

LOGGER = logging.getLogger(__name__)

#: rosbag2 metadata format written (ROS 2 Jazzy writes version 9).
METADATA_VERSION = 9
METADATA_FILE = 'metadata.yaml'
#: ``custom_data`` key telling whether the recorder finished the bag.
STATE_KEY = 'vocaltract_recording'
STATE_RECORDING = 'in_progress'
STATE_FINISHED = 'finished'

MCAP_MAGIC = b'\x89MCAP0\r\n'
#: Separator between the definitions of a ``ros2msg`` schema.
SCHEMA_SEPARATOR = '=' * 80
#: Default chunk size [bytes] (uncompressed chunk content), as rosbag2's MCAP plugin.
DEFAULT_CHUNK_SIZE = 1024 * 1024
COMPRESSIONS = {
    'none': CompressionType.NONE,
    'lz4': CompressionType.LZ4,
    'zstd': CompressionType.ZSTD,
}
# An MCAP record starts with a 1-byte opcode and an 8-byte little-endian length.
_RECORD_PREFIX = struct.Struct('<BQ')
# Files that a bag folder may hold; an overwrite removes them and refuses anything else.
_BAG_SUFFIXES = ('.mcap', '.yaml', '.yaml.tmp')


class BagError(VocalTractError):
    """A bag cannot be created, written, repaired or read."""


# --------------------------------------------------------------------------------------------
# Writing


class _UnbufferedFile:
    """Binary output written straight to the OS, so a killed process loses nothing written.

    The MCAP writer emits a whole chunk in one ``write``; passing every ``write`` to
    ``os.write`` at once (no user-space buffer) makes each completed chunk reach the kernel
    before the next message is accepted, which is what lets a SIGKILLed recording be
    repaired up to its last complete chunk.

    Parameters
    ----------
    path : Path
        File to create; an existing file is truncated.
    """

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o644)
        self._offset = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view.nbytes:
            written = os.write(self._fd, view)  # raises OSError, e.g. ENOSPC
            view = view[written:]
            self._offset += written
        return len(data)

    def tell(self) -> int:
        return self._offset

    def flush(self) -> None:
        """Nothing is buffered here."""

    def close(self) -> None:
        if self._fd >= 0:
            fd, self._fd = self._fd, -1
            os.close(fd)


@dataclasses.dataclass
class TopicRecord:
    """One recorded topic of a bag.

    Attributes
    ----------
    topic : str
        Fully qualified topic name, e.g. ``/mesh_state``.
    msgtype : str
        ROS 2 type name, ``pkg/msg/Type``.
    offered_qos_profiles : list of dict
        QoS of the publishers seen, in rosbag2's version-9 form (see :func:`qos_dict`).
    type_description_hash : str
        ``RIHS01_...`` hash of the type, or empty when unknown.
    message_count : int
        Messages written [1].
    """

    topic: str
    msgtype: str
    offered_qos_profiles: list[dict[str, Any]]
    type_description_hash: str = ''
    message_count: int = 0


def qos_dict(*, history: str = 'keep_last', depth: int = 10, reliability: str = 'reliable',
             durability: str = 'volatile', liveliness: str = 'automatic',
             deadline_ns: int = 2**63 - 1, lifespan_ns: int = 2**63 - 1,
             liveliness_lease_duration_ns: int = 2**63 - 1,
             avoid_ros_namespace_conventions: bool = False) -> dict[str, Any]:
    """Build one entry of ``offered_qos_profiles`` in rosbag2's metadata version 9.

    Parameters
    ----------
    history, reliability, durability, liveliness : str
        Policy names in lower case, as rclpy's enum names (``keep_last``, ``best_effort``,
        ``transient_local``, ``automatic``, ...).
    depth : int
        History depth [messages].
    deadline_ns, lifespan_ns, liveliness_lease_duration_ns : int
        Durations [ns]; ``2**63 - 1`` means infinite (as rmw reports it).
    avoid_ros_namespace_conventions : bool
        The QoS flag of the same name.

    Returns
    -------
    dict
        ``{'history': ..., 'depth': ..., 'deadline': {'sec': ..., 'nsec': ...}, ...}``.
    """
    def duration(ns: int) -> dict[str, int]:
        return {'sec': int(ns // 1_000_000_000), 'nsec': int(ns % 1_000_000_000)}

    return {
        'history': history,
        'depth': int(depth),
        'reliability': reliability,
        'durability': durability,
        'deadline': duration(deadline_ns),
        'lifespan': duration(lifespan_ns),
        'liveliness': liveliness,
        'liveliness_lease_duration': duration(liveliness_lease_duration_ns),
        'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions),
    }


def metadata_dict(mcap_name: str, topics: Iterable[TopicRecord], start_ns: int,
                  end_ns: int, *, finished: bool) -> dict[str, Any]:
    """The content of a bag's ``metadata.yaml`` (rosbag2 format version 9).

    Parameters
    ----------
    mcap_name : str
        File name of the MCAP file, relative to the bag folder.
    topics : iterable of TopicRecord
        Recorded topics with their message counts.
    start_ns, end_ns : int
        Log times of the first and last message [ns since the epoch]; ignored without
        messages.
    finished : bool
        Whether the recorder closed the bag (stored under ``custom_data``).

    Returns
    -------
    dict
        ``{'rosbag2_bagfile_information': {...}}``, ready for ``yaml.safe_dump``.
    """
    topics = list(topics)
    count = sum(t.message_count for t in topics)
    start = int(start_ns) if count else 0
    duration = max(0, int(end_ns) - int(start_ns)) if count else 0
    return {'rosbag2_bagfile_information': {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.topic,
                    'type': t.msgtype,
                    'serialization_format': 'cdr',
                    'offered_qos_profiles': t.offered_qos_profiles,
                    'type_description_hash': t.type_description_hash,
                },
                'message_count': t.message_count,
            }
            for t in topics
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [mcap_name],
        'files': [{
            'path': mcap_name,
            'starting_time': {'nanoseconds_since_epoch': start},
            'duration': {'nanoseconds': duration},
            'message_count': count,
        }],
        'custom_data': {STATE_KEY: STATE_FINISHED if finished else STATE_RECORDING},
        'ros_distro': 'jazzy',
    }}


def write_metadata(folder: Path, metadata: Mapping[str, Any]) -> None:
    """Write ``metadata.yaml`` atomically (temporary file, then rename).

    Raises
    ------
    OSError
        When the file cannot be written (e.g. ENOSPC); the old file is then left in place.
    """
    target = Path(folder) / METADATA_FILE
    tmp = target.with_name(METADATA_FILE + '.tmp')
    try:
        with open(tmp, 'w', encoding='utf-8') as stream:
            yaml.safe_dump(dict(metadata), stream, sort_keys=False)
        os.replace(tmp, target)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise


class BagWriter:
    """Writes serialised ROS 2 messages to a new rosbag2-compatible MCAP bag.

    Messages go into chunks of ``chunk_size`` bytes; each completed chunk is handed to the
    OS at once, so a killed recording keeps every complete chunk (see :func:`repair_bag`).
    ``metadata.yaml`` is written when the bag opens (marked in progress) and again by
    :meth:`finish`.

    Parameters
    ----------
    path : str or Path
        Bag folder to create (parents are created too).
    chunk_size : int
        Target uncompressed chunk size [bytes], > 0.
    compression : {'none', 'lz4', 'zstd'}
        Chunk compression.
    overwrite : bool
        Replace an existing bag folder. Only a folder holding nothing but ``.mcap`` and
        ``.yaml`` files is replaced; anything else is refused even so.

    Raises
    ------
    BagError
        Invalid arguments, an existing folder without ``overwrite``, or a path that cannot
        be created or written.
    """

    def __init__(self, path: str | os.PathLike, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str = 'none', overwrite: bool = False) -> None:
        if int(chunk_size) <= 0:
            raise BagError(f'chunk_size must be > 0 bytes, got {chunk_size}')
        if compression not in COMPRESSIONS:
            raise BagError(f'compression must be one of {sorted(COMPRESSIONS)}, '
                           f'got {compression!r}')
        self.path = Path(path)
        self.mcap_path = self.path / f'{self.path.name}_0.mcap'
        self.topics: dict[int, TopicRecord] = {}
        self.start_ns = 0
        self.end_ns = 0
        self._finished = False
        self._failed = False
        self._schemas: dict[str, int] = {}
        self._prepare_folder(overwrite)
        try:
            self._file = _UnbufferedFile(self.mcap_path)
            self._writer = Writer(self._file, chunk_size=int(chunk_size),
                                  compression=COMPRESSIONS[compression])
            self._writer.start(profile='ros2', library='vocaltract.bag')
            self._write_metadata(finished=False)
        except (OSError, McapError) as err:
            raise BagError(f'cannot write bag {self.path}: {err}') from err

    def _prepare_folder(self, overwrite: bool) -> None:
        if self.path.exists() or self.path.is_symlink():
            if not overwrite:
                raise BagError(f'output folder {self.path} already exists; choose another '
                               'or allow overwriting it')
            if not self.path.is_dir():
                raise BagError(f'output {self.path} exists and is not a folder; '
                               'not overwriting it')
            entries = list(self.path.iterdir())
            foreign = [e.name for e in entries
                       if not (e.is_file() and e.name.endswith(_BAG_SUFFIXES))]
            if foreign:
                raise BagError(f'output folder {self.path} holds more than a bag '
                               f'({", ".join(sorted(foreign)[:5])}); not overwriting it')
            try:
                for entry in entries:
                    entry.unlink()
            except OSError as err:
                raise BagError(f'cannot clear output folder {self.path}: {err}') from err
        else:
            try:
                self.path.mkdir(parents=True)
            except OSError as err:
                raise BagError(f'cannot create output folder {self.path}: {err}') from err

    @property
    def finished(self) -> bool:
        """Whether :meth:`finish` has run."""
        return self._finished

    @property
    def message_count(self) -> int:
        """Messages written so far [1]."""
        return sum(t.message_count for t in self.topics.values())

    def add_topic(self, topic: str, msgtype: str, msgdef: str,
                  offered_qos_profiles: list[dict[str, Any]] | None = None,
                  type_description_hash: str = '') -> int:
        """Register a topic; returns the channel id to pass to :meth:`write`.

        Parameters
        ----------
        topic : str
            Fully qualified topic name.
        msgtype : str
            ``pkg/msg/Type``.
        msgdef : str
            Full ``ros2msg`` definition (with nested types).
        offered_qos_profiles : list of dict, optional
            Publishers' QoS (:func:`qos_dict`); stored in the channel and the metadata.
        type_description_hash : str
            ``RIHS01_...`` type hash, or empty.
        """
        self._check_open()
        qos = list(offered_qos_profiles or [])
        try:
            schema_id = self._schemas.get(msgtype)
            if schema_id is None:
                schema_id = self._writer.register_schema(msgtype, 'ros2msg',
                                                         msgdef.encode('utf-8'))
                self._schemas[msgtype] = schema_id
            channel_id = self._writer.register_channel(
                topic, 'cdr', schema_id,
                {'offered_qos_profiles': yaml.safe_dump(qos, sort_keys=False),
                 'topic_type_hash': type_description_hash})
        except (OSError, McapError) as err:
            self._failed = True
            raise BagError(f'cannot write to {self.mcap_path}: {err}') from err
        self.topics[channel_id] = TopicRecord(topic, msgtype, qos, type_description_hash)
        return channel_id

    def write(self, channel_id: int, log_time_ns: int, data: bytes) -> None:
        """Append one serialised message.

        Parameters
        ----------
        channel_id : int
            From :meth:`add_topic`.
        log_time_ns : int
            Receive time [ns since the epoch]; also stored as the publish time.
        data : bytes
            The CDR-serialised message.

        Raises
        ------
        BagError
            The bag is finished or the file cannot be written (e.g. the disk is full).
        """
        if self._finished or self._failed:
            self._check_open()
        record = self.topics[channel_id]
        try:
            self._writer.add_message(channel_id, log_time_ns, data, log_time_ns,
                                     record.message_count)
        except (OSError, McapError) as err:
            self._failed = True
            raise BagError(f'cannot write to {self.mcap_path}: {err}') from err
        record.message_count += 1
        if log_time_ns > self.end_ns:
            self.end_ns = log_time_ns
        if not self.start_ns or log_time_ns < self.start_ns:
            self.start_ns = log_time_ns

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS (shorter chunks, less at risk)."""
        self._check_open()
        try:
            self._writer.flush()
        except (OSError, McapError) as err:
            self._failed = True
            raise BagError(f'cannot write to {self.mcap_path}: {err}') from err

    def finish(self) -> None:
        """Write the last chunk, the MCAP summary and the final ``metadata.yaml``.

        Safe to call twice. After a write error it still writes what it can: the MCAP summary
        is attempted, then the metadata; what was written before the error stays readable
        through :func:`repair_bag`.

        Raises
        ------
        BagError
            When the file or the metadata cannot be completed (the first call only).
        """
        if self._finished:
            return
        self._finished = True
        errors = []
        try:
            self._writer.finish()
        except (OSError, McapError) as err:
            errors.append(f'cannot complete {self.mcap_path}: {err}')
        finally:
            self._file.close()
        if errors or self._failed:
            errors.append(f'bag {self.path} is incomplete; python -m vocaltract.bag repair '
                          f'{self.path} recovers its complete chunks')
        else:
            try:
                self._write_metadata(finished=True)
            except OSError as err:
                errors.append(f'cannot write {self.path / METADATA_FILE}: {err}')
        if errors:
            raise BagError('; '.join(errors))

    def _write_metadata(self, *, finished: bool) -> None:
        write_metadata(self.path, metadata_dict(self.mcap_path.name, self.topics.values(),
                                                self.start_ns, self.end_ns,
                                                finished=finished))

    def _check_open(self) -> None:
        if self._finished:
            raise BagError(f'bag {self.path} is already finished')
        if self._failed:
            raise BagError(f'bag {self.path} had a write error; no more messages accepted')

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.finish()


# --------------------------------------------------------------------------------------------
# Checking and repairing


@dataclasses.dataclass
class McapScan:
    """What a record-by-record scan of an MCAP file found.

    Attributes
    ----------
    path : Path
        The file.
    size : int
        File size [bytes].
    complete : bool
        The file ends with a valid footer and magic.
    valid_end : int
        Offset just past the last complete, valid record of the data section [bytes].
    has_header : bool
        The file's header record is complete.
    schemas : dict
        Schema id -> :class:`mcap.records.Schema`.
    channels : dict
        Channel id -> :class:`mcap.records.Channel`.
    counts : dict
        Channel id -> messages found [1].
    start_ns, end_ns : int
        Smallest and largest message log time [ns]; 0 without messages.
    problem : str
        Why the scan stopped early, empty when it reached the end of the data section.
    """

    path: Path
    size: int
    complete: bool
    valid_end: int = 0
    has_header: bool = False
    schemas: dict[int, Schema] = dataclasses.field(default_factory=dict)
    channels: dict[int, Channel] = dataclasses.field(default_factory=dict)
    counts: dict[int, int] = dataclasses.field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    problem: str = ''

    def _add(self, record: object) -> None:
        if isinstance(record, Message):
            self.counts[record.channel_id] = self.counts.get(record.channel_id, 0) + 1
            if not self.start_ns or record.log_time < self.start_ns:
                self.start_ns = record.log_time
            self.end_ns = max(self.end_ns, record.log_time)
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        elif isinstance(record, Schema):
            self.schemas[record.id] = record

    def topics(self) -> list[TopicRecord]:
        """The recorded topics, from the channels and schemas found."""
        topics = []
        for cid, channel in sorted(self.channels.items()):
            schema = self.schemas.get(channel.schema_id)
            qos = yaml.safe_load(channel.metadata.get('offered_qos_profiles', '') or '[]')
            topics.append(TopicRecord(channel.topic, schema.name if schema else '',
                                      qos if isinstance(qos, list) else [],
                                      channel.metadata.get('topic_type_hash', ''),
                                      self.counts.get(cid, 0)))
        return topics


def scan_mcap(path: str | os.PathLike) -> McapScan:
    """Scan an MCAP file record by record, checking every chunk's CRC.

    Works on files cut short by a killed writer: the scan stops at the first incomplete or
    corrupt record and reports where the valid data ends.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file.

    Returns
    -------
    McapScan

    Raises
    ------
    BagError
        The file cannot be read or does not start like an MCAP file.
    """
    path = Path(path)
    try:
        with open(path, 'rb') as stream:
            size = os.fstat(stream.fileno()).st_size
            if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                raise BagError(f'{path} is not an MCAP file (bad magic)')
            complete = False
            if size >= 2 * len(MCAP_MAGIC) + 9 + 20:
                stream.seek(size - len(MCAP_MAGIC) - 29)
                tail = stream.read()
                complete = (tail[-len(MCAP_MAGIC):] == MCAP_MAGIC
                            and tail[0] == Opcode.FOOTER)
            stream.seek(len(MCAP_MAGIC))
            scan = McapScan(path, size, complete, valid_end=len(MCAP_MAGIC))
            _scan_records(stream, scan)
    except OSError as err:
        raise BagError(f'cannot read {path}: {err}') from err
    return scan


def _scan_records(stream: io.BufferedReader, scan: McapScan) -> None:
    while True:
        prefix = stream.read(_RECORD_PREFIX.size)
        if not prefix:
            scan.problem = 'file ends without a data-end record'
            return
        if len(prefix) < _RECORD_PREFIX.size:
            scan.problem = 'file ends inside a record header'
            return
        opcode, length = _RECORD_PREFIX.unpack(prefix)
        if opcode in (Opcode.DATA_END, Opcode.FOOTER):
            return
        body = stream.read(length) if length <= scan.size else b''
        if len(body) < length:
            scan.problem = f'file ends inside a record (opcode {opcode:#04x})'
            return
        if opcode == Opcode.HEADER:
            scan.has_header = True
        elif opcode == Opcode.CHUNK:
            try:
                chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
                records = breakup_chunk(chunk, validate_crc=True)
            except Exception as err:  # any decoding failure marks the end of valid data
                scan.problem = f'corrupt chunk at offset {scan.valid_end}: {err}'
                return
            for record in records:
                scan._add(record)
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
            data = ReadDataStream(io.BytesIO(body))
            record = {Opcode.SCHEMA: lambda: Schema.read(data),
                      Opcode.CHANNEL: lambda: Channel.read(data),
                      Opcode.MESSAGE: lambda: Message.read(data, length)}[opcode]()
            scan._add(record)
        scan.valid_end += _RECORD_PREFIX.size + length


def read_metadata(folder: str | os.PathLike) -> dict[str, Any] | None:
    """The ``rosbag2_bagfile_information`` of a bag folder, or None if it has none."""
    path = Path(folder) / METADATA_FILE
    if not path.is_file():
        return None
    try:
        content = yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as err:
        raise BagError(f'cannot read {path}: {err}') from err
    if not isinstance(content, dict) or 'rosbag2_bagfile_information' not in content:
        raise BagError(f'{path} is not rosbag2 metadata')
    return content['rosbag2_bagfile_information']


def _mcap_file(folder: Path, info: Mapping[str, Any] | None) -> Path:
    if info and info.get('relative_file_paths'):
        return folder / Path(info['relative_file_paths'][0]).name
    files = sorted(folder.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(f'{folder}: expected one .mcap file, found {len(files)}')
    return files[0]


def bag_is_complete(folder: str | os.PathLike) -> bool:
    """Whether a bag folder was finished: metadata present, not "in progress", MCAP footer.

    Parameters
    ----------
    folder : str or Path
        Bag folder.
    """
    folder = Path(folder)
    info = read_metadata(folder)
    if info is None:
        return False
    custom = info.get('custom_data') or {}
    if custom.get(STATE_KEY) == STATE_RECORDING:
        return False
    mcap = _mcap_file(folder, info)
    try:
        with open(mcap, 'rb') as stream:
            stream.seek(0, os.SEEK_END)
            if stream.tell() < 2 * len(MCAP_MAGIC):
                return False
            stream.seek(-len(MCAP_MAGIC), os.SEEK_END)
            return stream.read() == MCAP_MAGIC
    except OSError as err:
        raise BagError(f'cannot read {mcap}: {err}') from err


def _closing_records(scan: McapScan) -> bytes:
    # No summary: readers then scan the data section (allowed by the MCAP specification).
    builder = RecordBuilder()
    if not scan.has_header:  # killed while writing the header: write a new one
        Header(profile='ros2', library='vocaltract.bag').write(builder)
    DataEnd(data_section_crc=0).write(builder)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
    return builder.end() + MCAP_MAGIC


def repair_bag(folder: str | os.PathLike, dest: str | os.PathLike | None = None) -> McapScan:
    """Make a killed recording readable: keep every complete chunk, close the file.

    The MCAP file is cut after its last complete, CRC-valid record and closed with a
    data-end record and a footer; ``metadata.yaml`` is regenerated from the file's channels
    and messages. A bag that is already complete is left as it is (unless ``dest`` asks for
    a copy). Do not run it on a bag that a recorder is still writing.

    Parameters
    ----------
    folder : str or Path
        Bag folder.
    dest : str or Path, optional
        Write the repaired bag to this new folder instead of changing ``folder``.

    Returns
    -------
    McapScan
        The scan of the original file (``valid_end``, ``problem``, counts).

    Raises
    ------
    BagError
        The folder holds no readable MCAP file, or the repaired bag cannot be written.
    """
    folder = Path(folder)
    mcap = _mcap_file(folder, read_metadata(folder))
    scan = scan_mcap(mcap)
    try:
        if dest is not None:
            out_folder = Path(dest)
            out_folder.mkdir(parents=True)
            target = out_folder / mcap.name
            with open(mcap, 'rb') as src, open(target, 'wb') as dst:
                if scan.complete:
                    shutil.copyfileobj(src, dst)
                else:
                    _copy_prefix(src, dst, scan.valid_end)
                    dst.write(_closing_records(scan))
        elif bag_is_complete(folder):
            return scan
        else:
            out_folder, target = folder, mcap
            if not scan.complete:
                with open(mcap, 'r+b') as stream:
                    stream.truncate(scan.valid_end)
                    stream.seek(scan.valid_end)
                    stream.write(_closing_records(scan))
        write_metadata(out_folder, metadata_dict(target.name, scan.topics(), scan.start_ns,
                                                 scan.end_ns, finished=True))
    except OSError as err:
        raise BagError(f'cannot repair {folder}: {err}') from err
    if scan.problem and not scan.complete:
        LOGGER.info('repaired %s: kept %d messages up to byte %d of %d (%s)', folder,
                    sum(scan.counts.values()), scan.valid_end, scan.size, scan.problem)
    return scan


def _copy_prefix(src: io.BufferedReader, dst: io.BufferedWriter, length: int) -> None:
    remaining = length
    while remaining:
        block = src.read(min(remaining, 1 << 20))
        if not block:
            break
        dst.write(block)
        remaining -= len(block)


# --------------------------------------------------------------------------------------------
# Reading into arrays


@dataclasses.dataclass
class TopicData:
    """The messages of one topic as arrays, one row per message in log-time order.

    Attributes
    ----------
    topic : str
        Fully qualified topic name.
    msgtype : str
        ``pkg/msg/Type``.
    t : ndarray, shape (n,)
        Message time [s]: ``header.stamp`` where the message has a header (simulation time
        for the simulator's topics), else the log (receive) time.
    log_time : ndarray of int64, shape (n,)
        Receive time [ns since the epoch].
    fields : dict of str -> ndarray
        Every field, nested ones flattened with dotted names (``header.stamp.sec``,
        ``mn.x``). Scalars give shape (n,); numeric and string arrays of equal length
        give shape (n, k) (e.g. MeshState ``x``: (n, rows * cols)), ragged ones an object
        array of 1-D arrays; sequences of messages (e.g. MarkerArray ``markers``) an object
        array holding the decoded message lists.
    """

    topic: str
    msgtype: str
    t: np.ndarray
    log_time: np.ndarray
    fields: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.log_time)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.fields[name]
        except KeyError:
            raise KeyError(f'{self.topic} ({self.msgtype}) has no field {name!r}; fields: '
                           f'{", ".join(self.fields)}') from None


@functools.lru_cache(maxsize=None)
def _field_names(msg_class: type) -> tuple[str, ...]:
    # rosbags messages are dataclasses; __msgtype__ is rosbags' type marker, not a field.
    return tuple(f.name for f in dataclasses.fields(msg_class) if not f.name.startswith('__'))


def _flatten(msg: object, prefix: str, out: dict[str, Any]) -> None:
    for name in _field_names(type(msg)):
        value = getattr(msg, name)
        if dataclasses.is_dataclass(value):
            _flatten(value, f'{prefix}{name}.', out)
        else:
            out[prefix + name] = value


def _column(values: list[Any]) -> np.ndarray:
    first = values[0] if values else None
    if isinstance(first, np.ndarray) or (isinstance(first, list) and first
                                         and isinstance(first[0], str)):
        if len({len(v) for v in values}) == 1:
            return np.array([np.asarray(v) for v in values])
        column = np.empty(len(values), dtype=object)
        column[:] = [np.asarray(v) for v in values]
        return column
    if isinstance(first, list):  # sequences of messages, or empty lists
        column = np.empty(len(values), dtype=object)
        column[:] = values
        return column
    return np.asarray(values)


def read_bag(path: str | os.PathLike, topics: Iterable[str] | None = None
             ) -> dict[str, TopicData]:
    """Read a recorded bag into numpy arrays, one :class:`TopicData` per topic.

    Messages are decoded with ``rosbags`` from the schemas stored in the bag (types without
    a stored schema fall back to rosbags' ROS 2 Jazzy types). A bag whose recording was
    killed is read through a repaired temporary copy (see :func:`repair_bag`); the original
    is not modified.

    Parameters
    ----------
    path : str or Path
        Bag folder (with ``metadata.yaml``), or its ``.mcap`` file.
    topics : iterable of str, optional
        Fully qualified topic names to read; all topics by default.

    Returns
    -------
    dict of str -> TopicData
        Keyed by topic name; topics without messages are omitted.

    Raises
    ------
    BagError
        The bag cannot be opened or decoded.
    """
    folder = Path(path)
    if folder.is_file():
        folder = folder.parent
    if not folder.is_dir():
        raise BagError(f'no bag folder at {folder}')
    wanted = None if topics is None else set(topics)
    if bag_is_complete(folder):
        return _read_folder(folder, wanted)
    with tempfile.TemporaryDirectory(prefix='vocaltract-bag-') as tmp:
        scan = repair_bag(folder, Path(tmp) / folder.name)
        LOGGER.warning('bag %s was not finished (%s); read %d messages from its complete '
                       'chunks', folder, scan.problem or 'metadata marked in progress',
                       sum(scan.counts.values()))
        return _read_folder(Path(tmp) / folder.name, wanted)


def _read_folder(folder: Path, wanted: set[str] | None) -> dict[str, TopicData]:
    rows: dict[str, list[dict[str, Any]]] = {}
    stamps: dict[str, list[int]] = {}
    types: dict[str, str] = {}
    try:
        with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            connections = [c for c in reader.connections
                           if wanted is None or c.topic in wanted]
            if not connections:
                return {}
            for connection, log_time, raw in reader.messages(connections=connections):
                flat: dict[str, Any] = {}
                _flatten(reader.deserialize(raw, connection.msgtype), '', flat)
                rows.setdefault(connection.topic, []).append(flat)
                stamps.setdefault(connection.topic, []).append(log_time)
                types[connection.topic] = connection.msgtype
    except Exception as err:  # rosbags raises several unrelated exception types
        if isinstance(err, BagError):
            raise
        raise BagError(f'cannot read bag {folder}: {err}') from err
    result = {}
    for topic, messages in rows.items():
        fields = {name: _column([m[name] for m in messages]) for name in messages[0]}
        log_time = np.asarray(stamps[topic], dtype=np.int64)
        if 'header.stamp.sec' in fields and 'header.stamp.nanosec' in fields:
            t = fields['header.stamp.sec'] + 1e-9 * fields['header.stamp.nanosec']
        else:
            t = 1e-9 * log_time
        result[topic] = TopicData(topic, types[topic], np.asarray(t, dtype=float), log_time,
                                  fields)
    return result


# --------------------------------------------------------------------------------------------
# Command line


def main(argv: list[str] | None = None) -> int:
    """``python -m vocaltract.bag {info,repair} FOLDER``; returns the exit code."""
    parser = argparse.ArgumentParser(prog='python -m vocaltract.bag', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', required=True)
    info = sub.add_parser('info', help='topics, types, message counts, completeness')
    info.add_argument('folder', type=Path)
    repair = sub.add_parser('repair', help='make a killed recording readable, in place')
    repair.add_argument('folder', type=Path)
    repair.add_argument('--dest', type=Path, help='write the repaired bag here instead')
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='%(message)s')
    try:
        if args.command == 'repair':
            scan = repair_bag(args.folder, args.dest)
            state = 'was complete' if scan.complete else f'repaired ({scan.problem})'
            print(f'{args.folder}: {state}; {sum(scan.counts.values())} messages')
            return 0
        complete = bag_is_complete(args.folder)
        scan = scan_mcap(_mcap_file(args.folder, read_metadata(args.folder)))
        print(f'{args.folder}: {"complete" if complete else "NOT finished"}, '
              f'{sum(scan.counts.values())} messages')
        for topic in scan.topics():
            print(f'  {topic.topic:30s} {topic.msgtype:40s} {topic.message_count:8d}')
        return 0
    except BagError as err:
        print(f'error: {err}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
