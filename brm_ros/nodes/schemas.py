"""Each node's parameter schema, looked up by node name, and the shipped files read and checked against it.

The schemas are declared by their owners: :data:`brm_ros.planning.schema.PLANNER`,
:data:`brm_ros.sim.schema.SIM` and :data:`brm_ros.localization.schema.LOCALIZER` (the
model sections of :mod:`brm_ros.parameters.model` in each). The nodes look their schema up here
(:func:`node_schema`) when they need it, so a schema swapped in at its owner is the one used everywhere.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from brm_ros.localization import schema as localizer_schema
from brm_ros.parameters.files import MODEL_FILE_NAME, read_node_files
from brm_ros.parameters.spec import Schema
from brm_ros.planning import schema as planner_schema
from brm_ros.sim import schema as sim_schema

#: The file holding the model sections for every node (``/**:``).
MODEL_FILE = MODEL_FILE_NAME
#: The nodes, in the order of the documentation.
NODE_NAMES = ("brm_planner", "brm_sim", "brm_localizer")


def node_schemas() -> dict[str, Schema]:
    """The schema of each node, by node name, as its owner declares it now (read at every call)."""
    return {schema.node: schema
            for schema in (planner_schema.PLANNER, sim_schema.SIM, localizer_schema.LOCALIZER)}


def node_schema(node: str) -> Schema:
    """The schema of ``node`` (``brm_planner``, ``brm_sim``, ``brm_localizer``).

    Raises
    ------
    KeyError
        Another name.
    """
    schemas = node_schemas()
    try:
        return schemas[node]
    except KeyError:
        raise KeyError(f"no parameter schema for node {node!r} (known: {', '.join(schemas)})") from None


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
    params, model_path, params_path = read_node_files(node_name, params_file, model_file)
    if validate:
        try:
            params = node_schema(node_name).check(params)
        except ValueError as error:
            raise ValueError(f"{error} (params files {model_path}, {params_path})") from None
    return params

