"""Read rosbag2 MCAP bags: a bag directory (with or without ``metadata.yaml``)
or a lone ``.mcap`` file.

The MCAP files themselves are the authority on what was recorded (topics,
counts, times); ``metadata.yaml``, when present, names the files and supplies
the offered QoS profiles (else they come from the MCAP channel metadata).

A file whose summary or footer is missing (a recorder that was killed, a copy
cut short) is read linearly from the start, with the MCAP library's stream
reader: every message up to the damage is listed and yielded, and iterating
then raises :class:`BagError` saying where and why the file ends early.

Decoding uses the installed Python message classes and rclpy's CDR
deserialisation.  A topic whose type is not installed is skipped, with one
warning (``logging``) per topic.
"""
from __future__ import annotations

import heapq
import io
import logging
import os
import re
from pathlib import Path
from typing import Any, Iterable, Iterator, NamedTuple

from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader

from . import codec
from .errors import BagError, MessageTypeError
from .metadata import METADATA_FILENAME, BagMetadata, TopicMetadata, load_metadata_text, read_metadata_file
from .qos import parse_qos_profiles
from .schema import type_description_hash
from .typenames import import_message_class, normalize_type_name

_LOG = logging.getLogger(__name__)
_MAGIC = b"\x89MCAP0\r\n"
_RECORD_SIZE_LIMIT = 1 << 31


class BagMessage(NamedTuple):
    """One serialised message: topic, type (``pkg/msg/Type``), log time, CDR bytes."""

    topic: str
    type: str
    stamp_ns: int
    data: bytes


class DecodedMessage(NamedTuple):
    """One decoded message: topic, type, log time, message object."""

    topic: str
    type: str
    stamp_ns: int
    message: Any


def _schema_type(schema: Schema | None) -> str:
    if schema is None or not schema.name:
        return ""
    try:
        return normalize_type_name(schema.name)
    except MessageTypeError:
        return schema.name


