"""Beacon (UWB anchor) positions from a YAML file.

Accepted layouts::

    beacons:                 # a mapping with a "beacons" list of entries
      - {id: 0, x: 1.0, y: 2.0}
      - {x: 3.5, y: 2.0}     # id optional: defaults to the list index
      - [7.0, 1.5]           # a bare [x, y] pair also works (id = index)

    - [1.0, 2.0]             # or the whole file is a plain list of [x, y]
    - [3.5, 2.0]

Positions are world coordinates in metres (the map frame). Extra keys in an
entry (``z``, ``name``, ...) are ignored.
"""
from __future__ import annotations

import math
import os
from typing import Any

import numpy as np


class BeaconFileError(ValueError):
    """A beacon file that cannot be used; the message names the entry."""


def load_beacons_yaml(path: str | os.PathLike) -> tuple[list[int], np.ndarray]:
    """Read beacon ids and positions.

    Parameters
    ----------
    path : str or path-like
        YAML file in one of the layouts of the module docstring.

    Returns
    -------
    ids : list of int
        One id per beacon, unique.
    xy : ndarray, shape (B, 2), float
        Beacon positions (x, y) in metres, finite. B may be 0.

    Raises
    ------
    BeaconFileError (a ValueError)
        Unreadable or malformed file, or an entry with a missing, non-numeric
        or non-finite coordinate, a bad id, or a duplicate id; the message
        names the entry (``beacons[3]``) and the file.
    """
    import yaml  # local: only file loading needs PyYAML

    from brm_ros.parameters.files import safe_load_yaml

    path = os.fspath(path)
    try:
        with open(path, "r", encoding="utf-8") as stream:
            doc = safe_load_yaml(stream)
    except OSError as exc:
        raise BeaconFileError(f"cannot read beacon file: {exc.strerror or exc} (in {path})") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise BeaconFileError(f"malformed YAML: {exc} (in {path})") from None
    try:
        return parse_beacons(doc)
    except BeaconFileError as exc:
        raise BeaconFileError(f"{exc} (in {path})") from None


def parse_beacons(doc: Any) -> tuple[list[int], np.ndarray]:
    """Beacon ids and positions from an already-parsed YAML document.

    Parameters
    ----------
    doc : dict or list
        ``{"beacons": [...]}`` or a plain list of entries.

    Returns
    -------
    ids : list of int
    xy : ndarray, shape (B, 2), float
    """
    if isinstance(doc, dict):
        if "beacons" not in doc:
            raise BeaconFileError("beacons: required key is missing")
        entries = doc["beacons"]
    else:
        entries = doc
    if entries is None:
        entries = []
    if not isinstance(entries, list):
        raise BeaconFileError(f"beacons: expected a list of beacons, got {type(entries).__name__}")

    ids: list[int] = []
    xy = np.zeros((len(entries), 2))
    first_entry_of_id: dict[int, int] = {}
    for index, entry in enumerate(entries):
        where = f"beacons[{index}]"
        beacon_id, xy[index] = _parse_entry(entry, index, where)
        if beacon_id in first_entry_of_id:
            raise BeaconFileError(
                f"{where}: duplicate id {beacon_id} (already used by beacons[{first_entry_of_id[beacon_id]}])"
            )
        first_entry_of_id[beacon_id] = index
        ids.append(beacon_id)
    return ids, xy


def _parse_entry(entry: Any, index: int, where: str) -> tuple[int, tuple[float, float]]:
    """(id, (x, y)) of one list entry: a mapping with x, y [, id] or an [x, y] pair."""
    if isinstance(entry, dict):
        for key in ("x", "y"):
            if key not in entry:
                raise BeaconFileError(f"{where}: missing '{key}'")
        beacon_id = entry.get("id", index)
        if isinstance(beacon_id, bool) or not isinstance(beacon_id, int):
            raise BeaconFileError(f"{where}: id must be an integer, got {beacon_id!r}")
        return beacon_id, (_coordinate(entry["x"], where, "x"), _coordinate(entry["y"], where, "y"))
    if isinstance(entry, (list, tuple)):
        if len(entry) != 2:
            raise BeaconFileError(f"{where}: expected an [x, y] pair, got {len(entry)} values")
        return index, (_coordinate(entry[0], where, "x"), _coordinate(entry[1], where, "y"))
    raise BeaconFileError(f"{where}: expected {{x: .., y: ..}} or [x, y], got {entry!r}")


def _coordinate(value: Any, where: str, key: str) -> float:
    """A finite float coordinate, or an error naming the entry and key."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise BeaconFileError(f"{where}: '{key}' must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise BeaconFileError(f"{where}: '{key}' must be finite, got {value!r}")
    return value
