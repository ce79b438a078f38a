"""``metadata.yaml`` of a rosbag2 bag directory (no rclpy needed).

The file has one top-level key, ``rosbag2_bagfile_information``, holding
(version 9, as ROS 2 Jazzy writes it)::

    version: 9
    storage_identifier: mcap
    duration: {nanoseconds: N}
    starting_time: {nanoseconds_since_epoch: N}
    message_count: N
    topics_with_message_count:
      - topic_metadata:
          name: /map
          type: nav_msgs/msg/OccupancyGrid
          serialization_format: cdr
          offered_qos_profiles: [ ...QoS mappings, see brm_ros.bag.qos... ]
          type_description_hash: RIHS01_...
        message_count: N
    compression_format: ""
    compression_mode: ""
    relative_file_paths: [name_0.mcap]
    files:
      - path: name_0.mcap
        starting_time: {nanoseconds_since_epoch: N}
        duration: {nanoseconds: N}
        message_count: N
    custom_data: ~
    ros_distro: jazzy

Versions 4 to 8 stored ``offered_qos_profiles`` as a YAML *string* with enum
integers; version 7 added ``type_description_hash`` and version 8
``ros_distro``.  :func:`parse_metadata` reads versions 1 to 9 (and later ones,
with the fields it knows).
"""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from .errors import BagError
from .qos import QosProfileRecord, parse_qos_profiles

_LOG = logging.getLogger(__name__)

#: The metadata version this package writes (ROS 2 Jazzy's).
METADATA_VERSION = 9
#: The newest version whose layout this package knows.
NEWEST_KNOWN_VERSION = 9
METADATA_FILENAME = "metadata.yaml"
TOP_LEVEL_KEY = "rosbag2_bagfile_information"


@dataclass
class TopicMetadata:
    """One recorded topic.

    Attributes
    ----------
    name : str
        Fully qualified topic name.
    type : str
        Message type, ``pkg/msg/Type``.
    serialization_format : str
        ``"cdr"``.
    offered_qos_profiles : list of QosProfileRecord
        What the recorded publishers offered.
    type_description_hash : str
        ``RIHS01_...`` or ``""`` when unknown.
    message_count : int
        Messages recorded on the topic.
    """

    name: str
    type: str
    serialization_format: str = "cdr"
    offered_qos_profiles: list[QosProfileRecord] = field(default_factory=list)
    type_description_hash: str = ""
    message_count: int = 0


@dataclass
class FileMetadata:
    """One storage file of the bag (path relative to the bag directory)."""

    path: str
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0


@dataclass
class BagMetadata:
    """Contents of ``metadata.yaml``."""

    version: int = METADATA_VERSION
    storage_identifier: str = "mcap"
    duration_ns: int = 0
    starting_time_ns: int = 0
    message_count: int = 0
    topics: list[TopicMetadata] = field(default_factory=list)
    compression_format: str = ""
    compression_mode: str = ""
    relative_file_paths: list[str] = field(default_factory=list)
    files: list[FileMetadata] = field(default_factory=list)
    custom_data: dict[str, str] = field(default_factory=dict)
    ros_distro: str = field(default_factory=lambda: os.environ.get("ROS_DISTRO", ""))

    def to_yaml_mapping(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping, in rosbag2's key order."""
        return {
            "version": self.version,
            "storage_identifier": self.storage_identifier,
            "duration": {"nanoseconds": self.duration_ns},
            "starting_time": {"nanoseconds_since_epoch": self.starting_time_ns},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": topic.name,
                        "type": topic.type,
                        "serialization_format": topic.serialization_format,
                        "offered_qos_profiles": [p.to_yaml_mapping() for p in topic.offered_qos_profiles],
                        "type_description_hash": topic.type_description_hash,
                    },
                    "message_count": topic.message_count,
                }
                for topic in self.topics
            ],
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": list(self.relative_file_paths),
            "files": [
                {
                    "path": f.path,
                    "starting_time": {"nanoseconds_since_epoch": f.starting_time_ns},
                    "duration": {"nanoseconds": f.duration_ns},
                    "message_count": f.message_count,
                }
                for f in self.files
            ],
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": self.ros_distro,
        }

    def dump(self, top_level: bool = True) -> str:
        """YAML text; with ``top_level`` under ``rosbag2_bagfile_information``
        (``metadata.yaml``), without it as rosbag2 embeds it in the MCAP file."""
        mapping = self.to_yaml_mapping()
        document = {TOP_LEVEL_KEY: mapping} if top_level else mapping
        return yaml.safe_dump(document, sort_keys=False, default_flow_style=False, allow_unicode=True)

    def topic(self, name: str) -> TopicMetadata | None:
        """The topic called ``name``, or None."""
        return next((t for t in self.topics if t.name == name), None)


def _int(mapping: Mapping[str, Any], key: str, where: str, default: int | None = None) -> int:
    value = mapping.get(key, default)
    if value is None:
        raise BagError(f"{where}: missing '{key}'")
    try:
        return int(value)
    except (TypeError, ValueError) as exc:
        raise BagError(f"{where}: '{key}' is not an integer: {value!r}") from exc


