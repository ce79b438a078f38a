"""Message definitions for MCAP schemas, composed the way rosbag2 composes them.

rosbag2 stores, per message type, the type's ``.msg`` file verbatim followed by
the ``.msg`` file of every type it depends on (recursively, each type once).
Each dependency is introduced by a two-line delimiter, the first line being 80
``=`` characters and the second ``MSG: pkg/Type``::

    std_msgs/Header header
    MapMetaData info
    int8[] data
    ================================================================================
    MSG: nav_msgs/MapMetaData
    ...

The dependencies of one definition are visited in sorted order of their
``pkg/Type`` names, depth first, and every delimiter is preceded by a newline
(so a definition file that ends with a newline leaves a blank line before it).
Types without a ``.msg`` file fall back to their ``.idl`` files (encoding
``ros2idl``, delimiter ``IDL: pkg/msg/Type``), as rosbag2 does.

The definition files are read from the ``share/<pkg>/msg/`` folders found with
``ament_index_python`` (``AMENT_PREFIX_PATH``; when that is unset, it is set to
this interpreter's prefix, where the ROS 2 PyPI wheels install ``share/``).
Nothing here needs rclpy.
"""
from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path
from typing import Iterable, Sequence

from .errors import MessageTypeError, SchemaError
from .typenames import TypeName, parse_type_name

#: First line of the delimiter between concatenated definitions.
SEPARATOR = "=" * 80

#: MCAP schema encodings for the two definition formats.
ENCODING_MSG = "ros2msg"
ENCODING_IDL = "ros2idl"

#: Field types of ``.msg`` files that are not messages.
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})

_ARRAY_SUFFIX = re.compile(r"\[[^\]]*\]$")
_IDL_INCLUDE = re.compile(r'^#include\s+["<]([A-Za-z0-9_/]+)\.idl[">]', re.MULTILINE)


def ensure_ament_prefix_path() -> None:
    """Give ``AMENT_PREFIX_PATH`` a default (this interpreter's prefix) when unset.

    The ROS 2 PyPI wheels install ``share/<pkg>`` and the ament resource index
    under ``sys.prefix``; ``ament_index_python`` refuses to search without the
    variable.
    """
    if not os.environ.get("AMENT_PREFIX_PATH"):
        os.environ["AMENT_PREFIX_PATH"] = sys.prefix


def msg_dependencies(text: str, package: str) -> list[str]:
    """The message types that a ``.msg`` definition's fields use.

    Parameters
    ----------
    text : str
        Contents of a ``.msg`` file.
    package : str
        Package of that file; unqualified field types resolve into it, except
        ``Header``, which means ``std_msgs/Header``.

    Returns
    -------
    list of str
        Sorted, distinct ``pkg/Type`` names.

    Raises
    ------
    SchemaError
        If a field type cannot be parsed.
    """
    dependencies = set()
    for number, raw_line in enumerate(text.splitlines(), start=1):
        line = raw_line.strip()
        if not line or line.startswith("#"):
            continue
        field_type = line.split(None, 1)[0]
        base = _ARRAY_SUFFIX.sub("", field_type)
        base = base.split("<=", 1)[0]  # bounded strings: string<=10
        if base in PRIMITIVE_TYPES:
            continue
        if "/" not in base:
            base = "std_msgs/Header" if base == "Header" else f"{package}/{base}"
        try:
            dependencies.add(parse_type_name(base).short)
        except MessageTypeError as exc:
            raise SchemaError(
                f"line {number} of a {package} definition has a field type that cannot be "
                f"parsed: {raw_line.strip()!r}") from exc
    return sorted(dependencies)


def idl_dependencies(text: str) -> list[str]:
    """The ``pkg/msg/Type`` names that an ``.idl`` definition includes, sorted."""
    return sorted(set(_IDL_INCLUDE.findall(text)))


