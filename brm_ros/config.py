"""Reading the planner's parameters file without ROS.

The file is a ROS 2 parameters file (``brm_planner: ros__parameters: ...``);
the ROS node reads it through ``--params-file`` and the offline tools read it
here, so both use the same values. Nested keys are flattened to the dotted
names ROS gives them (``motion.down_floor``).
"""
from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any, Mapping

import yaml

from .core.motion_model import ControlNoise
from .core.range_model import RangeModel
from .resources import config_file

#: The planner's parameters file inside the config folder.
PLANNER_PARAMS_FILE = "brm_planner.yaml"


def default_params_file() -> Path:
    """Path of the shipped ``config/brm_planner.yaml`` of this install (see :mod:`brm_ros.resources`)."""
    return config_file(PLANNER_PARAMS_FILE)


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested mappings to dotted keys: ``{"a": {"b": 1}} -> {"a.b": 1}``."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def load_parameters(path: str | Path | None = None, node_name: str = "brm_planner") -> dict[str, Any]:
    """Read the ``ros__parameters`` of ``node_name`` (or ``/**``) from a params file.

    Parameters
    ----------
    path : str or Path, optional
        Parameters file; the shipped default when omitted.
    node_name : str
        Node whose section is read.

    Returns
    -------
    dict
        Dotted parameter names to values.

    Raises
    ------
    ValueError
        Unreadable file, malformed YAML, or no section for the node.
    """
    path = Path(path) if path is not None else default_params_file()
    try:
        document = yaml.safe_load(path.read_text())
    except OSError as error:
        raise ValueError(f"params file {path}: cannot read ({error.strerror})") from None
    except yaml.YAMLError as error:
        raise ValueError(f"params file {path}: malformed YAML ({error})") from None
    if not isinstance(document, Mapping):
        raise ValueError(f"params file {path}: expected a mapping of node names")
    for key in (node_name, "/" + node_name, "/**"):
        section = document.get(key)
        if isinstance(section, Mapping) and isinstance(section.get("ros__parameters"), Mapping):
            return flatten(section["ros__parameters"])
    raise ValueError(f"params file {path}: no '{node_name}: ros__parameters:' section")


def _section(params: Mapping[str, Any], prefix: str, cls):
    known = {f.name for f in fields(cls)}
    values = {}
    for key, value in params.items():
        if key.startswith(prefix + "."):
            name = key[len(prefix) + 1:]
            if name not in known:
                raise ValueError(f"{key}: unknown parameter (known: {', '.join(sorted(known))})")
            values[name] = value
    try:
        return cls(**values)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{prefix}.{error}") from None


def control_noise_from(params: Mapping[str, Any]) -> ControlNoise:
    """Build the :class:`ControlNoise` from ``motion.*`` parameters (defaults for the rest)."""
    return _section(params, "motion", ControlNoise)


def range_model_from(params: Mapping[str, Any]) -> RangeModel:
    """Build the :class:`RangeModel` from ``range.*`` parameters (defaults for the rest)."""
    return _section(params, "range", RangeModel)
