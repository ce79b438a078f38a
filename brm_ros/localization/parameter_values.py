"""Typed reading of flattened node parameters (dotted names -> values).

Shared by the ``brm_sim`` and ``brm_localizer`` settings. The values come
either from ROS (``Node.get_parameter(...).value``; arrays may arrive as
``array.array``) or from :func:`brm_ros.config.load_parameters`; every
failure is a ``ValueError`` naming the parameter.
"""
from __future__ import annotations

from dataclasses import fields
from typing import Any, Mapping

import numpy as np

from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel


def model_defaults() -> dict[str, Any]:
    """``motion.*`` and ``range.*`` defaults (the core dataclasses' defaults)."""
    defaults: dict[str, Any] = {}
    for prefix, cls in (("motion", ControlNoise), ("range", RangeModel)):
        instance = cls()
        defaults.update({f"{prefix}.{f.name}": getattr(instance, f.name) for f in fields(cls)})
    return defaults


def check_known(params: Mapping[str, Any], defaults: Mapping[str, Any], node: str) -> None:
    """Raise ``ValueError`` for a parameter name the node does not know (a typo)."""
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise ValueError(f"{node}: unknown parameter(s) {', '.join(unknown)}")


def number(params: Mapping[str, Any], key: str) -> float:
    """A finite float (ints accepted, bools not)."""
    value = params[key]
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{key}: expected a number, got {value!r}")
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{key}: must be finite, got {value!r}")
    return value


def positive_number(params: Mapping[str, Any], key: str) -> float:
    """A finite float > 0."""
    value = number(params, key)
    if value <= 0:
        raise ValueError(f"{key}: must be > 0, got {value!r}")
    return value


def integer(params: Mapping[str, Any], key: str, minimum: int | None = None) -> int:
    """An int (a float with an integral value is accepted), optionally >= ``minimum``."""
    value = params[key]
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not float(value).is_integer():
        raise ValueError(f"{key}: expected an integer, got {value!r}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ValueError(f"{key}: must be >= {minimum}, got {value}")
    return value


def boolean(params: Mapping[str, Any], key: str) -> bool:
    """A bool (true/false only)."""
    value = params[key]
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{key}: expected true or false, got {value!r}")
    return bool(value)


def text(params: Mapping[str, Any], key: str, choices: tuple[str, ...] | None = None,
         allow_empty: bool = True) -> str:
    """A string, optionally one of ``choices``."""
    value = params[key]
    if not isinstance(value, str):
        raise ValueError(f"{key}: expected a string, got {value!r}")
    if not allow_empty and not value:
        raise ValueError(f"{key}: must not be empty")
    if choices is not None and value not in choices:
        raise ValueError(f"{key}: expected one of {', '.join(choices)}, got {value!r}")
    return value


def vector(params: Mapping[str, Any], key: str, lengths: tuple[int, ...]) -> np.ndarray:
    """A finite float vector whose length is one of ``lengths``."""
    value = params[key]
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{key}: expected a list of numbers, got {value!r}")
    try:
        array = np.asarray(list(value), dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{key}: expected a list of numbers, got {value!r}") from None
    if array.ndim != 1 or array.shape[0] not in lengths:
        raise ValueError(f"{key}: expected {' or '.join(map(str, lengths))} numbers, got {len(array)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{key}: values must be finite, got {list(value)!r}")
    return array


def period_multiple(control_rate: float, rate: float, key: str) -> int:
    """How many control periods one period at ``rate`` spans (an integer >= 1)."""
    ratio = control_rate / rate
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"{key}: {rate} Hz must divide control_rate {control_rate} Hz "
                         f"(control_rate / {key} must be a whole number >= 1)")
    return int(round(ratio))
