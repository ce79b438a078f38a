"""rosbag2-compatible MCAP bags: write, read, record and play.

ROS-free (importable without rclpy; decoding message objects needs it):

- :class:`BagWriter` (``writer``) writes a bag directory: ``metadata.yaml`` and
  ``<name>_0.mcap`` with ``ros2msg`` schemas, CDR messages, offered QoS.
- :class:`BagReader` (``reader``) reads a bag directory or a lone ``.mcap``.
- ``schema``, ``qos``, ``metadata``: the rosbag2 conventions themselves.

With rclpy: :func:`record` / :class:`Recorder` (``recorder``) and
:func:`play` / :class:`Player` (``player``), imported on first use.
"""
from __future__ import annotations

from typing import Any

from .errors import BagError, MessageTypeError, SchemaError
from .metadata import BagMetadata, FileMetadata, TopicMetadata
from .qos import QosProfileRecord
from .reader import BagMessage, BagReader, DecodedMessage
from .writer import BagWriter

_LAZY = {
    "Recorder": "recorder", "record": "recorder",
    "Player": "player", "PlaybackStats": "player", "play": "player",
}

__all__ = [
    "BagError", "BagMessage", "BagMetadata", "BagReader", "BagWriter", "DecodedMessage",
    "FileMetadata", "MessageTypeError", "PlaybackStats", "Player", "QosProfileRecord",
    "Recorder", "SchemaError", "TopicMetadata", "play", "record",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib
        module = importlib.import_module(f".{_LAZY[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