class DefinitionSource:
    """Finds and caches interface definition files.

    Parameters
    ----------
    prefixes : sequence of path-like, optional
        Install prefixes to search, each holding ``share/<pkg>/<interface>/``.
        By default the packages are found through the ament index
        (``AMENT_PREFIX_PATH``).
    """

    def __init__(self, prefixes: Sequence[str | os.PathLike] | None = None) -> None:
        self._prefixes = None if prefixes is None else [Path(p) for p in prefixes]
        self._texts: dict[tuple[str, str], str | None] = {}
        self._full: dict[str, tuple[str, str]] = {}

    def _share_directories(self, package: str) -> Iterable[Path]:
        if self._prefixes is not None:
            return [prefix / "share" / package for prefix in self._prefixes]
        ensure_ament_prefix_path()
        try:
            from ament_index_python.packages import (PackageNotFoundError,
                                                     get_package_share_directory)
        except ImportError:  # no ament_index_python: search the prefixes by hand
            prefixes = os.environ["AMENT_PREFIX_PATH"].split(os.pathsep)
            return [Path(p) / "share" / package for p in prefixes if p]
        try:
            return [Path(get_package_share_directory(package))]
        except (PackageNotFoundError, OSError, ValueError):
            return []

    def find_file(self, type_name: TypeName, extension: str) -> Path | None:
        """Path of ``<share>/<pkg>/<interface>/<Type><extension>``, or None if absent."""
        for share in self._share_directories(type_name.package):
            candidate = share / type_name.interface / f"{type_name.name}{extension}"
            if candidate.is_file():
                return candidate
        return None

    def read_definition(self, type_name: TypeName, extension: str) -> str | None:
        """Text of a definition file (cached), or None if there is none."""
        key = (str(type_name), extension)
        if key not in self._texts:
            path = self.find_file(type_name, extension)
            if path is None:
                self._texts[key] = None
            else:
                try:
                    self._texts[key] = path.read_text(encoding="utf-8")
                except (OSError, UnicodeDecodeError) as exc:
                    raise SchemaError(f"cannot read the definition of {type_name} at {path}: {exc}") from exc
        return self._texts[key]

    def full_definition(self, type_name: str) -> tuple[str, str]:
        """The complete definition of a type: ``(encoding, text)``.

        Parameters
        ----------
        type_name : str
            ``pkg/msg/Type`` or ``pkg/Type``.

        Returns
        -------
        tuple of str
            ``("ros2msg", text)`` or, for a type with only an ``.idl`` file,
            ``("ros2idl", text)``.

        Raises
        ------
        SchemaError
            If the type or one of its dependencies has no definition file.
        MessageTypeError
            If ``type_name`` is malformed.
        """
        root = parse_type_name(type_name)
        key = str(root)
        if key not in self._full:
            if self.read_definition(root, ".msg") is not None:
                self._full[key] = (ENCODING_MSG, self._compose_msg(root))
            elif self.read_definition(root, ".idl") is not None:
                self._full[key] = (ENCODING_IDL, self._compose_idl(root))
            else:
                raise SchemaError(
                    f"no definition of {root} found (looked for {root.interface}/{root.name}.msg "
                    f"in the share/{root.package} folder; is the package installed and "
                    f"AMENT_PREFIX_PATH set?)")
        return self._full[key]

    def _compose_msg(self, root: TypeName) -> str:
        seen = {root.short}
        parts: list[str] = []

        def append(type_name: TypeName) -> None:
            text = self.read_definition(type_name, ".msg")
            if text is None:
                raise SchemaError(f"no .msg definition of {type_name} (needed by {root})")
            parts.append(text)
            for dependency in msg_dependencies(text, type_name.package):
                if dependency in seen:
                    continue
                seen.add(dependency)
                parts.append(f"\n{SEPARATOR}\nMSG: {dependency}\n")
                append(parse_type_name(dependency))

        append(root)
        return "".join(parts)

    def _compose_idl(self, root: TypeName) -> str:
        seen = {str(root)}
        parts = [f"{SEPARATOR}\nIDL: {root}\n"]

        def append(type_name: TypeName) -> None:
            text = self.read_definition(type_name, ".idl")
            if text is None:
                raise SchemaError(f"no .idl definition of {type_name} (needed by {root})")
            parts.append(text)
            for dependency in idl_dependencies(text):
                if dependency in seen:
                    continue
                seen.add(dependency)
                parts.append(f"\n{SEPARATOR}\nIDL: {dependency}\n")
                append(parse_type_name(dependency))

        append(root)
        return "".join(parts)

    def type_description_hash(self, type_name: str) -> str:
        """The ``RIHS01_...`` type hash from ``share/<pkg>/msg/<Type>.json``, or ``""``.

        rosidl writes this file next to the ``.msg``; the hash is what the ROS
        graph reports as the topic's type hash.
        """
        parsed = parse_type_name(type_name)
        path = self.find_file(parsed, ".json")
        if path is None:
            return ""
        try:
            document = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return ""
        for entry in document.get("type_hashes", []) if isinstance(document, dict) else []:
            if isinstance(entry, dict) and entry.get("type_name") == str(parsed):
                value = entry.get("hash_string", "")
                return value if isinstance(value, str) else ""
        return ""


_DEFAULT_SOURCE = DefinitionSource()


def message_definition(type_name: str, source: DefinitionSource | None = None) -> tuple[str, str]:
    """``(encoding, text)`` of the complete definition of ``type_name``.

    See :meth:`DefinitionSource.full_definition`; the default source looks the
    packages up through the ament index.
    """
    return (source or _DEFAULT_SOURCE).full_definition(type_name)


def type_description_hash(type_name: str, source: DefinitionSource | None = None) -> str:
    """The ``RIHS01_...`` hash of ``type_name`` if rosidl installed one, else ``""``."""
    return (source or _DEFAULT_SOURCE).type_description_hash(type_name)
