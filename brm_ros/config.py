"""Reading the parameters files without ROS.

The files are ROS 2 parameters files: ``config/brm_model.yaml`` holds the
shared model (``/**: ros__parameters: motion: ... range: ...``), and
``config/<node>.yaml`` each node's own parameters (``brm_planner:
ros__parameters: ...``). The nodes read them through ``--params-file`` (the
model file first) and the offline tools here (:func:`load_node_parameters`),
so both use the same values. Nested keys are flattened to the dotted names
ROS gives them (``motion.down_floor``).
"""
from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Any, Mapping

import yaml

from .core.motion_model import ControlNoise
from .core.range_model import RangeModel
from .parameters import node_schema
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
    """Read the ``ros__parameters`` that apply to ``node_name`` in a params file.

    As ROS does, the wildcard section ``/**`` applies to every node and the
    node's own section (``node_name`` or ``/node_name``) to that node; both
    are read, the node's values winning.

    Parameters
    ----------
    path : str or Path, optional
        Parameters file; the shipped default when omitted.
    node_name : str
        Node whose sections are read.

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
    params: dict[str, Any] = {}
    found = False
    for key in ("/**", node_name, "/" + node_name):
        section = document.get(key)
        if isinstance(section, Mapping) and isinstance(section.get("ros__parameters"), Mapping):
            params.update(flatten(section["ros__parameters"]))
            found = True
    if not found:
        raise ValueError(f"params file {path}: no '{node_name}: ros__parameters:' (or '/**') section")
    return params


#: The shared model file (``motion.*``, ``range.*`` in a ``/**:`` section), beside the node files.
MODEL_FILE_NAME = "brm_model.yaml"


def default_model_file() -> Path:
    """Path of ``config/brm_model.yaml``: in the folder of :func:`default_params_file`."""
    return default_params_file().with_name(MODEL_FILE_NAME)


def default_node_params_file(node_name: str) -> Path:
    """Path of ``config/<node_name>.yaml``: in the folder of :func:`default_params_file`."""
    return default_params_file().with_name(f"{node_name}.yaml")


def load_node_parameters(node_name: str = "brm_planner", params_file: str | Path | None = None,
                         model_file: str | Path | None = None, validate: bool = True) -> dict[str, Any]:
    """The parameters a node started with the shipped files would have, without ROS.

    Reads the model file, then the node's params file over it: what
    ``--params-file brm_model.yaml --params-file <node>.yaml`` gives the node.

    Parameters
    ----------
    node_name : str
        ``brm_planner``, ``brm_sim`` or ``brm_localizer``.
    params_file : str or Path, optional
        The node's file; ``config/<node_name>.yaml`` when omitted.
    model_file : str or Path, optional
        The model file; ``config/brm_model.yaml`` when omitted.
    validate : bool
        Check every value against the node's schema (unknown names refused);
        values come back in their canonical type (an int given for a double
        is a float).

    Returns
    -------
    dict
        Dotted names to values: those of the two files (defaults are not filled in).

    Raises
    ------
    ValueError
        Unreadable files, or (``validate``) an unknown or bad parameter.
    """
    model_path = Path(model_file) if model_file is not None else default_model_file()
    params_path = Path(params_file) if params_file is not None else default_node_params_file(node_name)
    params = {**load_parameters(model_path, node_name), **load_parameters(params_path, node_name)}
    if validate:
        try:
            params = node_schema(node_name).check(params)
        except ValueError as error:
            raise ValueError(f"{error} (params files {model_path}, {params_path})") from None
    return params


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
