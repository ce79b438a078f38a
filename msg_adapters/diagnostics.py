"""``diagnostic_msgs`` for the planner's status (``/diagnostics``)."""
from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

from ._checks import copy_header

#: Level names accepted by :func:`planning_status` -> ``DiagnosticStatus`` byte.
LEVELS = {
    "OK": DiagnosticStatus.OK,
    "WARN": DiagnosticStatus.WARN,
    "ERROR": DiagnosticStatus.ERROR,
}


def _value_text(key: str, value: str | float | int) -> str:
    """Text of one diagnostic value: strings verbatim, numbers in shortest round-trip form."""
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"values[{key!r}]: expected str or number, got {type(value).__name__}") from None
    if not np.isfinite(number):
        raise ValueError(f"values[{key!r}]: must be finite, got {number!r}")
    return repr(number)


def planning_status(
    name: str,
    level: str,
    message: str,
    values: Mapping[str, str | float] | None = None,
    hardware_id: str = "",
) -> DiagnosticStatus:
    """A ``diagnostic_msgs/DiagnosticStatus``.

    Parameters
    ----------
    name : str
        Status name, e.g. ``"brm_planner: planning"`` (non-empty).
    level : {"OK", "WARN", "ERROR"}
        Severity (case-insensitive).
    message : str
        One-line human summary.
    values : mapping of str to str or number, optional
        Key/value details, in insertion order; numbers are written with
        ``repr`` (shortest exact form), so ``0.1 -> "0.1"``.
    hardware_id : str
        Optional hardware id.

    Raises
    ------
    ValueError
        On an unknown level, empty name or key, or a non-finite number.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"name: must be a non-empty string, got {name!r}")
    level_key = level.upper() if isinstance(level, str) else None
    if level_key not in LEVELS:
        raise ValueError(f"level: must be one of {sorted(LEVELS)}, got {level!r}")
    key_values = []
    for key, value in (values or {}).items():
        if not isinstance(key, str) or not key:
            raise ValueError(f"values: keys must be non-empty strings, got {key!r}")
        key_values.append(KeyValue(key=key, value=_value_text(key, value)))
    return DiagnosticStatus(
        level=LEVELS[level_key],
        name=name,
        message=str(message),
        hardware_id=hardware_id,
        values=key_values,
    )


def diagnostic_array(header: Header, statuses: Iterable[DiagnosticStatus]) -> DiagnosticArray:
    """A ``diagnostic_msgs/DiagnosticArray`` of ``statuses`` (header copied)."""
    return DiagnosticArray(header=copy_header(header), status=list(statuses))
