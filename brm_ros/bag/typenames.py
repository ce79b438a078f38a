"""ROS 2 interface type names (``pkg/msg/Type``) and their Python message classes.

Bags name a message type either ``pkg/msg/Type`` (rosbag2 since Iron, and the ROS
graph) or ``pkg/Type`` (older rosbag2 and ``.msg`` field types).  Everything in
this package normalises to the three-part form.
"""
from __future__ import annotations

import importlib
import re
from dataclasses import dataclass
from typing import Any

from .errors import MessageTypeError

_IDENTIFIER = r"[A-Za-z][A-Za-z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_IDENTIFIER})/(?:({_IDENTIFIER})/)?({_IDENTIFIER})$")


@dataclass(frozen=True)
class TypeName:
    """A parsed interface type name.

    Attributes
    ----------
    package : str
        Package name, e.g. ``"nav_msgs"``.
    interface : str
        Interface kind folder: ``"msg"`` for messages (``"srv"`` for service events).
    name : str
        Type name, e.g. ``"OccupancyGrid"``.
    """

    package: str
    interface: str
    name: str

    def __str__(self) -> str:
        return f"{self.package}/{self.interface}/{self.name}"

    @property
    def short(self) -> str:
        """The two-part ``pkg/Type`` form used inside ``.msg`` files."""
        return f"{self.package}/{self.name}"


def parse_type_name(text: str) -> TypeName:
    """Parse ``pkg/msg/Type`` or ``pkg/Type`` (which means ``pkg/msg/Type``).

    Raises
    ------
    MessageTypeError
        If ``text`` is not a type name of either form.
    """
    if not isinstance(text, str):
        raise MessageTypeError(f"a message type name must be a string, not {type(text).__name__}")
    match = _TYPE_NAME.match(text.strip())
    if match is None:
        raise MessageTypeError(
            f"{text!r} is not a ROS 2 message type name (expected 'pkg/msg/Type' or 'pkg/Type')")
    package, interface, name = match.groups()
    return TypeName(package, interface or "msg", name)


def normalize_type_name(text: str) -> str:
    """Return ``text`` in the ``pkg/msg/Type`` form."""
    return str(parse_type_name(text))


def is_message_class(obj: Any) -> bool:
    """Whether ``obj`` is a rosidl-generated Python message class."""
    return isinstance(obj, type) and callable(getattr(obj, "get_fields_and_field_types", None))


def type_name_of(msg_or_class: Any) -> str:
    """The ``pkg/msg/Type`` name of a message instance or class.

    Raises
    ------
    MessageTypeError
        If the object is not a rosidl-generated message (class).
    """
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    parts = cls.__module__.split(".")
    if not is_message_class(cls) or len(parts) < 2:
        raise MessageTypeError(f"{cls.__module__}.{cls.__qualname__} is not a ROS message type")
    return f"{parts[0]}/{parts[1]}/{cls.__name__}"


def import_message_class(type_name: str) -> type:
    """Import the Python class of a message type.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` or ``pkg/Type``.

    Raises
    ------
    MessageTypeError
        If the name is malformed or the package/type is not installed.
    """
    parsed = parse_type_name(type_name)
    module_name = f"{parsed.package}.{parsed.interface}"
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise MessageTypeError(
            f"message type {parsed} is not installed (cannot import {module_name}: {exc})") from exc
    cls = getattr(module, parsed.name, None)
    if not is_message_class(cls):
        raise MessageTypeError(f"message type {parsed} is not installed ({module_name} has no {parsed.name})")
    return cls