def _nested_int(mapping: Mapping[str, Any], key: str, inner: str, where: str) -> int:
    value = mapping.get(key)
    if isinstance(value, Mapping):
        return _int(value, inner, f"{where}.{key}", default=0)
    if value is None:
        return 0
    raise BagError(f"{where}: '{key}' must be a mapping with '{inner}', got {value!r}")


def parse_metadata(document: Any, source: str = "metadata") -> BagMetadata:
    """Build a :class:`BagMetadata` from a parsed ``metadata.yaml`` document.

    Accepts the document with or without the ``rosbag2_bagfile_information``
    key.

    Raises
    ------
    BagError
        If required fields are missing or malformed.
    """
    if isinstance(document, Mapping) and TOP_LEVEL_KEY in document:
        document = document[TOP_LEVEL_KEY]
    if not isinstance(document, Mapping):
        raise BagError(f"{source}: expected a mapping under '{TOP_LEVEL_KEY}'")
    version = _int(document, "version", source)
    if version > NEWEST_KNOWN_VERSION:
        _LOG.warning("%s: metadata version %d is newer than %d; reading the fields known here",
                     source, version, NEWEST_KNOWN_VERSION)
    topics = []
    entries = document.get("topics_with_message_count") or []
    if not isinstance(entries, list):
        raise BagError(f"{source}: 'topics_with_message_count' must be a sequence")
    for index, entry in enumerate(entries):
        where = f"{source}: topics_with_message_count[{index}]"
        if not isinstance(entry, Mapping) or not isinstance(entry.get("topic_metadata"), Mapping):
            raise BagError(f"{where}: expected a mapping with 'topic_metadata'")
        meta = entry["topic_metadata"]
        for key in ("name", "type"):
            if not isinstance(meta.get(key), str):
                raise BagError(f"{where}: topic_metadata.{key} is missing or not a string")
        try:
            profiles = parse_qos_profiles(meta.get("offered_qos_profiles"))
        except BagError as exc:
            raise BagError(f"{where} ({meta['name']}): {exc}") from exc
        topics.append(TopicMetadata(
            name=meta["name"],
            type=meta["type"],
            serialization_format=str(meta.get("serialization_format", "cdr")),
            offered_qos_profiles=profiles,
            type_description_hash=str(meta.get("type_description_hash") or ""),
            message_count=_int(entry, "message_count", where, default=0),
        ))
    paths = document.get("relative_file_paths") or []
    if not isinstance(paths, list) or not all(isinstance(p, str) for p in paths):
        raise BagError(f"{source}: 'relative_file_paths' must be a sequence of strings")
    files = []
    for index, entry in enumerate(document.get("files") or []):
        where = f"{source}: files[{index}]"
        if not isinstance(entry, Mapping) or not isinstance(entry.get("path"), str):
            raise BagError(f"{where}: expected a mapping with a 'path' string")
        files.append(FileMetadata(
            path=entry["path"],
            starting_time_ns=_nested_int(entry, "starting_time", "nanoseconds_since_epoch", where),
            duration_ns=_nested_int(entry, "duration", "nanoseconds", where),
            message_count=_int(entry, "message_count", where, default=0),
        ))
    custom = document.get("custom_data") or {}
    if not isinstance(custom, Mapping):
        raise BagError(f"{source}: 'custom_data' must be a mapping")
    return BagMetadata(
        version=version,
        storage_identifier=str(document.get("storage_identifier", "")),
        duration_ns=_nested_int(document, "duration", "nanoseconds", source),
        starting_time_ns=_nested_int(document, "starting_time", "nanoseconds_since_epoch", source),
        message_count=_int(document, "message_count", source, default=0),
        topics=topics,
        compression_format=str(document.get("compression_format") or ""),
        compression_mode=str(document.get("compression_mode") or ""),
        relative_file_paths=list(paths),
        files=files,
        custom_data={str(k): str(v) for k, v in custom.items()},
        ros_distro=str(document.get("ros_distro") or ""),
    )


def load_metadata_text(text: str, source: str = "metadata") -> BagMetadata:
    """Parse ``metadata.yaml`` text (see :func:`parse_metadata`)."""
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise BagError(f"{source} is not valid YAML: {exc}") from exc
    return parse_metadata(document, source)


def read_metadata_file(path: str | os.PathLike) -> BagMetadata:
    """Read and parse a ``metadata.yaml`` file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise BagError(f"cannot read {path}: {exc}") from exc
    return load_metadata_text(text, str(path))


def write_metadata_file(directory: str | os.PathLike, metadata: BagMetadata) -> Path:
    """Write ``<directory>/metadata.yaml`` (atomically: temp file, then rename)."""
    target = Path(directory) / METADATA_FILENAME
    temporary = target.with_name(f".{METADATA_FILENAME}.tmp")
    temporary.write_text(metadata.dump(), encoding="utf-8")
    os.replace(temporary, target)
    return target