class _McapFile:
    """Index of one MCAP file: schemas, channels, counts, times, damage."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.counts: dict[int, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.metadata_records: list[Metadata] = []
        self.problem: str | None = None
        self.indexed = False
        self._check_magic()
        if not self._load_summary():
            self._scan()

    # -- opening ---------------------------------------------------------
    def _open(self) -> io.BufferedReader:
        try:
            return open(self.path, "rb")
        except OSError as exc:
            raise BagError(f"cannot open {self.path}: {exc}") from exc

    def _check_magic(self) -> None:
        with self._open() as stream:
            magic = stream.read(len(_MAGIC))
        if magic != _MAGIC:
            kind = "it is empty" if not magic else "it does not start with the MCAP magic bytes"
            raise BagError(f"{self.path} is not an MCAP file ({kind})")

    def _load_summary(self) -> bool:
        """Use the summary section; False when it is missing or unusable."""
        try:
            with self._open() as stream:
                reader = SeekingReader(stream, validate_crcs=True, record_size_limit=_RECORD_SIZE_LIMIT)
                summary = reader.get_summary()
                if summary is None or summary.statistics is None:
                    return False
                metadata_records = list(reader.iter_metadata())
        except BagError:
            raise
        except Exception as exc:  # footer missing or garbled: fall back to a linear scan
            _LOG.debug("%s: no usable summary (%s); scanning linearly", self.path, exc)
            return False
        stats: Statistics = summary.statistics
        self.schemas = dict(summary.schemas)
        self.channels = dict(summary.channels)
        self.counts = {cid: n for cid, n in stats.channel_message_counts.items() if n}
        if stats.message_count:
            self.start_ns, self.end_ns = stats.message_start_time, stats.message_end_time
        self.metadata_records = metadata_records
        self.indexed = bool(summary.chunk_indexes)
        return True

    def _records(self, stream: io.BufferedReader) -> Iterator[Any]:
        """Records in file order; a damaged tail raises BagError after the good ones."""
        reader = StreamReader(stream, validate_crcs=True, record_size_limit=_RECORD_SIZE_LIMIT)
        try:
            for record in reader.records:
                yield record
        except Exception as exc:  # McapError, CRC ValueError, EOF, decompressor errors...
            raise BagError(self._damage_text(stream, exc)) from exc

    def _damage_text(self, stream: io.BufferedReader, exc: BaseException) -> str:
        try:
            offset = stream.tell()
        except (OSError, ValueError):
            offset = -1
        size = self.path.stat().st_size if self.path.exists() else 0
        reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        return (f"{self.path} is truncated or corrupt: reading stopped near byte {offset} of {size} "
                f"({reason}); messages before that point were read")

    def _scan(self) -> None:
        with self._open() as stream:
            try:
                for record in self._records(stream):
                    if isinstance(record, Schema):
                        self.schemas[record.id] = record
                    elif isinstance(record, Channel):
                        self.channels[record.id] = record
                    elif isinstance(record, Message):
                        if record.channel_id not in self.channels:
                            raise BagError(f"{self.path} is corrupt: a message refers to unknown "
                                           f"channel {record.channel_id}")
                        self.counts[record.channel_id] = self.counts.get(record.channel_id, 0) + 1
                        t = record.log_time
                        self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
                        self.end_ns = t if self.end_ns is None else max(self.end_ns, t)
                    elif isinstance(record, Metadata):
                        self.metadata_records.append(record)
            except BagError as exc:
                self.problem = str(exc)
                _LOG.warning("%s", exc)

    # -- messages --------------------------------------------------------
    def iter_messages(self, topics: set[str] | None) -> Iterator[tuple[Schema | None, Channel, Message]]:
        """Messages of the selected topics; log-time order when indexed, else file order."""
        if self.indexed and self.problem is None:
            yield from self._iter_indexed(topics)
        else:
            yield from self._iter_linear(topics)

    def _iter_indexed(self, topics: set[str] | None) -> Iterator[tuple[Schema | None, Channel, Message]]:
        with self._open() as stream:
            reader = SeekingReader(stream, validate_crcs=True, record_size_limit=_RECORD_SIZE_LIMIT)
            try:
                yield from reader.iter_messages(topics=None if topics is None else list(topics),
                                                log_time_order=True)
            except Exception as exc:  # a damaged chunk inside an indexed file
                raise BagError(self._damage_text(stream, exc)) from exc

    def _iter_linear(self, topics: set[str] | None) -> Iterator[tuple[Schema | None, Channel, Message]]:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        with self._open() as stream:
            for record in self._records(stream):
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        raise BagError(f"{self.path} is corrupt: a message refers to unknown "
                                       f"channel {record.channel_id}")
                    if topics is not None and channel.topic not in topics:
                        continue
                    yield schemas.get(channel.schema_id), channel, record


def _natural_key(path: Path) -> list:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]


class BagReader:
    """Read a rosbag2 MCAP bag.

    Parameters
    ----------
    path : path-like
        A bag directory (with ``metadata.yaml``, or just ``.mcap`` files) or a
        single ``.mcap`` file.

    Raises
    ------
    BagError
        If the path does not exist, is not a bag, or a file is not MCAP.  A
        truncated file does not raise here: see :attr:`problems`.

    Examples
    --------
    >>> bag = BagReader("run1")                                 # doctest: +SKIP
    >>> for topic, type_name, stamp_ns, data in bag:           # doctest: +SKIP
    ...     ...
    >>> for item in bag.read_messages(["/map"]):               # doctest: +SKIP
    ...     grid = item.message
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.metadata: BagMetadata | None = None
        if not self.path.exists():
            raise BagError(f"no bag at {self.path}: no such file or directory")
        if self.path.is_dir():
            file_paths = self._files_of_directory()
        else:
            file_paths = [self.path]
        self._files = [_McapFile(p) for p in file_paths]
        self._topics = self._collect_topics()
        self._classes: dict[str, type | None] = {}
        self._warned: set[str] = set()

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()

    def close(self) -> None:
        """Nothing to release (files are opened per pass); for symmetry."""

    # -- locating files ----------------------------------------------------
    def _files_of_directory(self) -> list[Path]:
        metadata_path = self.path / METADATA_FILENAME
        if metadata_path.is_file():
            self.metadata = read_metadata_file(metadata_path)
            storage = self.metadata.storage_identifier
            if storage and storage != "mcap":
                raise BagError(f"{self.path} uses storage '{storage}'; only 'mcap' bags can be read "
                               f"(convert with 'ros2 bag convert')")
            if self.metadata.compression_mode:
                raise BagError(f"{self.path} is compressed with rosbag2 {self.metadata.compression_mode} "
                               f"compression ({self.metadata.compression_format}), which is not supported")
            paths = []
            for relative in self.metadata.relative_file_paths:
                for candidate in (self.path / relative, self.path / Path(relative).name):
                    if candidate.is_file():
                        paths.append(candidate)
                        break
                else:
                    raise BagError(f"{metadata_path} lists {relative}, which is missing")
            if paths:
                return paths
        paths = sorted(self.path.glob("*.mcap"), key=_natural_key)
        if not paths:
            if any(self.path.glob("*.db3")):
                raise BagError(f"{self.path} is a sqlite3 bag; only MCAP bags can be read "
                               f"(convert with 'ros2 bag convert')")
            raise BagError(f"{self.path} is not a bag: no {METADATA_FILENAME} and no .mcap file in it")
        return paths

    def _embedded_metadata(self) -> BagMetadata | None:
        for mcap_file in self._files:
            for record in mcap_file.metadata_records:
                text = record.metadata.get("serialized_metadata") if record.name == "rosbag2" else None
                if text:
                    try:
                        return load_metadata_text(text, f"{mcap_file.path} (rosbag2 metadata record)")
                    except BagError as exc:
                        _LOG.warning("%s", exc)
        return None

    def _collect_topics(self) -> dict[str, TopicMetadata]:
        described = self.metadata or self._embedded_metadata()
        topics: dict[str, TopicMetadata] = {}
        for mcap_file in self._files:
            for channel_id, channel in sorted(mcap_file.channels.items()):
                count = mcap_file.counts.get(channel_id, 0)
                existing = topics.get(channel.topic)
                if existing is not None:
                    existing.message_count += count
                    continue
                schema = mcap_file.schemas.get(channel.schema_id)
                topic = TopicMetadata(
                    name=channel.topic,
                    type=_schema_type(schema),
                    serialization_format=channel.message_encoding,
                    type_description_hash=channel.metadata.get("topic_type_hash", ""),
                    message_count=count,
                )
                known = described.topic(channel.topic) if described else None
                if known is not None and known.offered_qos_profiles:
                    topic.offered_qos_profiles = list(known.offered_qos_profiles)
                else:
                    try:
                        topic.offered_qos_profiles = parse_qos_profiles(
                            channel.metadata.get("offered_qos_profiles"))
                    except BagError as exc:
                        _LOG.warning("%s, topic %s: ignoring its offered_qos_profiles: %s",
                                     mcap_file.path, channel.topic, exc)
                if not topic.type_description_hash and known is not None:
                    topic.type_description_hash = known.type_description_hash
                topics[channel.topic] = topic
        return topics

    # -- description -------------------------------------------------------
    @property
    def files(self) -> list[Path]:
        """The MCAP files, in order."""
        return [f.path for f in self._files]

    @property
    def topics(self) -> list[TopicMetadata]:
        """Recorded topics (name, type, counts, offered QoS), sorted by name."""
        return [self._topics[name] for name in sorted(self._topics)]

    def topic(self, name: str) -> TopicMetadata:
        """The topic called ``name``; BagError if the bag has none."""
        try:
            return self._topics[name]
        except KeyError:
            raise BagError(f"bag {self.path} has no topic {name!r} "
                           f"(it has: {', '.join(sorted(self._topics)) or 'none'})") from None

    @property
    def message_count(self) -> int:
        """Messages readable in the bag."""
        return sum(sum(f.counts.values()) for f in self._files)

    @property
    def start_time_ns(self) -> int:
        """Log time of the first message (0 for an empty bag)."""
        starts = [f.start_ns for f in self._files if f.start_ns is not None]
        return min(starts) if starts else 0

    @property
    def end_time_ns(self) -> int:
        """Log time of the last message (0 for an empty bag)."""
        ends = [f.end_ns for f in self._files if f.end_ns is not None]
        return max(ends) if ends else 0

    @property
    def duration_ns(self) -> int:
        """``end_time_ns - start_time_ns``."""
        return self.end_time_ns - self.start_time_ns

    @property
    def problems(self) -> list[str]:
        """Why files were found truncated or corrupt (empty for a sound bag)."""
        return [f.problem for f in self._files if f.problem]

    @property
    def ros_distro(self) -> str:
        """ROS distribution recorded in the metadata, or ``""``."""
        described = self.metadata or self._embedded_metadata()
        return described.ros_distro if described else ""

    @property
    def size_bytes(self) -> int:
        """Total size of the MCAP files."""
        return sum(f.path.stat().st_size for f in self._files)

    # -- iteration -----------------------------------------------------------
    def _selection(self, topics: Iterable[str] | None) -> set[str] | None:
        if topics is None:
            return None
        if isinstance(topics, str):
            topics = [topics]
        return set(topics)

    def read_serialized(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Serialised messages in log-time order.

        Parameters
        ----------
        topics : iterable of str, optional
            Only these topics (default: all).

        Raises
        ------
        BagError
            After the last readable message of a truncated or corrupt file.
        """
        selection = self._selection(topics)
        streams = [self._file_messages(f, selection) for f in self._files]
        if len(streams) == 1:
            yield from streams[0]
        else:
            yield from heapq.merge(*streams, key=lambda m: m.stamp_ns)

    def _file_messages(self, mcap_file: _McapFile, selection: set[str] | None) -> Iterator[BagMessage]:
        for schema, channel, message in mcap_file.iter_messages(selection):
            topic = self._topics.get(channel.topic)
            type_name = topic.type if topic is not None else _schema_type(schema)
            yield BagMessage(channel.topic, type_name, message.log_time, message.data)

    __iter__ = read_serialized

    def message_class(self, topic: str) -> type | None:
        """The installed Python class for a topic's type, or None (warned once)."""
        if topic in self._classes:
            return self._classes[topic]
        info = self._topics.get(topic)
        cls = None
        reason = ""
        if info is None or not info.type:
            reason = "it has no schema naming its type"
        elif info.serialization_format != "cdr":
            reason = f"its serialization format is {info.serialization_format!r}, not 'cdr'"
        else:
            try:
                cls = import_message_class(info.type)
            except MessageTypeError as exc:
                reason = str(exc)
        if cls is None and topic not in self._warned:
            self._warned.add(topic)
            count = info.message_count if info else 0
            _LOG.warning("skipping topic %s (%d messages): %s", topic, count, reason)
        if cls is not None:
            self._check_type_hash(info, cls)
        self._classes[topic] = cls
        return cls

    def _check_type_hash(self, info: TopicMetadata, cls: type) -> None:
        if not info.type_description_hash:
            return
        installed = type_description_hash(info.type)
        if installed and installed != info.type_description_hash:
            _LOG.warning("topic %s: the installed %s differs from the recorded one (type hash %s, "
                         "recorded %s); decoding may fail", info.name, info.type, installed,
                         info.type_description_hash)

    def read_messages(self, topics: Iterable[str] | None = None) -> Iterator[DecodedMessage]:
        """Decoded messages in log-time order; topics of uninstalled types are skipped.

        Raises
        ------
        BagError
            After the last readable message of a damaged file, or if a message's
            bytes do not decode as its type.
        """
        for item in self.read_serialized(topics):
            cls = self.message_class(item.topic)
            if cls is None:
                continue
            try:
                message = codec.deserialize(item.data, cls)
            except BagError as exc:
                raise BagError(f"{self.path}: message on {item.topic} at {item.stamp_ns} ns: {exc}") from exc
            yield DecodedMessage(item.topic, item.type, item.stamp_ns, message)


__all__ = ["BagMessage", "BagReader", "DecodedMessage"]
