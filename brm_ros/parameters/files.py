"""Reading ROS 2 parameters files without ROS.

The files are ROS 2 parameters files: ``config/brm_model.yaml`` holds the
shared model (``/**: ros__parameters: motion: ... range: ...``), and
``config/<node>.yaml`` each node's own parameters (``brm_planner:
ros__parameters: ...``). The nodes read them through ``--params-file`` (the
model file first) and the offline tools here (:func:`brm_ros.nodes.schemas.load_node_parameters`, which also checks them),
so both use the same values. Nested keys are flattened to the dotted names
ROS gives them (``motion.down_floor``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import yaml

from brm_ros.resources import config_file

#: The planner's parameters file inside the config folder.
PLANNER_PARAMS_FILE = "brm_planner.yaml"
#: PyYAML's safe loader on libyaml's C parser where PyYAML was built with it (its wheels are), else the
#: pure-Python one: the same safe constructors and resolver, ~7x faster to read a file (every node and every
#: simulated run reads several).
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def safe_load_yaml(stream: str | Any) -> Any:
    """``yaml.safe_load`` with :data:`SAFE_LOADER`: a document from a string or a text stream."""
    return yaml.load(stream, Loader=SAFE_LOADER)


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
        document = safe_load_yaml(path.read_text())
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


def read_node_files(node_name: str, params_file: str | Path | None = None,
                    model_file: str | Path | None = None) -> tuple[dict[str, Any], Path, Path]:
    """The values a node started with the shipped files would have, unchecked.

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

    Returns
    -------
    params : dict
        Dotted names to values: those of the two files (defaults are not filled in).
    model_path, params_path : Path
        The two files read (for error messages).

    Raises
    ------
    ValueError
        Unreadable files.
    """
    model_path = Path(model_file) if model_file is not None else default_model_file()
    params_path = Path(params_file) if params_file is not None else default_node_params_file(node_name)
    return {**load_parameters(model_path, node_name), **load_parameters(params_path, node_name)}, model_path, params_path
