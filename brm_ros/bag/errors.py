"""Exceptions raised by the bag library."""
from __future__ import annotations


class BagError(Exception):
    """A bag cannot be written or read: bad path, bad content, or damaged file."""


class SchemaError(BagError):
    """A message definition cannot be found or understood."""


class MessageTypeError(BagError):
    """A ROS message type name is malformed or its Python class cannot be imported."""
