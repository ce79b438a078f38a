"""CDR (de)serialisation of ROS messages through rclpy's type support.

rclpy is imported on first use, so that the ROS-free parts of the bag package
(writing pre-serialised bytes, listing a bag) work without it.
"""
from __future__ import annotations

from typing import Any

from .errors import BagError


def _serialization() -> Any:
    try:
        from rclpy import serialization
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise BagError(f"(de)serialising ROS messages needs rclpy, which cannot be imported: {exc}") from exc
    return serialization


def serialize(message: Any) -> bytes:
    """CDR bytes of a ROS message (as a publisher would send them).

    Raises
    ------
    BagError
        If the object cannot be serialised (not a message, or a field out of range).
    """
    try:
        return _serialization().serialize_message(message)
    except BagError:
        raise
    except Exception as exc:  # rclpy raises TypeError/ValueError/RuntimeError variously
        raise BagError(f"cannot serialise {type(message).__qualname__}: {exc}") from exc


def deserialize(data: bytes, message_class: type) -> Any:
    """The message of type ``message_class`` that the CDR ``data`` encodes.

    Raises
    ------
    BagError
        If the bytes are not a valid encoding of that type.
    """
    try:
        return _serialization().deserialize_message(bytes(data), message_class)
    except BagError:
        raise
    except Exception as exc:
        raise BagError(f"cannot deserialise {len(data)} bytes as {message_class.__qualname__}: {exc}") from exc
